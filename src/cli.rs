//! Command-line interface (clap derive): one doc comment per flag; `--help` shows them.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use gpucur::env::{EnvConfig, EnvKind};
use gpucur::gpu::BackendChoice;

/// gpucur: curiosity-driven RL (ICM) with envs in WGSL compute shaders and a bit-exact CPU twin.
#[derive(Debug, Parser)]
#[command(name = "gpucur", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Measure envs, the learner, or the whole training loop.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Render agent-view frames and a top-down map of one episode into a PNG.
    Render(RenderArgs),
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Agent steps per second of an env under random actions.
    Env(BenchEnvArgs),
    /// Transitions per second of the learner's update (A2C + curiosity) and env-steps per
    /// second of its inference, on synthetic rollouts.
    Learn(BenchLearnArgs),
}

/// What `bench learn` times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LearnBenchKind {
    /// Updates (`T × N` transitions each).
    Update,
    /// Inference steps (`N` env-steps each).
    Act,
    /// Both, update rows first.
    Both,
}

#[derive(Debug, Args)]
pub struct BenchLearnArgs {
    /// cpu (burn Flex), wgpu (any adapter, lavapipe included), or auto.
    #[arg(long, value_enum, default_value_t = BackendChoice::Cpu)]
    pub backend: BackendChoice,
    /// Policy network: lstm or ff.
    #[arg(long, value_enum, default_value_t = gpucur::model::policy::PolicyKind::Lstm)]
    pub policy: gpucur::model::policy::PolicyKind,
    /// Curiosity: icm, pixels, none, noise-uniform, noise-gaussian, noise-laplace.
    #[arg(long, value_enum, default_value_t = gpucur::algo::Curiosity::Icm)]
    pub curiosity: gpucur::algo::Curiosity,
    /// Hyper-parameter preset: reference or paper (timing does not depend on it).
    #[arg(long, value_enum, default_value_t = gpucur::algo::Preset::Reference)]
    pub preset: gpucur::algo::Preset,
    /// Comma-separated env counts N, e.g. 16,64,256.
    #[arg(long, default_value = "16,64,256")]
    pub envs: String,
    /// Rollout length T of an update.
    #[arg(long, default_value_t = 20)]
    pub rollout: usize,
    /// Number of actions (4: the maze; 14: the platformer).
    #[arg(long, default_value_t = 4)]
    pub actions: usize,
    /// Timed updates per row (after one untimed).
    #[arg(long, default_value_t = 5)]
    pub iters: usize,
    /// Timed inference steps per act row (after one untimed).
    #[arg(long, default_value_t = 50)]
    pub act_iters: usize,
    /// update, act, or both.
    #[arg(long, value_enum, default_value_t = LearnBenchKind::Both)]
    pub kind: LearnBenchKind,
    /// Envs per forward/backward pass of an update (0: automatic, 64 on the CPU, all on a GPU).
    #[arg(long, default_value_t = 0)]
    pub update_env_chunk: usize,
    /// One JSON object per row instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Which env and how it is set up (shared by bench, render, train and eval).
#[derive(Debug, Clone, Args)]
pub struct EnvArgs {
    /// Which game.
    #[arg(long, value_enum, default_value_t = EnvKind::Maze)]
    pub env: EnvKind,
    /// Maze task: dense, sparse, very-sparse, or a task the map file defines.
    #[arg(long, default_value = "sparse")]
    pub task: String,
    /// Maze map: a built-in name (mywayhome, pretrain) or a map file (format in README).
    #[arg(long, default_value = "mywayhome")]
    pub map: String,
    /// Platformer level: 1, 2, 3, or a level file (format in README).
    #[arg(long, default_value = "1")]
    pub level: String,
    /// Extrinsic reward always 0 and episodes run to the time limit.
    #[arg(long)]
    pub no_reward: bool,
    /// Maze: replace a fixed 40% region of every frame with fresh white noise.
    #[arg(long)]
    pub noise: bool,
    /// Engine tics per agent step (default: 4 maze, 6 platformer; any value >= 1).
    #[arg(long)]
    pub action_repeat: Option<u32>,
    /// Reward added every tic (ViZDoom uses -0.0001; default 0 as in the reference code).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub living_penalty: f32,
    /// Episode time limit in tics (default: 2100 maze, the level timer for the platformer).
    #[arg(long)]
    pub timeout_tics: Option<u32>,
    /// Platformer reward: none (curiosity only) or distance (Δx per step).
    #[arg(long, default_value = "none")]
    pub reward: String,
}

impl EnvArgs {
    pub fn to_config(&self) -> EnvConfig {
        EnvConfig {
            kind: self.env,
            task: self.task.clone(),
            map: self.map.clone(),
            level: self.level.clone(),
            no_reward: self.no_reward,
            noise: self.noise,
            action_repeat: self.action_repeat,
            living_penalty: self.living_penalty,
            timeout_tics: self.timeout_tics,
            reward: self.reward.clone(),
        }
    }
}

#[derive(Debug, Args)]
pub struct BenchEnvArgs {
    #[command(flatten)]
    pub env: EnvArgs,
    /// cpu (Rust twin), wgpu (any adapter, lavapipe included), or auto.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Comma-separated env counts, e.g. 1,64,1024 or 4k,64k,256k.
    #[arg(long, default_value = "1,64,1024")]
    pub envs: String,
    /// Agent steps per env in each row.
    #[arg(long, default_value_t = 200)]
    pub steps: usize,
    /// Untimed steps before each row.
    #[arg(long, default_value_t = 10)]
    pub warmup: usize,
    /// One JSON object per row instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub env: EnvArgs,
    /// Agent steps to run (random actions unless --actions is given).
    #[arg(long, default_value_t = 200)]
    pub steps: usize,
    /// Seed of the episode.
    #[arg(long, default_value_t = 0)]
    pub seed: u32,
    /// cpu or wgpu (the picture is the same bit for bit).
    #[arg(long, value_enum, default_value_t = BackendChoice::Cpu)]
    pub backend: BackendChoice,
    /// Output PNG.
    #[arg(long, default_value = "frames.png")]
    pub out: PathBuf,
}
