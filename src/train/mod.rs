//! `gpucur train`: synchronous batched rollouts on the device, ICM + A2C updates, run
//! directories with metrics and atomic checkpoints.

pub mod run_dir;
