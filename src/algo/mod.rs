//! The learning rules: configuration and presets ([`config`]); the two update rules, each in
//! its own file ([`a2c`], [`ppo`]); the reward and advantage pass they share ([`rewards`]:
//! intrinsic rewards, their normaliser [`reward_norm`], returns and advantages [`returns`]);
//! the episodic novelty bonus ([`episodic`]); self-imitation of successful episodes ([`sil`]); loss terms ([`losses`]); random-noise rewards
//! ([`noise`]); and the optimiser with per-module global-norm clipping ([`adam`]).

pub mod a2c;
pub mod adam;
pub mod config;
pub mod episodic;
pub mod losses;
pub mod noise;
pub mod ppo;
pub mod returns;
pub mod reward_norm;
pub mod rewards;
pub mod sil;

pub use config::{Algo, Curiosity, LearnerConfig, MinibatchBy, Preset};
