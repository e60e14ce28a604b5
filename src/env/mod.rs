//! Batched environments: one trait ([`VecEnv`]) over both paths.
//!
//! Every env is a pure `reset` / `step` over a batched state (one `#[repr(C)]` struct per env,
//! mirrored in WGSL) plus a static params struct. The WGSL path keeps the state, the
//! observations and the step outputs in device buffers ([`DeviceEnv`]); the CPU path is the
//! line-for-line Rust twin of each shader and keeps the same arrays on the host. Seeds are
//! explicit and per env (see [`rng`]); auto-reset is branchless; `terminated` and `truncated`
//! are separate; the host reads summaries of finished episodes only.
//!
//! Observations: `u8 [env][frame][y][x]`, [`STACK`] frames of [`FRAME`]×[`FRAME`], oldest frame
//! first, zeros in the frames before an episode's first one. On the device the bytes are
//! packed little-endian into `u32` words (4 pixels a word), which is the same memory.

use std::borrow::Cow;

use crate::error::Result;

pub mod canvas;
pub mod maze;
pub mod platformer;
pub mod rng;
pub mod snapshot;

/// Side of one observation frame, in pixels.
pub const FRAME: usize = 42;
/// Frames per observation.
pub const STACK: usize = 4;
/// Bytes of one env's observation (`STACK * FRAME * FRAME`).
pub const OBS_BYTES: usize = STACK * FRAME * FRAME;

/// Which game.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum EnvKind {
    /// The Doom-like first-person maze (after ViZDoom's MyWayHome).
    Maze,
    /// The Super-Mario-like side-scroller.
    Platformer,
}

impl std::fmt::Display for EnvKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            EnvKind::Maze => "maze",
            EnvKind::Platformer => "platformer",
        })
    }
}

/// Static description of a batched env.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EnvSpec {
    /// Which game.
    pub kind: EnvKind,
    /// Number of envs in the batch.
    pub num_envs: usize,
    /// Number of discrete actions.
    pub num_actions: usize,
    /// A name for each action, in action-index order.
    pub action_names: Vec<&'static str>,
    /// Engine tics per agent step.
    pub action_repeat: u32,
    /// Episode time limit in engine tics (truncation).
    pub max_episode_tics: u32,
}

impl EnvSpec {
    /// Observation shape `[STACK, FRAME, FRAME]`.
    pub fn obs_shape(&self) -> [usize; 3] {
        [STACK, FRAME, FRAME]
    }

    /// Episode time limit in agent steps (rounded up).
    pub fn max_episode_steps(&self) -> u32 {
        self.max_episode_tics.div_ceil(self.action_repeat)
    }
}

/// `EpisodeSummary::flags` bit: the episode reached its goal.
pub const FLAG_SUCCESS: u32 = 1;
/// `EpisodeSummary::flags` bit: the episode ended in a terminal state (goal, death).
pub const FLAG_TERMINATED: u32 = 2;
/// `EpisodeSummary::flags` bit: the episode hit its time limit.
pub const FLAG_TRUNCATED: u32 = 4;

/// What the host learns about one finished episode. Mirrors `EpisodeSummary` in
/// `shaders/common/io.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable, serde::Serialize)]
pub struct EpisodeSummary {
    /// Env index in the batch.
    pub env: u32,
    /// Episode number of that env (0 for the first after `reset`).
    pub episode: u32,
    /// Sum of extrinsic rewards.
    pub episode_return: f32,
    /// Length in agent steps.
    pub length: u32,
    /// [`FLAG_SUCCESS`] | [`FLAG_TERMINATED`] | [`FLAG_TRUNCATED`].
    pub flags: u32,
    /// Maze: bitmask of the map areas visited. Platformer: 0.
    pub visited: u32,
    /// Maze: number of rooms visited. Platformer: the largest x reached (distance).
    pub metric: i32,
    /// Platformer: cause of death (0 none). Maze: the area the episode ended in.
    pub cause: u32,
}

impl EpisodeSummary {
    /// The goal was reached.
    pub fn success(&self) -> bool {
        self.flags & FLAG_SUCCESS != 0
    }
    /// The episode ended in a terminal state.
    pub fn terminated(&self) -> bool {
        self.flags & FLAG_TERMINATED != 0
    }
    /// The episode hit the time limit.
    pub fn truncated(&self) -> bool {
        self.flags & FLAG_TRUNCATED != 0
    }
}

/// The outputs of the last step, per env.
#[derive(Debug, Clone)]
pub struct StepView<'a> {
    /// Extrinsic reward summed over the action repeat.
    pub rewards: Cow<'a, [f32]>,
    /// 1 where the episode ended in a terminal state this step (then auto-reset).
    pub terminated: Cow<'a, [u32]>,
    /// 1 where the episode hit its time limit this step (then auto-reset).
    pub truncated: Cow<'a, [u32]>,
}

/// A batch of envs, on either path.
///
/// After `step`, the observation of an env whose episode ended is already the first
/// observation of its next episode; the last observation of the finished episode is kept
/// for [`VecEnv::final_observation`].
pub trait VecEnv: Send {
    /// Static description.
    fn spec(&self) -> &EnvSpec;
    /// Start episode 0 of every env under `seed`.
    fn reset(&mut self, seed: u32) -> Result<()>;
    /// Advance every env by one agent step (`action_repeat` tics). `actions.len()` must be
    /// `num_envs` and each action `< num_actions`.
    fn step(&mut self, actions: &[u32]) -> Result<()>;
    /// Current observations, `u8 [env][frame][y][x]` (a device read on the WGSL path).
    fn observations(&mut self) -> Result<Cow<'_, [u8]>>;
    /// Rewards and episode ends of the last step (a device read on the WGSL path).
    fn step_view(&mut self) -> Result<StepView<'_>>;
    /// Summaries of the episodes that ended since the last call, sorted by (env, episode).
    fn take_finished(&mut self) -> Result<Vec<EpisodeSummary>>;
    /// The last observation of the most recently finished episode of `env`.
    fn final_observation(&mut self, env: usize) -> Result<Vec<u8>>;
    /// The raw per-env state structs as bytes (for equivalence tests and tools).
    fn state_bytes(&mut self) -> Result<Vec<u8>>;
    /// Everything needed to continue exactly where this batch is (per-env state, observation
    /// stacks, last step outputs, pending summaries), for checkpoints.
    fn save_state(&mut self) -> Result<Vec<u8>> {
        Err(crate::Error::Usage(format!(
            "the {} env cannot save its state yet",
            self.spec().kind
        )))
    }
    /// Restore what [`VecEnv::save_state`] wrote (same env kind, config and batch size).
    fn load_state(&mut self, bytes: &[u8]) -> Result<()> {
        let _ = bytes;
        Err(crate::Error::Usage(format!(
            "the {} env cannot load a saved state yet",
            self.spec().kind
        )))
    }
    /// The device side of this env, when it runs on wgpu.
    fn as_device(&mut self) -> Option<&mut dyn DeviceEnv> {
        None
    }
}

/// The device side of a WGSL env: step with actions already on the device, observations
/// and step outputs left in device buffers.
pub trait DeviceEnv {
    /// The context the buffers live in.
    fn ctx(&self) -> &std::sync::Arc<crate::gpu::GpuContext>;
    /// Record one agent step into `encoder`, reading one `u32` (or non-negative `i32`) action
    /// per env from `actions`. Out-of-range actions act as action 0. Between two calls of
    /// [`VecEnv::take_finished`] at most [`DeviceEnv::summary_capacity_steps`] steps may be
    /// encoded.
    fn encode_step(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        actions: wgpu::BufferBinding<'_>,
    ) -> Result<()>;
    /// Observations, `u8 [env][frame][y][x]` packed in `u32` words.
    fn obs_buffer(&self) -> &wgpu::Buffer;
    /// `f32 [env]` rewards of the last step.
    fn reward_buffer(&self) -> &wgpu::Buffer;
    /// `u32 [env]` terminated flags of the last step.
    fn terminated_buffer(&self) -> &wgpu::Buffer;
    /// `u32 [env]` truncated flags of the last step.
    fn truncated_buffer(&self) -> &wgpu::Buffer;
    /// How many encoded steps the summary ring holds.
    fn summary_capacity_steps(&self) -> u32;
}

/// Everything that selects and configures an env; one flat struct so that the CLI, the run
/// directory's `config.json` and the benches share it. Fields that do not apply to `kind` are
/// ignored by that env (and rejected when set to a non-default value, see each env's `make`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnvConfig {
    /// Which game.
    pub kind: EnvKind,
    /// Maze: the task, `dense`, `sparse`, `very-sparse`, or another task the map defines.
    pub task: String,
    /// Maze: a built-in map (`mywayhome`, `pretrain`) or the path of a map file.
    pub map: String,
    /// Platformer: a built-in level (`1`, `2`, `3`) or the path of a level file.
    pub level: String,
    /// Extrinsic reward always 0; episodes run to the time limit (exploration experiments).
    pub no_reward: bool,
    /// Maze: replace a fixed 40% region of every frame with fresh white noise.
    pub noise: bool,
    /// Engine tics per agent step (`None`: 4 for the maze, 6 for the platformer).
    pub action_repeat: Option<u32>,
    /// Reward added every tic (ViZDoom's MyWayHome uses -0.0001; the reference code drops it).
    pub living_penalty: f32,
    /// Episode time limit in tics (`None`: 2100 for the maze, the level's timer for the platformer).
    pub timeout_tics: Option<u32>,
    /// Platformer: `none` (curiosity only, as in the paper) or `distance` (Δx per step).
    pub reward: String,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            kind: EnvKind::Maze,
            task: "sparse".into(),
            map: "mywayhome".into(),
            level: "1".into(),
            no_reward: false,
            noise: false,
            action_repeat: None,
            living_penalty: 0.0,
            timeout_tics: None,
            reward: "none".into(),
        }
    }
}

impl EnvConfig {
    /// The task or level this config names, for run names and tables.
    pub fn task_label(&self) -> String {
        match self.kind {
            EnvKind::Maze => self.task.clone(),
            EnvKind::Platformer => format!("level{}", self.level),
        }
    }
}

/// Build `num_envs` envs of `cfg` on `backend`.
pub fn make_env(
    cfg: &EnvConfig,
    backend: &crate::gpu::Backend,
    num_envs: usize,
) -> Result<Box<dyn VecEnv>> {
    if num_envs == 0 {
        return Err(crate::Error::config(
            "the number of envs must be at least 1",
        ));
    }
    if cfg.action_repeat == Some(0) {
        return Err(crate::Error::config("action repeat must be at least 1"));
    }
    match cfg.kind {
        EnvKind::Maze => maze::make(cfg, backend, num_envs),
        EnvKind::Platformer => platformer::make(cfg, backend, num_envs),
    }
}

/// Run one episode batch of `cfg` (env 0, random actions from `seed`) for `steps` agent steps
/// and write a PNG a person can look at: agent-view frames plus an overview of the world with
/// the trajectory (top-down map for the maze, a strip of the level for the platformer).
pub fn render_episode(
    cfg: &EnvConfig,
    backend: &crate::gpu::Backend,
    seed: u32,
    steps: usize,
    out: &std::path::Path,
) -> Result<()> {
    match cfg.kind {
        EnvKind::Maze => maze::render_episode(cfg, backend, seed, steps, out),
        EnvKind::Platformer => platformer::render_episode(cfg, backend, seed, steps, out),
    }
}

/// Check a host action batch against a spec (shared by every env).
pub fn check_actions(spec: &EnvSpec, actions: &[u32]) -> Result<()> {
    if actions.len() != spec.num_envs {
        return Err(crate::Error::Usage(format!(
            "step: got {} actions for {} envs",
            actions.len(),
            spec.num_envs
        )));
    }
    if let Some((i, a)) = actions
        .iter()
        .enumerate()
        .find(|(_, a)| **a as usize >= spec.num_actions)
    {
        return Err(crate::Error::Usage(format!(
            "step: action {a} of env {i} is out of range (the {} env has {} actions)",
            spec.kind, spec.num_actions
        )));
    }
    Ok(())
}
