//! PPO and the shared reward pass on burn's Flex backend: the clipped losses against hand-derived
//! numbers, minibatches that use every transition once per epoch (LSTM sequences and single
//! transitions included), the intrinsic-reward normaliser against a direct computation and
//! across a checkpoint, and learning a contextual bandit.

use burn::tensor::{DType, Int, Tensor, TensorData};
use gpucur::algo::losses::{ppo_sums, value_sum};
use gpucur::algo::ppo::env_minibatches;
use gpucur::algo::reward_norm::RewardNorm;
use gpucur::algo::rewards::{ValueTarget, col, targets};
use gpucur::algo::{Algo, Curiosity, LearnerConfig, MinibatchBy};
use gpucur::learner::Learner;
use gpucur::model::policy::PolicyKind;

use crate::learner::{bandit_hit_rates, flex, noise_bytes, rollout_from, small_cfg};

fn f32s<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec_as::<f32>().unwrap()
}

fn close(got: &[f32], want: &[f32], tol: f32) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g - w).abs() <= tol * w.abs().max(1.0),
            "{got:?} vs {want:?}"
        );
    }
}

/// PPO settings on the small test network.
pub fn ppo_cfg(curiosity: Curiosity, policy: PolicyKind) -> LearnerConfig {
    let mut cfg = small_cfg(curiosity, policy);
    cfg.algo = Algo::Ppo;
    cfg.loss_scale = 1.0;
    cfg.icm_scale = 1.0;
    cfg.grad_clip = 0.5;
    cfg.lr = 1e-3;
    cfg.norm_adv = true;
    cfg
}

#[test]
fn ppo_clipped_surrogate_matches_hand_derived_values() {
    let ad = flex().autodiff();
    // Row 0: π = (½, ½), action 0, old p ¼ → ρ = 2, A = 1: max(−2, −1.2) = −1.2 (clipped).
    // Row 1: π = (¾, ¼), action 1, old p ½ → ρ = ½, A = −2: max(1, 1.6) = 1.6 (clipped).
    // Row 2: π = (½, ½), action 1, old p ½ / 1.1 → ρ = 1.1, A = 3: −3.3 (inside the clip range).
    let ln3 = 3f32.ln();
    let logits = Tensor::<2>::from_data(
        TensorData::new(vec![0.0, 0.0, ln3, 0.0, 0.0, 0.0], [3, 2]),
        &ad,
    )
    .require_grad();
    let actions =
        Tensor::<1, Int>::from_data(TensorData::new(vec![0i32, 1, 1], [3]), (&ad, DType::I32));
    let old = Tensor::<1>::from_floats([0.25f32.ln(), 0.5f32.ln(), 0.5f32.ln() - 1.1f32.ln()], &ad);
    let adv = Tensor::<1>::from_floats([1.0, -2.0, 3.0], &ad);
    let s = ppo_sums(logits.clone(), actions, old, adv, 0.2);
    close(&f32s(s.policy.clone()), &[-1.2 + 1.6 - 3.3], 1e-5);
    let h = |p: f32| -(p * p.ln() + (1.0 - p) * (1.0 - p).ln());
    close(&f32s(s.entropy.clone()), &[2.0 * h(0.5) + h(0.75)], 1e-5);
    // KL estimate (ρ − 1) − ln ρ per row.
    let kl = |r: f32| (r - 1.0) - r.ln();
    close(&f32s(s.approx_kl), &[kl(2.0) + kl(0.5) + kl(1.1)], 1e-5);
    close(&f32s(s.clipped), &[2.0], 0.0);
    // The gradient reaches only the unclipped row: d(−A ρ)/d logits = −A ρ (onehot − π).
    let grads = s.policy.backward();
    let g = f32s(logits.grad(&grads).unwrap());
    close(&g[..4], &[0.0; 4], 1e-6);
    close(&g[4..], &[3.3 * 0.5, -3.3 * 0.5], 1e-5);

    // Clipped value loss: V = 1, old 0, R = 2, ε 0.2: max((2 − 1)², (2 − 0.2)²) / 2 = 1.62;
    // V = 0.1, old 0, R = −1: max(1.21, 1.21) / 2 = 0.605.
    let dev = flex();
    let v = Tensor::<1>::from_floats([1.0, 0.1], &dev);
    let r = Tensor::<1>::from_floats([2.0, -1.0], &dev);
    let o = Tensor::<1>::from_floats([0.0, 0.0], &dev);
    close(
        &f32s(value_sum(v.clone(), r.clone(), Some((o, 0.2)))),
        &[1.62 + 0.605],
        1e-5,
    );
    close(&f32s(value_sum(v, r, None)), &[0.5 + 0.605], 1e-5);
}

#[test]
fn minibatches_hold_every_env_once_per_epoch() {
    for n in [1usize, 2, 5, 8, 13, 64] {
        for m in [1usize, 2, 3, 4, 8] {
            if m > n {
                continue;
            }
            let mut orders = Vec::new();
            for epoch in 0..3 {
                let mbs = env_minibatches(7, 11, epoch, n, m);
                assert_eq!(mbs.len(), m);
                let sizes: Vec<usize> = mbs.iter().map(Vec::len).collect();
                let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
                assert!(hi - lo <= 1, "n {n}, m {m}: sizes {sizes:?}");
                let mut all: Vec<usize> = mbs.concat();
                orders.push(all.clone());
                all.sort();
                assert_eq!(all, (0..n).collect::<Vec<_>>(), "n {n}, m {m}");
            }
            if n >= 8 {
                assert_ne!(
                    orders[0], orders[1],
                    "epochs should reshuffle (n {n}, m {m})"
                );
            }
        }
    }
}

/// With a learning rate far too small to move any weight, every minibatch pass recomputes the
/// rollout pass exactly: ratio 1, KL 0, nothing clipped; and the value loss summed over the
/// passes is `epochs` times the whole rollout's, computed here step by step through `evaluate`
/// (LSTM state reset where episodes end). A transition left out or used twice, or a sequence
/// replayed from the wrong state, would change both.
#[test]
fn ppo_minibatches_replay_every_transition_once_per_epoch() {
    let dev = flex();
    for (policy, by) in [
        (PolicyKind::Lstm, MinibatchBy::Envs),
        (PolicyKind::Ff, MinibatchBy::Envs),
        // Three minibatches of ten transitions, each gathered in two passes of five rows; the
        // ICM trains apart, on three minibatches of env sequences.
        (PolicyKind::Ff, MinibatchBy::Transitions),
    ] {
        let mut cfg = ppo_cfg(Curiosity::Icm, policy);
        cfg.minibatch_by = by;
        cfg.lr = 1e-30;
        cfg.eta = 0.0; // the ICM trains, but its rewards stay out of the returns below
        cfg.epochs = 2;
        cfg.minibatches = 3;
        cfg.update_env_chunk = 1; // minibatches of two envs run as two passes
        cfg.reward_clip = None;
        let (t_len, n) = (5usize, 6usize);
        let mut l = Learner::new(cfg.clone(), 4, dev.clone(), 3).unwrap();
        let frames: Vec<Vec<u8>> = (0..=t_len)
            .map(|t| noise_bytes(n, 500 + t as u32))
            .collect();
        let actions: Vec<i32> = (0..t_len * n).map(|i| (i * 7 % 4) as i32).collect();
        // Rewards that differ between envs, so no env's transitions can stand in for another's.
        let rewards: Vec<f32> = (0..t_len * n)
            .map(|i| {
                if i % 5 == 2 {
                    (i % n) as f32 + 1.0
                } else {
                    0.0
                }
            })
            .collect();
        let term: Vec<i32> = (0..t_len * n).map(|i| (i % 7 == 3) as i32).collect();
        let trunc: Vec<i32> = (0..t_len * n).map(|i| (i % 11 == 9) as i32).collect();
        let mut r = rollout_from(
            &l,
            &frames,
            actions,
            rewards.clone(),
            term.clone(),
            trunc.clone(),
            n,
        );
        // A rollout that starts mid-episode: its LSTM start state is not zero.
        let warm = l.obs_from_bytes(&noise_bytes(n, 77), n).unwrap();
        r.initial_state = l.evaluate(warm, l.initial_state(n)).unwrap().1;
        // The values, step by step.
        let mut state = r.initial_state.clone();
        let mut values = Vec::new();
        for (t, f) in frames.iter().enumerate() {
            let obs = l.obs_from_bytes(f, n).unwrap();
            let (out, next) = l.evaluate(obs, state).unwrap();
            values.extend(f32s(out.value));
            let ended: Vec<f32> = (0..n)
                .map(|e| {
                    let i = t.min(t_len - 1) * n + e;
                    (term[i] + trunc[i]).min(1) as f32
                })
                .collect();
            state = next.reset_where(Tensor::from_data(TensorData::new(ended, [n]), &dev));
        }
        let dones: Vec<f32> = term
            .iter()
            .zip(&trunc)
            .map(|(a, b)| (a + b).min(1) as f32)
            .collect();
        let v = Tensor::<2>::from_data(TensorData::new(values.clone(), [t_len + 1, n]), &dev);
        let tg = targets(
            &cfg,
            Tensor::from_data(TensorData::new(rewards, [t_len, n]), &dev),
            Tensor::zeros([t_len, n], &dev),
            v.clone(),
            None,
            Tensor::from_data(TensorData::new(dones, [t_len, n]), &dev),
            None,
            ValueTarget::LambdaReturn,
        );
        let want: f32 = f32s(tg.returns)
            .iter()
            .zip(&values[..t_len * n])
            .map(|(r, v)| 0.5 * (r - v) * (r - v))
            .sum::<f32>()
            / (t_len * n) as f32;
        let s = l.update(&r).unwrap();
        assert_eq!(s.optimizer_steps, 6);
        assert!(s.approx_kl.abs() < 1e-6, "{policy:?}: KL {}", s.approx_kl);
        assert_eq!(s.clip_frac, 0.0, "{policy:?}");
        close(&[s.value_loss], &[want], 1e-4);
        assert!(s.inverse_loss > 0.0 && s.grad_norm_icm > 0.0);
    }
}

#[test]
fn advantage_terms_add_up_to_the_advantage_and_their_stds_are_direct() {
    let dev = flex();
    let (t_len, n) = (6usize, 3usize);
    let mut cfg = ppo_cfg(Curiosity::Icm, PolicyKind::Ff);
    cfg.int_episodic = false;
    cfg.ext_coef = 2.0;
    cfg.int_coef = 0.3;
    let k = t_len * n;
    let t2 = |v: Vec<f32>, rows: usize| Tensor::<2>::from_data(TensorData::new(v, [rows, n]), &dev);
    let wave = |a: f32, b: usize| (0..).take(b).map(move |i| (a * i as f32).sin()).collect();
    let tg = targets(
        &cfg,
        t2((0..k).map(|i| (i % 7 == 3) as i32 as f32).collect(), t_len),
        t2(wave(0.7, k), t_len),
        t2(wave(1.3, k + n), t_len + 1),
        Some(t2(wave(0.4, k + n), t_len + 1)),
        t2((0..k).map(|i| (i % 5 == 4) as i32 as f32).collect(), t_len),
        None,
        ValueTarget::LambdaReturn,
    );
    let (e, i) = tg.parts.clone().expect("two heads have two terms");
    let (e, i, all) = (f32s(e), f32s(i), f32s(tg.advantages.clone()));
    for j in 0..k {
        assert!(
            (e[j] + i[j] - all[j]).abs() < 1e-6,
            "{j}: {} + {} vs {}",
            e[j],
            i[j],
            all[j]
        );
    }
    let direct = |x: &[f32]| {
        let m = x.iter().map(|&v| v as f64).sum::<f64>() / k as f64;
        (x.iter().map(|&v| (v as f64 - m).powi(2)).sum::<f64>() / k as f64).sqrt() as f32
    };
    let mut c = vec![0.0f64; col::COUNT];
    for (at, t) in tg.part_sums() {
        c[at] = f32s(t)[0] as f64;
    }
    let (se, si) = col::advantage_stds(&c, k as f64);
    let got = [se, si];
    close(&got, &[direct(&e), direct(&i)], 1e-4);
    assert!(got[0] > 0.0 && got[1] > 0.0, "{got:?}");
    // One value head: the terms are not apart, and there is nothing to sum.
    let one = targets(
        &cfg,
        t2(vec![0.0; k], t_len),
        t2(wave(0.7, k), t_len),
        t2(wave(1.3, k + n), t_len + 1),
        None,
        t2(vec![0.0; k], t_len),
        None,
        ValueTarget::LambdaReturn,
    );
    assert!(one.parts.is_none() && one.part_sums().is_empty());
}

/// Every `q_t = γ q_t−1 + r_t` of every env, in f64, with optional resets.
fn direct_moments(
    batches: &[Vec<f32>],
    resets: &[Vec<f32>],
    t_len: usize,
    n: usize,
    gamma: f64,
) -> (f64, f64) {
    let mut q = vec![0f64; n];
    let mut all = Vec::new();
    for (b, rs) in batches.iter().zip(resets) {
        for t in 0..t_len {
            for e in 0..n {
                q[e] = gamma * q[e] + b[t * n + e] as f64;
                all.push(q[e]);
                q[e] *= 1.0 - rs[t * n + e] as f64;
            }
        }
    }
    let mean = all.iter().sum::<f64>() / all.len() as f64;
    let var = all.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / all.len() as f64;
    (mean, var)
}

#[test]
fn reward_normaliser_matches_a_direct_computation() {
    let dev = flex();
    let (t_len, n) = (7usize, 5usize);
    let raw = |b: usize| -> Vec<f32> {
        (0..t_len * n)
            .map(|i| {
                let u = gpucur::env::rng::rng_u32(
                    gpucur::env::rng::rng_key(b as u32, 1, 2, 3),
                    i as u32,
                );
                (u % 1000) as f32 / 100.0 + 3.0
            })
            .collect()
    };
    let t2 = |v: &[f32]| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [t_len, n]), &dev);
    for episodic in [false, true] {
        let batches: Vec<Vec<f32>> = (0..3).map(raw).collect();
        let resets: Vec<Vec<f32>> = (0..3)
            .map(|b| {
                (0..t_len * n)
                    .map(|i| {
                        if episodic && (i + b) % 6 == 0 {
                            1.0
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect();
        let mut norm = RewardNorm::new(&dev);
        assert_eq!(f32s(norm.scale()), vec![1.0]);
        for (k, (b, rs)) in batches.iter().zip(&resets).enumerate() {
            let reset = episodic.then(|| t2(rs));
            let p = if k == 1 {
                // The second batch in two env chunks (as the A2C path feeds it).
                let cols = |x: Tensor<2>, a: usize, w: usize| x.narrow(1, a, w);
                let p = norm.observe(
                    cols(t2(b), 0, 2),
                    reset.clone().map(|r| cols(r, 0, 2)),
                    0.9,
                    0,
                    n,
                    None,
                );
                norm.observe(
                    cols(t2(b), 2, 3),
                    reset.map(|r| cols(r, 2, 3)),
                    0.9,
                    2,
                    n,
                    Some(p),
                )
            } else {
                norm.observe(t2(b), reset, 0.9, 0, n, None)
            };
            norm.commit(p, 0);
            let (mean, var) = direct_moments(&batches[..=k], &resets[..=k], t_len, n, 0.9);
            let got_mean = f32s(norm.mean.clone())[0] as f64;
            let got_var = f32s(norm.var.clone())[0] as f64;
            assert!(
                (got_mean - mean).abs() < 1e-4 * mean.abs(),
                "{got_mean} vs {mean}"
            );
            assert!((got_var - var).abs() < 1e-3 * var, "{got_var} vs {var}");
            let scale = f32s(norm.scale())[0] as f64;
            assert!((scale - 1.0 / var.sqrt()).abs() < 1e-3 * scale);
            assert_eq!(norm.count, ((k + 1) * t_len * n) as f64);
        }
    }
}

#[test]
fn a_windowed_normaliser_weighs_at_most_its_window() {
    // Direct computation: each value carries a weight; before a batch merges, the weights of
    // what was seen are scaled so that they sum to at most the window; the batch's weigh 1.
    let dev = flex();
    let (t_len, n, window) = (7usize, 5usize, 50u64);
    let t2 = |v: &[f32]| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [t_len, n]), &dev);
    let mut norm = RewardNorm::new(&dev);
    let mut q = vec![0f64; n];
    let mut seen: Vec<(f64, f64)> = Vec::new();
    for b in 0..4u32 {
        // A large first batch, as from untrained networks, then small ones.
        let scale = if b == 0 { 100.0 } else { 1.0 };
        let raw: Vec<f32> = (0..t_len * n)
            .map(|i| {
                let u = gpucur::env::rng::rng_u32(gpucur::env::rng::rng_key(b, 7, 7, 7), i as u32);
                scale * ((u % 1000) as f32 / 1000.0 + 0.5)
            })
            .collect();
        let p = norm.observe(t2(&raw), None, 0.9, 0, n, None);
        norm.commit(p, window);
        let total: f64 = seen.iter().map(|x| x.1).sum();
        if total > window as f64 {
            seen.iter_mut().for_each(|x| x.1 *= window as f64 / total);
        }
        for t in 0..t_len {
            for e in 0..n {
                q[e] = 0.9 * q[e] + raw[t * n + e] as f64;
                seen.push((q[e], 1.0));
            }
        }
        let w: f64 = seen.iter().map(|x| x.1).sum();
        let mean = seen.iter().map(|x| x.0 * x.1).sum::<f64>() / w;
        let var = seen.iter().map(|x| (x.0 - mean).powi(2) * x.1).sum::<f64>() / w;
        let got_mean = f32s(norm.mean.clone())[0] as f64;
        let got_var = f32s(norm.var.clone())[0] as f64;
        assert!(
            (got_mean - mean).abs() < 1e-4 * mean.abs(),
            "batch {b}: {got_mean} vs {mean}"
        );
        assert!(
            (got_var - var).abs() < 1e-3 * var,
            "batch {b}: {got_var} vs {var}"
        );
        assert!((norm.count - w).abs() < 1e-9, "{} vs {w}", norm.count);
    }
}

#[test]
fn normaliser_and_second_value_head_survive_a_checkpoint_exactly() {
    let dev = flex();
    let dir = std::env::temp_dir().join(format!("gpucur-ppo-ckpt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("learner.ckpt");
    let mut cfg = ppo_cfg(Curiosity::Icm, PolicyKind::Lstm);
    cfg.int_reward_norm = true;
    cfg.int_episodic = false;
    cfg.ext_coef = 2.0;
    let (t_len, n) = (4usize, 4usize);
    let rollout = |l: &Learner, salt: u32| {
        let frames: Vec<Vec<u8>> = (0..=t_len)
            .map(|t| noise_bytes(n, salt + t as u32))
            .collect();
        let k = t_len * n;
        rollout_from(
            l,
            &frames,
            (0..k).map(|i| (i % 4) as i32).collect(),
            (0..k).map(|i| (i % 9 == 0) as i32 as f32).collect(),
            (0..k).map(|i| (i % 6 == 5) as i32).collect(),
            vec![0; k],
            n,
        )
    };
    let mut a = Learner::new(cfg, 4, dev.clone(), 5).unwrap();
    assert!(a.policy().value_int.is_some());
    let s1 = a.update(&rollout(&a, 10)).unwrap();
    assert!(s1.int_reward_std > 0.0 && s1.value_loss > 0.0);
    assert!(s1.adv_ext_std > 0.0 && s1.adv_int_std > 0.0, "{s1:?}");
    a.save(&path).unwrap();
    let mut b = Learner::load(&path, dev).unwrap();
    let (na, nb) = (a.reward_norm(), b.reward_norm());
    assert_eq!(na.count, nb.count);
    assert_eq!(f32s(na.mean.clone()), f32s(nb.mean.clone()));
    assert_eq!(f32s(na.var.clone()), f32s(nb.var.clone()));
    assert_eq!(f32s(na.ret.clone().unwrap()), f32s(nb.ret.clone().unwrap()));
    let r2 = rollout(&a, 20);
    assert_eq!(a.update(&r2).unwrap(), b.update(&r2).unwrap());
    assert_eq!(
        f32s(a.reward_norm().var.clone()),
        f32s(b.reward_norm().var.clone())
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A rollout of 3 steps × 2 envs on noise frames (salts `salt ..`), every action taken, env 1
/// terminating after step 0.
fn three_step_rollout(l: &Learner, salt: u32) -> gpucur::learner::Rollout {
    let frames: Vec<Vec<u8>> = (0..4).map(|t| noise_bytes(2, salt + t)).collect();
    rollout_from(
        l,
        &frames,
        vec![1, 2, 3, 0, 1, 2],
        vec![0.0; 6],
        vec![0, 1, 0, 0, 0, 0],
        vec![0; 6],
        2,
    )
}

#[test]
fn every_curiosity_kind_trains_with_ppo_and_bad_settings_are_refused() {
    let dev = flex();
    for curiosity in [
        Curiosity::Icm,
        Curiosity::Pixels,
        Curiosity::Rnd,
        Curiosity::None,
        Curiosity::NoiseGaussian,
    ] {
        for episodic in [true, false] {
            let mut cfg = ppo_cfg(curiosity, PolicyKind::Ff);
            cfg.int_episodic = episodic;
            cfg.int_reward_norm = true;
            cfg.clip_vloss = true;
            cfg.minibatches = 2;
            let mut l = Learner::new(cfg, 4, dev.clone(), 1).unwrap();
            let r = three_step_rollout(&l, 40);
            let s = l.update(&r).unwrap();
            assert!(
                s.total_loss.is_finite() && s.entropy > 1.0,
                "{curiosity}: {s:?}"
            );
            assert_eq!(s.optimizer_steps, 8);
        }
    }
    // More minibatches than envs, and PPO-only options under A2C, are errors naming the flag.
    let mut cfg = ppo_cfg(Curiosity::None, PolicyKind::Ff);
    cfg.minibatches = 3;
    let mut l = Learner::new(cfg, 4, dev.clone(), 1).unwrap();
    let frames: Vec<Vec<u8>> = (0..3).map(|t| noise_bytes(2, t)).collect();
    let r = rollout_from(
        &l,
        &frames,
        vec![0; 4],
        vec![0.0; 4],
        vec![0; 4],
        vec![0; 4],
        2,
    );
    let err = l.update(&r).unwrap_err().to_string();
    assert!(err.contains("--minibatches"), "{err}");
    let mut cfg = small_cfg(Curiosity::None, PolicyKind::Ff);
    cfg.norm_adv = true;
    let err = Learner::new(cfg, 4, dev.clone(), 1)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("norm_adv applies to ppo only"), "{err}");
    let mut cfg = ppo_cfg(Curiosity::None, PolicyKind::Ff);
    cfg.epochs = 0;
    let err = Learner::new(cfg, 4, dev.clone(), 1)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("epochs must be at least 1"), "{err}");
    // Transition minibatches break the LSTM's sequences.
    let mut cfg = ppo_cfg(Curiosity::None, PolicyKind::Lstm);
    cfg.minibatch_by = MinibatchBy::Transitions;
    let err = Learner::new(cfg, 4, dev, 1).err().unwrap().to_string();
    assert!(
        err.contains("--minibatch-by transitions needs --policy ff"),
        "{err}"
    );
    let mut cfg = small_cfg(Curiosity::None, PolicyKind::Ff);
    cfg.minibatch_by = MinibatchBy::Transitions;
    let err = Learner::new(cfg, 4, flex(), 1).err().unwrap().to_string();
    assert!(err.contains("transitions applies to ppo only"), "{err}");
}

#[test]
fn ppo_learns_a_contextual_bandit() {
    for (policy, by) in [
        (PolicyKind::Ff, MinibatchBy::Envs),
        (PolicyKind::Lstm, MinibatchBy::Envs),
        (PolicyKind::Ff, MinibatchBy::Transitions),
    ] {
        let mut cfg = ppo_cfg(Curiosity::None, policy);
        cfg.lr = 1e-3;
        cfg.minibatch_by = by;
        let (first, last) = bandit_hit_rates(cfg, 40, 10);
        eprintln!("ppo {policy:?} by {by}: rewarded action taken {first:.3} → {last:.3}");
        assert!(
            last > 0.6 && last > first + 0.25,
            "ppo {policy:?} by {by}: the rewarded action's share went {first:.3} → {last:.3}"
        );
    }
}

/// A module's weights, tensor by tensor.
fn weights<M: burn::module::Module>(m: &M) -> Vec<Vec<f32>> {
    gpucur::model::params::flat_params(m)
        .into_iter()
        .map(|(_, _, t)| f32s(t))
        .collect()
}

/// A `t_len` × `n` rollout of fixed frames for `l`: action `i % 4` at transition `i`, reward 1
/// at every `reward_every`-th, no episode ends.
fn fixed_rollout(
    l: &Learner,
    frames: &[Vec<u8>],
    t_len: usize,
    n: usize,
    reward_every: usize,
) -> gpucur::learner::Rollout {
    let k = t_len * n;
    rollout_from(
        l,
        frames,
        (0..k).map(|i| (i % 4) as i32).collect(),
        (0..k)
            .map(|i| (i % reward_every == 0) as i32 as f32)
            .collect(),
        vec![0; k],
        vec![0; k],
        n,
    )
}

#[test]
fn icm_epochs_limits_the_curiosity_network_to_the_first_epochs() {
    // The ICM's gradients do not depend on the policy, and epoch 0's minibatches do not depend
    // on the epoch count: with `icm_epochs 1`, the ICM after a 3-epoch update equals the ICM
    // after a 1-epoch update, bit for bit, while the policy trains on all 3 epochs.
    let dev = flex();
    let (t_len, n) = (4usize, 4usize);
    let learner = |epochs: usize, icm_epochs: usize| {
        let mut cfg = ppo_cfg(Curiosity::Icm, PolicyKind::Ff);
        cfg.epochs = epochs;
        cfg.minibatches = 2;
        cfg.icm_epochs = icm_epochs;
        Learner::new(cfg, 4, dev.clone(), 9).unwrap()
    };
    let frames: Vec<Vec<u8>> = (0..=t_len).map(|t| noise_bytes(n, 40 + t as u32)).collect();
    let r = |l: &Learner| fixed_rollout(l, &frames, t_len, n, 7);
    let icm = |l: &Learner| weights(l.icm().unwrap());
    let policy = |l: &Learner| weights(l.policy());
    let (mut one, mut three, mut all) = (learner(1, 0), learner(3, 1), learner(3, 0));
    let before = icm(&one);
    let s1 = one.update(&r(&one)).unwrap();
    let s3 = three.update(&r(&three)).unwrap();
    all.update(&r(&all)).unwrap();
    assert_ne!(icm(&one), before, "the ICM trained");
    assert_eq!(
        icm(&three),
        icm(&one),
        "icm_epochs 1: the ICM saw epoch 0 only"
    );
    assert_ne!(
        icm(&all),
        icm(&one),
        "icm_epochs 0: the ICM trains in every epoch"
    );
    assert_ne!(
        policy(&three),
        policy(&one),
        "the policy trained on all three epochs"
    );
    // The ICM's statistics are means over the epochs it trained in.
    assert_eq!(s3.inverse_loss, s1.inverse_loss);
    assert_eq!(s3.forward_loss, s1.forward_loss);
}

#[test]
fn icm_minibatches_train_the_curiosity_network_apart_from_the_policy() {
    // The policy's gradients do not depend on the ICM (its rewards come from the ICM as it was
    // before the update), so training the ICM in minibatches of its own leaves the policy's
    // update bit for bit as it was, while the ICM takes `icm_minibatches` Adam steps per epoch
    // it trains in instead of one per policy minibatch.
    let dev = flex();
    let (t_len, n) = (4usize, 4usize);
    let learner = |icm_minibatches: usize, icm_epochs: usize| {
        let mut cfg = ppo_cfg(Curiosity::Icm, PolicyKind::Ff);
        cfg.epochs = 3;
        cfg.minibatches = 2;
        cfg.icm_epochs = icm_epochs;
        cfg.icm_minibatches = icm_minibatches;
        Learner::new(cfg, 4, dev.clone(), 9).unwrap()
    };
    let frames: Vec<Vec<u8>> = (0..=t_len).map(|t| noise_bytes(n, 70 + t as u32)).collect();
    let r = |l: &Learner| fixed_rollout(l, &frames, t_len, n, 5);
    let icm = |l: &Learner| weights(l.icm().unwrap());
    let policy = |l: &Learner| weights(l.policy());
    let (mut shared, mut apart, mut apart_one) = (learner(0, 0), learner(4, 0), learner(4, 1));
    let before = icm(&apart);
    for l in [&mut shared, &mut apart, &mut apart_one] {
        let roll = r(l);
        l.update(&roll).unwrap();
    }
    assert_eq!(
        shared.adam_steps(),
        (6, 6),
        "3 epochs × 2 minibatches, both networks"
    );
    assert_eq!(
        apart.adam_steps(),
        (6, 12),
        "the ICM: 3 epochs × 4 of its own minibatches"
    );
    assert_eq!(
        apart_one.adam_steps(),
        (6, 4),
        "icm_epochs 1: one pass of 4"
    );
    assert_eq!(
        policy(&apart),
        policy(&shared),
        "the policy's update is unchanged"
    );
    assert_eq!(policy(&apart_one), policy(&shared));
    assert_ne!(icm(&apart), before, "the ICM trained");
    assert_ne!(icm(&apart), icm(&shared), "in other minibatches");
    let mut cfg = small_cfg(Curiosity::Icm, PolicyKind::Ff);
    cfg.icm_minibatches = 2;
    let err = Learner::new(cfg, 4, dev, 1).err().unwrap().to_string();
    assert!(err.contains("icm_minibatches applies to ppo only"), "{err}");
}

#[test]
fn episodic_bonus_pays_for_new_views_and_survives_a_checkpoint_exactly() {
    use gpucur::algo::episodic::Episodic;
    let dev = flex();
    let dir = std::env::temp_dir().join(format!("gpucur-episodic-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("learner.ckpt");
    let mut cfg = ppo_cfg(Curiosity::Icm, PolicyKind::Ff);
    cfg.episodic = Episodic::Only;
    cfg.episodic_k = 3;
    cfg.minibatches = 2;
    let (t_len, n) = (6usize, 2usize);
    // `same`: every observation the same frame; else a fresh frame every step. Env 1's
    // episode ends at step 2.
    let rollout = |l: &Learner, salt: u32, same: bool| {
        let frames: Vec<Vec<u8>> = (0..=t_len)
            .map(|t| noise_bytes(n, if same { salt } else { salt + t as u32 }))
            .collect();
        let k = t_len * n;
        rollout_from(
            l,
            &frames,
            (0..k).map(|i| (i % 4) as i32).collect(),
            vec![0.0; k],
            (0..k).map(|i| (i == 2 * n + 1) as i32).collect(),
            vec![0; k],
            n,
        )
    };
    let mut seen = Learner::new(cfg.clone(), 4, dev.clone(), 5).unwrap();
    let mut fresh = Learner::new(cfg.clone(), 4, dev.clone(), 5).unwrap();
    let s_seen = seen.update(&rollout(&seen, 10, true)).unwrap();
    let s_fresh = fresh.update(&rollout(&fresh, 10, false)).unwrap();
    // One view over and over pays at most 1 / (1 + c); views unlike the memory pay ~1/√(kε).
    assert!(s_seen.intrinsic_reward < 1.0, "{s_seen:?}");
    assert!(s_fresh.intrinsic_reward > 10.0, "{s_fresh:?}");
    // Env 0 remembers all 7 observations; env 1 only those after its episode ended at step 2.
    let mem = fresh.episodic_memory();
    let d = mem.dim;
    assert_eq!(d, 9 * cfg.model.channels);
    assert_eq!((mem.mem[0].len() / d, mem.mem[1].len() / d), (7, 4));

    fresh.save(&path).unwrap();
    let mut back = Learner::load(&path, dev).unwrap();
    assert_eq!(back.episodic_memory(), fresh.episodic_memory());
    let r2 = rollout(&fresh, 30, false);
    assert_eq!(fresh.update(&r2).unwrap(), back.update(&r2).unwrap());
    assert_eq!(back.episodic_memory(), fresh.episodic_memory());

    // RND's target features serve as the embedding too.
    let mut rnd_cfg = cfg.clone();
    rnd_cfg.curiosity = Curiosity::Rnd;
    let mut rnd = Learner::new(rnd_cfg, 4, flex(), 5).unwrap();
    let s_rnd = rnd.update(&rollout(&rnd, 10, false)).unwrap();
    assert!(s_rnd.intrinsic_reward > 10.0, "{s_rnd:?}");
    assert_eq!(
        rnd.episodic_memory().mem[0].len(),
        7 * rnd.episodic_memory().dim
    );

    // It needs PPO and an embedding (the ICM's or RND's).
    for (algo, cur) in [(Algo::A2c, Curiosity::Icm), (Algo::Ppo, Curiosity::Pixels)] {
        let mut bad = cfg.clone();
        bad.algo = algo;
        bad.curiosity = cur;
        bad.norm_adv = algo == Algo::Ppo;
        let err = bad.validate().unwrap_err().to_string();
        assert!(
            err.contains("episodic only needs algo ppo and curiosity icm or rnd"),
            "{err}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn action_baseline_takes_each_actions_own_mean_and_trains() {
    use gpucur::algo::rewards::action_centred;
    let dev = flex();
    // T 3, N 2: three actions, one transition outside an episode (t 1, env 1).
    let raw = [0.5f32, 2.0, 1.5, 9.0, 0.25, 4.0];
    let acts = [0i64, 1, 0, 2, 2, 1];
    let inside = [1.0f32, 1.0, 1.0, 0.0, 1.0, 1.0];
    let got = f32s(action_centred(
        Tensor::from_data(TensorData::new(raw.to_vec(), [3, 2]), &dev),
        &Tensor::<2, Int>::from_data(TensorData::new(acts.to_vec(), [3, 2]), &dev),
        &Tensor::from_data(TensorData::new(inside.to_vec(), [3, 2]), &dev),
        4,
    ));
    let mut want = vec![0.0f32; 6];
    for i in 0..6 {
        if inside[i] == 0.0 {
            continue;
        }
        let same: Vec<f32> = (0..6)
            .filter(|&j| acts[j] == acts[i] && inside[j] == 1.0)
            .map(|j| raw[j])
            .collect();
        want[i] = raw[i] - same.iter().sum::<f32>() / same.len() as f32;
    }
    close(&got, &want, 1e-6);
    assert_eq!(want, vec![-0.5, -1.0, 0.5, 0.0, 0.0, 1.0]);

    // A PPO update with it runs; without an intrinsic reward, or under A2C, it is refused.
    let mut cfg = ppo_cfg(Curiosity::Icm, PolicyKind::Ff);
    cfg.int_action_baseline = true;
    cfg.int_episodic = false;
    cfg.int_reward_norm = true;
    cfg.minibatches = 2;
    let mut l = Learner::new(cfg, 4, dev.clone(), 1).unwrap();
    let r = three_step_rollout(&l, 70);
    let s = l.update(&r).unwrap();
    assert!(s.total_loss.is_finite(), "{s:?}");
    for (curiosity, algo) in [(Curiosity::None, Algo::Ppo), (Curiosity::Icm, Algo::A2c)] {
        let mut cfg = ppo_cfg(curiosity, PolicyKind::Ff);
        cfg.algo = algo;
        cfg.norm_adv = algo == Algo::Ppo;
        cfg.int_action_baseline = true;
        let err = Learner::new(cfg, 4, dev.clone(), 1)
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("int_action_baseline needs"), "{err}");
    }
}
