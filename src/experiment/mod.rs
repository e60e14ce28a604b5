//! `gpucur experiment NAME`: each experiment of the paper as one command that trains every arm
//! and seed, evaluates them and writes the summary.
//!
//! - [`registry`]: the experiments, their arms (train flags), default budgets and the paper's
//!   figures beside which the results go.
//! - [`plan`]: an experiment, seeds and budget laid out as runs (one run directory per arm ×
//!   seed under `--out`) with the command each needs now: train, resume, evaluate, or nothing.
//! - [`summary`]: the evaluations and training curves of finished runs gathered into
//!   `summary.json` and `summary.md`.
//!
//! Running the commands (child `gpucur train` / `gpucur eval` processes, `--jobs` at a time) is
//! the binary's: the library only says what to run and reads what the runs wrote.

pub mod plan;
pub mod registry;
pub mod summary;

pub use plan::{Plan, PlannedRun, Step};
pub use registry::{Arm, Experiment, experiment, experiments};
