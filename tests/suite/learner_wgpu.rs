//! The learner on burn's wgpu backend, on the shared wgpu device (lavapipe in CI), against
//! the Flex backend. Kept small: on lavapipe every new kernel is compiled on first use.

use burn::tensor::{Device, Tensor};
use gpucur::algo::{Curiosity, LearnerConfig};
use gpucur::learner::Learner;
use gpucur::model::obs::{packed_from_bytes, unpack};
use gpucur::model::policy::PolicyKind;

use crate::learner::{noise_bytes, small_cfg};

fn wgpu_device() -> Device {
    crate::common::gpu()
        .burn_device()
        .expect("burn on the shared wgpu device")
}

fn host(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_into_vec_as::<f32>().unwrap()
}

/// Relative error in the max norm: `max |a − b| <= tol · max |a|` (element-wise relative
/// error is meaningless for entries near zero).
fn assert_rel(a: &[f32], b: &[f32], tol: f32, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    let scale = a.iter().fold(0f32, |m, x| m.max(x.abs())).max(1e-12);
    let (i, d) = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .enumerate()
        .fold(
            (0, 0f32),
            |(bi, bd), (i, d)| if d > bd { (i, d) } else { (bi, bd) },
        );
    eprintln!("{what}: max |flex − wgpu| / max |flex| = {:.2e}", d / scale);
    assert!(
        d <= tol * scale,
        "{what}[{i}]: flex {} vs wgpu {} (max |flex| {scale})",
        a[i],
        b[i]
    );
}

#[test]
fn wgpu_unpacks_observations_like_flex() {
    let n = 3;
    let bytes = noise_bytes(n, 17);
    let flex = unpack(packed_from_bytes(&bytes, n, &Device::flex()).unwrap());
    let wgpu = unpack(packed_from_bytes(&bytes, n, &wgpu_device()).unwrap());
    assert_eq!(
        flex.into_data().try_into_vec_as::<f32>().unwrap(),
        wgpu.into_data().try_into_vec_as::<f32>().unwrap()
    );
}

#[test]
fn wgpu_forward_outputs_match_flex() {
    let n = 4;
    let cfg = LearnerConfig::default(); // the paper's network sizes
    let flex = Learner::new(cfg.clone(), 4, Device::flex(), 3).unwrap();
    let wgpu = Learner::new(cfg, 4, wgpu_device(), 3).unwrap();
    let bytes: Vec<Vec<u8>> = (0..2).map(|t| noise_bytes(n, 30 + t)).collect();
    let (mut sf, mut sw) = (flex.initial_state(n), wgpu.initial_state(n));
    for b in &bytes {
        let of = flex.act(flex.obs_from_bytes(b, n).unwrap(), sf, 9).unwrap();
        let ow = wgpu.act(wgpu.obs_from_bytes(b, n).unwrap(), sw, 9).unwrap();
        assert_rel(&host(of.logits), &host(ow.logits), 1e-4, "logits");
        assert_rel(
            &of.value.into_data().try_into_vec_as::<f32>().unwrap(),
            &ow.value.into_data().try_into_vec_as::<f32>().unwrap(),
            1e-4,
            "value",
        );
        let (hf, _) = of.state.lstm.clone().unwrap();
        let (hw, _) = ow.state.lstm.clone().unwrap();
        assert_rel(&host(hf), &host(hw), 1e-4, "lstm h");
        (sf, sw) = (of.state, ow.state);
    }
    // The ICM's features, inverse logits and forward predictions.
    let icm_out = |l: &Learner| {
        let icm = l.icm().unwrap();
        let x0 = unpack(l.obs_from_bytes(&bytes[0], n).unwrap());
        let x1 = unpack(l.obs_from_bytes(&bytes[1], n).unwrap());
        let p0 = icm.encoder.forward(x0, 0).without_autodiff();
        let p1 = icm.encoder.forward(x1, 0).without_autodiff();
        let a = gpucur::model::icm::one_hot(
            Tensor::<1, burn::tensor::Int>::from_data([0, 1, 2, 3], l.device()),
            4,
        );
        let inv = icm.inverse(p0.clone(), p1).without_autodiff();
        let fwd = icm.forward_model(p0.clone(), a).without_autodiff();
        (host(p0), host(inv), host(fwd))
    };
    let (f0, f1, f2) = icm_out(&flex);
    let (w0, w1, w2) = icm_out(&wgpu);
    assert_rel(&f0, &w0, 1e-4, "phi");
    assert_rel(&f1, &w1, 1e-4, "inverse logits");
    assert_rel(&f2, &w2, 1e-4, "forward prediction");
}

/// One update of a tiny learner on wgpu equals the same update on Flex (same seed, same
/// rollout) up to float rounding.
#[test]
fn wgpu_update_matches_flex() {
    let mut cfg = small_cfg(Curiosity::Icm, PolicyKind::Lstm);
    cfg.model.channels = 4;
    update_matches(cfg);
}

/// The same for a PPO update (two epochs of two minibatches, env selection by index, the
/// reward normaliser and the second value head) on the device.
#[test]
fn wgpu_ppo_update_matches_flex() {
    let mut cfg = crate::ppo::ppo_cfg(Curiosity::Icm, PolicyKind::Lstm);
    cfg.model.channels = 4;
    cfg.epochs = 2;
    cfg.minibatches = 2;
    cfg.int_reward_norm = true;
    cfg.int_episodic = false;
    update_matches(cfg);
}

/// The same for RND (its input statistics, whitening and one-frame networks) under A2C.
#[test]
fn wgpu_rnd_update_matches_flex() {
    let mut cfg = small_cfg(Curiosity::Rnd, PolicyKind::Ff);
    cfg.model.channels = 4;
    update_matches(cfg);
}

fn update_matches(cfg: LearnerConfig) {
    let mut flex = Learner::new(cfg.clone(), 4, Device::flex(), 6).unwrap();
    let mut wgpu = Learner::new(cfg, 4, wgpu_device(), 6).unwrap();
    let (t_len, n) = (2, 2);
    let frames: Vec<Vec<u8>> = (0..=t_len).map(|t| noise_bytes(n, 70 + t as u32)).collect();
    let acts = vec![1, 2, 3, 0];
    let rew = vec![0.0, 0.0, 1.0, 0.0];
    let term = vec![0, 0, 1, 0];
    let trunc = vec![0, 0, 0, 0];
    let rf = crate::learner::rollout_from(
        &flex,
        &frames,
        acts.clone(),
        rew.clone(),
        term.clone(),
        trunc.clone(),
        n,
    );
    let rw = crate::learner::rollout_from(&wgpu, &frames, acts, rew, term, trunc, n);
    let sf = flex.update(&rf).unwrap();
    let sw = wgpu.update(&rw).unwrap();
    for (name, f, w) in [
        ("total_loss", sf.total_loss, sw.total_loss),
        ("policy_loss", sf.policy_loss, sw.policy_loss),
        ("value_loss", sf.value_loss, sw.value_loss),
        ("entropy", sf.entropy, sw.entropy),
        ("inverse_loss", sf.inverse_loss, sw.inverse_loss),
        ("forward_loss", sf.forward_loss, sw.forward_loss),
        ("intrinsic_reward", sf.intrinsic_reward, sw.intrinsic_reward),
        ("grad_norm_policy", sf.grad_norm_policy, sw.grad_norm_policy),
        ("grad_norm_icm", sf.grad_norm_icm, sw.grad_norm_icm),
        ("int_reward_std", sf.int_reward_std, sw.int_reward_std),
    ] {
        assert_rel(&[f], &[w], 1e-3, name);
    }
    // The weights after the step agree too.
    let pf = gpucur::model::params::named_params(flex.policy()).unwrap();
    let pw = gpucur::model::params::named_params(wgpu.policy()).unwrap();
    for (a, b) in pf.iter().zip(&pw) {
        assert_rel(&a.values, &b.values, 1e-3, &a.path);
    }
    // The optimiser step after the statistics' read-back is still queued: wait for it. On
    // lavapipe the queue thread JIT-compiles kernels at their first dispatch, and a process
    // that exits meanwhile crashes in LLVM as `exit` tears LLVM's globals down under that
    // thread (seen as SIGSEGV / SIGABRT after every test passed).
    wgpu.sync().unwrap();
}

/// burn-wgpu on lavapipe returns wrong values for a whole-tensor `mean()` of a 1-D tensor with
/// 262,144 or more elements (here: 300,000 elements give a mean 13% low; `sum()` of the same
/// tensor is right). The learner never takes a whole-tensor mean: it sums through
/// `gpucur::model::total_sum` (two `sum_dim`s over a 2-D view) and divides by known counts.
/// This test shows the bug on software adapters (so a burn upgrade that fixes it is noticed)
/// and checks the learner's path on every adapter.
#[test]
fn wgpu_large_1d_mean_is_wrong_on_lavapipe_and_total_sum_is_right() {
    let ctx = crate::common::gpu();
    let dev = wgpu_device();
    let n = 300_000;
    let v: Vec<f32> = (0..n).map(|i| (i % 13) as f32 / 13.0).collect();
    let exact: f64 = v.iter().map(|x| *x as f64).sum();
    let t = Tensor::<1>::from_data(burn::tensor::TensorData::new(v, [n]), &dev);
    let safe: f32 = gpucur::model::total_sum(t.clone()).into_scalar();
    assert!(
        (safe as f64 - exact).abs() < 1e-5 * exact,
        "total_sum {safe} vs {exact}"
    );
    let plain: f32 = t.clone().sum().into_scalar();
    let mean: f32 = t.mean().into_scalar();
    let mean_err = (mean as f64 * n as f64 - exact).abs() / exact;
    eprintln!(
        "on {}: 1-D sum() {plain} (exact {exact:.1}), mean() · n {:.1} (relative error {mean_err:.3})",
        ctx.describe(),
        mean as f64 * n as f64
    );
    if ctx.is_software() {
        assert!(
            mean_err > 1e-3,
            "burn-wgpu's large 1-D mean() is right on this lavapipe now: the bug this test \
             documents is gone (update the note in docs/learner.md)"
        );
    }
}
