//! The one typed configuration of a training run, saved with every run (`config.json`).

use crate::algo::{LearnerConfig, Preset};
use crate::env::EnvConfig;
use crate::error::{Error, Result};
use crate::gpu::BackendChoice;

/// Everything that defines a training run. Defaults (in brackets) are those of
/// `gpucur train` with no flags.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrainConfig {
    /// The env [maze, task sparse, map mywayhome].
    pub env: EnvConfig,
    /// Envs stepped in lock-step [4096 on a GPU, 64 on the CPU path].
    pub num_envs: usize,
    /// Agent steps in all, summed over envs (the paper's "steps") [20M].
    pub total_steps: u64,
    /// Steps per env between updates, T [the preset's: 20, the reference code's, for `reference`
    /// and `paper`; 128 for `fast`].
    pub rollout: usize,
    /// Seed of the envs' spawns, the weights and the action sampling [0].
    pub seed: u32,
    /// Backend asked for [auto: a hardware GPU, else the CPU path].
    pub backend: BackendChoice,
    /// Preset the learner settings started from [reference].
    pub preset: Preset,
    /// The learner's settings (after preset and overrides).
    pub learner: LearnerConfig,
    /// Write a checkpoint every this many updates; 0 turns it off [500].
    pub checkpoint_every: u64,
    /// Also write one when this many minutes passed since the last; 0 turns it off [10].
    pub checkpoint_minutes: f64,
}

/// Most envs a run may have (a sanity bound on configs read from files).
pub const MAX_ENVS: usize = 1 << 20;
/// Longest rollout a run may have.
pub const MAX_ROLLOUT: usize = 1 << 16;

impl TrainConfig {
    /// Check values and combinations; every error names the flag.
    pub fn validate(&self) -> Result<()> {
        if self.num_envs == 0 {
            return Err(Error::config("--envs must be at least 1"));
        }
        if self.num_envs > MAX_ENVS || self.rollout > MAX_ROLLOUT {
            return Err(Error::config(format!(
                "--envs {} / --rollout {}: at most {MAX_ENVS} envs and {MAX_ROLLOUT} steps",
                self.num_envs, self.rollout
            )));
        }
        if self.rollout == 0 {
            return Err(Error::config("--rollout must be at least 1"));
        }
        if self.total_steps == 0 {
            return Err(Error::config("--steps must be at least 1"));
        }
        if !(self.checkpoint_minutes >= 0.0) || !self.checkpoint_minutes.is_finite() {
            return Err(Error::config(format!(
                "--checkpoint-minutes must be a number >= 0, got {}",
                self.checkpoint_minutes
            )));
        }
        self.learner.validate()?;
        if self.learner.algo == crate::algo::Algo::Ppo && self.learner.minibatches > self.num_envs {
            return Err(Error::config(format!(
                "--minibatches {} exceeds --envs {}: a PPO minibatch is a set of whole env \
                 sequences, so there are at most as many as envs",
                self.learner.minibatches, self.num_envs
            )));
        }
        Ok(())
    }

    /// Agent steps one update consumes (`num_envs * rollout`).
    pub fn steps_per_update(&self) -> u64 {
        (self.num_envs * self.rollout) as u64
    }

    /// Updates needed to reach `total_steps` (rounded up).
    pub fn total_updates(&self) -> u64 {
        self.total_steps.div_ceil(self.steps_per_update())
    }

    /// Fill in the memory chunking the learner leaves at 0 (automatic), for `backend`:
    /// - on the CPU, updates run [`crate::learner::cpu_update_env_chunk`] envs per
    ///   forward/backward pass (`⌈1280 / T⌉`, 64 at T = 20; gradients are accumulated, the result
    ///   equals one pass up to float rounding), which bounds memory and stays in cache;
    /// - on wgpu, chunks keep the largest activation (the first conv layer's,
    ///   `channels × 21 × 21` floats a frame) within a quarter of the device's largest storage
    ///   binding (lavapipe: 128 MiB), for inference (`encoder_chunk`) and updates.
    ///
    /// Values set by the user (non-zero) are kept. The resolved values are what `config.json`
    /// records.
    pub fn resolve_chunks(&mut self, backend: &crate::gpu::Backend) {
        let t = self.rollout.max(1);
        let n = self.num_envs;
        let l = &mut self.learner;
        match backend {
            crate::gpu::Backend::Cpu => {
                let chunk = crate::learner::cpu_update_env_chunk(t);
                if l.update_env_chunk == 0 && n > chunk {
                    l.update_env_chunk = chunk;
                }
            }
            crate::gpu::Backend::Wgpu(ctx) => {
                let per_frame = (l.model.channels * 21 * 21 * 4).max(1) as u64;
                let frames = (ctx.max_binding() / 4 / per_frame).max(1) as usize;
                if l.encoder_chunk == 0 && n > frames {
                    l.encoder_chunk = frames;
                }
                if l.update_env_chunk == 0 && n * (t + 1) > frames {
                    l.update_env_chunk = (frames / (t + 1)).max(1);
                }
            }
        }
    }

    /// The curiosity name used in run names (`icm`, `none`, ...).
    pub fn curiosity_label(&self) -> String {
        self.learner.curiosity.to_string()
    }
}
