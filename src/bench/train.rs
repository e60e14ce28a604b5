//! `gpucur bench train`: end-to-end training throughput with its split.

use std::time::Instant;

use crate::Result;
use crate::gpu::Backend;
use crate::train::{TrainConfig, Trainer};

/// One measured configuration.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrainBenchRow {
    /// `cpu` or `wgpu`.
    pub backend: String,
    /// Adapter or CPU description.
    pub device: String,
    /// Env name.
    pub env: String,
    /// Policy network (`lstm`, `ff`).
    pub policy: String,
    /// Curiosity (`icm`, `none`, ...).
    pub curiosity: String,
    /// Number of envs.
    pub envs: usize,
    /// Steps per env per update.
    pub rollout: usize,
    /// Timed updates.
    pub updates: u64,
    /// Wall seconds of the timed updates.
    pub seconds: f64,
    /// CPU seconds of this process meanwhile.
    pub cpu_seconds: f64,
    /// Agent steps per second, end to end.
    pub agent_steps_per_s: f64,
    /// Seconds in env steps (device waited on after each phase).
    pub env_s: f64,
    /// Seconds in policy inference.
    pub inference_s: f64,
    /// Seconds in updates.
    pub update_s: f64,
}

/// Time `updates` updates (after one untimed) of a fresh trainer, waiting for the device after
/// each phase so the split is exact (which costs a little end-to-end speed).
pub fn bench_train(cfg: TrainConfig, backend: Backend, updates: u64) -> Result<TrainBenchRow> {
    let device = backend.describe();
    let name = backend.name().to_string();
    let mut t = Trainer::new(cfg, backend)?;
    t.profile = true;
    t.update_once()?;
    let (t0, c0) = (Instant::now(), super::process_cpu_seconds());
    let (mut env_s, mut inference_s, mut update_s) = (0.0, 0.0, 0.0);
    for _ in 0..updates {
        let r = t.update_once()?;
        env_s += r.timing.env;
        inference_s += r.timing.inference;
        update_s += r.timing.update;
    }
    let seconds = t0.elapsed().as_secs_f64();
    let steps = (updates * t.cfg.steps_per_update()) as f64;
    Ok(TrainBenchRow {
        backend: name,
        device,
        env: t.cfg.env.kind.to_string(),
        policy: t.cfg.learner.policy.to_string(),
        curiosity: t.cfg.curiosity_label(),
        envs: t.cfg.num_envs,
        rollout: t.cfg.rollout,
        updates,
        seconds,
        cpu_seconds: super::process_cpu_seconds() - c0,
        agent_steps_per_s: steps / seconds,
        env_s,
        inference_s,
        update_s,
    })
}
