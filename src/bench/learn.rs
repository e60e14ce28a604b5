//! `gpucur bench learn`: the learner alone on synthetic rollouts (random frames, actions,
//! rewards and a few episode ends), timed per update (`T × N` transitions) and per inference
//! step (`N` env-steps of [`Learner::act`]). The device is drained before each clock stops
//! ([`Learner::sync`] after the last update; the last actions read back).

use std::time::Instant;

use burn::tensor::{Device, Int, Tensor, TensorData};

use crate::Result;
use crate::algo::LearnerConfig;
use crate::env::OBS_BYTES;
use crate::env::rng::{rng_key, rng_u32};
use crate::learner::{Learner, Rollout};

/// One measured configuration.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LearnBenchRow {
    /// `update` (transitions of A2C + curiosity updates) or `act` (inference env-steps).
    pub kind: String,
    /// `cpu` (burn Flex) or `wgpu`.
    pub backend: String,
    /// The device in words.
    pub device: String,
    /// `lstm` or `ff`.
    pub policy: String,
    /// Curiosity module (`icm`, `pixels`, `none`, ...).
    pub curiosity: String,
    /// Envs `N`.
    pub envs: usize,
    /// Rollout length `T` (1 for `act` rows).
    pub rollout: usize,
    /// Timed iterations (updates or inference steps).
    pub iters: usize,
    /// Wall-clock seconds of the timed iterations.
    pub seconds: f64,
    /// CPU seconds this process used meanwhile (all threads).
    pub cpu_seconds: f64,
    /// Update rows: `iters · T · N / seconds`; act rows: env-steps per second `iters · N / seconds`.
    pub transitions_per_s: f64,
    /// Seconds of the first (untimed) iteration: kernel compilation on wgpu.
    pub first_seconds: f64,
}

fn synthetic_obs(n: usize, salt: u32, device: &Device) -> Tensor<2, Int> {
    // Smooth-ish frames (a gradient plus noise), not that content matters for timing.
    let bytes: Vec<u8> = (0..n * OBS_BYTES)
        .map(|i| {
            let r = rng_u32(rng_key(salt, (i / OBS_BYTES) as u32, 0, 0), i as u32);
            ((i % 42) as u32 * 4 + (r & 63)) as u8
        })
        .collect();
    crate::model::obs::packed_from_bytes(&bytes, n, device).expect("sizes match")
}

/// A synthetic rollout of `t_len` steps of `n` envs for `num_actions` actions.
pub fn synthetic_rollout(learner: &Learner, t_len: usize, n: usize, salt: u32) -> Result<Rollout> {
    let device = learner.device().clone();
    let obs: Vec<Tensor<2, Int>> = (0..=t_len)
        .map(|t| synthetic_obs(n, salt.wrapping_add(t as u32), &device))
        .collect();
    let a = learner.num_actions() as u32;
    let mut actions = Vec::with_capacity(t_len * n);
    let mut rewards = Vec::with_capacity(t_len * n);
    let mut term = Vec::with_capacity(t_len * n);
    let mut trunc = Vec::with_capacity(t_len * n);
    for t in 0..t_len {
        for e in 0..n {
            let k = rng_key(salt ^ 0xa5a5, e as u32, t as u32, 1);
            actions.push((rng_u32(k, 0) % a) as i32);
            let end = rng_u32(k, 1) % 200;
            rewards.push(if end == 0 { 1.0f32 } else { 0.0 });
            term.push((end == 0) as i32);
            trunc.push((end == 1) as i32);
        }
    }
    let int2 = |v: Vec<i32>| {
        Tensor::<2, Int>::from_data(
            TensorData::new(v, [t_len, n]),
            (&device, burn::tensor::DType::I32),
        )
    };
    Ok(Rollout {
        obs: Tensor::stack(obs, 0),
        actions: int2(actions),
        rewards: Tensor::from_data(TensorData::new(rewards, [t_len, n]), &device),
        terminated: int2(term),
        truncated: int2(trunc),
        initial_state: learner.initial_state(n),
        final_values: None,
    })
}

/// Time `iters` updates on one synthetic rollout of `t_len × n` (after one untimed update).
pub fn bench_update(
    cfg: &LearnerConfig,
    num_actions: usize,
    device: &Device,
    describe: &str,
    backend: &str,
    n: usize,
    t_len: usize,
    iters: usize,
) -> Result<LearnBenchRow> {
    let mut learner = Learner::new(cfg.clone(), num_actions, device.clone(), 0)?;
    let rollout = synthetic_rollout(&learner, t_len, n, 1)?;
    let f0 = Instant::now();
    learner.update(&rollout)?;
    learner.sync()?;
    let first_seconds = f0.elapsed().as_secs_f64();
    let (t0, c0) = (Instant::now(), super::process_cpu_seconds());
    for _ in 0..iters {
        learner.update(&rollout)?;
    }
    // The last optimiser step is still queued on a GPU: count it.
    learner.sync()?;
    let seconds = t0.elapsed().as_secs_f64();
    Ok(LearnBenchRow {
        kind: "update".into(),
        backend: backend.into(),
        device: describe.into(),
        policy: cfg.policy.to_string(),
        curiosity: cfg.curiosity.to_string(),
        envs: n,
        rollout: t_len,
        iters,
        seconds,
        cpu_seconds: super::process_cpu_seconds() - c0,
        transitions_per_s: (iters * t_len * n) as f64 / seconds,
        first_seconds,
    })
}

/// Time `iters` inference steps of `n` envs (the state carried from step to step).
pub fn bench_act(
    cfg: &LearnerConfig,
    num_actions: usize,
    device: &Device,
    describe: &str,
    backend: &str,
    n: usize,
    iters: usize,
) -> Result<LearnBenchRow> {
    let learner = Learner::new(cfg.clone(), num_actions, device.clone(), 0)?;
    let obs = synthetic_obs(n, 3, learner.device());
    let mut state = learner.initial_state(n);
    let f0 = Instant::now();
    let out = learner.act(obs.clone(), state, 0)?;
    let _ = out.actions.clone().into_data();
    state = out.state;
    let first_seconds = f0.elapsed().as_secs_f64();
    let (t0, c0) = (Instant::now(), super::process_cpu_seconds());
    let mut last = None;
    for i in 0..iters {
        let out = learner.act(obs.clone(), state, i as u64 + 1)?;
        state = out.state;
        last = Some(out.actions);
    }
    if let Some(a) = last {
        let _ = a.into_data();
    }
    learner.sync()?;
    let seconds = t0.elapsed().as_secs_f64();
    Ok(LearnBenchRow {
        kind: "act".into(),
        backend: backend.into(),
        device: describe.into(),
        policy: cfg.policy.to_string(),
        curiosity: cfg.curiosity.to_string(),
        envs: n,
        rollout: 1,
        iters,
        seconds,
        cpu_seconds: super::process_cpu_seconds() - c0,
        transitions_per_s: (iters * n) as f64 / seconds,
        first_seconds,
    })
}
