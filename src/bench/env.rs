//! `gpucur bench env`: agent steps per second of a batched env under random actions.

use std::time::Instant;

use crate::Result;
use crate::env::{VecEnv, rng};

/// One measured configuration.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EnvBenchRow {
    /// Env name (`maze`, `platformer`).
    pub env: String,
    /// Task or level.
    pub task: String,
    /// `cpu` or `wgpu`.
    pub backend: String,
    /// Adapter or CPU description.
    pub device: String,
    /// Number of envs.
    pub envs: usize,
    /// Agent steps per env.
    pub steps: usize,
    /// Wall-clock seconds for all steps.
    pub seconds: f64,
    /// CPU seconds this process used meanwhile (all threads).
    pub cpu_seconds: f64,
    /// `envs * steps / seconds`.
    pub agent_steps_per_s: f64,
    /// `envs * steps / cpu_seconds`.
    pub agent_steps_per_cpu_s: f64,
    /// Engine frames (tics) simulated per second: `agent_steps_per_s * action_repeat`.
    pub frames_per_s: f64,
}

/// Random actions for `n` envs: `BATCHES` fixed batches, cycled, so that generating actions
/// costs nothing inside the timed loop.
const BATCHES: usize = 16;

fn action_batches(n: usize, num_actions: usize) -> Vec<Vec<u32>> {
    (0..BATCHES)
        .map(|b| {
            (0..n)
                .map(|e| {
                    rng::rng_below(
                        rng::rng_key(0xbe7c, e as u32, b as u32, 0),
                        0,
                        num_actions as u32,
                    )
                })
                .collect()
        })
        .collect()
}

/// Time `steps` agent steps of `env` (already built for `envs` envs) under random actions,
/// after `warmup` untimed steps. On the WGSL path the action batches are uploaded once and the
/// steps are encoded with [`crate::env::DeviceEnv::encode_step`], so the row measures the env
/// shaders alone; the queue is drained before the clock stops.
pub fn bench_env(
    env: &mut dyn VecEnv,
    task: &str,
    device: &str,
    steps: usize,
    warmup: usize,
) -> Result<EnvBenchRow> {
    let spec = env.spec().clone();
    let n = spec.num_envs;
    let batches = action_batches(n, spec.num_actions);
    env.reset(0)?;
    let on_device = env.as_device().is_some();
    let (t0, c0);
    if on_device {
        let (ctx, cap) = {
            let dev = env.as_device().expect("checked above");
            (
                dev.ctx().clone(),
                dev.summary_capacity_steps().max(1) as usize,
            )
        };
        let bufs: Vec<wgpu::Buffer> = batches
            .iter()
            .map(|b| ctx.storage_init("bench actions", bytemuck::cast_slice(b)))
            .collect();
        let one = |env: &mut dyn VecEnv, s: usize| -> Result<()> {
            let dev = env.as_device().expect("checked above");
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            dev.encode_step(&mut enc, bufs[s % BATCHES].as_entire_buffer_binding())?;
            ctx.queue.submit([enc.finish()]);
            if (s + 1) % cap == 0 {
                // Drain the summary ring as a training loop would, once per `cap` steps.
                env.take_finished()?;
            }
            Ok(())
        };
        for s in 0..warmup {
            one(env, s)?;
        }
        ctx.wait()?;
        env.take_finished()?;
        (t0, c0) = (Instant::now(), super::process_cpu_seconds());
        for s in 0..steps {
            one(env, s)?;
        }
        ctx.wait()?;
    } else {
        for s in 0..warmup {
            env.step(&batches[s % BATCHES])?;
        }
        env.take_finished()?;
        (t0, c0) = (Instant::now(), super::process_cpu_seconds());
        for s in 0..steps {
            env.step(&batches[s % BATCHES])?;
            if (s + 1) % 64 == 0 {
                env.take_finished()?;
            }
        }
    }
    let (seconds, cpu_seconds) = (
        t0.elapsed().as_secs_f64(),
        super::process_cpu_seconds() - c0,
    );
    let backend = if on_device { "wgpu" } else { "cpu" };
    let total = (n * steps) as f64;
    Ok(EnvBenchRow {
        env: spec.kind.to_string(),
        task: task.to_string(),
        backend: backend.to_string(),
        device: device.to_string(),
        envs: n,
        steps,
        seconds,
        cpu_seconds,
        agent_steps_per_s: total / seconds,
        agent_steps_per_cpu_s: total / cpu_seconds,
        frames_per_s: total * spec.action_repeat as f64 / seconds,
    })
}
