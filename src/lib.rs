//! # gpucur
//!
//! Curiosity-driven reinforcement learning (the Intrinsic Curiosity Module of Pathak et al.,
//! 2017) with thousands of game instances stepping inside WGSL compute shaders, and a CPU path
//! (the Rust twin of every shader plus burn's Flex backend) that gives the same bits.
//!
//! The data's path:
//!
//! ```text
//! env state buffers → step + render shaders (shaders/) → observation buffer
//!   → policy forward (model/) → sampled actions → env step … rollout [T, N]
//!   → ICM + A2C losses (algo/) → optimizer
//! ```
//!
//! - [`gpu`]: the one wgpu device/queue, shared with burn.
//! - [`env`]: the batched env trait and the envs (`maze`, `platformer`), each a WGSL shader
//!   with a line-for-line CPU twin.
//! - [`model`]: the networks (encoder, actor-critic, ICM, ICM-pixels) in burn.
//! - [`algo`]: returns, losses, presets, noise rewards, Adam with global-norm clipping.
//! - [`learner`]: the [`learner::Learner`] the training loop drives (`act`, `update`,
//!   checkpoints).
//! - [`bench`]: the measurements behind `gpucur bench`.
//! - [`experiment`]: the paper's experiments as plans of runs, and their summaries.
//! - [`viz`]: `gpucur coverage` and `gpucur video` (pictures of what a policy does).
//! - [`report`]: learning curves of run directories (`gpucur plot`).
//! - [`provenance`]: the commit and host recorded beside every run and benchmark.

pub mod algo;
pub mod bench;
pub mod env;
pub mod error;
pub mod eval;
pub mod experiment;
pub mod gpu;
pub mod interop;
pub mod learner;
pub mod model;
pub mod provenance;
pub mod report;
pub mod train;
pub mod viz;

pub use error::{Error, Result};

/// The crate version, recorded in every run's `config.json`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
