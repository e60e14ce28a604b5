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
    /// Train a policy (A2C + curiosity) and write a run directory.
    Train(Box<TrainArgs>),
    /// Run a trained policy (or a random one) for a number of episodes, without learning.
    Eval(EvalArgs),
    /// Run one of the paper's experiments: train and evaluate every arm × seed, then summarise.
    Experiment(ExperimentArgs),
    /// Where a policy goes: per-room visit shares and a position heat map on the top-down
    /// map (maze), or a histogram of episode distances over the level (platformer), as a PNG.
    Coverage(CoverageArgs),
    /// An animated GIF of a policy's episodes: the agent's view beside the map with the
    /// trajectory so far.
    Video(VideoArgs),
    /// Draw learning curves of run directories into a PNG: one line per group of runs (mean
    /// over its seeds) with a shaded ± stderr band.
    Plot(PlotArgs),
}

#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// The experiment: fig5-dense, fig5-sparse, fig5-very-sparse, fig6-noise, noise-sanity,
    /// fig8-coverage, fig9-transfer, table1-mario (--list says what each runs).
    #[arg(required_unless_present = "list")]
    pub name: Option<String>,
    /// Show every experiment with its arms, default budget and the paper's figure.
    #[arg(long)]
    pub list: bool,
    /// Seeds per arm (0 .. N-1).
    #[arg(long, default_value_t = 3)]
    pub seeds: u32,
    /// Agent steps of a full arm: 20M, 1.5M, 500k [the experiment's, the paper's where it
    /// gives one]; arms with a share of the budget (pre-training) scale with it.
    #[arg(long)]
    pub steps: Option<String>,
    /// Only these arms (comma-separated), with the arms they need [all].
    #[arg(long, value_delimiter = ',')]
    pub arms: Vec<String>,
    /// Runs at a time; the CPU threads are split between them.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// auto, wgpu or cpu, for every train and eval.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Parent of the run directories and the summary [results/NAME].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Episodes of each final evaluation.
    #[arg(long, default_value_t = 400)]
    pub eval_episodes: usize,
    /// Print the runs and the commands each still needs, and run nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// `gpucur train` flags for every trained arm, after `--` (e.g. `-- --channels 16 --envs
    /// 16`); --seed, --steps, --out, --resume, --init and --backend are the experiment's.
    #[arg(last = true)]
    pub train_flags: Vec<String>,
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Agent steps per second of an env under random actions.
    Env(BenchEnvArgs),
    /// End-to-end training steps per second, split into env / inference / update.
    Train(BenchTrainArgs),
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
    /// Curiosity: icm, pixels, rnd, none, noise-uniform, noise-gaussian, noise-laplace.
    #[arg(long, value_enum, default_value_t = gpucur::algo::Curiosity::Icm)]
    pub curiosity: gpucur::algo::Curiosity,
    /// Hyper-parameter preset: reference, paper, fast, explore or explore-sil (the last three
    /// time PPO's update; explore-sil adds its self-imitation steps).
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

/// Learner hyper-parameters; each overrides the preset's value when given.
#[derive(Debug, Clone, Args)]
pub struct LearnerArgs {
    /// Settings to start from: fast (PPO, normalised non-episodic curiosity, feed-forward
    /// policy), explore (fast for sparse rewards: the ICM trains 32× more often, γ 0.999,
    /// intrinsic weight 0.03), explore-sil (explore with self-imitation: --sil-coef 1
    /// --sil-gamma 0.99 --sil-alpha 0.6), reference (the reference code's A3C) or paper (the
    /// paper's text) [the recommended one: explore-sil for maze sparse and very-sparse, fast
    /// otherwise].
    #[arg(long, value_enum)]
    pub preset: Option<gpucur::algo::Preset>,
    /// Intrinsic reward: icm, pixels, rnd, none, noise-uniform, noise-gaussian, noise-laplace.
    #[arg(long, value_enum, default_value_t = gpucur::algo::Curiosity::Icm)]
    pub curiosity: gpucur::algo::Curiosity,
    /// Policy network: lstm (the paper's) or ff (encoder → Linear 256 ELU) [fast: ff;
    /// reference, paper: lstm].
    #[arg(long, value_enum)]
    pub policy: Option<gpucur::model::policy::PolicyKind>,
    /// Update rule: a2c (one step per rollout) or ppo [fast: ppo; reference, paper: a2c].
    #[arg(long, value_enum)]
    pub algo: Option<gpucur::algo::Algo>,
    /// PPO: passes over each rollout [4].
    #[arg(long)]
    pub epochs: Option<usize>,
    /// PPO: minibatches per epoch, each a set of whole env sequences or of single transitions
    /// (--minibatch-by), at most --envs [4].
    #[arg(long)]
    pub minibatches: Option<usize>,
    /// PPO: what a minibatch holds: envs (whole env sequences) or transitions (single steps
    /// drawn from the whole rollout; --policy ff only; the ICM then trains on its own
    /// minibatches of env sequences, --icm-minibatches or as many as --minibatches) [envs].
    #[arg(long, value_enum)]
    pub minibatch_by: Option<gpucur::algo::MinibatchBy>,
    /// PPO: the curiosity network trains in the first N epochs only; 0: all [fast 1, else 0].
    #[arg(long)]
    pub icm_epochs: Option<usize>,
    /// PPO: train the curiosity network apart from the policy, in N minibatches of whole env
    /// sequences per epoch (N Adam steps, at most --envs); 0: on the policy's minibatches [0].
    #[arg(long)]
    pub icm_minibatches: Option<usize>,
    /// PPO: clip ε of the probability ratio [fast 0.1, else 0.2].
    #[arg(long, allow_negative_numbers = true)]
    pub clip_coef: Option<f32>,
    /// PPO: clip the value loss around the rollout's values: true or false [false].
    #[arg(long)]
    pub clip_vloss: Option<bool>,
    /// PPO: standardise advantages per minibatch: true or false [fast true, else false].
    #[arg(long)]
    pub norm_adv: Option<bool>,
    /// Anneal the learning rate linearly to 0 over the run: true or false [false].
    #[arg(long)]
    pub anneal_lr: Option<bool>,
    /// Divide intrinsic rewards by the running std of their discounted sum: true or false
    /// [fast true, else false].
    #[arg(long)]
    pub int_reward_norm: Option<bool>,
    /// The intrinsic-reward normaliser's memory in transitions; 0: all [fast 100000, else 0].
    #[arg(long)]
    pub int_norm_window: Option<u64>,
    /// Weight of the extrinsic reward (one value head) or advantage (two) [fast 2, else 1].
    #[arg(long, allow_negative_numbers = true)]
    pub ext_coef: Option<f32>,
    /// Weight of the intrinsic reward (one value head) or advantage (two) [fast 0.1, else 1].
    #[arg(long, allow_negative_numbers = true)]
    pub int_coef: Option<f32>,
    /// The intrinsic return stops at episode ends (one value head): true; or false for a
    /// non-episodic intrinsic return on its own value head [fast false, else true].
    #[arg(long)]
    pub int_episodic: Option<bool>,
    /// Discount of the non-episodic intrinsic return [0.99].
    #[arg(long, allow_negative_numbers = true)]
    pub gamma_int: Option<f32>,
    /// Episodic novelty bonus (NGU) over the ICM's features or RND's target features: off,
    /// only (r_i is the bonus) or product (the curiosity reward times the bonus); PPO with
    /// --curiosity icm or rnd only [off].
    #[arg(long, value_enum)]
    pub episodic: Option<gpucur::algo::episodic::Episodic>,
    /// Neighbours the episodic bonus counts [10].
    #[arg(long)]
    pub episodic_k: Option<usize>,
    /// The episodic bonus compares a view with those of at least this many steps ago (0: the
    /// whole episode, as NGU) [0].
    #[arg(long)]
    pub episodic_recent: Option<usize>,
    /// Kernel ε of the episodic bonus; larger counts farther neighbours [1e-4].
    #[arg(long)]
    pub episodic_eps: Option<f32>,
    /// Subtract from each intrinsic reward the rollout's mean intrinsic reward of the same
    /// action, so that no action pays more than another on average (true / false) [false].
    #[arg(long)]
    pub int_action_baseline: Option<bool>,
    /// Weight of self-imitation: episodes that reached an extrinsic reward are replayed after
    /// each update with −log π(a|s)·(R − V)₊; 0 is off (feed-forward policy only) [0].
    #[arg(long, allow_negative_numbers = true)]
    pub sil_coef: Option<f32>,
    /// Weight of self-imitation's value term ½(R − V)₊² [0.01].
    #[arg(long, allow_negative_numbers = true)]
    pub sil_value_coef: Option<f32>,
    /// Self-imitation Adam steps after each update [4].
    #[arg(long)]
    pub sil_batches: Option<usize>,
    /// Transitions per self-imitation step [512].
    #[arg(long)]
    pub sil_batch: Option<usize>,
    /// Exponent α of prioritised self-imitation draws (∝ (R − V)₊^α; the paper's 0.6); 0 draws
    /// uniformly [0].
    #[arg(long, allow_negative_numbers = true)]
    pub sil_alpha: Option<f32>,
    /// Exponent β of prioritised draws' importance weights [0.1].
    #[arg(long, allow_negative_numbers = true)]
    pub sil_beta: Option<f32>,
    /// Discount of self-imitation's returns [the run's --gamma].
    #[arg(long, allow_negative_numbers = true)]
    pub sil_gamma: Option<f32>,
    /// Transitions the self-imitation buffer holds (7 KB each) [25000].
    #[arg(long)]
    pub sil_capacity: Option<usize>,
    /// Adam learning rate [preset: 1e-4 reference, 1e-3 paper].
    #[arg(long, allow_negative_numbers = true)]
    pub lr: Option<f64>,
    /// Adam β1 [0.9].
    #[arg(long, allow_negative_numbers = true)]
    pub adam_beta1: Option<f64>,
    /// Adam β2 [0.999].
    #[arg(long, allow_negative_numbers = true)]
    pub adam_beta2: Option<f64>,
    /// Adam ε [1e-8].
    #[arg(long, allow_negative_numbers = true)]
    pub adam_eps: Option<f64>,
    /// Discount γ [0.99].
    #[arg(long, allow_negative_numbers = true)]
    pub gamma: Option<f32>,
    /// GAE λ [1.0].
    #[arg(long, allow_negative_numbers = true)]
    pub gae_lambda: Option<f32>,
    /// Entropy bonus coefficient [0.01 maze, 0.0005 platformer].
    #[arg(long, allow_negative_numbers = true)]
    pub entropy_coef: Option<f32>,
    /// Value-loss weight [0.5].
    #[arg(long, allow_negative_numbers = true)]
    pub value_coef: Option<f32>,
    /// Weight λ of the policy term [1.0 reference, 0.1 paper].
    #[arg(long, allow_negative_numbers = true)]
    pub policy_weight: Option<f32>,
    /// Weight s of the ICM loss [10 reference, 1 paper].
    #[arg(long, allow_negative_numbers = true)]
    pub icm_scale: Option<f32>,
    /// β, forward-loss share of the ICM loss [0.2].
    #[arg(long, allow_negative_numbers = true)]
    pub beta: Option<f32>,
    /// η, intrinsic reward scale [0.01 maze, 0.2 platformer].
    #[arg(long, allow_negative_numbers = true)]
    pub eta: Option<f32>,
    /// Overall loss multiplier [20, the reference code's batch factor].
    #[arg(long, allow_negative_numbers = true)]
    pub loss_scale: Option<f32>,
    /// Global gradient-norm clip per module; 0 turns it off [40].
    #[arg(long, allow_negative_numbers = true)]
    pub grad_clip: Option<f32>,
    /// Clip r_e + r_i to [-c, c]: a number, or "off" [1].
    #[arg(long)]
    pub reward_clip: Option<String>,
    /// Whether L_F also trains the ICM encoder: true or false [true].
    #[arg(long)]
    pub forward_trains_encoder: Option<bool>,
    /// Location of the noise rewards [0].
    #[arg(long, allow_negative_numbers = true)]
    pub noise_loc: Option<f32>,
    /// Scale of the noise rewards [0.01].
    #[arg(long, allow_negative_numbers = true)]
    pub noise_scale: Option<f32>,
    /// Frames per convolution call; 0: all at once (bounds memory) [0].
    #[arg(long)]
    pub encoder_chunk: Option<usize>,
    /// Envs per forward/backward pass of an update; 0: all at once (bounds memory) [0].
    #[arg(long)]
    pub update_env_chunk: Option<usize>,
    /// Channels of every encoder convolution (features = 9 × channels) [32, the paper's].
    #[arg(long)]
    pub channels: Option<usize>,
    /// LSTM state size of the recurrent policy [256].
    #[arg(long)]
    pub lstm_hidden: Option<usize>,
    /// Hidden layer of the feed-forward policy [256].
    #[arg(long)]
    pub ff_hidden: Option<usize>,
    /// Hidden layer of the ICM's inverse and forward models [256].
    #[arg(long)]
    pub icm_hidden: Option<usize>,
}

impl LearnerArgs {
    /// `--preset`, or the one recommended for `env` when it is not given.
    pub fn preset_for(&self, env: &gpucur::env::EnvConfig) -> gpucur::algo::Preset {
        self.preset
            .unwrap_or_else(|| gpucur::algo::Preset::recommended(env))
    }
}

#[derive(Debug, Args)]
pub struct TrainArgs {
    #[command(flatten)]
    pub env: EnvArgs,
    #[command(flatten)]
    pub learner: LearnerArgs,
    /// Envs stepped in lock-step [4096 on a GPU, 64 on the CPU path].
    #[arg(long)]
    pub envs: Option<usize>,
    /// Agent steps in all, summed over envs: 20M, 1.5M, 500k, 4096 [20M].
    #[arg(long, default_value = "20M")]
    pub steps: String,
    /// Steps per env between updates, T [the preset's: 20 reference and paper, 128 fast].
    #[arg(long)]
    pub rollout: Option<usize>,
    /// Seed of spawns, weights and action sampling [0].
    #[arg(long, default_value_t = 0)]
    pub seed: u32,
    /// auto (a hardware GPU, else the CPU path), wgpu (any adapter, lavapipe included), cpu.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Run directory [runs/{env}__{task}__{curiosity}__{seed}__{time}].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Parent of default run directories [runs].
    #[arg(long, default_value = "runs")]
    pub runs_dir: PathBuf,
    /// Continue the run in this directory from its latest checkpoint (only --steps,
    /// --backend and --checkpoint-* may be given with it).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Start from another run's weights: a checkpoint file or a run directory (its latest).
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// Which parts --init loads: policy, icm, or both (comma-separated) [policy,icm].
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [gpucur::learner::Part::Policy, gpucur::learner::Part::Icm])]
    pub init_parts: Vec<gpucur::learner::Part>,
    /// Checkpoint every this many updates; 0 turns it off [500].
    #[arg(long, default_value_t = 500)]
    pub checkpoint_every: u64,
    /// Also checkpoint when this many minutes passed since the last; 0 turns it off [10].
    #[arg(long, default_value_t = 10.0)]
    pub checkpoint_minutes: f64,
}

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// The policy: a checkpoint or the random one, with its sampling, repeat, seed, backend.
    #[command(flatten)]
    pub policy: PolicyArgs,
    /// Env settings; each given flag overrides the checkpoint run's own.
    #[command(flatten)]
    pub env: EnvArgs,
    /// Episodes to count.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Envs run in parallel (each contributes an equal share of the episodes) [min(episodes, 32)].
    #[arg(long)]
    pub envs: Option<usize>,
    /// One JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct BenchTrainArgs {
    #[command(flatten)]
    pub env: EnvArgs,
    #[command(flatten)]
    pub learner: LearnerArgs,
    /// Comma-separated env counts.
    #[arg(long, default_value = "64,1024,4096")]
    pub envs: String,
    /// Steps per env between updates, T [the preset's: 20 reference and paper, 128 fast].
    #[arg(long)]
    pub rollout: Option<usize>,
    /// Timed updates per row (after one untimed).
    #[arg(long, default_value_t = 3)]
    pub updates: u64,
    /// auto (hardware GPU else CPU), wgpu, or cpu.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// One JSON object per row instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// The policy that drives `coverage` and `video` (as `eval` picks it).
#[derive(Debug, Args)]
pub struct PolicyArgs {
    /// A checkpoint file or a run directory (its latest checkpoint).
    #[arg(long, required_unless_present = "random")]
    pub checkpoint: Option<PathBuf>,
    /// A uniformly random policy instead of a checkpoint.
    #[arg(long, conflicts_with = "checkpoint")]
    pub random: bool,
    /// Take the most probable action instead of sampling.
    #[arg(long)]
    pub greedy: bool,
    /// Action repeat (the paper tests without repeat: 1) [the run's].
    #[arg(long)]
    pub repeat: Option<u32>,
    /// Seed of the episodes (eval's default, so the episodes are eval's).
    #[arg(long, default_value_t = 1_000_003)]
    pub seed: u32,
    /// auto, wgpu or cpu.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
}

#[derive(Debug, Args)]
pub struct CoverageArgs {
    #[command(flatten)]
    pub policy: PolicyArgs,
    /// Env settings; each given flag overrides the checkpoint run's own.
    #[command(flatten)]
    pub env: EnvArgs,
    /// Episodes to count.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Envs run in parallel (each contributes an equal share of the episodes) [min(episodes, 32)].
    #[arg(long)]
    pub envs: Option<usize>,
    /// Output PNG.
    #[arg(long, default_value = "coverage.png")]
    pub out: PathBuf,
    /// Print the counts as one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct VideoArgs {
    #[command(flatten)]
    pub policy: PolicyArgs,
    /// Env settings; each given flag overrides the checkpoint run's own.
    #[command(flatten)]
    pub env: EnvArgs,
    /// Episodes to record (one after another, one env).
    #[arg(long, default_value_t = 1)]
    pub episodes: usize,
    /// Stop after this many agent steps in all [no limit].
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// Milliseconds each frame (one agent step) is shown, in steps of 10.
    #[arg(long, default_value_t = 100)]
    pub frame_ms: u32,
    /// Output GIF.
    #[arg(long, default_value = "episode.gif")]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct PlotArgs {
    /// Run directories written by `gpucur train` (config.json + metrics.jsonl).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// The metrics.jsonl key on the y axis (charts/success_rate, charts/rooms_visited,
    /// charts/episodic_return, losses/entropy, ...).
    #[arg(long, default_value = "charts/success_rate")]
    pub metric: String,
    /// Config keys that make a curve, comma-separated: short names (curiosity, task, algo,
    /// policy, num_envs, ...) looked up in config.learner, config.env and config, or dotted
    /// paths (config.learner.model.channels) [every key that differs between the runs
    /// except the seed; one curve if only seeds differ].
    #[arg(long, value_delimiter = ',')]
    pub group_by: Vec<String>,
    /// Window of the step grid in agent steps, e.g. 40k [the longest run's steps / 50,
    /// rounded to 1, 2, 2.5 or 5 × 10^k].
    #[arg(long)]
    pub smooth: Option<String>,
    /// Title [the metric and the window].
    #[arg(long)]
    pub title: Option<String>,
    /// Width of the picture in pixels.
    #[arg(long, default_value_t = 1200)]
    pub width: u32,
    /// Height of the picture in pixels.
    #[arg(long, default_value_t = 720)]
    pub height: u32,
    /// Output PNG.
    #[arg(long, default_value = "curves.png")]
    pub out: PathBuf,
}
