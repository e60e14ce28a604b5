//! Self-imitation (`sil_coef`): its loss against a direct computation, the buffer a learner
//! fills from rollouts, and an exact resume with the buffer and the open episodes in the
//! checkpoint.

use burn::tensor::{DType, Int, Tensor, TensorData};
use gpucur::algo::losses::{SilSums, sil_sums};
use gpucur::algo::{Curiosity, LearnerConfig, Preset};
use gpucur::env::EnvKind;
use gpucur::learner::Learner;
use gpucur::model::params::named_params;
use gpucur::model::policy::PolicyKind;

use crate::learner::{flex, noise_bytes, rollout_from, small_cfg};

fn one(t: Tensor<1>) -> f32 {
    t.into_data().try_into_vec_as::<f32>().unwrap()[0]
}

/// The sums for two rows with logits [0, ln 3] (log-softmax [ln ¼, ln ¾]), actions 1 and 0,
/// and the given values, returns and importance weights.
fn two_rows(values: [f32; 2], returns: [f32; 2], weights: Option<[f32; 2]>) -> SilSums {
    let dev = flex();
    let logits = Tensor::<2>::from_data(
        TensorData::new(vec![0.0f32, 3f32.ln(), 0.0, 3f32.ln()], [2, 2]),
        &dev,
    );
    let row = |v: [f32; 2]| Tensor::<1>::from_data(TensorData::new(v.to_vec(), [2]), &dev);
    let actions =
        Tensor::<1, Int>::from_data(TensorData::new(vec![1i32, 0], [2]), (&dev, DType::I32));
    sil_sums(logits, row(values), actions, row(returns), weights.map(row))
}

#[test]
fn sil_loss_counts_only_rows_whose_return_beats_their_value() {
    let s = two_rows([0.2, 0.9], [0.7, 0.5], None);
    // Row 0: gap 0.5, action 1 (p ¾); row 1: return below its value, nothing.
    let expect_policy = -(0.75f32.ln()) * 0.5;
    assert!((one(s.policy) - expect_policy).abs() < 1e-6);
    assert!((one(s.value) - 0.5 * 0.25).abs() < 1e-6);
    assert_eq!(one(s.positive), 1.0);
}

#[test]
fn sil_loss_weights_each_row_by_its_importance_weight() {
    let s = two_rows([0.2, 0.1], [0.7, 0.5], Some([0.5, 2.0]));
    // Gaps 0.5 (action 1, p ¾) and 0.4 (action 0, p ¼), weighted ½ and 2.
    let expect_policy = -(0.75f32.ln()) * 0.5 * 0.5 - (0.25f32.ln()) * 0.4 * 2.0;
    assert!((one(s.policy) - expect_policy).abs() < 1e-5);
    assert!((one(s.value) - 0.5 * (0.25 * 0.5 + 0.16 * 2.0)).abs() < 1e-6);
    assert_eq!(one(s.positive), 2.0);
    let gap = s.gap.into_data().try_into_vec_as::<f32>().unwrap();
    assert!((gap[0] - 0.5).abs() < 1e-6 && (gap[1] - 0.4).abs() < 1e-6);
}

fn sil_cfg() -> LearnerConfig {
    let mut cfg = LearnerConfig::preset_with(Preset::Fast, EnvKind::Maze, Curiosity::Icm);
    cfg.model = small_cfg(Curiosity::Icm, PolicyKind::Ff).model;
    cfg.minibatches = 2;
    cfg.sil_coef = 1.0;
    cfg.sil_batch = 8;
    cfg.sil_batches = 2;
    cfg.sil_capacity = 8;
    cfg
}

/// Rollout `k` of 3 steps for 2 envs: env 0 reaches the goal at its second step (rollout 0)
/// or third (rollout 1); env 1 never does.
fn rollout(l: &Learner, k: u32) -> gpucur::learner::Rollout {
    let frames: Vec<Vec<u8>> = (0..=3).map(|t| noise_bytes(2, 40 * k + t)).collect();
    let at = if k == 0 { 1 } else { 2 };
    let mut rewards = vec![0.0f32; 6];
    let mut term = vec![0i32; 6];
    rewards[at * 2] = 1.0;
    term[at * 2] = 1;
    rollout_from(
        l,
        &frames,
        vec![1, 2, 3, 0, 1, 1],
        rewards,
        term,
        vec![0; 6],
        2,
    )
}

#[test]
fn sil_learner_buffers_successes_and_resumes_exactly() {
    resumes_exactly(0.0);
}

/// With prioritised draws the priorities the draws set travel in the checkpoint too.
#[test]
fn prioritised_sil_resumes_exactly() {
    resumes_exactly(0.6);
}

fn resumes_exactly(alpha: f32) {
    let dev = flex();
    let dir = std::env::temp_dir().join(format!("gpucur-sil-ckpt-{}-{alpha}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("learner.ckpt");
    let mut cfg = sil_cfg();
    cfg.sil_alpha = alpha;
    let mut a = Learner::new(cfg, 4, dev.clone(), 3).unwrap();
    let (r0, r1, r2) = (rollout(&a, 0), rollout(&a, 1), rollout(&a, 2));
    let s0 = a.update(&r0).unwrap();
    // Env 0's steps 0 and 1, with returns γ and 1 (γ = 0.99).
    assert_eq!(s0.sil_buffer, 2);
    assert_eq!(a.sil_buffer().returns_oldest_first(), vec![0.99, 1.0]);
    assert!(s0.sil_positive > 0.0 && s0.sil_policy > 0.0, "{s0:?}");
    a.update(&r1).unwrap();
    // Env 0's step 2 of rollout 0 and steps 0-2 of rollout 1 make its second episode.
    assert_eq!(a.sil_buffer().len(), 6);
    assert_eq!(a.sil_buffer().episodes(), 2);
    if alpha > 0.0 {
        // The draws have set priorities, so the checkpoint has something to carry.
        let p = a.sil_buffer().priorities_flat();
        assert!(p[1..].iter().any(|&x| x != 1.0), "{p:?}");
    }
    a.save(&path).unwrap();
    let mut b = Learner::load(&path, dev.clone()).unwrap();
    assert_eq!(b.sil_buffer(), a.sil_buffer());
    // The next update (the ring wraps, env 1's long open episode is carried) is the same.
    let sa = a.update(&r2).unwrap();
    let sb = b.update(&r2).unwrap();
    assert_eq!(sa, sb);
    assert_eq!(a.sil_buffer().len(), 8);
    assert_eq!(
        named_params(a.policy()).unwrap(),
        named_params(b.policy()).unwrap()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sil_needs_a_feed_forward_policy() {
    let mut cfg = sil_cfg();
    cfg.policy = PolicyKind::Lstm;
    let err = cfg.validate().unwrap_err().to_string();
    assert!(err.contains("sil_coef 1 needs policy ff"), "{err}");
    let mut cfg = sil_cfg();
    cfg.sil_capacity = 0;
    let err = cfg.validate().unwrap_err().to_string();
    assert!(err.contains("sil_capacity must be in 1..=1000000"), "{err}");
    let mut cfg = sil_cfg();
    cfg.sil_gamma = Some(1.5);
    let err = cfg.validate().unwrap_err().to_string();
    assert!(
        err.contains("sil_gamma must be in [0, 1], got 1.5"),
        "{err}"
    );
    let mut cfg = sil_cfg();
    cfg.sil_alpha = -0.6;
    let err = cfg.validate().unwrap_err().to_string();
    assert!(err.contains("sil_alpha must be >= 0, got -0.6"), "{err}");
}
