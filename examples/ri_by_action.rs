//! Diagnostic: the intrinsic reward a checkpoint's curiosity network (ICM, ICM-pixels or RND)
//! gives to maze transitions, by action, on the checkpoint's own policy or on uniform-random
//! actions from the same spawns. Where a policy has collapsed onto a few actions, the two
//! means say whether its own transitions still pay more than random ones (a reward the
//! predictor cannot learn away) or less (the policy is not following the reward).
//!
//! ```sh
//! cargo run --release --example ri_by_action -- CHECKPOINT.bin TASK policy|random [ENVS] [STEPS] [SEED]
//! ```
//! CHECKPOINT is a run checkpoint (`RUN/checkpoints/ckpt_*.bin`); prints one line per action
//! (and, for RND, how its whitened inputs look). A run with the episodic bonus is scored with
//! it, as it trained (from an empty memory: the envs start new episodes); `RI_RECENT=N` scores
//! it with `--episodic-recent N` instead, `RI_EPS=E` with `--episodic-eps E`. With
//! `RI_REFIT=1` it then runs 30 updates on that one rollout and prints the curiosity loss:
//! whether the network can fit it at all.
use std::path::Path;

use anyhow::{Context, bail};
use burn::module::Module;
use burn::tensor::{Device, Int, Tensor, TensorData};
use gpucur::algo::episodic::{Episodic, EpisodicMemory};
use gpucur::algo::rewards::{
    ChunkInputs, CuriosityNet, Envs, Episodes, OwnedModels, curiosity, episodic_bonus,
};
use gpucur::env::{EnvConfig, make_env};
use gpucur::gpu::Backend;
use gpucur::learner::RolloutBuilder;
use gpucur::train::run_dir::Container;
use gpucur::train::trainer::load_learner;

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 4 {
        bail!("usage: ri_by_action CHECKPOINT TASK policy|random [ENVS] [STEPS] [SEED]");
    }
    let ckpt = Path::new(&a[1]);
    let use_policy = match a[3].as_str() {
        "policy" => true,
        "random" => false,
        other => bail!("the third argument must be policy or random, not {other:?}"),
    };
    let num = |i: usize, default: usize| -> anyhow::Result<usize> {
        a.get(i).map_or(Ok(default), |s| {
            s.parse()
                .with_context(|| format!("argument {i}: {s:?} is not a count"))
        })
    };
    let (n, t_len, seed) = (num(4, 16)?, num(5, 128)?, num(6, 3)? as u32);
    let dev = Device::flex();
    let l = load_learner(&Container::read(ckpt)?, ckpt, dev.clone())?;
    let cfg = EnvConfig {
        task: a[2].clone(),
        ..Default::default()
    };
    let mut env = make_env(&cfg, &Backend::Cpu, n)?;
    env.reset(seed)?;
    let na = env.spec().num_actions;
    let ints = |v: Vec<i32>| Tensor::<1, Int>::from_data(TensorData::new(v, [n]), &dev);
    let mut rng = seed as u64 * 2_654_435_761 + 1;
    let mut state = l.initial_state(n);
    let mut b = RolloutBuilder::new(state.clone());
    let mut taken = Vec::new();
    for t in 0..t_len {
        let obs = l.obs_from_bytes(&env.observations()?, n)?;
        let acts: Vec<u32> = if use_policy {
            let out = l.act(obs.clone(), state, 1000 * seed as u64 + t as u64)?;
            state = out.state;
            out.actions
                .into_data()
                .try_to_vec::<i32>()?
                .into_iter()
                .map(|x| x as u32)
                .collect()
        } else {
            (0..n)
                .map(|_| {
                    rng = rng
                        .wrapping_mul(6_364_136_223_846_793_005)
                        .wrapping_add(1_442_695_040_888_963_407);
                    ((rng >> 33) % na as u64) as u32
                })
                .collect()
        };
        env.step(&acts)?;
        let v = env.step_view()?;
        let ended: Vec<f32> = v
            .terminated
            .iter()
            .zip(v.truncated.iter())
            .map(|(&a, &b)| f32::from(u8::from(a != 0 || b != 0)))
            .collect();
        let rew = Tensor::<1>::from_data(TensorData::new(v.rewards.to_vec(), [n]), &dev);
        let term = ints(v.terminated.iter().map(|&x| x as i32).collect());
        let trunc = ints(v.truncated.iter().map(|&x| x as i32).collect());
        b.push(
            obs,
            ints(acts.iter().map(|&x| x as i32).collect()),
            rew,
            term,
            trunc,
        );
        taken.extend(acts);
        if use_policy {
            state = state.reset_where(Tensor::<1>::from_data(TensorData::new(ended, [n]), &dev));
        }
    }
    let r = b.finish(l.obs_from_bytes(&env.observations()?, n)?)?;
    let lc = l.config().clone();
    let ep = Episodes::new(&lc, &r, 0, 0);
    let inp = ChunkInputs::of(&r, &ep, &Envs::Range(0, n));
    let models = OwnedModels(
        l.icm().map(|m| m.valid()),
        l.pixel_icm().map(|m| m.valid()),
        l.rnd().map(|m| m.valid()),
    );
    if let Some(rnd) = models.2.as_ref() {
        // How the whitened inputs look: mean |x| and the share of pixels at the clip.
        let x = rnd.input(inp.frames.clone().narrow(0, n, t_len * n));
        let v = x.into_data().try_to_vec::<f32>()?;
        let clip = gpucur::model::rnd::OBS_CLIP;
        let mean_abs = v.iter().map(|x| x.abs() as f64).sum::<f64>() / v.len() as f64;
        let clipped = v.iter().filter(|x| x.abs() >= clip).count() as f64 / v.len() as f64;
        let sd: Vec<f32> = rnd.obs_var.val().into_data().try_to_vec::<f32>()?;
        let small = sd.iter().filter(|&&v| v.sqrt() < 0.01).count();
        println!(
            "rnd inputs: mean |x| {mean_abs:.3}, {:.2}% at ±{clip}; {small} of {} pixels have σ < 0.01",
            100.0 * clipped,
            sd.len()
        );
    }
    let net = CuriosityNet::of(models.as_ref(), None);
    let mask = inp.mask.clone();
    let out = curiosity(&net, &lc, inp.frames, n, t_len * n, inp.actions, mask, na);
    // With the episodic bonus, the reward the run trained on: the bonus (`only`) or the
    // curiosity reward times it (`product`), from an empty memory (the envs were just reset).
    let rw = match (lc.episodic, out.embed) {
        (Episodic::Off, _) | (_, None) => out.reward,
        (mode, Some(embed)) => {
            let mut mem = EpisodicMemory::default();
            let ended = ep.ended.clone();
            let var = |name: &str| std::env::var(name).ok();
            let mut p = lc.episodic_params();
            if let Some(v) = var("RI_RECENT") {
                p.recent = v.parse().with_context(|| format!("RI_RECENT={v:?}"))?;
            }
            if let Some(v) = var("RI_EPS") {
                p.eps = v.parse().with_context(|| format!("RI_EPS={v:?}"))?;
            }
            let bonus = episodic_bonus(&mut mem, &p, vec![embed], &ended)?.reshape([t_len * n]);
            println!(
                "episodic {mode}: running mean k-NN distance {:.4} after this rollout",
                mem.mean_d2
            );
            if mode == Episodic::Only {
                bonus
            } else {
                out.reward * bonus
            }
        }
    };
    let rw = rw.into_data().try_to_vec::<f32>()?;
    let mask = inp.mask.into_data().try_to_vec::<f32>()?;
    let (mut sum, mut cnt) = (vec![0f64; na], vec![0usize; na]);
    for (i, (&r, &m)) in rw.iter().zip(&mask).enumerate() {
        if m > 0.0 {
            sum[taken[i] as usize] += r as f64;
            cnt[taken[i] as usize] += 1;
        }
    }
    let all: f64 = sum.iter().sum::<f64>() / cnt.iter().sum::<usize>().max(1) as f64;
    println!(
        "{} actions, curiosity {}: mean r_i {all:.6}",
        a[3], lc.curiosity
    );
    for (k, name) in env.spec().action_names.iter().enumerate() {
        let mean = sum[k] / cnt[k].max(1) as f64;
        println!("  {name:14} {:6} transitions, mean r_i {mean:.6}", cnt[k]);
    }
    if std::env::var_os("RI_REFIT").is_some() {
        // Refit on this one rollout: does the curiosity loss fall on a fixed batch?
        let mut l = l;
        for k in 0..30 {
            let st = l.update(&r)?;
            if k % 5 == 0 || k == 29 {
                println!("refit {k}: forward loss {:.4}", st.forward_loss);
            }
        }
    }
    Ok(())
}
