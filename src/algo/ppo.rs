//! PPO (+ curiosity), as large-scale-curiosity and CleanRL do it.
//!
//! 1. **The rollout pass** (no gradient), chunk by chunk over the envs: the policy as it acted
//!    gives the values (both heads) and the log-probabilities of the actions taken; the
//!    curiosity network as it is before this update gives the intrinsic rewards. Then the
//!    normaliser takes in this rollout's intrinsic returns and divides the rewards by its std,
//!    and [`crate::algo::rewards::targets`] gives the advantages and λ-return value targets.
//! 2. **`epochs` passes**, each over `minibatches` minibatches of whole env sequences (every
//!    transition once per epoch, [`env_minibatches`]; an LSTM policy replays each sequence
//!    from its rollout start state). For each minibatch: advantages standardised within it
//!    (`norm_adv`), the clipped surrogate, the (optionally clipped) value loss, the entropy
//!    bonus, and the curiosity losses on the same transitions; each module's gradient is
//!    clipped to its global norm and each Adam takes a step. With `minibatch_by = transitions`
//!    (feed-forward policy) a minibatch is instead a set of single transitions drawn from the
//!    whole rollout (`transition_epoch`), and the curiosity network trains as in step 3.
//! 3. With `icm_minibatches` > 0 the curiosity network leaves step 2 and trains on its own: each
//!    of its epochs in that many minibatches of whole env sequences, one Adam step each
//!    ([`curiosity_passes`]), so that its optimiser steps do not fall as the batch grows.
//!
//! Everything stays on the device; the update's statistics are read back once at the end. A
//! non-finite loss restores the weights, optimiser and normaliser state from before the update.

use burn::tensor::{DType, Int, Tensor, TensorData};

use crate::algo::a2c::{check_finite, env_chunk};
use crate::algo::adam::Grads;
use crate::algo::config::{LearnerConfig, MinibatchBy};
use crate::algo::episodic::Episodic;
use crate::algo::losses::{log_prob, ppo_sums, value_sum};
use crate::algo::rewards::{
    ChunkInputs, CuriosityNet, Envs, Episodes, Models, Sums, Targets, ValueTarget, action_centred,
    col, curiosity, episodic_bonus, observe_intrinsic, targets,
};
use crate::env::rng::{rng_key, rng_u32};
use crate::error::Result;
use crate::learner::{Learner, Rollout, UpdateStats};
use crate::model::obs::{OBS_WORDS, unpack};
use crate::model::policy::{PolicyOut, PolicyState};
use crate::model::total_sum;

/// The env indices of each minibatch of epoch `epoch` of update `update`: a permutation of
/// `0 .. n` drawn from `seed` (the learner's), cut into `m` runs whose sizes differ by at most
/// one. Every env (so every transition of its sequence) is in exactly one minibatch. With
/// `n = T · N` it draws transition minibatches the same way (`transition_epoch`).
pub fn env_minibatches(
    seed: u64,
    update: u64,
    epoch: usize,
    n: usize,
    m: usize,
) -> Vec<Vec<usize>> {
    let m = m.clamp(1, n.max(1));
    let key = rng_key(
        seed as u32 ^ 0x7070_6f21,
        (seed >> 32) as u32,
        update as u32,
        (epoch as u32) ^ (((update >> 32) as u32) << 16),
    );
    let mut perm: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = (rng_u32(key, i as u32) as u64 * (i as u64 + 1) >> 32) as usize;
        perm.swap(i, j);
    }
    let (base, extra) = (n / m, n % m);
    let mut out = Vec::with_capacity(m);
    let mut at = 0;
    for k in 0..m {
        let len = base + usize::from(k < extra);
        out.push(perm[at..at + len].to_vec());
        at += len;
    }
    out
}

/// `[v.len()]` the env indices `v` as a tensor on `dev`.
fn env_index(v: &[usize], dev: &burn::tensor::Device) -> Tensor<1, Int> {
    Tensor::<1, Int>::from_data(
        TensorData::new(v.iter().map(|&e| e as i32).collect::<Vec<i32>>(), [v.len()]),
        (dev, DType::I32),
    )
}

/// What the rollout pass leaves for the minibatch passes, `[T, N]` each.
struct Pass {
    old_logp: Tensor<2>,
    values: Tensor<2>,
    values_int: Option<Tensor<2>>,
    targets: Targets,
}

/// One PPO update of `l` on `r` (the caller, [`Learner::update`], counts it).
pub fn update(l: &mut Learner, r: &Rollout) -> Result<UpdateStats> {
    let (t_len, n) = l.check_rollout(r)?;
    let cfg = l.cfg.clone();
    let dev = l.device.clone();
    let ep = Episodes::new(&cfg, r, l.seed, l.updates);
    let chunk = env_chunk(l, n, t_len);
    let before = (
        l.policy.clone(),
        l.models_owned(),
        l.adam_policy.clone(),
        l.adam_icm.clone(),
        l.norm.clone(),
    );
    let episodic_before = (cfg.episodic != Episodic::Off).then(|| l.episodic.clone());
    let mut sums = Sums::default();

    // 1. The rollout pass.
    let (pass, raw_sum) = rollout_pass(l, r, &ep, chunk, t_len, n)?;

    // 2. Epochs of minibatches.
    let mut norms_p = Vec::new();
    let mut norms_i = Vec::new();
    let lr = l.current_lr();
    let idx_tensor = |v: &[usize]| env_index(v, &dev);
    let cur_epochs = cfg.curiosity_epochs();
    for epoch in 0..cfg.epochs {
        if cfg.minibatch_by == MinibatchBy::Transitions {
            transition_epoch(
                l,
                r,
                &pass,
                epoch,
                chunk * t_len,
                lr,
                &mut sums,
                &mut norms_p,
            );
            continue;
        }
        let train_curiosity = epoch < cur_epochs && cfg.curiosity_minibatches() == 0;
        for mb in env_minibatches(l.seed, l.updates, epoch, n, cfg.minibatches) {
            let m = mb.len();
            let mb_envs = Envs::Index(idx_tensor(&mb));
            let mut adv = mb_envs.take(pass.targets.advantages.clone(), 1);
            if cfg.norm_adv {
                adv = standardise(adv, t_len * m);
            }
            let mask_mb = mb_envs.take(ep.in_episode.clone(), 1);
            let inv_count = total_sum(mask_mb).clamp_min(1.0).recip();
            let inv_rows = 1.0 / (t_len * m) as f32;
            let mut g_policy = Grads::default();
            let mut g_icm = Grads::default();
            for s0 in (0..m).step_by(chunk) {
                let mc = chunk.min(m - s0);
                let envs = Envs::Index(idx_tensor(&mb[s0..s0 + mc]));
                let sub = |x: &Tensor<2>| envs.take(x.clone(), 1);
                let sub_mb = |x: &Tensor<2>| x.clone().narrow(1, s0, mc);
                let rows = t_len * mc;
                let ChunkInputs {
                    frames,
                    actions,
                    mask,
                    state,
                    starts,
                } = ChunkInputs::of(r, &ep, &envs);
                // Only the T steps that took actions (no bootstrap value needed here).
                let (pout, _) = l.policy.sequence(
                    frames.clone().narrow(0, 0, rows),
                    state,
                    starts.narrow(0, 0, t_len),
                    cfg.encoder_chunk,
                );
                let flat = |x: Tensor<2>| x.reshape([rows]);
                let pick = |x: &Tensor<2>| flat(sub(x));
                let adv_rows = flat(sub_mb(&adv));
                let (mut loss, mut row) = policy_loss(
                    &cfg,
                    &pass,
                    pout,
                    actions.clone(),
                    adv_rows,
                    &pick,
                    inv_rows,
                );
                let det = |x: Tensor<1>| x.detach().without_autodiff();
                if train_curiosity {
                    let net = CuriosityNet::of(l.models(), None);
                    let cur = curiosity(&net, &cfg, frames, mc, rows, actions, mask, l.num_actions);
                    if let Some(c) = cur.loss {
                        loss = loss + (c * inv_count.clone()).mul_scalar(cfg.icm_scale);
                    }
                    row.extend([
                        (col::INVERSE, det(cur.inverse)),
                        (col::FORWARD, det(cur.forward)),
                        (col::CORRECT, det(cur.correct)),
                    ]);
                }
                let loss = loss.mul_scalar(cfg.loss_scale);
                row.push((col::TOTAL, det(loss.clone())));
                sums.push(row);
                let grads = loss.backward();
                l.collect_grads(&grads, &mut g_policy, &mut g_icm);
            }
            if let Some(norm) = g_policy.clip_global_norm(cfg.grad_clip) {
                norms_p.push(norm);
            }
            if let Some(norm) = g_icm.clip_global_norm(cfg.grad_clip) {
                norms_i.push(norm);
            }
            l.adam_step(&g_policy, &g_icm, lr);
        }
    }

    // 3. The curiosity network's own minibatches, if it has them.
    let trained = matches!(
        l.models(),
        Models(Some(_), _, _) | Models(_, Some(_), _) | Models(_, _, Some(_))
    );
    if cfg.curiosity_minibatches() > 0 && trained {
        curiosity_passes(l, r, &ep, chunk, lr, &mut sums, &mut norms_i);
    }

    // One read-back.
    let zero = || Tensor::<1>::zeros([1], &dev);
    let mean_of = |v: Vec<Tensor<1>>| {
        let k = v.len().max(1) as f32;
        v.into_iter()
            .reduce(|a, b| a + b)
            .map(|s| s.div_scalar(k))
            .unwrap_or_else(zero)
    };
    let steps = (cfg.epochs * cfg.minibatches.min(n)) as u64;
    let mut row = vec![
        (col::INTRINSIC, raw_sum),
        (col::EXTRINSIC, total_sum(r.rewards.clone())),
        (col::VALUE_MEAN, total_sum(pass.values.clone())),
    ];
    row.extend(pass.targets.part_sums());
    sums.push(row);
    let std = if cfg.int_reward_norm {
        l.norm.std()
    } else {
        zero()
    };
    let (c, extra) = sums.read(vec![
        total_sum(ep.in_episode.clone()),
        mean_of(norms_p),
        mean_of(norms_i),
        std,
    ])?;
    let tn = (t_len * n) as f64;
    let passes = tn * cfg.epochs as f64;
    let count = (extra[0] as f64).max(1.0) * cur_epochs as f64;
    let (adv_ext_std, adv_int_std) = col::advantage_stds(&c, tn);
    let stats = UpdateStats {
        total_loss: (c[col::TOTAL] / steps as f64) as f32,
        policy_loss: (c[col::POLICY] / passes) as f32,
        value_loss: (c[col::VALUE] / passes) as f32,
        entropy: (c[col::ENTROPY] / passes) as f32,
        inverse_loss: (c[col::INVERSE] / count) as f32,
        forward_loss: (c[col::FORWARD] / count) as f32,
        inverse_accuracy: (c[col::CORRECT] / count) as f32,
        intrinsic_reward: (c[col::INTRINSIC] / tn) as f32,
        extrinsic_reward: (c[col::EXTRINSIC] / tn) as f32,
        value_mean: (c[col::VALUE_MEAN] / tn) as f32,
        grad_norm_policy: extra[1],
        grad_norm_icm: extra[2],
        transitions: (t_len * n) as u64,
        approx_kl: (c[col::APPROX_KL] / passes) as f32,
        clip_frac: (c[col::CLIPPED] / passes) as f32,
        int_reward_std: extra[3],
        optimizer_steps: steps,
        adv_ext_std,
        adv_int_std,
        ..Default::default()
    };
    if let Err(e) = check_finite(&stats, l.updates) {
        let models;
        (l.policy, models, l.adam_policy, l.adam_icm, l.norm) = before;
        l.restore_models(models);
        if let Some(m) = episodic_before {
            l.episodic = m;
        }
        return Err(e);
    }
    Ok(stats)
}

/// `x` less its mean, over its std (`count` entries; the unbiased estimate, as CleanRL's).
fn standardise<const D: usize>(x: Tensor<D>, count: usize) -> Tensor<D> {
    let count = count as f32;
    let mean = total_sum(x.clone()).div_scalar(count);
    let centred = x - mean.reshape([1; D]);
    let var = total_sum(centred.clone().square()).div_scalar((count - 1.0).max(1.0));
    centred / var.sqrt().add_scalar(1e-8).reshape([1; D])
}

/// The policy's loss on some rows of a minibatch, `1 / rows_in_minibatch` (`inv_rows`) times
/// the sum of the clipped surrogate, `value_coef` × the value losses (both heads) and
/// −`entropy_coef` × the entropy; and its statistics row. `pout` is the policy's output on
/// those rows, `pick` takes their entries, in `pout`'s order, from a `[T, N]` tensor of the
/// rollout pass, and `adv` holds their (standardised) advantages.
fn policy_loss(
    cfg: &LearnerConfig,
    pass: &Pass,
    pout: PolicyOut,
    actions: Tensor<1, Int>,
    adv: Tensor<1>,
    pick: &dyn Fn(&Tensor<2>) -> Tensor<1>,
    inv_rows: f32,
) -> (Tensor<1>, Vec<(usize, Tensor<1>)>) {
    let ps = ppo_sums(
        pout.logits,
        actions,
        pick(&pass.old_logp),
        adv,
        cfg.clip_coef,
    );
    let vclip = |old: &Tensor<2>| cfg.clip_vloss.then(|| (pick(old), cfg.clip_coef));
    let mut value = value_sum(pout.value, pick(&pass.targets.returns), vclip(&pass.values));
    if let (Some(vi), Some(ri), Some(old)) =
        (pout.value_int, &pass.targets.returns_int, &pass.values_int)
    {
        value = value + value_sum(vi, pick(ri), vclip(old));
    }
    let loss = (ps.policy.clone() + value.clone().mul_scalar(cfg.value_coef)
        - ps.entropy.clone().mul_scalar(cfg.entropy_coef))
    .mul_scalar(cfg.policy_weight * inv_rows);
    let det = |x: Tensor<1>| x.detach().without_autodiff();
    let row = vec![
        (col::POLICY, det(ps.policy)),
        (col::VALUE, det(value)),
        (col::ENTROPY, det(ps.entropy)),
        (col::APPROX_KL, det(ps.approx_kl)),
        (col::CLIPPED, det(ps.clipped)),
    ];
    (loss, row)
}

/// One epoch of a feed-forward policy over minibatches of single transitions
/// (`minibatch_by = transitions`): a permutation of the rollout's `T · N` transitions cut into
/// `minibatches` parts, each gathered from the flattened rollout `rows_per_pass` rows at a time
/// (gradients summed over the passes), one Adam step of the policy each. The curiosity network
/// sits these out ([`curiosity_passes`] trains it).
#[allow(clippy::too_many_arguments)]
fn transition_epoch(
    l: &mut Learner,
    r: &Rollout,
    pass: &Pass,
    epoch: usize,
    rows_per_pass: usize,
    lr: f64,
    sums: &mut Sums,
    norms: &mut Vec<Tensor<1>>,
) {
    let cfg = l.cfg.clone();
    let dev = l.device.clone();
    let [t_len, n] = r.actions.dims();
    let total = t_len * n;
    // Row `t · N + e` of each: step `t` of env `e`. The observations keep their row `T` (never
    // drawn): a reshape of the whole tensor is a view, where one of a narrowed part made every
    // `select` below copy all of it (a fifth of the update's time in a profile).
    let obs = r.obs.clone().reshape([(t_len + 1) * n, OBS_WORDS]);
    let actions = r.actions.clone().reshape([total]);
    let flat = |x: &Tensor<2>| x.clone().reshape([total]);
    let advantages = flat(&pass.targets.advantages);
    for mb in env_minibatches(l.seed, l.updates, epoch, total, cfg.minibatches) {
        let b = mb.len();
        let idx = env_index(&mb, &dev);
        let mut adv = advantages.clone().select(0, idx.clone());
        if cfg.norm_adv {
            adv = standardise(adv, b);
        }
        let inv_rows = 1.0 / b as f32;
        let mut g_policy = Grads::default();
        let step = rows_per_pass.max(1);
        for c0 in (0..b).step_by(step) {
            let bc = step.min(b - c0);
            let rows = idx.clone().narrow(0, c0, bc);
            let frames = unpack(obs.clone().select(0, rows.clone()).without_autodiff());
            let (pout, _) = l.policy.sequence(
                frames,
                PolicyState { lstm: None },
                Tensor::zeros([1, bc], &dev),
                cfg.encoder_chunk,
            );
            let pick = |x: &Tensor<2>| flat(x).select(0, rows.clone());
            let acts = actions.clone().select(0, rows.clone());
            let adv_rows = adv.clone().narrow(0, c0, bc);
            let (loss, mut row) = policy_loss(&cfg, pass, pout, acts, adv_rows, &pick, inv_rows);
            let loss = loss.mul_scalar(cfg.loss_scale);
            row.push((col::TOTAL, loss.clone().detach().without_autodiff()));
            sums.push(row);
            l.collect_grads(&loss.backward(), &mut g_policy, &mut Grads::default());
        }
        if let Some(norm) = g_policy.clip_global_norm(cfg.grad_clip) {
            norms.push(norm);
        }
        l.adam_step(&g_policy, &Grads::default(), lr);
    }
}

/// The curiosity network trained apart from the policy (`icm_minibatches` > 0, or transition
/// minibatches): `curiosity_epochs` passes over the rollout, each in `curiosity_minibatches`
/// minibatches of whole env sequences (every transition once per pass), one Adam step of the
/// curiosity network per minibatch. The PPO
/// minibatches then leave it out, so its optimiser steps per rollout no longer shrink as the
/// batch grows (the reference A3C's ICM takes one step per 20 transitions).
fn curiosity_passes(
    l: &mut Learner,
    r: &Rollout,
    ep: &Episodes,
    chunk: usize,
    lr: f64,
    sums: &mut Sums,
    norms: &mut Vec<Tensor<1>>,
) {
    let cfg = l.cfg.clone();
    let dev = l.device.clone();
    let [t_len, n] = r.actions.dims();
    let idx_tensor = |v: &[usize]| env_index(v, &dev);
    for pass in 0..cfg.curiosity_epochs() {
        // Draws of their own: the key's epoch counts on from the policy's epochs.
        let draw = cfg.epochs + pass;
        for mb in env_minibatches(l.seed, l.updates, draw, n, cfg.curiosity_minibatches()) {
            let m = mb.len();
            let mask_mb = Envs::Index(idx_tensor(&mb)).take(ep.in_episode.clone(), 1);
            let inv_count = total_sum(mask_mb).clamp_min(1.0).recip();
            let mut g_icm = Grads::default();
            for s0 in (0..m).step_by(chunk) {
                let mc = chunk.min(m - s0);
                let envs = Envs::Index(idx_tensor(&mb[s0..s0 + mc]));
                let rows = t_len * mc;
                let inp = ChunkInputs::of(r, ep, &envs);
                let net = CuriosityNet::of(l.models(), None);
                let cur = curiosity(
                    &net,
                    &cfg,
                    inp.frames,
                    mc,
                    rows,
                    inp.actions,
                    inp.mask,
                    l.num_actions,
                );
                let det = |x: Tensor<1>| x.detach().without_autodiff();
                sums.push(vec![
                    (col::INVERSE, det(cur.inverse)),
                    (col::FORWARD, det(cur.forward)),
                    (col::CORRECT, det(cur.correct)),
                ]);
                if let Some(c) = cur.loss {
                    let loss = (c * inv_count.clone()).mul_scalar(cfg.icm_scale * cfg.loss_scale);
                    l.collect_curiosity_grads(&loss.backward(), &mut g_icm);
                }
            }
            if let Some(norm) = g_icm.clip_global_norm(cfg.grad_clip) {
                norms.push(norm);
            }
            l.adam_step_curiosity(&g_icm, lr);
        }
    }
}

/// The rollout pass: old log-probabilities, values, normalised rewards and targets; and the
/// `[1]` sum of the raw intrinsic rewards.
fn rollout_pass(
    l: &mut Learner,
    r: &Rollout,
    ep: &Episodes,
    chunk: usize,
    t_len: usize,
    n: usize,
) -> Result<(Pass, Tensor<1>)> {
    let cfg = l.cfg.clone();
    let models = l.models_valid();
    let (mut logp, mut vals, mut vals_int, mut raws) = (vec![], vec![], vec![], vec![]);
    let mut embeds = vec![];
    for n0 in (0..n).step_by(chunk) {
        let nc = chunk.min(n - n0);
        let cols = |x: &Tensor<2>| x.clone().narrow(1, n0, nc);
        let rows = t_len * nc;
        let ChunkInputs {
            frames,
            actions,
            mask,
            state,
            starts,
        } = ChunkInputs::of(r, ep, &Envs::Range(n0, nc));
        let (pout, _) = l
            .policy_infer
            .sequence(frames.clone(), state, starts, cfg.encoder_chunk);
        logp.push(log_prob(pout.logits.narrow(0, 0, rows), actions.clone()).reshape([t_len, nc]));
        vals.push(pout.value.reshape([t_len + 1, nc]));
        if let Some(vi) = pout.value_int {
            vals_int.push(vi.reshape([t_len + 1, nc]));
        }
        let noise = ep.noise.as_ref().map(|x| cols(x).reshape([rows]));
        let net = CuriosityNet::of(models.as_ref(), noise);
        let cur = curiosity(&net, &cfg, frames, nc, rows, actions, mask, l.num_actions);
        raws.push(cur.reward.reshape([t_len, nc]));
        embeds.extend(cur.embed);
    }
    let values = Tensor::cat(vals, 1);
    let values_int = (!vals_int.is_empty()).then(|| Tensor::cat(vals_int, 1));
    let raw = Tensor::cat(raws, 1);
    let raw = match cfg.episodic {
        Episodic::Off => raw,
        mode => {
            let bonus = episodic_bonus(&mut l.episodic, &cfg.episodic_params(), embeds, &ep.ended)?;
            if mode == Episodic::Only {
                bonus
            } else {
                raw * bonus
            }
        }
    };
    let raw = if cfg.int_action_baseline {
        action_centred(raw, &r.actions, &ep.in_episode, l.num_actions)
    } else {
        raw
    };
    let int = if cfg.int_reward_norm {
        let p = observe_intrinsic(&mut l.norm, &cfg, raw.clone(), ep.dones.clone(), 0, n, None);
        l.norm.commit(p, cfg.int_norm_window);
        raw.clone() * l.norm.scale().reshape([1, 1])
    } else {
        raw.clone()
    };
    let tg = targets(
        &cfg,
        r.rewards.clone(),
        int,
        values.clone(),
        values_int.clone(),
        ep.dones.clone(),
        ep.cut.clone(),
        ValueTarget::LambdaReturn,
    );
    let t = |v: Tensor<2>| v.narrow(0, 0, t_len);
    Ok((
        Pass {
            old_logp: Tensor::cat(logp, 1),
            values: t(values),
            values_int: values_int.map(t),
            targets: tg,
        },
        total_sum(raw),
    ))
}
