//! The learning rules: configuration and presets ([`config`]), returns and advantages
//! ([`returns`]), A2C and ICM losses ([`losses`]), random-noise rewards ([`noise`]), and the
//! optimiser with per-module global-norm clipping ([`adam`]).

pub mod adam;
pub mod config;
pub mod losses;
pub mod noise;
pub mod returns;

pub use config::{Curiosity, LearnerConfig, Preset};
