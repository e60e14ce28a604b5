//! The learner on burn's Flex (CPU) backend: shapes and parameter counts against reference.md,
//! returns against a plain loop, losses against hand-derived numbers, a finite-difference
//! gradient check, LSTM resets, learning on synthetic batches, checkpoints, bad configs.

use burn::tensor::{DType, Device, Int, Tensor, TensorData};
use gpucur::algo::adam::Grads;
use gpucur::algo::losses::{forward_error, inverse_sums, pixel_error, policy_sums};
use gpucur::algo::returns::advantages;
use gpucur::algo::{Curiosity, LearnerConfig, Preset};
use gpucur::env::{EnvKind, OBS_BYTES};
use gpucur::learner::{Learner, Part, Rollout, RolloutBuilder, episode_starts};
use gpucur::model::ModelConfig;
use gpucur::model::obs::{OBS_WORDS, packed_from_bytes, unpack};
use gpucur::model::params::{load_params, named_params};
use gpucur::model::policy::{PolicyKind, PolicyState};

pub fn flex() -> Device {
    Device::flex()
}

/// A small network (fast on a 2-core machine) with the reference preset's loss settings.
pub fn small_cfg(curiosity: Curiosity, policy: PolicyKind) -> LearnerConfig {
    let mut cfg = LearnerConfig::preset_with(Preset::Reference, EnvKind::Maze, curiosity);
    cfg.policy = policy;
    cfg.model = ModelConfig {
        channels: 8,
        lstm_hidden: 32,
        ff_hidden: 32,
        icm_hidden: 32,
    };
    cfg
}

fn f32s(t: Tensor<1>) -> Vec<f32> {
    t.into_data().try_into_vec_as::<f32>().unwrap()
}

fn f32s2(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_into_vec_as::<f32>().unwrap()
}

fn ints(t: Tensor<1, Int>) -> Vec<i64> {
    t.into_data().try_into_vec_as::<i64>().unwrap()
}

fn int2(v: Vec<i32>, shape: [usize; 2], dev: &Device) -> Tensor<2, Int> {
    Tensor::from_data(TensorData::new(v, shape), (dev, DType::I32))
}

/// Deterministic pseudo-random bytes for `n` observations.
pub fn noise_bytes(n: usize, salt: u32) -> Vec<u8> {
    (0..n * OBS_BYTES)
        .map(|i| {
            gpucur::env::rng::rng_u32(gpucur::env::rng::rng_key(salt, 0, 0, 0), i as u32) as u8
        })
        .collect()
}

fn rel_close(a: &[f32], b: &[f32], tol: f32) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let d = (x - y).abs();
        assert!(
            d <= tol * x.abs().max(y.abs()).max(1e-3),
            "element {i}: {x} vs {y} (|d| = {d})"
        );
    }
}

/// `|a − b| <= rel · max(|a|, |b|) + abs`, element by element.
fn close(a: &[f32], b: &[f32], rel: f32, abs: f32) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let d = (x - y).abs();
        assert!(
            d <= rel * x.abs().max(y.abs()) + abs,
            "element {i}: {x} vs {y} (|d| = {d})"
        );
    }
}

#[test]
fn parameter_counts_match_reference_md() {
    let dev = flex();
    let l = Learner::new(LearnerConfig::default(), 4, dev.clone(), 0).unwrap();
    assert_eq!(l.policy_params(), 589_317, "LSTM policy");
    assert_eq!(l.icm_params(), 326_692, "ICM");
    let mut ff = LearnerConfig::default();
    ff.policy = PolicyKind::Ff;
    let l = Learner::new(ff, 4, dev.clone(), 0).unwrap();
    assert_eq!(l.policy_params(), 104_197, "feed-forward policy");
    // The platformer's 14 actions change only the heads and the ICM's action layers.
    let l = Learner::new(LearnerConfig::default(), 14, dev.clone(), 0).unwrap();
    assert_eq!(l.policy_params(), 589_317 + 10 * 257);
    assert_eq!(l.icm_params(), 326_692 + 10 * (256 + 1) + 10 * 256);
    // ICM-pixels: encoder 28,928 + [288 + 4 → 288] 84,384 + transposed convs 3 × 9,216 + 1,152.
    let mut px = LearnerConfig::default();
    px.curiosity = Curiosity::Pixels;
    let l = Learner::new(px, 4, dev.clone(), 0).unwrap();
    assert_eq!(l.icm_params(), 142_112, "ICM-pixels");
    // RND, the predictor only (the target is fixed): one-frame encoder 28,064 + [288 → 256]
    // 73,984 + [256 → 256] 65,792.
    let mut rnd = LearnerConfig::default();
    rnd.curiosity = Curiosity::Rnd;
    let l = Learner::new(rnd, 4, dev.clone(), 0).unwrap();
    assert_eq!(l.icm_params(), 167_840, "RND");
    let mut none = LearnerConfig::default();
    none.curiosity = Curiosity::None;
    assert_eq!(Learner::new(none, 4, dev, 0).unwrap().icm_params(), 0);
}

#[test]
fn shapes_of_act_and_networks() {
    let dev = flex();
    let l = Learner::new(LearnerConfig::default(), 4, dev.clone(), 0).unwrap();
    let n = 3;
    let obs = l.obs_from_bytes(&noise_bytes(n, 1), n).unwrap();
    assert_eq!(obs.dims(), [n, OBS_WORDS]);
    let x = unpack(obs.clone());
    assert_eq!(x.dims(), [n, 4, 42, 42]);
    let phi = l.icm().unwrap().encoder.forward(x, 0);
    assert_eq!(phi.dims(), [n, 288]);
    let out = l.act(obs, l.initial_state(n), 7).unwrap();
    assert_eq!(out.actions.dims(), [n]);
    assert_eq!(out.value.dims(), [n]);
    assert_eq!(out.logits.dims(), [n, 4]);
    let (h, c) = out.state.lstm.unwrap();
    assert_eq!(h.dims(), [n, 256]);
    assert_eq!(c.dims(), [n, 256]);
    assert!(ints(out.actions).iter().all(|a| (0..4).contains(a)));
}

#[test]
fn unpacking_matches_the_bytes() {
    let dev = flex();
    let n = 2;
    let bytes = noise_bytes(n, 9);
    let x = unpack(packed_from_bytes(&bytes, n, &dev).unwrap());
    let got = x.into_data().try_into_vec_as::<f32>().unwrap();
    let want: Vec<f32> = bytes.iter().map(|b| *b as f32 / 255.0).collect();
    assert_eq!(got, want);
    // RND's input statistics read the newest (last) frame of each observation.
    let newest = gpucur::model::obs::unpack_newest(packed_from_bytes(&bytes, n, &dev).unwrap());
    let got = newest.into_data().try_into_vec_as::<f32>().unwrap();
    let frame = 42 * 42;
    let want: Vec<f32> = (0..n)
        .flat_map(|e| &bytes[(e * 4 + 3) * frame..(e * 4 + 4) * frame])
        .map(|b| *b as f32 / 255.0)
        .collect();
    assert_eq!(got, want);
    let err = packed_from_bytes(&bytes[1..], n, &dev)
        .unwrap_err()
        .to_string();
    assert!(err.contains("expected 14112"), "{err}");
}

/// GAE / returns written as the plain loop of the reference code (per env, backwards).
fn loop_returns(
    r: &[f32],
    v: &[f32],
    d: &[f32],
    b: &[f32],
    t_len: usize,
    n: usize,
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let mut adv = vec![0.0; t_len * n];
    let mut ret = vec![0.0; t_len * n];
    for e in 0..n {
        let mut a_next = 0.0f32;
        let mut r_next = v[t_len * n + e];
        for t in (0..t_len).rev() {
            let i = t * n + e;
            let (next_v, next_r, next_a) = if d[i] > 0.5 {
                (b[i], b[i], 0.0)
            } else {
                (v[(t + 1) * n + e], r_next, a_next)
            };
            let delta = r[i] + gamma * next_v - v[i];
            adv[i] = delta + gamma * lambda * next_a;
            ret[i] = r[i] + gamma * next_r;
            a_next = adv[i];
            r_next = ret[i];
        }
    }
    (adv, ret)
}

#[test]
fn gae_and_returns_match_a_plain_loop_with_dones_mid_rollout() {
    let dev = flex();
    let (t_len, n) = (7, 3);
    let u = |i: usize, s: u32| {
        (gpucur::env::rng::rng_u32(gpucur::env::rng::rng_key(s, 0, 0, 0), i as u32) % 1000) as f32
            / 500.0
            - 1.0
    };
    let r: Vec<f32> = (0..t_len * n).map(|i| u(i, 1)).collect();
    let v: Vec<f32> = (0..(t_len + 1) * n).map(|i| u(i, 2)).collect();
    let mut d = vec![0.0f32; t_len * n];
    d[2 * n] = 1.0; // env 0 ends at t = 2
    d[5 * n] = 1.0; // and again at t = 5
    d[3 * n + 1] = 1.0; // env 1 ends at t = 3
    d[(t_len - 1) * n + 2] = 1.0; // env 2 ends at the last step (no bootstrap)
    let mut b = vec![0.0f32; t_len * n];
    b[3 * n + 1] = 0.7; // a truncation bootstrapping from V(final obs) = 0.7
    let t2 =
        |x: &Vec<f32>, rows| Tensor::<2>::from_data(TensorData::new(x.clone(), [rows, n]), &dev);
    for (gamma, lambda) in [(0.99, 1.0), (0.9, 0.95), (0.5, 0.0)] {
        let zeros = vec![0.0; t_len * n];
        for (bootstrap, bv) in [(None, &zeros), (Some(t2(&b, t_len)), &b)] {
            let got = advantages(
                t2(&r, t_len),
                t2(&v, t_len + 1),
                t2(&d, t_len),
                bootstrap,
                gamma,
                lambda,
            );
            let (adv, ret) = loop_returns(&r, &v, &d, bv, t_len, n, gamma, lambda);
            rel_close(&f32s2(got.advantages), &adv, 1e-5);
            rel_close(&f32s2(got.returns), &ret, 1e-5);
        }
    }
    // With λ = 1 the value target is A + V.
    let got = advantages(
        t2(&r, t_len),
        t2(&v, t_len + 1),
        t2(&d, t_len),
        None,
        0.99,
        1.0,
    );
    let sum: Vec<f32> = f32s2(got.advantages)
        .iter()
        .zip(&v[..t_len * n])
        .map(|(a, v)| a + v)
        .collect();
    rel_close(&f32s2(got.returns), &sum, 1e-5);
}

#[test]
fn losses_on_tiny_inputs_match_hand_derived_values() {
    let dev = flex();
    // Two rows, two actions. Row 0: logits (0, ln 3) → π = (1/4, 3/4); row 1: (0, 0) → (½, ½).
    let ln3 = 3f32.ln();
    let logits = Tensor::<2>::from_data(TensorData::new(vec![0.0, ln3, 0.0, 0.0], [2, 2]), &dev);
    let values = Tensor::<1>::from_floats([0.5, -1.0], &dev);
    let actions =
        Tensor::<1, Int>::from_data(TensorData::new(vec![1i32, 0], [2]), (&dev, DType::I32));
    let adv = Tensor::<1>::from_floats([2.0, -1.0], &dev);
    let ret = Tensor::<1>::from_floats([1.5, 1.0], &dev);
    let s = policy_sums(logits.clone(), values, actions.clone(), adv, ret);
    // −[ln(3/4)·2 + ln(1/2)·(−1)] = −2 ln 0.75 − ln 2
    let policy = -2.0 * 0.75f32.ln() - 2f32.ln();
    // ½ (1.5 − 0.5)² + ½ (1 + 1)² = 0.5 + 2
    let value = 2.5;
    // H(¼, ¾) + H(½, ½) = −(¼ ln ¼ + ¾ ln ¾) + ln 2
    let entropy = -(0.25 * 0.25f32.ln() + 0.75 * 0.75f32.ln()) + 2f32.ln();
    rel_close(&f32s(s.policy), &[policy], 1e-5);
    rel_close(&f32s(s.value), &[value], 1e-6);
    rel_close(&f32s(s.entropy), &[entropy], 1e-5);

    // Inverse cross-entropy, masked: row 0 (action 1, p = ¾) counts, row 1 is masked out.
    let mask = Tensor::<1>::from_floats([1.0, 0.0], &dev);
    let (ce, correct) = inverse_sums(logits, actions, mask);
    rel_close(&f32s(ce), &[-(0.75f32.ln())], 1e-5);
    assert_eq!(f32s(correct), vec![1.0]);

    // Forward error ½ Σ (pred − target)²: (1, 2) vs (0, 0) → 2.5; (0, −3) vs (1, 1) → 8.5.
    let pred = Tensor::<2>::from_data(TensorData::new(vec![1.0, 2.0, 0.0, -3.0], [2, 2]), &dev);
    let target = Tensor::<2>::from_data(TensorData::new(vec![0.0, 0.0, 1.0, 1.0], [2, 2]), &dev);
    assert_eq!(f32s(forward_error(pred, target)), vec![2.5, 8.5]);
    // Pixel error ½ mean: a [1, 1, 2, 2] image off by (1, 1, 1, 3) → ½ · 12 / 4 = 1.5.
    let p = Tensor::<4>::from_data(
        TensorData::new(vec![1.0, 1.0, 1.0, 3.0], [1, 1, 2, 2]),
        &dev,
    );
    let z = Tensor::<4>::zeros([1, 1, 2, 2], &dev);
    assert_eq!(f32s(pixel_error(p, z)), vec![1.5]);
}

/// A rollout from the given per-step bytes (`t_len + 1` frames of `n` envs), actions,
/// rewards and ends.
pub fn rollout_from(
    l: &Learner,
    frames: &[Vec<u8>],
    actions: Vec<i32>,
    rewards: Vec<f32>,
    term: Vec<i32>,
    trunc: Vec<i32>,
    n: usize,
) -> Rollout {
    let dev = l.device().clone();
    let t_len = frames.len() - 1;
    let obs: Vec<Tensor<2, Int>> = frames
        .iter()
        .map(|f| l.obs_from_bytes(f, n).unwrap())
        .collect();
    Rollout {
        obs: Tensor::stack(obs, 0),
        actions: int2(actions, [t_len, n], &dev),
        rewards: Tensor::from_data(TensorData::new(rewards, [t_len, n]), &dev),
        terminated: int2(term, [t_len, n], &dev),
        truncated: int2(trunc, [t_len, n], &dev),
        initial_state: l.initial_state(n),
        final_values: None,
    }
}

#[test]
fn total_loss_is_the_documented_combination_of_its_terms() {
    let dev = flex();
    let (t_len, n) = (3, 2);
    for (preset, curiosity) in [
        (Preset::Reference, Curiosity::Icm),
        (Preset::Paper, Curiosity::Icm),
        (Preset::Reference, Curiosity::Pixels),
        (Preset::Reference, Curiosity::None),
    ] {
        let mut cfg = LearnerConfig::preset_with(preset, EnvKind::Maze, curiosity);
        cfg.model = small_cfg(curiosity, PolicyKind::Lstm).model;
        let mut l = Learner::new(cfg.clone(), 4, dev.clone(), 5).unwrap();
        let frames: Vec<Vec<u8>> = (0..=t_len).map(|t| noise_bytes(n, t as u32)).collect();
        let r = rollout_from(
            &l,
            &frames,
            vec![0, 1, 2, 3, 1, 0],
            vec![0.0, 1.0, 0.0, 0.0, 0.0, 0.5],
            vec![0, 1, 0, 0, 0, 0],
            vec![0, 0, 0, 0, 0, 1],
            n,
        );
        let s = l.update(&r).unwrap();
        let icm = match curiosity {
            Curiosity::Icm => (1.0 - cfg.beta) * s.inverse_loss + cfg.beta * s.forward_loss,
            Curiosity::Pixels => s.forward_loss,
            _ => 0.0,
        };
        let want = cfg.loss_scale
            * (cfg.policy_weight
                * (s.policy_loss + cfg.value_coef * s.value_loss - cfg.entropy_coef * s.entropy)
                + cfg.icm_scale * icm);
        rel_close(&[s.total_loss], &[want], 1e-4);
        assert!(s.entropy > 0.0 && s.entropy <= 4f32.ln() + 1e-6);
        assert_eq!(s.transitions, (t_len * n) as u64);
        assert!((s.extrinsic_reward - 1.5 / 6.0).abs() < 1e-6);
        if curiosity == Curiosity::None {
            assert_eq!(
                (s.inverse_loss, s.forward_loss, s.grad_norm_icm),
                (0.0, 0.0, 0.0)
            );
        } else {
            assert!(s.grad_norm_icm > 0.0 && s.intrinsic_reward > 0.0);
        }
    }
}

#[test]
fn finite_difference_gradient_check_on_a_tiny_network() {
    use gpucur::model::icm::{Icm, one_hot};
    use gpucur::model::init::Init;
    use gpucur::model::policy::ActorCritic;
    let dev = flex();
    let ad = dev.clone().autodiff();
    let cfg = ModelConfig {
        channels: 2,
        lstm_hidden: 3,
        ff_hidden: 3,
        icm_hidden: 3,
    };
    let (t_len, n, a) = (3usize, 2usize, 3usize);
    // Weights of order 0.3 (the reference initialisers give the heads tiny weights, where a
    // finite difference would be all curvature and no slope).
    let rescale = |params: Vec<gpucur::model::params::NamedParam>, salt: u32| {
        params
            .into_iter()
            .enumerate()
            .map(|(k, mut p)| {
                for (i, v) in p.values.iter_mut().enumerate() {
                    let u = gpucur::env::rng::rng_u32(
                        gpucur::env::rng::rng_key(salt, k as u32, 1, 0),
                        i as u32,
                    );
                    *v = ((u % 2001) as f32 / 1000.0 - 1.0) * 0.3;
                }
                p
            })
            .collect::<Vec<_>>()
    };
    let policy = ActorCritic::new(PolicyKind::Lstm, &cfg, a, false, &mut Init::new(1, 2, &ad));
    let policy = load_params(
        policy.clone(),
        &rescale(named_params(&policy).unwrap(), 5),
        "t",
    )
    .unwrap();
    let icm = Icm::new(&cfg, a, &mut Init::new(1, 3, &ad));
    let icm = load_params(icm.clone(), &rescale(named_params(&icm).unwrap(), 6), "t").unwrap();
    let frames: Vec<u8> = (0..=t_len)
        .flat_map(|t| noise_bytes(n, 40 + t as u32))
        .collect();
    let obs = unpack(packed_from_bytes(&frames, (t_len + 1) * n, &dev).unwrap());
    let actions = Tensor::<1, Int>::from_data(
        TensorData::new(vec![0i32, 1, 2, 2, 1, 0], [t_len * n]),
        (&dev, DType::I32),
    );
    // Fixed advantages and targets (in the learner they carry no gradient).
    let adv = Tensor::<1>::from_floats([0.5, -1.0, 2.0, 0.3, -0.7, 1.1], &dev);
    let ret = Tensor::<1>::from_floats([1.0, 0.0, -0.5, 0.2, 0.9, -1.2], &dev);
    let mask = Tensor::<1>::from_floats([1.0, 1.0, 0.0, 1.0, 1.0, 1.0], &dev);
    // Episode start for env 1 before step 2 (its LSTM state is zeroed there).
    let starts = Tensor::<2>::from_data(
        TensorData::new(
            vec![0.0f32, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
            [t_len + 1, n],
        ),
        &dev,
    );
    let loss_of = |policy: &ActorCritic, icm: &Icm| -> Tensor<1> {
        let state = PolicyState::zeros(PolicyKind::Lstm, &cfg, n, &dev);
        let (out, _) = policy.sequence(obs.clone(), state, starts.clone(), 0);
        let rows = t_len * n;
        let ps = policy_sums(
            out.logits.narrow(0, 0, rows),
            out.value.narrow(0, 0, rows),
            actions.clone(),
            adv.clone(),
            ret.clone(),
        );
        let phi = icm.encoder.forward(obs.clone(), 0);
        let phi_t = phi.clone().narrow(0, 0, rows);
        let phi_n = phi.narrow(0, n, rows);
        let pred = icm.forward_model(phi_t.clone(), one_hot(actions.clone(), a));
        let fwd = gpucur::model::total_sum(forward_error(pred, phi_n.clone()) * mask.clone());
        let (inv, _) = inverse_sums(icm.inverse(phi_t, phi_n), actions.clone(), mask.clone());
        ps.policy + ps.value.mul_scalar(0.5) - ps.entropy.mul_scalar(0.1)
            + inv.mul_scalar(0.8 * 3.0)
            + fwd.mul_scalar(0.2 * 3.0)
    };
    let loss = loss_of(&policy, &icm);
    let grads = loss.backward();
    let g_policy = Grads::collect(&policy, &grads);
    let g_icm = Grads::collect(&icm, &grads);
    let p0 = named_params(&policy).unwrap();
    let i0 = named_params(&icm).unwrap();
    assert_eq!(
        g_policy.map.len(),
        p0.len(),
        "every policy parameter has a gradient"
    );
    assert_eq!(
        g_icm.map.len(),
        i0.len(),
        "every ICM parameter has a gradient"
    );

    // Directional derivatives along a random direction, one parameter tensor at a time.
    let eps = 2e-3f32;
    let mut checked = 0;
    let mut worst = 0.0f64;
    for (which, params, grads) in [("policy", &p0, &g_policy), ("icm", &i0, &g_icm)] {
        for (k, p) in params.iter().enumerate() {
            let dir: Vec<f32> = (0..p.values.len())
                .map(|i| {
                    let u = gpucur::env::rng::rng_u32(
                        gpucur::env::rng::rng_key(77, k as u32, 0, 0),
                        i as u32,
                    );
                    (u % 2001) as f32 / 1000.0 - 1.0
                })
                .collect();
            let g = f32s(grads.map[&p.path].clone());
            let analytic: f64 = g
                .iter()
                .zip(&dir)
                .map(|(g, d)| (*g as f64) * (*d as f64))
                .sum();
            let shifted = |sign: f32| {
                let mut moved = params.clone();
                for (v, d) in moved[k].values.iter_mut().zip(&dir) {
                    *v += sign * eps * d;
                }
                let l = if which == "policy" {
                    let pol = load_params(policy.clone(), &moved, "test").unwrap();
                    loss_of(&pol, &icm)
                } else {
                    let m = load_params(icm.clone(), &moved, "test").unwrap();
                    loss_of(&policy, &m)
                };
                f32s(l.without_autodiff())[0] as f64
            };
            let numeric = (shifted(1.0) - shifted(-1.0)) / (2.0 * eps as f64);
            let err = (numeric - analytic).abs();
            worst = worst.max(err / (analytic.abs().max(numeric.abs()) + 1e-3));
            assert!(
                err <= 3e-2 * analytic.abs().max(numeric.abs()) + 1e-3,
                "{which} {}: analytic {analytic} vs finite difference {numeric}",
                p.path
            );
            checked += 1;
        }
    }
    assert!(checked >= 20, "checked {checked} parameter tensors");
    eprintln!("finite differences: {checked} tensors, worst relative error {worst:.2e}");
}

#[test]
fn lstm_state_is_zeroed_where_an_episode_starts() {
    let dev = flex();
    let cfg = small_cfg(Curiosity::None, PolicyKind::Lstm);
    let l = Learner::new(cfg, 4, dev.clone(), 3).unwrap();
    let n = 3;
    // reset_where zeroes exactly the flagged rows.
    let h = Tensor::<2>::ones([n, 32], &dev);
    let st = PolicyState {
        lstm: Some((h.clone(), h.mul_scalar(2.0))),
    };
    let starts = episode_starts(
        Tensor::from_data(TensorData::new(vec![0i32, 1, 0], [n]), (&dev, DType::I32)),
        Tensor::from_data(TensorData::new(vec![0i32, 0, 1], [n]), (&dev, DType::I32)),
    );
    assert_eq!(f32s(starts.clone()), vec![0.0, 1.0, 1.0]);
    let (h, c) = st.reset_where(starts).lstm.unwrap();
    let h = f32s2(h);
    let c = f32s2(c);
    for e in 0..n {
        let want = if e == 0 { (1.0, 2.0) } else { (0.0, 0.0) };
        assert!(h[e * 32..(e + 1) * 32].iter().all(|v| *v == want.0));
        assert!(c[e * 32..(e + 1) * 32].iter().all(|v| *v == want.1));
    }
    // Stepping with act: after some steps, a reset row acts exactly like a fresh state.
    let obs: Vec<_> = (0..4)
        .map(|t| l.obs_from_bytes(&noise_bytes(n, 60 + t), n).unwrap())
        .collect();
    let mut state = l.initial_state(n);
    for o in &obs[..3] {
        state = l.act(o.clone(), state, 1).unwrap().state;
    }
    let mask = Tensor::<1>::from_floats([0.0, 1.0, 0.0], &dev);
    let reset = l
        .act(obs[3].clone(), state.clone().reset_where(mask), 2)
        .unwrap();
    let fresh = l.act(obs[3].clone(), l.initial_state(n), 2).unwrap();
    let carried = l.act(obs[3].clone(), state, 2).unwrap();
    let (lr, lf, lc) = (
        f32s2(reset.logits),
        f32s2(fresh.logits),
        f32s2(carried.logits),
    );
    assert_eq!(&lr[4..8], &lf[4..8], "env 1 was reset");
    assert_eq!(&lr[0..4], &lc[0..4], "env 0 kept its state");
    assert_ne!(&lr[0..4], &lf[0..4], "the carried state matters");
    // In the update's sequence pass, a start flag mid-rollout zeroes the state the same way.
    let x = unpack(Tensor::cat(obs.clone(), 0));
    let mut starts = vec![0.0f32; 4 * n];
    starts[3 * n + 1] = 1.0;
    let starts = Tensor::<2>::from_data(TensorData::new(starts, [4, n]), &dev);
    let (out, _) = l.policy().sequence(x, l.initial_state(n), starts, 0);
    let seq = f32s2(out.logits.without_autodiff());
    rel_close(&seq[(3 * n + 1) * 4..(3 * n + 2) * 4], &lf[4..8], 1e-5);
    rel_close(&seq[(3 * n) * 4..(3 * n + 1) * 4], &lc[0..4], 1e-5);
}

#[test]
fn act_samples_from_the_softmax_deterministically() {
    let dev = flex();
    let mut cfg = small_cfg(Curiosity::None, PolicyKind::Ff);
    cfg.model.channels = 2;
    let l = Learner::new(cfg, 4, dev.clone(), 11).unwrap();
    let n = 2000;
    let one = noise_bytes(1, 5);
    let bytes: Vec<u8> = (0..n).flat_map(|_| one.iter().copied()).collect();
    let obs = l.obs_from_bytes(&bytes, n).unwrap();
    let a1 = l.act(obs.clone(), l.initial_state(n), 42).unwrap();
    let a2 = l.act(obs.clone(), l.initial_state(n), 42).unwrap();
    let a3 = l.act(obs.clone(), l.initial_state(n), 43).unwrap();
    let (v1, v2, v3) = (ints(a1.actions), ints(a2.actions), ints(a3.actions));
    assert_eq!(v1, v2, "same seed, same actions");
    assert_ne!(v1, v3, "another seed, other actions");
    // All envs see the same frame: the action histogram follows π.
    let logits = f32s2(a1.logits);
    let z: f32 = logits[..4].iter().map(|x| x.exp()).sum();
    for k in 0..4 {
        let p = logits[k].exp() / z;
        let freq = v1.iter().filter(|a| **a == k as i64).count() as f32 / n as f32;
        assert!(
            (freq - p).abs() < 0.04,
            "action {k}: frequency {freq} vs π {p}"
        );
    }
    let g = ints(l.act_greedy(obs, l.initial_state(n)).unwrap().actions);
    let best = (0..4)
        .max_by(|a, b| logits[*a].total_cmp(&logits[*b]))
        .unwrap() as i64;
    assert!(g.iter().all(|a| *a == best));
}

/// A batch where the action is visible in the frame change: the newest frame of `s_t+1` shows
/// a bright 10×10 square in the quadrant named by the action, on a random background.
fn visible_action_rollout(l: &Learner, t_len: usize, n: usize, salt: u32) -> Rollout {
    let mut frames = Vec::new();
    let mut actions = Vec::new();
    for t in 0..=t_len {
        let mut bytes = noise_bytes(n, salt * 100 + t as u32);
        for b in bytes.iter_mut() {
            *b /= 4; // dim background
        }
        if t > 0 {
            for e in 0..n {
                let a = actions[(t - 1) * n + e] as usize;
                let (y0, x0) = ((a / 2) * 21 + 5, (a % 2) * 21 + 5);
                for y in y0..y0 + 10 {
                    for x in x0..x0 + 10 {
                        bytes[e * OBS_BYTES + 3 * 1764 + y * 42 + x] = 255;
                    }
                }
            }
        }
        if t < t_len {
            for e in 0..n {
                actions.push(
                    (gpucur::env::rng::rng_u32(
                        gpucur::env::rng::rng_key(salt, e as u32, t as u32, 9),
                        0,
                    ) % 4) as i32,
                );
            }
        }
        frames.push(bytes);
    }
    let z = vec![0i32; t_len * n];
    rollout_from(l, &frames, actions, vec![0.0; t_len * n], z.clone(), z, n)
}

#[test]
fn inverse_model_learns_an_action_visible_in_the_frame_change() {
    let dev = flex();
    let mut cfg = small_cfg(Curiosity::Icm, PolicyKind::Ff);
    cfg.lr = 1e-3;
    let mut l = Learner::new(cfg, 4, dev, 2).unwrap();
    let (t_len, n) = (4, 16);
    let mut acc = 0.0;
    for i in 0..60 {
        let r = visible_action_rollout(&l, t_len, n, i % 8);
        acc = l.update(&r).unwrap().inverse_accuracy;
        if i >= 20 && acc > 0.95 {
            break;
        }
    }
    // Accuracy on a batch it has not trained on (statistics come before the weight update).
    let held_out = l.update(&visible_action_rollout(&l, t_len, n, 99)).unwrap();
    assert!(
        held_out.inverse_accuracy > 0.9,
        "inverse accuracy {} on a fresh batch (last training batch {acc})",
        held_out.inverse_accuracy
    );
}

#[test]
fn forward_loss_falls_and_one_update_lowers_the_total_loss_on_a_repeated_batch() {
    let dev = flex();
    let cfg = small_cfg(Curiosity::Icm, PolicyKind::Lstm);
    let mut l = Learner::new(cfg, 4, dev, 4).unwrap();
    let r = visible_action_rollout(&l, 5, 8, 3);
    let first = l.update(&r).unwrap();
    let second = l.update(&r).unwrap();
    assert!(
        second.total_loss < first.total_loss,
        "total loss {} then {}",
        first.total_loss,
        second.total_loss
    );
    let mut last = second;
    for _ in 0..25 {
        last = l.update(&r).unwrap();
    }
    assert!(
        last.forward_loss < 0.7 * first.forward_loss,
        "forward loss {} → {}",
        first.forward_loss,
        last.forward_loss
    );
    assert_eq!(l.updates(), 27);
    assert_eq!(l.transitions(), 27 * 40);
}

/// RND: the predictor learns a repeated batch (its error, the reward, falls) while the target
/// never moves, and a checkpoint resumes it exactly.
#[test]
fn rnd_predictor_learns_while_its_target_stays_fixed() {
    let dev = flex();
    let mut cfg = small_cfg(Curiosity::Rnd, PolicyKind::Ff);
    cfg.lr = 1e-3;
    let mut l = Learner::new(cfg, 4, dev.clone(), 6).unwrap();
    let r = visible_action_rollout(&l, 4, 6, 2);
    let params = |l: &Learner| named_params(l.rnd().unwrap()).unwrap();
    let (target0, pred0): (Vec<_>, Vec<_>) = params(&l)
        .into_iter()
        .partition(|p| p.path.starts_with("target"));
    assert!(!target0.is_empty() && !pred0.is_empty());
    let first = l.update(&r).unwrap();
    // The input statistics after one rollout: the mean and population variance of its newest
    // frames s_t+1.
    let [t1, n, w] = r.obs.dims();
    let next = r
        .obs
        .clone()
        .narrow(0, 1, t1 - 1)
        .reshape([(t1 - 1) * n, w]);
    let frames: Vec<f32> = gpucur::model::obs::unpack_newest(next)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    let m = (t1 - 1) * n;
    let stat = |l: &Learner, name: &str| {
        params(l)
            .into_iter()
            .find(|p| p.path == name)
            .unwrap()
            .values
    };
    let (mean, var) = (stat(&l, "obs_mean"), stat(&l, "obs_var"));
    assert_eq!(stat(&l, "obs_count"), vec![m as f32]);
    for px in (0..42 * 42).step_by(97) {
        let col: Vec<f64> = (0..m).map(|i| frames[i * 42 * 42 + px] as f64).collect();
        let mu = col.iter().sum::<f64>() / m as f64;
        let v = col.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / m as f64;
        assert!(
            (mean[px] as f64 - mu).abs() < 1e-5,
            "pixel {px}: mean {} vs {mu}",
            mean[px]
        );
        assert!(
            (var[px] as f64 - v).abs() < 1e-5,
            "pixel {px}: var {} vs {v}",
            var[px]
        );
    }
    let mut last = first.clone();
    for _ in 0..20 {
        last = l.update(&r).unwrap();
    }
    assert!(
        last.forward_loss < 0.75 * first.forward_loss,
        "predictor error {} → {}",
        first.forward_loss,
        last.forward_loss
    );
    assert!(last.intrinsic_reward < first.intrinsic_reward);
    let (target1, pred1): (Vec<_>, Vec<_>) = params(&l)
        .into_iter()
        .partition(|p| p.path.starts_with("target"));
    assert_eq!(target0, target1, "the target network moved");
    for (a, b) in pred0.iter().zip(&pred1) {
        assert_ne!(a.values, b.values, "{} did not train or observe", a.path);
    }
    assert_eq!(stat(&l, "obs_count"), vec![21.0 * m as f32]);
    let dir = std::env::temp_dir().join(format!("gpucur-rnd-ckpt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("learner.ckpt");
    l.save(&path).unwrap();
    let mut back = Learner::load(&path, dev).unwrap();
    assert_eq!(params(&back), params(&l));
    assert_eq!(l.update(&r).unwrap(), back.update(&r).unwrap());
    assert_eq!(params(&back), params(&l));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn chunked_update_equals_the_whole_batch() {
    let dev = flex();
    let cfg = small_cfg(Curiosity::Icm, PolicyKind::Lstm);
    let mut whole = Learner::new(cfg.clone(), 4, dev.clone(), 8).unwrap();
    let mut chunked_cfg = cfg;
    chunked_cfg.update_env_chunk = 3;
    chunked_cfg.encoder_chunk = 5;
    let mut chunked = Learner::new(chunked_cfg, 4, dev, 8).unwrap();
    let r = visible_action_rollout(&whole, 3, 7, 5);
    let a = whole.update(&r).unwrap();
    let b = chunked.update(&r).unwrap();
    rel_close(
        &[
            a.total_loss,
            a.policy_loss,
            a.value_loss,
            a.forward_loss,
            a.grad_norm_policy,
            a.grad_norm_icm,
        ],
        &[
            b.total_loss,
            b.policy_loss,
            b.value_loss,
            b.forward_loss,
            b.grad_norm_policy,
            b.grad_norm_icm,
        ],
        1e-4,
    );
    let pa = named_params(whole.policy()).unwrap();
    let pb = named_params(chunked.policy()).unwrap();
    for (x, y) in pa.iter().zip(&pb) {
        rel_close(&x.values, &y.values, 1e-3);
    }
}

#[test]
fn every_curiosity_kind_updates_and_noise_rewards_are_drawn() {
    let dev = flex();
    for c in [
        Curiosity::Pixels,
        Curiosity::Rnd,
        Curiosity::None,
        Curiosity::NoiseUniform,
        Curiosity::NoiseGaussian,
        Curiosity::NoiseLaplace,
    ] {
        let mut cfg = small_cfg(c, PolicyKind::Ff);
        cfg.noise_loc = 0.5;
        cfg.noise_scale = 0.1;
        let mut l = Learner::new(cfg, 4, dev.clone(), 1).unwrap();
        let r = visible_action_rollout(&l, 2, 3, 1);
        let s = l.update(&r).unwrap();
        assert!(s.total_loss.is_finite(), "{c}");
        match c {
            Curiosity::None => assert_eq!(s.intrinsic_reward, 0.0),
            Curiosity::Pixels | Curiosity::Rnd => {
                assert!(s.intrinsic_reward > 0.0 && s.forward_loss > 0.0, "{c}")
            }
            _ => assert!(
                (s.intrinsic_reward - 0.5).abs() < 0.15,
                "{c}: {}",
                s.intrinsic_reward
            ),
        }
    }
}

#[test]
fn bad_configurations_are_rejected_with_messages() {
    let dev = flex();
    let check = |f: &dyn Fn(&mut LearnerConfig), needle: &str| {
        let mut cfg = LearnerConfig::default();
        f(&mut cfg);
        let err = Learner::new(cfg, 4, dev.clone(), 0)
            .err()
            .expect("rejected")
            .to_string();
        assert!(err.contains(needle), "{err:?} should mention {needle:?}");
    };
    check(&|c| c.beta = 1.5, "beta must be in [0, 1], got 1.5");
    check(&|c| c.beta = -0.1, "beta");
    check(&|c| c.lr = -1e-4, "lr (learning rate) must be > 0");
    check(&|c| c.lr = 0.0, "lr");
    check(&|c| c.lr = f64::NAN, "lr must be a finite number");
    check(&|c| c.gamma = 1.01, "gamma must be in [0, 1]");
    check(&|c| c.gae_lambda = -1.0, "gae_lambda");
    check(&|c| c.adam_beta2 = 1.0, "adam_beta2 must be in [0, 1)");
    check(&|c| c.entropy_coef = -0.01, "entropy_coef must be >= 0");
    check(&|c| c.eta = f32::INFINITY, "eta must be a finite number");
    check(&|c| c.grad_clip = -1.0, "grad_clip");
    check(
        &|c| c.reward_clip = Some(0.0),
        "reward_clip must be a positive number",
    );
    check(&|c| c.loss_scale = 0.0, "loss_scale");
    check(
        &|c| c.model.channels = 0,
        "model.channels must be at least 1",
    );
    let err = Learner::new(LearnerConfig::default(), 0, dev.clone(), 0)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("number of actions must be at least 1"),
        "{err}"
    );
    let err = LearnerConfig::from_json(r#"{"lr": 0.001, "betta": 0.3}"#, "cfg.json".as_ref())
        .unwrap_err()
        .to_string();
    assert!(err.contains("cfg.json") && err.contains("betta"), "{err}");
    let err = LearnerConfig::from_json(r#"{"beta": 2.0}"#, "cfg.json".as_ref())
        .unwrap_err()
        .to_string();
    assert!(err.contains("beta must be in [0, 1], got 2"), "{err}");
    let ok = LearnerConfig::from_json(r#"{"lr": 0.001}"#, "cfg.json".as_ref()).unwrap();
    assert_eq!(ok.lr, 0.001);
    assert_eq!(ok.beta, 0.2, "missing fields take the defaults");
}

#[test]
fn mismatched_inputs_are_errors_not_panics() {
    let dev = flex();
    let cfg = small_cfg(Curiosity::Icm, PolicyKind::Lstm);
    let mut l = Learner::new(cfg, 4, dev.clone(), 0).unwrap();
    let obs = l.obs_from_bytes(&noise_bytes(2, 1), 2).unwrap();
    let err = l
        .act(obs.clone(), l.initial_state(3), 0)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("2 observations but a state for 3 envs"),
        "{err}"
    );
    let bad = Tensor::<2, Int>::zeros([2, 10], &dev);
    let err = l.act(bad, l.initial_state(2), 0).unwrap_err().to_string();
    assert!(err.contains("[N, 1764]"), "{err}");
    let mut r = visible_action_rollout(&l, 2, 2, 1);
    r.rewards = Tensor::zeros([3, 2], &dev);
    let err = l.update(&r).unwrap_err().to_string();
    assert!(
        err.contains("rewards must be [T, N] = [2, 2], got [3, 2]"),
        "{err}"
    );
    let mut cfg = small_cfg(Curiosity::Icm, PolicyKind::Lstm);
    cfg.bootstrap_truncated = true;
    let mut l2 = Learner::new(cfg, 4, dev, 0).unwrap();
    let r = visible_action_rollout(&l2, 2, 2, 1);
    let err = l2.update(&r).unwrap_err().to_string();
    assert!(
        err.contains("bootstrap_truncated needs Rollout::final_values"),
        "{err}"
    );
}

#[test]
fn rollout_builder_stacks_steps() {
    let dev = flex();
    let l = Learner::new(
        small_cfg(Curiosity::None, PolicyKind::Ff),
        4,
        dev.clone(),
        0,
    )
    .unwrap();
    let n = 2;
    let mut b = RolloutBuilder::new(l.initial_state(n));
    assert!(b.is_empty());
    assert!(
        RolloutBuilder::new(l.initial_state(n))
            .finish(l.obs_from_bytes(&noise_bytes(n, 0), n).unwrap())
            .is_err()
    );
    for t in 0..3 {
        let obs = l.obs_from_bytes(&noise_bytes(n, t), n).unwrap();
        let out = l.act(obs.clone(), l.initial_state(n), t as u64).unwrap();
        let z = Tensor::<1, Int>::zeros([n], &dev);
        b.push(obs, out.actions, Tensor::zeros([n], &dev), z.clone(), z);
    }
    assert_eq!(b.len(), 3);
    let r = b
        .finish(l.obs_from_bytes(&noise_bytes(n, 9), n).unwrap())
        .unwrap();
    assert_eq!(r.obs.dims(), [4, n, OBS_WORDS]);
    assert_eq!(r.actions.dims(), [3, n]);
}

#[test]
fn checkpoint_round_trip_resumes_exactly_and_loads_parts() {
    let dev = flex();
    let dir = std::env::temp_dir().join(format!("gpucur-learner-ckpt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("learner.ckpt");
    let cfg = small_cfg(Curiosity::Icm, PolicyKind::Lstm);
    let mut a = Learner::new(cfg.clone(), 4, dev.clone(), 21).unwrap();
    let r1 = visible_action_rollout(&a, 3, 4, 1);
    let r2 = visible_action_rollout(&a, 3, 4, 2);
    a.update(&r1).unwrap();
    a.save(&path).unwrap();
    let mut b = Learner::load(&path, dev.clone()).unwrap();
    assert_eq!((b.updates(), b.transitions(), b.seed()), (1, 12, 21));
    assert_eq!(b.config(), a.config());
    // Identical outputs.
    let obs = a.obs_from_bytes(&noise_bytes(4, 3), 4).unwrap();
    let oa = a.act(obs.clone(), a.initial_state(4), 5).unwrap();
    let ob = b.act(obs.clone(), b.initial_state(4), 5).unwrap();
    assert_eq!(f32s2(oa.logits), f32s2(ob.logits));
    assert_eq!(ints(oa.actions), ints(ob.actions));
    // The next update (Adam state included) is the same.
    let sa = a.update(&r2).unwrap();
    let sb = b.update(&r2).unwrap();
    assert_eq!(sa, sb);
    assert_eq!(
        named_params(a.policy()).unwrap(),
        named_params(b.policy()).unwrap()
    );
    assert_eq!(
        named_params(a.icm().unwrap()).unwrap(),
        named_params(b.icm().unwrap()).unwrap()
    );

    // Fine-tuning: a fresh learner takes the policy only, or the ICM only.
    let mut c = Learner::new(cfg.clone(), 4, dev.clone(), 99).unwrap();
    c.load_parts(&path, &[Part::Policy]).unwrap();
    let saved = Learner::load(&path, dev.clone()).unwrap();
    assert_eq!(
        named_params(c.policy()).unwrap(),
        named_params(saved.policy()).unwrap()
    );
    assert_ne!(
        named_params(c.icm().unwrap()).unwrap(),
        named_params(saved.icm().unwrap()).unwrap()
    );
    assert_eq!(c.updates(), 0);
    c.load_parts(&path, &[Part::Icm]).unwrap();
    assert_eq!(
        named_params(c.icm().unwrap()).unwrap(),
        named_params(saved.icm().unwrap()).unwrap()
    );

    // Errors name the problem.
    let mut other = cfg.clone();
    other.model.lstm_hidden = 16;
    let mut d = Learner::new(other, 4, dev.clone(), 0).unwrap();
    let err = d
        .load_parts(&path, &[Part::Policy])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("lstm.hidden.weight has shape [32, 128], the network expects [16, 64]"),
        "{err}"
    );
    let mut e = Learner::new(
        small_cfg(Curiosity::None, PolicyKind::Lstm),
        4,
        dev.clone(),
        0,
    )
    .unwrap();
    let err = e.load_parts(&path, &[Part::Icm]).unwrap_err().to_string();
    assert!(err.contains("has no curiosity network"), "{err}");
    let junk = dir.join("junk.ckpt");
    std::fs::write(&junk, b"not a checkpoint").unwrap();
    let err = Learner::load(&junk, dev.clone()).err().unwrap().to_string();
    assert!(err.contains("not a gpucur learner checkpoint"), "{err}");
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&junk, &bytes[..bytes.len() - 10]).unwrap();
    let err = Learner::load(&junk, dev.clone()).err().unwrap().to_string();
    assert!(err.contains("truncated"), "{err}");
    let err = Learner::load(&dir.join("missing.ckpt"), dev)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("missing.ckpt"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// 6 channels takes the general im2col path; 16 and 32 (the `fast` runs' and the paper's
/// width) take the fixed-width copies.
#[test]
fn fused_cpu_convolutions_match_burn_conv2d_forward_and_backward() {
    for channels in [6, 16, 32] {
        fused_convolutions_match_burn(channels);
    }
}

fn fused_convolutions_match_burn(channels: usize) {
    use gpucur::model::encoder::{ConvPath, Encoder};
    use gpucur::model::init::Init;
    let dev = flex();
    let ad = dev.clone().autodiff();
    let cfg = ModelConfig {
        channels,
        ..ModelConfig::default()
    };
    let enc = Encoder::new(&cfg, &mut Init::new(3, 4, &ad));
    // Non-zero biases, so that the bias gradient and the ELU's both branches are exercised.
    let mut params = named_params(&enc).unwrap();
    for (k, p) in params.iter_mut().enumerate() {
        if p.path.ends_with("bias") {
            for (i, v) in p.values.iter_mut().enumerate() {
                *v = ((i + k) % 5) as f32 * 0.1 - 0.2;
            }
        }
    }
    let enc = load_params(enc, &params, "test").unwrap();
    let b = 5;
    let bytes = noise_bytes(b, 8);
    let x = unpack(packed_from_bytes(&bytes, b, &dev).unwrap());
    let xg = x.clone().autodiff().require_grad();
    let proj = Tensor::<2>::from_data(
        TensorData::new(
            (0..b * cfg.features())
                .map(|i| ((i * 7919) % 13) as f32 / 13.0 - 0.5)
                .collect::<Vec<f32>>(),
            [b, cfg.features()],
        ),
        &dev,
    );
    let run = |path: ConvPath| {
        let f = enc.forward_with(xg.clone(), 0, path);
        let loss = (f.clone() * proj.clone()).sum();
        let grads = loss.backward();
        let g = Grads::collect(&enc, &grads);
        let dx = xg.grad(&grads).unwrap();
        (
            f32s2(f.without_autodiff()),
            g,
            dx.into_data().try_into_vec_as::<f32>().unwrap(),
        )
    };
    let (f_fast, g_fast, dx_fast) = run(ConvPath::Auto);
    let (f_burn, g_burn, dx_burn) = run(ConvPath::Burn);
    close(&f_fast, &f_burn, 1e-4, 1e-6);
    assert_eq!(g_fast.map.len(), 8);
    for (path, g) in &g_burn.map {
        close(
            &f32s(g_fast.map[path].clone()),
            &f32s(g.clone()),
            1e-4,
            1e-5,
        );
    }
    close(&dx_fast, &dx_burn, 1e-4, 1e-6);
    // A batch that spans several work chunks (512 output pixels each) gives the same rows.
    let big = 40;
    let xb = unpack(packed_from_bytes(&noise_bytes(big, 2), big, &dev).unwrap());
    let enc_inf = burn::module::Module::valid(&enc);
    let fast = f32s2(enc_inf.forward_with(xb.clone(), 0, ConvPath::Auto));
    let slow = f32s2(enc_inf.forward_with(xb, 0, ConvPath::Burn));
    close(&fast, &slow, 1e-4, 1e-6);
}

/// The fused CPU recurrence (`model::fastlstm`) against the same recurrence in burn's tensor
/// ops: outputs and the gradients of all five inputs, with resets mid-sequence, env counts
/// that split unevenly over threads, and a hidden size that is not a multiple of 16.
#[test]
fn fused_cpu_lstm_matches_burn_ops_forward_and_backward() {
    use burn::tensor::activation::{sigmoid, tanh};
    use gpucur::model::fastlstm::lstm_sequence;
    let dev = flex();
    for &(s, n, h) in &[(7, 5, 16), (3, 1, 20), (4, 16, 256)] {
        let vals = |len: usize, salt: usize, scale: f32| -> Vec<f32> {
            (0..len)
                .map(|i| (((i * 7919 + salt * 104_729) % 1009) as f32 / 1009.0 - 0.5) * scale)
                .collect()
        };
        let leaf = |v: Vec<f32>, shape: Vec<usize>| {
            Tensor::<1>::from_data(TensorData::new(v, [shape.iter().product::<usize>()]), &dev)
                .autodiff()
                .require_grad()
        };
        // Fresh leaves per path: the two backward passes must not share a graph.
        let run = |fused: bool| {
            let xw = leaf(vals(s * n * 4 * h, 1, 4.0), vec![s, n, 4 * h]);
            let wh = leaf(vals(h * 4 * h, 2, 0.6), vec![h, 4 * h]);
            let bh = leaf(vals(4 * h, 3, 1.0), vec![4 * h]);
            let h0 = leaf(vals(n * h, 4, 1.6), vec![n, h]);
            let c0 = leaf(vals(n * h, 5, 3.0), vec![n, h]);
            let keep: Vec<f32> = (0..s * n)
                .map(|i| if i % 3 == 1 { 0.0 } else { 1.0 })
                .collect();
            let keep = Tensor::<2>::from_data(TensorData::new(keep, [s, n]), &dev).autodiff();
            let proj = Tensor::<3>::from_data(
                TensorData::new(vals((s + 1) * n * h, 6, 2.0), [s + 1, n, h]),
                &dev,
            )
            .autodiff();
            let x3 = xw.clone().reshape([s, n, 4 * h]);
            let w2 = wh.clone().reshape([h, 4 * h]);
            let (mut hc, mut cc) = (h0.clone().reshape([n, h]), c0.clone().reshape([n, h]));
            let out = if fused {
                lstm_sequence(x3, w2, bh.clone(), keep, hc, cc)
            } else {
                // The same recurrence, op by op.
                let mut rows = Vec::new();
                for t in 0..s {
                    let k = keep.clone().narrow(0, t, 1).reshape([n, 1]);
                    hc = hc * k.clone();
                    cc = cc * k;
                    let z = x3.clone().narrow(0, t, 1).reshape([n, 4 * h])
                        + hc.clone().matmul(w2.clone())
                        + bh.clone().reshape([1, 4 * h]);
                    let g: Vec<Tensor<2>> = z.chunk(4, 1);
                    cc = sigmoid(g[1].clone()) * cc + sigmoid(g[0].clone()) * tanh(g[2].clone());
                    hc = sigmoid(g[3].clone()) * tanh(cc.clone());
                    rows.push(hc.clone().reshape([1, n, h]));
                }
                rows.push(cc.reshape([1, n, h]));
                Tensor::cat(rows, 0)
            };
            let grads = (out.clone() * proj).sum().backward();
            let g: Vec<Vec<f32>> = [&xw, &wh, &bh, &h0, &c0]
                .iter()
                .map(|p| f32s(p.grad(&grads).expect("gradient")))
                .collect();
            (f32s(out.without_autodiff().reshape([(s + 1) * n * h])), g)
        };
        let (out_f, g_f) = run(true);
        let (out_r, g_r) = run(false);
        close(&out_f, &out_r, 1e-5, 1e-6);
        for (name, (a, b)) in ["xw", "wh", "bh", "h0", "c0"]
            .iter()
            .zip(g_f.iter().zip(&g_r))
        {
            assert_eq!(a.len(), b.len(), "{name}");
            let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            close(a, b, 1e-4, 1e-5 * scale.max(1.0));
        }
    }
}

#[test]
fn a_non_finite_loss_is_an_error_and_leaves_the_weights_unchanged() {
    let dev = flex();
    let mut l = Learner::new(
        small_cfg(Curiosity::None, PolicyKind::Ff),
        4,
        dev.clone(),
        0,
    )
    .unwrap();
    let mut cfg = small_cfg(Curiosity::None, PolicyKind::Ff);
    cfg.reward_clip = None; // a clip would turn the NaN into a number
    let mut l2 = Learner::new(cfg, 4, dev.clone(), 0).unwrap();
    let mut r = visible_action_rollout(&l, 2, 2, 1);
    r.rewards = Tensor::from_data(TensorData::new(vec![0.0, f32::NAN, 0.0, 0.0], [2, 2]), &dev);
    for learner in [&mut l, &mut l2] {
        let before = named_params(learner.policy()).unwrap();
        match learner.update(&r) {
            Err(gpucur::Error::Diverged(msg)) => assert!(msg.contains("non-finite"), "{msg}"),
            other => panic!("expected Diverged, got {other:?}"),
        }
        assert_eq!(named_params(learner.policy()).unwrap(), before);
        assert_eq!(learner.updates(), 0);
    }
}

#[test]
fn forward_trains_encoder_option_decides_whether_l_f_reaches_the_icm_encoder() {
    let dev = flex();
    for trains in [true, false] {
        let mut cfg = small_cfg(Curiosity::Icm, PolicyKind::Ff);
        cfg.beta = 1.0; // only L_F in the ICM loss
        cfg.forward_trains_encoder = trains;
        let mut l = Learner::new(cfg, 4, dev.clone(), 3).unwrap();
        let r = visible_action_rollout(&l, 2, 3, 1);
        let enc = |l: &Learner| named_params(&l.icm().unwrap().encoder).unwrap();
        let fwd = |l: &Learner| named_params(&l.icm().unwrap().fwd_out).unwrap();
        let (e0, f0) = (enc(&l), fwd(&l));
        l.update(&r).unwrap();
        assert_ne!(fwd(&l), f0, "the forward model always trains");
        if trains {
            assert_ne!(enc(&l), e0, "L_F trains the ICM encoder (reference code)");
        } else {
            assert_eq!(
                enc(&l),
                e0,
                "with forward_trains_encoder = false it does not"
            );
        }
    }
}

/// A contextual bandit run through `act` and `update`: the newest frame of every observation
/// shows a bright square in one of four quadrants, the action naming that quadrant earns
/// reward 1, and every step ends its episode. Returns the share of steps that took the
/// rewarded action in the first and in the last `window` updates.
pub fn bandit_hit_rates(cfg: LearnerConfig, updates: usize, window: usize) -> (f32, f32) {
    let dev = flex();
    let mut l = Learner::new(cfg, 4, dev, 21).unwrap();
    let (t_len, n) = (4, 32);
    let mut rates = Vec::new();
    for u in 0..updates {
        let mut state = l.initial_state(n);
        let mut b = RolloutBuilder::new(state.clone());
        let mut hits = 0usize;
        let frame = |t: usize| {
            let mut bytes = noise_bytes(n, 7000 + (u * (t_len + 1) + t) as u32);
            let mut target = Vec::with_capacity(n);
            for e in 0..n {
                let k = (gpucur::env::rng::rng_u32(
                    gpucur::env::rng::rng_key(u as u32, e as u32, t as u32, 3),
                    0,
                ) % 4) as usize;
                for byte in &mut bytes[e * OBS_BYTES..(e + 1) * OBS_BYTES] {
                    *byte /= 4;
                }
                let (y0, x0) = ((k / 2) * 21 + 5, (k % 2) * 21 + 5);
                for y in y0..y0 + 10 {
                    for x in x0..x0 + 10 {
                        bytes[e * OBS_BYTES + 3 * 1764 + y * 42 + x] = 255;
                    }
                }
                target.push(k as i64);
            }
            (bytes, target)
        };
        for t in 0..t_len {
            let (bytes, target) = frame(t);
            let obs = l.obs_from_bytes(&bytes, n).unwrap();
            let out = l.act(obs.clone(), state, (u * 100 + t) as u64).unwrap();
            let a = ints(out.actions.clone());
            let r: Vec<f32> = a
                .iter()
                .zip(&target)
                .map(|(a, k)| if a == k { 1.0 } else { 0.0 })
                .collect();
            hits += r.iter().filter(|x| **x > 0.0).count();
            let dev = l.device().clone();
            let ones: Tensor<1, Int> =
                Tensor::from_data(TensorData::new(vec![1i32; n], [n]), (&dev, DType::I32));
            let zeros: Tensor<1, Int> =
                Tensor::from_data(TensorData::new(vec![0i32; n], [n]), (&dev, DType::I32));
            b.push(
                obs,
                out.actions,
                Tensor::from_data(TensorData::new(r, [n]), &dev),
                ones.clone(),
                zeros.clone(),
            );
            state = out.state.reset_where(episode_starts(ones, zeros));
        }
        let last = l.obs_from_bytes(&frame(t_len).0, n).unwrap();
        l.update(&b.finish(last).unwrap()).unwrap();
        rates.push(hits as f32 / (t_len * n) as f32);
    }
    let mean = |s: &[f32]| s.iter().sum::<f32>() / s.len() as f32;
    (mean(&rates[..window]), mean(&rates[updates - window..]))
}

#[test]
fn policy_gradient_learns_a_contextual_bandit() {
    for policy in [PolicyKind::Ff, PolicyKind::Lstm] {
        let mut cfg = small_cfg(Curiosity::None, policy);
        cfg.lr = 3e-3;
        let (first, last) = bandit_hit_rates(cfg, 150, 20);
        eprintln!("{policy:?}: rewarded action taken {first:.3} → {last:.3}");
        assert!(
            last > 0.6 && last > first + 0.25,
            "{policy:?}: the rewarded action's share went {first:.3} → {last:.3}"
        );
    }
}
