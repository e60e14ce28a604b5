//! [`LearnerConfig`]: every hyper-parameter of the learner, with the two presets of the issue
//! (`reference`: the reference code, noreward-rl; `paper`: the paper's text) for each env.
//!
//! [`LearnerConfig::default`] is `LearnerConfig::preset(Preset::Reference, EnvKind::Maze)`.

use crate::env::{EnvConfig, EnvKind};
use crate::error::{Error, Result};
use crate::model::ModelConfig;
use crate::model::policy::PolicyKind;

/// Where the intrinsic reward comes from.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Curiosity {
    /// The ICM: `r_i = η · ½ Σ_features (φ̂_t+1 − φ_t+1)²`.
    Icm,
    /// ICM-pixels: `r_i = η · ½ mean_pixels (ŝ_t+1 − s_t+1)²`; no inverse model.
    Pixels,
    /// Random Network Distillation: `r_i = η · ½ Σ_features (f̂(s_t+1) − f(s_t+1))²`, a trained
    /// predictor against a fixed random network (state novelty, not action-conditioned).
    Rnd,
    /// No intrinsic reward (plain A2C).
    None,
    /// `r_i ~ U[loc − scale, loc + scale]`, fresh per transition.
    NoiseUniform,
    /// `r_i ~ N(loc, scale²)`.
    NoiseGaussian,
    /// `r_i ~ Laplace(loc, scale)`.
    NoiseLaplace,
}

impl Curiosity {
    /// True for the variants with a trained curiosity network (ICM, ICM-pixels, RND).
    pub fn has_model(self) -> bool {
        matches!(self, Curiosity::Icm | Curiosity::Pixels | Curiosity::Rnd)
    }

    /// True for the random-noise baselines.
    pub fn is_noise(self) -> bool {
        matches!(
            self,
            Curiosity::NoiseUniform | Curiosity::NoiseGaussian | Curiosity::NoiseLaplace
        )
    }
}

impl std::fmt::Display for Curiosity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Curiosity::Icm => "icm",
            Curiosity::Pixels => "pixels",
            Curiosity::Rnd => "rnd",
            Curiosity::None => "none",
            Curiosity::NoiseUniform => "noise-uniform",
            Curiosity::NoiseGaussian => "noise-gaussian",
            Curiosity::NoiseLaplace => "noise-laplace",
        })
    }
}

/// The update rule.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    /// Synchronous A2C: one gradient step per rollout (the paper's A3C, made synchronous).
    A2c,
    /// PPO: `epochs` passes over each rollout in `minibatches` minibatches of whole env
    /// sequences, clipped surrogate (large-scale-curiosity, CleanRL).
    Ppo,
}

impl std::fmt::Display for Algo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Algo::A2c => "a2c",
            Algo::Ppo => "ppo",
        })
    }
}

/// What a PPO minibatch is made of.
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Eq,
    clap::ValueEnum,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum MinibatchBy {
    /// Whole env sequences with their start states: any policy, and the only choice for the
    /// LSTM, which replays each sequence from its start.
    #[default]
    Envs,
    /// Single transitions drawn from the whole rollout, as CleanRL does: a feed-forward policy
    /// only. Each minibatch then mixes every env's steps instead of a few envs' runs of
    /// consecutive (correlated) ones. The curiosity network, which predicts each step from the
    /// next frame, trains apart on minibatches of env sequences (`icm_minibatches`, or as many as
    /// `minibatches` when that is 0).
    Transitions,
}

impl std::fmt::Display for MinibatchBy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            MinibatchBy::Envs => "envs",
            MinibatchBy::Transitions => "transitions",
        })
    }
}

/// Envs per PPO minibatch once a batch is larger than `minibatches` of them (see
/// [`LearnerConfig::minibatches_for`]): 8 envs × T 128 = 1,024 transitions per optimiser step.
pub const ENVS_PER_MINIBATCH: usize = 8;

/// A named set of defaults.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The reference code (noreward-rl): lr 1e-4, ICM loss ×10, policy loss unscaled.
    Reference,
    /// The paper's text: lr 1e-3, policy term weighted by λ = 0.1, ICM loss unscaled.
    Paper,
    /// The recommended recipe: PPO, intrinsic rewards divided by the running std of their
    /// discounted sum, a non-episodic intrinsic return on its own value head, feed-forward
    /// policy, rollouts of 128 steps (see [`LearnerConfig::preset`]).
    Fast,
    /// `fast` for sparse rewards: the curiosity network trains apart from the policy, 64
    /// minibatches × 4 epochs per rollout (`icm_minibatches`, `icm_epochs`), the extrinsic return
    /// discounted by 0.999, and the intrinsic advantage weighted 0.03 instead of 0.1. The recipe
    /// that solved maze sparse at 64 envs in two seeds of three (docs/results.md); its update
    /// costs about twice `fast`'s.
    Explore,
    /// `explore` with self-imitation of the policy's own good returns: `sil_coef` 1, returns
    /// discounted by `sil_gamma` 0.99, draws prioritised by `(R − V)₊^0.6` (`sil_alpha`). The
    /// recipe that solved maze sparse within 90 minutes alone in two seeds of three where
    /// `explore` had solved one (twenty-fifth sitting), and very sparse in three of three
    /// (twenty-sixth; docs/results.md). Feed-forward only, like every self-imitation run.
    #[serde(rename = "explore-sil")]
    ExploreSil,
}

impl Preset {
    /// Steps per env between updates that the preset is tuned for (`--rollout`'s default):
    /// 20 for `reference` and `paper` (the reference code's), 128 for `fast` and `explore`.
    pub fn rollout(self) -> usize {
        match self {
            Preset::Reference | Preset::Paper => 20,
            Preset::Fast | Preset::Explore | Preset::ExploreSil => 128,
        }
    }

    /// The preset `gpucur train` uses when `--preset` is not given: `explore-sil` on the maze's
    /// `sparse` and `very-sparse` tasks, `fast` on everything else. Each is the one measured to
    /// solve its task on the CPU (docs/results.md): `fast` solved dense in 3 of 3 seeds within
    /// 30 minutes but collapses on sparse; `explore` collapsed on dense (seed 0: 0.035 after 30
    /// minutes) and solved sparse within 90 minutes alone in 1 seed of 3, `explore-sil` in 2 of
    /// 3, and very sparse as well.
    pub fn recommended(env: &EnvConfig) -> Preset {
        match (env.kind, env.task.as_str()) {
            (EnvKind::Maze, "sparse" | "very-sparse") => Preset::ExploreSil,
            _ => Preset::Fast,
        }
    }
}

impl std::fmt::Display for Preset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Preset::Reference => "reference",
            Preset::Paper => "paper",
            Preset::Fast => "fast",
            Preset::Explore => "explore",
            Preset::ExploreSil => "explore-sil",
        })
    }
}

/// Every setting of the learner. Defaults (in brackets) are the `reference` preset for the maze.
///
/// The loss the optimiser minimises, per update over a rollout of `T × N` transitions (means
/// over the `T × N` transitions; ICM means over the transitions that stay inside an episode):
///
/// ```text
/// total = loss_scale · ( policy_weight · (L_pi + value_coef · L_v − entropy_coef · H)
///                      + icm_scale · ((1 − β) · L_I + β · L_F) )
/// L_pi = −mean(log π(a_t) · A_t)     L_v = ½ mean (R_t − V_t)²     H = mean entropy
/// L_I  = mean cross-entropy of the inverse model     L_F = ½ mean Σ_features (φ̂ − φ)²
/// ```
///
/// (ICM-pixels: `icm_scale · L_F` with `L_F` the per-pixel mean; no curiosity network: no ICM
/// term.) The reference code's `loss × 20` ("batch size 20") is `loss_scale`. With `algo = ppo`
/// `L_pi` is the clipped surrogate and every mean is over one minibatch (see
/// [`crate::algo::ppo`]).
///
/// Rewards (see [`crate::algo::rewards`]): `r̃_i = r_i / std(discounted r_i)` with
/// `int_reward_norm`, else `r_i`. With one value head (`int_episodic`, the default) the return is
/// of `clip(ext_coef · r_e + int_coef · r̃_i)`; with two (`int_episodic = false`) each reward has
/// its own return and value head, `r_e` is clipped alone, the intrinsic return ignores episode
/// ends and is discounted by `gamma_int`, and `A = ext_coef · A_e + int_coef · A_i`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnerConfig {
    /// Policy network: `lstm` or `ff` [lstm].
    pub policy: PolicyKind,
    /// Intrinsic reward source [icm].
    pub curiosity: Curiosity,
    /// Location of the noise rewards (mean / centre) [0].
    pub noise_loc: f32,
    /// Scale of the noise rewards (uniform half-width, Gaussian std, Laplace scale) [0.01].
    pub noise_scale: f32,
    /// Adam learning rate [1e-4; paper 1e-3].
    pub lr: f64,
    /// Adam β1 [0.9].
    pub adam_beta1: f64,
    /// Adam β2 [0.999].
    pub adam_beta2: f64,
    /// Adam ε, added to `sqrt(v)` as in TensorFlow's Adam [1e-8].
    pub adam_eps: f64,
    /// Discount γ [0.99].
    pub gamma: f32,
    /// GAE λ [1.0].
    pub gae_lambda: f32,
    /// Entropy bonus coefficient [0.01 maze, 0.0005 platformer].
    pub entropy_coef: f32,
    /// Weight of the value loss `½ (R − V)²` [0.5, as the reference code's `0.5 · vf_loss`].
    pub value_coef: f32,
    /// Weight λ of the whole policy term [1.0; paper 0.1].
    pub policy_weight: f32,
    /// Weight s of the ICM term [10; paper 1]. ICM-pixels presets use 40 (the reference
    /// code's "30-50" for its state predictor).
    pub icm_scale: f32,
    /// β: forward-loss share of the ICM loss, `(1 − β) L_I + β L_F` [0.2].
    pub beta: f32,
    /// η: intrinsic reward = η · L_F of the transition [0.01 maze, 0.2 platformer; ICM-pixels
    /// 0.5].
    pub eta: f32,
    /// Overall loss multiplier (the reference code's ×20) [20].
    pub loss_scale: f32,
    /// Global gradient-norm clip, separately for the policy and the ICM; 0 turns it off [40].
    pub grad_clip: f32,
    /// Clip `r_e + r_i` to `[−c, c]`; `null` turns it off [1.0].
    pub reward_clip: Option<f32>,
    /// L_F trains the ICM encoder too (the reference code: yes) [true].
    pub forward_trains_encoder: bool,
    /// Bootstrap from `V(final observation)` at time-limit truncations, which needs
    /// [`crate::learner::Rollout::final_values`]. `false` treats every episode end as terminal,
    /// as the reference code does [false].
    pub bootstrap_truncated: bool,
    /// Layer sizes [the paper's].
    pub model: ModelConfig,
    /// Update rule: `a2c` or `ppo` [a2c; fast: ppo].
    pub algo: Algo,
    /// PPO: passes over each rollout [4].
    pub epochs: usize,
    /// PPO: minibatches per epoch, each a set of whole env sequences (with their LSTM start
    /// states) or of single transitions (`minibatch_by`), at most the number of envs [4].
    pub minibatches: usize,
    /// PPO: what a minibatch is made of, whole env sequences or single transitions (feed-forward
    /// policy only) [envs].
    pub minibatch_by: MinibatchBy,
    /// PPO: the curiosity network trains in the first `icm_epochs` epochs only; 0: in all of
    /// them. The reference code's ICM takes one gradient step per transition, as 1 does here,
    /// and each epoch it skips saves about a tenth of the update's time [0; fast: 1].
    pub icm_epochs: usize,
    /// PPO: 0 trains the curiosity network on the policy's minibatches (one Adam step each);
    /// K > 0 trains it apart, each of its epochs in K minibatches of whole env sequences (at
    /// most the envs), so it takes K Adam steps per epoch whatever the batch [0].
    pub icm_minibatches: usize,
    /// PPO: clip ε of the probability ratio [0.2; fast: 0.1].
    pub clip_coef: f32,
    /// PPO: clip the value loss around the rollout's values with the same ε [false].
    pub clip_vloss: bool,
    /// PPO: standardise the advantages within each minibatch [false; fast: true].
    pub norm_adv: bool,
    /// Anneal the learning rate linearly to 0 over the run's updates [false].
    pub anneal_lr: bool,
    /// Divide intrinsic rewards by the running std of their discounted sum (RND,
    /// large-scale-curiosity) [false; fast: true].
    pub int_reward_norm: bool,
    /// The normaliser's memory in transitions: its moments weigh at most this many values, so
    /// the first rewards of untrained networks fade; 0: every value ever seen (RND's
    /// `RunningMeanStd`) [0; fast: 100000].
    pub int_norm_window: u64,
    /// Weight of the extrinsic reward (one head) or advantage (two heads) [1; fast: 2].
    pub ext_coef: f32,
    /// Weight of the intrinsic reward (one head) or advantage (two heads) [1; fast: 0.1].
    pub int_coef: f32,
    /// The intrinsic return stops at episode ends, and shares the extrinsic value head. `false`:
    /// a second value head for a non-episodic intrinsic return [true; fast: false].
    pub int_episodic: bool,
    /// Discount of the intrinsic return (and of its normaliser's running sum) when it is
    /// non-episodic [0.99].
    pub gamma_int: f32,
    /// The episodic novelty bonus ([`crate::algo::episodic`]) over the ICM's features or RND's
    /// target features: `off`, `only` (`r_i` is the bonus) or `product` (`r_i` is the curiosity
    /// reward times the bonus); PPO with `curiosity = icm` or `rnd` only [off].
    pub episodic: crate::algo::episodic::Episodic,
    /// Neighbours the episodic bonus counts [10].
    pub episodic_k: usize,
    /// The episodic bonus looks for neighbours among the views of at least this many steps
    /// ago (0: all of the episode, as NGU) [0].
    pub episodic_recent: usize,
    /// Kernel ε of the episodic bonus: larger values count farther neighbours, so near and far
    /// views differ more in bonus [1e-4, NGU's].
    pub episodic_eps: f32,
    /// Subtract from each intrinsic reward the rollout's mean intrinsic reward of the same
    /// action (over the transitions inside an episode; after the episodic bonus, before the
    /// normaliser), so that no action pays more than another on average and only the states it
    /// leads to count ([`crate::algo::rewards::action_centred`]) [false].
    pub int_action_baseline: bool,
    /// Weight of the self-imitation loss ([`crate::algo::sil`]): the transitions of episodes
    /// that reached an extrinsic reward, replayed after each update with
    /// `−log π(a|s) · (R − V)₊`; 0 turns it off (feed-forward policy only) [0].
    pub sil_coef: f32,
    /// Weight of self-imitation's value term `½ (R − V)₊²` within it [0.01, the paper's].
    pub sil_value_coef: f32,
    /// Self-imitation Adam steps after each update [4, the paper's].
    pub sil_batches: usize,
    /// Transitions per self-imitation step [512, the paper's].
    pub sil_batch: usize,
    /// Exponent α of self-imitation's prioritised draws: a buffered transition is drawn with
    /// probability `∝ p^α`, `p` its `(R − V)₊` when last drawn (new ones: the largest so far);
    /// 0 draws uniformly [0; the paper's: 0.6].
    pub sil_alpha: f32,
    /// Exponent β of the importance weights `(N · P(i))^−β` of prioritised draws (unused with
    /// `sil_alpha` 0) [0.1, the paper's].
    pub sil_beta: f32,
    /// Discount of self-imitation's returns; `null`: the run's `gamma`. Below `gamma` it
    /// weighs the steps near a success more than the start of a long, wandering episode
    /// [null; the paper's: 0.99].
    pub sil_gamma: Option<f32>,
    /// Transitions the self-imitation buffer holds, oldest dropped first (7 KB each in host
    /// memory and in checkpoints) [25000].
    pub sil_capacity: usize,
    /// Frames per convolution call in the encoders; 0: all at once [0].
    pub encoder_chunk: usize,
    /// Envs per forward/backward pass of an update (gradients are accumulated, the result is
    /// the same up to float rounding); 0: automatic, `⌈1280 / T⌉` (64 at T = 20) on the CPU
    /// backend ([`crate::learner::cpu_update_env_chunk`]) and the whole batch on a GPU [0].
    pub update_env_chunk: usize,
}

impl Default for LearnerConfig {
    fn default() -> Self {
        LearnerConfig::preset(Preset::Reference, EnvKind::Maze)
    }
}

/// The widest layer a config may ask for (channels, hidden units). A sanity bound: a config
/// read from a damaged file cannot ask for terabytes of weights.
pub const MAX_MODEL_WIDTH: usize = 8192;

impl LearnerConfig {
    /// The preset's values for `env` (ICM curiosity, LSTM policy).
    pub fn preset(preset: Preset, env: EnvKind) -> LearnerConfig {
        let (eta, entropy) = match env {
            EnvKind::Maze => (0.01, 0.01),
            EnvKind::Platformer => (0.2, 0.0005),
        };
        let (lr, policy_weight, icm_scale) = match preset {
            Preset::Reference => (1e-4, 1.0, 10.0),
            Preset::Paper => (1e-3, 0.1, 1.0),
            Preset::Fast | Preset::Explore | Preset::ExploreSil => (3e-4, 1.0, 1.0),
        };
        let base = LearnerConfig {
            policy: PolicyKind::Lstm,
            curiosity: Curiosity::Icm,
            noise_loc: 0.0,
            noise_scale: 0.01,
            lr,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            gamma: 0.99,
            gae_lambda: 1.0,
            entropy_coef: entropy,
            value_coef: 0.5,
            policy_weight,
            icm_scale,
            beta: 0.2,
            eta,
            loss_scale: 20.0,
            grad_clip: 40.0,
            reward_clip: Some(1.0),
            forward_trains_encoder: true,
            bootstrap_truncated: false,
            model: ModelConfig::default(),
            encoder_chunk: 0,
            update_env_chunk: 0,
            algo: Algo::A2c,
            epochs: 4,
            minibatches: 4,
            minibatch_by: MinibatchBy::Envs,
            icm_epochs: 0,
            icm_minibatches: 0,
            clip_coef: 0.2,
            clip_vloss: false,
            norm_adv: false,
            anneal_lr: false,
            int_reward_norm: false,
            int_norm_window: 0,
            ext_coef: 1.0,
            int_coef: 1.0,
            int_episodic: true,
            gamma_int: 0.99,
            episodic: crate::algo::episodic::Episodic::Off,
            episodic_k: 10,
            episodic_recent: 0,
            episodic_eps: crate::algo::episodic::KERNEL_EPS,
            int_action_baseline: false,
            sil_coef: 0.0,
            sil_value_coef: 0.01,
            sil_batches: 4,
            sil_batch: 512,
            sil_alpha: 0.0,
            sil_beta: 0.1,
            sil_gamma: None,
            sil_capacity: 25_000,
        };
        let fast = LearnerConfig {
            policy: PolicyKind::Ff,
            algo: Algo::Ppo,
            clip_coef: 0.1,
            norm_adv: true,
            int_reward_norm: true,
            int_norm_window: 100_000,
            icm_epochs: 1,
            ext_coef: 2.0,
            // At 1 the normalised bonus drove the policy onto turning in place (maze dense,
            // seed 0: 84% turns at 115k steps, success below random); at 0.1 it explores
            // more rooms than the random policy and finds the goal more often.
            int_coef: 0.1,
            int_episodic: false,
            loss_scale: 1.0,
            grad_clip: 0.5,
            gae_lambda: 0.95,
            ..base.clone()
        };
        // Maze sparse, 64 envs, seed 0 of the seventh sitting: with the ICM on the policy's
        // 8 minibatches (one Adam step per 1,024 transitions) its error tracked the policy's
        // own turning and the policy stayed in the spawn room; 256 steps per rollout kept it
        // exploring. γ 0.999 keeps the goal's +2 worth following from several hundred steps
        // away, and with the intrinsic weight at 0.1 the policy left the goal again once
        // found (docs/results.md, seventh and eighth sittings).
        let explore = LearnerConfig {
            icm_minibatches: 64,
            icm_epochs: 4,
            gamma: 0.999,
            int_coef: 0.03,
            ..fast.clone()
        };
        match preset {
            Preset::Reference | Preset::Paper => base,
            Preset::Fast => fast,
            Preset::Explore => explore,
            // Maze sparse, 64 envs, alone for up to 90 minutes (twenty-second to twenty-fifth
            // sittings): with uniform draws from the buffer one seed of three solved; drawn in
            // proportion to (R − V)₊^0.6 two did. Its returns are discounted by 0.99: at the
            // run's 0.999 nearly every step of a long wandering success had R > V, and the
            // policy was pulled towards the random walk that found the goal (seed 0, entropy
            // up from 0.90 to 1.14, no climb in 33 minutes).
            Preset::ExploreSil => LearnerConfig {
                sil_coef: 1.0,
                sil_gamma: Some(0.99),
                sil_alpha: 0.6,
                ..explore
            },
        }
    }

    /// The preset for `env` with `curiosity`; ICM-pixels gets its own η and scale (the
    /// reference code's state predictor: η 0.5, scale 30-50, here 40 for `reference` and 4 for
    /// `paper`).
    pub fn preset_with(preset: Preset, env: EnvKind, curiosity: Curiosity) -> LearnerConfig {
        let mut cfg = LearnerConfig::preset(preset, env);
        cfg.curiosity = curiosity;
        if curiosity == Curiosity::Pixels {
            cfg.eta = 0.5;
            cfg.icm_scale = match preset {
                Preset::Reference => 40.0,
                Preset::Paper => 4.0,
                // PPO: the ICM-pixels model has its own Adam, so only the clip sees the scale.
                Preset::Fast | Preset::Explore | Preset::ExploreSil => 1.0,
            };
        }
        cfg
    }

    /// Check every value; the message names the field and the value.
    pub fn validate(&self) -> Result<()> {
        fn bad(msg: String) -> Result<()> {
            Err(Error::config(msg))
        }
        fn finite(name: &str, v: f64) -> Result<()> {
            if v.is_finite() {
                Ok(())
            } else {
                bad(format!("{name} must be a finite number, got {v}"))
            }
        }
        let f = [
            ("noise_loc", self.noise_loc as f64),
            ("noise_scale", self.noise_scale as f64),
            ("lr", self.lr),
            ("adam_beta1", self.adam_beta1),
            ("adam_beta2", self.adam_beta2),
            ("adam_eps", self.adam_eps),
            ("gamma", self.gamma as f64),
            ("gae_lambda", self.gae_lambda as f64),
            ("entropy_coef", self.entropy_coef as f64),
            ("value_coef", self.value_coef as f64),
            ("policy_weight", self.policy_weight as f64),
            ("icm_scale", self.icm_scale as f64),
            ("beta", self.beta as f64),
            ("eta", self.eta as f64),
            ("loss_scale", self.loss_scale as f64),
            ("grad_clip", self.grad_clip as f64),
            ("clip_coef", self.clip_coef as f64),
            ("ext_coef", self.ext_coef as f64),
            ("int_coef", self.int_coef as f64),
            ("gamma_int", self.gamma_int as f64),
            ("sil_coef", self.sil_coef as f64),
            ("sil_value_coef", self.sil_value_coef as f64),
            ("sil_alpha", self.sil_alpha as f64),
            ("sil_beta", self.sil_beta as f64),
        ];
        for (name, v) in f {
            finite(name, v)?;
        }
        if self.lr <= 0.0 {
            return bad(format!("lr (learning rate) must be > 0, got {}", self.lr));
        }
        for (name, v) in [
            ("adam_beta1", self.adam_beta1),
            ("adam_beta2", self.adam_beta2),
        ] {
            if !(0.0..1.0).contains(&v) {
                return bad(format!("{name} must be in [0, 1), got {v}"));
            }
        }
        if self.adam_eps <= 0.0 {
            return bad(format!("adam_eps must be > 0, got {}", self.adam_eps));
        }
        for (name, v) in [
            ("gamma", self.gamma),
            ("gae_lambda", self.gae_lambda),
            ("beta", self.beta),
            ("gamma_int", self.gamma_int),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(format!("{name} must be in [0, 1], got {v}"));
            }
        }
        for (name, v) in [
            ("entropy_coef", self.entropy_coef),
            ("value_coef", self.value_coef),
            ("policy_weight", self.policy_weight),
            ("icm_scale", self.icm_scale),
            ("eta", self.eta),
            ("grad_clip", self.grad_clip),
            ("ext_coef", self.ext_coef),
            ("int_coef", self.int_coef),
            ("sil_coef", self.sil_coef),
            ("sil_value_coef", self.sil_value_coef),
            ("sil_alpha", self.sil_alpha),
            ("sil_beta", self.sil_beta),
        ] {
            if v < 0.0 {
                return bad(format!("{name} must be >= 0, got {v}"));
            }
        }
        if self.loss_scale <= 0.0 {
            return bad(format!("loss_scale must be > 0, got {}", self.loss_scale));
        }
        if self.curiosity.is_noise() && self.noise_scale < 0.0 {
            return bad(format!(
                "noise_scale must be >= 0, got {}",
                self.noise_scale
            ));
        }
        if let Some(c) = self.reward_clip
            && !(c.is_finite() && c > 0.0)
        {
            return bad(format!(
                "reward_clip must be a positive number (or null for no clipping), got {c}"
            ));
        }
        if self.algo == Algo::Ppo {
            if self.epochs == 0 {
                return bad("epochs must be at least 1 for ppo, got 0".into());
            }
            if self.minibatches == 0 {
                return bad("minibatches must be at least 1 for ppo, got 0".into());
            }
            if !(self.clip_coef > 0.0) {
                return bad(format!(
                    "clip_coef must be > 0 for ppo, got {}",
                    self.clip_coef
                ));
            }
            if self.minibatch_by == MinibatchBy::Transitions && self.policy != PolicyKind::Ff {
                return bad(format!(
                    "--minibatch-by transitions needs --policy ff (policy is {}): the LSTM \
                     replays whole env sequences from their start states",
                    self.policy
                ));
            }
        } else if self.icm_minibatches > 0 {
            return bad(format!(
                "icm_minibatches applies to ppo only (algo is {}): A2C takes one step of \
                 every network per rollout",
                self.algo
            ));
        } else if self.norm_adv || self.clip_vloss {
            return bad(format!(
                "{} applies to ppo only (algo is {}): per-minibatch advantages and the \
                 clipped value loss have no meaning for one A2C step",
                if self.norm_adv {
                    "norm_adv"
                } else {
                    "clip_vloss"
                },
                self.algo
            ));
        } else if self.minibatch_by == MinibatchBy::Transitions {
            return bad(format!(
                "--minibatch-by transitions applies to ppo only (algo is {}): A2C takes one \
                 step over the whole rollout",
                self.algo
            ));
        }
        if self.episodic != crate::algo::episodic::Episodic::Off {
            if self.algo != Algo::Ppo || !matches!(self.curiosity, Curiosity::Icm | Curiosity::Rnd)
            {
                return bad(format!(
                    "episodic {} needs algo ppo and curiosity icm or rnd (its embedding is the \
                     ICM's features or RND's target features, computed once per rollout), got \
                     algo {} and curiosity {}",
                    self.episodic, self.algo, self.curiosity
                ));
            }
            if self.episodic_recent >= crate::algo::episodic::CAPACITY {
                return bad(format!(
                    "episodic_recent must be below the memory's {} entries, got {}",
                    crate::algo::episodic::CAPACITY,
                    self.episodic_recent
                ));
            }
            if !(self.episodic_eps.is_finite() && self.episodic_eps > 0.0) {
                return bad(format!(
                    "episodic_eps must be a positive number, got {}",
                    self.episodic_eps
                ));
            }
            if self.episodic_k == 0 || self.episodic_k > 1024 {
                return bad(format!(
                    "episodic_k must be in 1..=1024, got {}",
                    self.episodic_k
                ));
            }
        }
        if self.sil_coef > 0.0 {
            if self.policy != PolicyKind::Ff {
                return bad(format!(
                    "sil_coef {} needs policy ff (self-imitation replays single transitions, \
                     without the LSTM state they were taken in), got policy {}; use --policy ff, \
                     or a preset without self-imitation (--preset explore)",
                    self.sil_coef, self.policy
                ));
            }
            if let Some(g) = self.sil_gamma
                && !(0.0..=1.0).contains(&g)
            {
                return bad(format!("sil_gamma must be in [0, 1], got {g}"));
            }
            if self.sil_batch == 0 || self.sil_batch > 65_536 {
                return bad(format!(
                    "sil_batch must be in 1..=65536, got {}",
                    self.sil_batch
                ));
            }
            if self.sil_capacity == 0 || self.sil_capacity > 1_000_000 {
                return bad(format!(
                    "sil_capacity must be in 1..=1000000 transitions (7 KB each), got {}",
                    self.sil_capacity
                ));
            }
        }
        if self.int_action_baseline && (self.algo != Algo::Ppo || self.curiosity == Curiosity::None)
        {
            return bad(format!(
                "int_action_baseline needs algo ppo and an intrinsic reward (curiosity other \
                 than none), got algo {} and curiosity {}",
                self.algo, self.curiosity
            ));
        }
        let m = &self.model;
        for (name, v) in [
            ("model.channels", m.channels),
            ("model.lstm_hidden", m.lstm_hidden),
            ("model.ff_hidden", m.ff_hidden),
            ("model.icm_hidden", m.icm_hidden),
        ] {
            if v == 0 {
                return bad(format!("{name} must be at least 1, got 0"));
            }
            if v > MAX_MODEL_WIDTH {
                return bad(format!(
                    "{name} must be at most {MAX_MODEL_WIDTH}, got {v} (a corrupt config?)"
                ));
            }
        }
        Ok(())
    }

    /// The episodic bonus's settings.
    pub fn episodic_params(&self) -> crate::algo::episodic::EpisodicParams {
        crate::algo::episodic::EpisodicParams {
            k: self.episodic_k,
            recent: self.episodic_recent,
            eps: self.episodic_eps,
        }
    }

    /// PPO: minibatches of env sequences per epoch in which the curiosity network trains apart
    /// from the policy: `icm_minibatches`, or with transition minibatches and
    /// `icm_minibatches` 0, `minibatches`; 0 when it trains on the policy's minibatches.
    pub fn curiosity_minibatches(&self) -> usize {
        match (self.icm_minibatches, self.minibatch_by) {
            (0, MinibatchBy::Transitions) => self.minibatches,
            (k, _) => k,
        }
    }

    /// PPO epochs in which the curiosity network trains: `icm_epochs`, or every epoch when it
    /// is 0, and never more than `epochs`.
    pub fn curiosity_epochs(&self) -> usize {
        match self.icm_epochs {
            0 => self.epochs,
            k => k.min(self.epochs),
        }
    }

    /// PPO's minibatches per epoch for a batch of `num_envs` envs: at least the configured
    /// `minibatches`, one per [`ENVS_PER_MINIBATCH`] envs beyond that (optimiser steps grow with
    /// the batch instead of one step covering 4096 envs), and at most one per env.
    pub fn minibatches_for(&self, num_envs: usize) -> usize {
        self.minibatches
            .max(num_envs / ENVS_PER_MINIBATCH)
            .min(num_envs)
            .max(1)
    }

    /// Check the number of actions an env offers.
    pub fn validate_actions(num_actions: usize) -> Result<()> {
        if num_actions == 0 {
            return Err(Error::config(format!(
                "the number of actions must be at least 1, got 0"
            )));
        }
        if num_actions > 1024 {
            return Err(Error::config(format!(
                "the number of actions must be at most 1024, got {num_actions}"
            )));
        }
        Ok(())
    }

    /// Read a config from JSON (e.g. a run's `config.json` section); unknown fields are errors.
    pub fn from_json(text: &str, path: &std::path::Path) -> Result<LearnerConfig> {
        let cfg: LearnerConfig = serde_json::from_str(text).map_err(|source| Error::Json {
            path: path.to_path_buf(),
            source,
        })?;
        cfg.validate()?;
        Ok(cfg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate() {
        for p in [
            Preset::Reference,
            Preset::Paper,
            Preset::Fast,
            Preset::Explore,
            Preset::ExploreSil,
        ] {
            for e in [EnvKind::Maze, EnvKind::Platformer] {
                for c in [
                    Curiosity::Icm,
                    Curiosity::Pixels,
                    Curiosity::None,
                    Curiosity::NoiseUniform,
                    Curiosity::NoiseGaussian,
                    Curiosity::NoiseLaplace,
                ] {
                    LearnerConfig::preset_with(p, e, c).validate().unwrap();
                }
            }
        }
    }

    #[test]
    fn recommended_preset_is_explore_sil_on_sparse_maze_tasks_only() {
        let env = |kind, task: &str| EnvConfig {
            kind,
            task: task.into(),
            ..EnvConfig::default()
        };
        let got: Vec<Preset> = [
            env(EnvKind::Maze, "dense"),
            env(EnvKind::Maze, "sparse"),
            env(EnvKind::Maze, "very-sparse"),
            env(EnvKind::Platformer, "sparse"),
        ]
        .iter()
        .map(Preset::recommended)
        .collect();
        assert_eq!(
            got,
            vec![
                Preset::Fast,
                Preset::ExploreSil,
                Preset::ExploreSil,
                Preset::Fast
            ]
        );
    }

    #[test]
    fn minibatches_follow_the_batch() {
        let c = LearnerConfig::preset(Preset::Fast, EnvKind::Maze);
        let got: Vec<usize> = [1, 2, 16, 32, 64, 256, 4096]
            .iter()
            .map(|&n| c.minibatches_for(n))
            .collect();
        assert_eq!(got, vec![1, 2, 4, 4, 8, 32, 512]);
    }

    #[test]
    fn explore_is_fast_with_four_fields_changed() {
        for e in [EnvKind::Maze, EnvKind::Platformer] {
            let x = LearnerConfig::preset(Preset::Explore, e);
            let want = LearnerConfig {
                icm_minibatches: 64,
                icm_epochs: 4,
                gamma: 0.999,
                int_coef: 0.03,
                ..LearnerConfig::preset(Preset::Fast, e)
            };
            assert_eq!(x, want);
        }
        assert_eq!(Preset::Explore.rollout(), Preset::Fast.rollout());
    }

    #[test]
    fn explore_sil_is_explore_with_three_fields_changed() {
        for e in [EnvKind::Maze, EnvKind::Platformer] {
            let x = LearnerConfig::preset(Preset::ExploreSil, e);
            let want = LearnerConfig {
                sil_coef: 1.0,
                sil_gamma: Some(0.99),
                sil_alpha: 0.6,
                ..LearnerConfig::preset(Preset::Explore, e)
            };
            assert_eq!(x, want);
        }
        assert_eq!(Preset::ExploreSil.rollout(), Preset::Fast.rollout());
        assert_eq!(Preset::ExploreSil.to_string(), "explore-sil");
        let json = serde_json::to_string(&Preset::ExploreSil).unwrap();
        assert_eq!(json, "\"explore-sil\"");
        assert_eq!(
            serde_json::from_str::<Preset>(&json).unwrap(),
            Preset::ExploreSil
        );
    }
}
