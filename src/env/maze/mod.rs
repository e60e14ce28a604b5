//! The maze env (placeholder until the maze lands: every call says so).

use crate::env::{EnvConfig, VecEnv};
use crate::gpu::Backend;
use crate::{Error, Result};

/// Build the maze env.
pub fn make(_cfg: &EnvConfig, _backend: &Backend, _n: usize) -> Result<Box<dyn VecEnv>> {
    Err(Error::config("the maze env is not built yet"))
}

/// Render an episode.
pub fn render_episode(
    _cfg: &EnvConfig,
    _backend: &Backend,
    _seed: u32,
    _steps: usize,
    _out: &std::path::Path,
) -> Result<()> {
    Err(Error::config("the maze env is not built yet"))
}
