//! `gpucur train`: synchronous batched rollouts on the device, ICM + A2C updates, and run
//! directories with metrics and atomic checkpoints.
//!
//! [`run`] drives a [`Trainer`] until `total_steps`, a stop request (SIGINT / SIGTERM) or an error:
//! a metrics row after every update, a checkpoint every `checkpoint_every` updates or
//! `checkpoint_minutes`, at the end and on a stop. A diverged update (NaN/Inf loss) stops
//! the run with [`crate::Error::Diverged`] and writes nothing more, so the last checkpoint
//! written is the last good one.

pub mod config;
pub mod run_dir;
pub mod trainer;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

pub use config::TrainConfig;
pub use trainer::{Progress, Timing, Trainer, UpdateReport};

use crate::env::{EnvKind, EpisodeSummary};
use crate::error::Result;
use run_dir::RunDir;

/// The metric names of `metrics.jsonl`, stable across versions.
pub const METRIC_NAMES: &[&str] = &[
    "global_step",
    "update",
    "time",
    "charts/SPS",
    "charts/episodes",
    "charts/episodic_return",
    "charts/success_rate",
    "charts/episode_length",
    "charts/rooms_visited",
    "charts/distance",
    "charts/intrinsic_reward",
    "charts/extrinsic_reward",
    "losses/policy",
    "losses/value",
    "losses/entropy",
    "losses/inverse",
    "losses/forward",
    "losses/total",
    "losses/inverse_accuracy",
    "losses/grad_norm_policy",
    "losses/grad_norm_icm",
    "losses/value_mean",
    "losses/approx_kl",
    "losses/clipfrac",
    "charts/int_reward_std",
    "charts/learning_rate",
    "charts/adv_ext_std",
    "charts/adv_int_std",
    "losses/sil_policy",
    "losses/sil_value",
    "charts/sil_positive",
    "charts/sil_buffer",
];

fn mean(xs: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// Means over finished episodes: (return, success rate, length, rooms visited, distance).
pub fn episode_means(eps: &[EpisodeSummary], kind: EnvKind) -> [Option<f64>; 5] {
    let it = || eps.iter();
    [
        mean(it().map(|e| e.episode_return as f64)),
        mean(it().map(|e| e.success() as u8 as f64)),
        mean(it().map(|e| e.length as f64)),
        if kind == EnvKind::Maze {
            mean(it().map(|e| e.metric as f64))
        } else {
            None
        },
        if kind == EnvKind::Platformer {
            mean(it().map(|e| e.metric as f64))
        } else {
            None
        },
    ]
}

/// One `metrics.jsonl` row (episode means are over the episodes that ended in this update,
/// `null` when none did).
pub fn metrics_row(r: &UpdateReport, time: f64, sps: f64, kind: EnvKind) -> serde_json::Value {
    let [ret, succ, len, rooms, dist] = episode_means(&r.finished, kind);
    let s = &r.stats;
    serde_json::json!({
        "global_step": r.progress.global_step,
        "update": r.progress.update,
        "time": time,
        "charts/SPS": sps,
        "charts/episodes": r.finished.len(),
        "charts/episodic_return": ret,
        "charts/success_rate": succ,
        "charts/episode_length": len,
        "charts/rooms_visited": rooms,
        "charts/distance": dist,
        "charts/intrinsic_reward": s.intrinsic_reward,
        "charts/extrinsic_reward": s.extrinsic_reward,
        "losses/policy": s.policy_loss,
        "losses/value": s.value_loss,
        "losses/entropy": s.entropy,
        "losses/inverse": s.inverse_loss,
        "losses/forward": s.forward_loss,
        "losses/total": s.total_loss,
        "losses/inverse_accuracy": s.inverse_accuracy,
        "losses/grad_norm_policy": s.grad_norm_policy,
        "losses/grad_norm_icm": s.grad_norm_icm,
        "losses/value_mean": s.value_mean,
        "losses/approx_kl": s.approx_kl,
        "losses/clipfrac": s.clip_frac,
        "charts/int_reward_std": s.int_reward_std,
        "charts/learning_rate": r.learning_rate,
        "charts/adv_ext_std": s.adv_ext_std,
        "charts/adv_int_std": s.adv_int_std,
        "losses/sil_policy": s.sil_policy,
        "losses/sil_value": s.sil_value,
        "charts/sil_positive": s.sil_positive,
        "charts/sil_buffer": s.sil_buffer,
    })
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// `total_steps` reached.
    Finished,
    /// A stop was requested (SIGINT or SIGTERM); a checkpoint was written.
    Stopped,
}

/// The `config.json` of a run: the resolved config plus where it ran.
pub fn config_json(t: &Trainer) -> serde_json::Value {
    serde_json::json!({
        "gpucur_version": crate::VERSION,
        "build": crate::provenance::build(),
        "host": crate::provenance::host(),
        "backend": t.backend.name(),
        "adapter": t.backend.describe(),
        "env_spec": t.driver.env.spec(),
        "config": t.cfg,
    })
}

/// The resolved config stored in a run directory's `config.json`.
pub fn config_from_json(v: &serde_json::Value, path: &Path) -> Result<TrainConfig> {
    serde_json::from_value(v.get("config").cloned().unwrap_or(serde_json::Value::Null)).map_err(
        |e| crate::Error::Json {
            path: path.join("config.json"),
            source: e,
        },
    )
}

fn save(t: &mut Trainer, dir: &RunDir, elapsed: f64) -> Result<PathBuf> {
    t.progress.elapsed = elapsed;
    let c = t.checkpoint()?;
    dir.save_checkpoint(t.progress.update, &c.to_bytes())
}

/// A run directory opened to continue it.
pub struct Resumed {
    /// The trainer restored from the newest checkpoint that loads.
    pub trainer: Trainer,
    /// The directory, its metrics cut back to that checkpoint's step.
    pub dir: RunDir,
    /// The checkpoint used, and newer ones skipped because they did not load.
    pub checkpoint: run_dir::Picked<()>,
    /// The run's `config.json`.
    pub config: serde_json::Value,
}

/// Open a run directory to continue it from its newest checkpoint that loads (a corrupt newest
/// one falls back to the one before, see [`run_dir::load_newest`]).
pub fn resume(path: &Path, backend: crate::gpu::Backend) -> Result<Resumed> {
    let (mut dir, config) = RunDir::open(path)?;
    let picked = run_dir::load_newest(path, |p, c| Trainer::restore(&c, p, backend.clone()))?;
    let run_dir::Picked {
        path: ckpt,
        value: trainer,
        skipped,
    } = picked;
    dir.truncate_metrics_after(trainer.progress.global_step)?;
    Ok(Resumed {
        trainer,
        dir,
        checkpoint: run_dir::Picked {
            path: ckpt,
            value: (),
            skipped,
        },
        config,
    })
}

/// The backend a run directory's `config.json` says it ran on (`"cpu"` or `"wgpu"`), if it
/// says one.
pub fn recorded_backend(config: &serde_json::Value) -> Option<crate::gpu::BackendChoice> {
    match config.get("backend")?.as_str()? {
        "cpu" => Some(crate::gpu::BackendChoice::Cpu),
        "wgpu" => Some(crate::gpu::BackendChoice::Wgpu),
        _ => None,
    }
}

/// Train until `t.cfg.total_steps`, `stop`, or an error. `on_update` sees every report (the
/// binary draws its progress bar there).
pub fn run(
    t: &mut Trainer,
    dir: &mut RunDir,
    stop: &AtomicBool,
    on_update: &mut dyn FnMut(&Trainer, &UpdateReport),
) -> Result<Outcome> {
    let start = Instant::now();
    let start_step = t.progress.global_step;
    let base = t.progress.elapsed;
    let elapsed = || base + start.elapsed().as_secs_f64();
    let mut last_ckpt = Instant::now();
    dir.log_session(&crate::provenance::session_row(
        t.progress.global_step,
        t.progress.update,
        &t.backend.describe(),
    ))?;
    if run_dir::list_checkpoints(&dir.path)?.is_empty() {
        save(t, dir, elapsed())?;
    }
    let total = t.cfg.total_updates();
    while t.progress.update < total {
        if stop.load(Ordering::SeqCst) {
            save(t, dir, elapsed())?;
            return Ok(Outcome::Stopped);
        }
        let r = t.update_once()?;
        let here = start.elapsed().as_secs_f64();
        let sps = (r.progress.global_step - start_step) as f64 / here.max(1e-9);
        dir.log(&metrics_row(&r, elapsed(), sps, t.cfg.env.kind))?;
        on_update(t, &r);
        let every = t.cfg.checkpoint_every;
        let by_count = every > 0 && t.progress.update % every == 0;
        let mins = t.cfg.checkpoint_minutes;
        let by_time = mins > 0.0 && last_ckpt.elapsed().as_secs_f64() >= mins * 60.0;
        if by_count || by_time {
            save(t, dir, elapsed())?;
            last_ckpt = Instant::now();
        }
    }
    save(t, dir, elapsed())?;
    Ok(Outcome::Finished)
}
