//! Pictures of what a policy does, for people: `gpucur coverage` (which rooms episodes reach
//! and where the agent spends its steps, after Fig. 8 of Pathak et al. 2017; for the
//! platformer a histogram of episode distances over the level) and `gpucur video` (an
//! animated GIF of episodes: the agent's view beside the map with the trajectory so far).
//!
//! Both run the policy through [`crate::eval::drive`], so they see exactly the episodes
//! `gpucur eval` counts with the same seed and env count.
//!
//! - [`draw`]: colour scales, a built-in digit font, arrows, colour bars.
//! - [`coverage`]: per-room visit counts, the position heat map and their pictures.
//! - [`video`]: GIF episodes.
//! - [`gifenc`]: the GIF writer (the `gif` crate, a fixed palette, changed rectangles only).

pub mod coverage;
pub mod draw;
pub mod gifenc;
pub mod video;

use crate::env::EnvConfig;
use crate::eval::EvalPolicy;
use crate::gpu::Backend;

/// What to run: a policy on envs of a config, as `gpucur eval` does.
pub struct RunSpec<'a> {
    /// The policy.
    pub policy: &'a EvalPolicy,
    /// How reports name the policy (`checkpoint PATH`, `random`).
    pub label: String,
    /// The env.
    pub cfg: &'a EnvConfig,
    /// Where the envs (and burn) run.
    pub backend: &'a Backend,
    /// Episodes to count (at least 1).
    pub episodes: usize,
    /// Envs run side by side (clamped to 1..=episodes).
    pub envs: usize,
    /// Seed of the envs (and of the policy's sampling).
    pub seed: u32,
}
