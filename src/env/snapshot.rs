//! Env checkpoints: everything a batch needs to continue exactly where it was, in one format
//! shared by every env and both paths (a CPU batch's snapshot loads on the device and back,
//! since both hold the same bytes).

use std::path::Path;

use crate::env::{EnvKind, EpisodeSummary, OBS_BYTES};
use crate::error::{Error, Result};
use crate::train::run_dir::Container;

/// The arrays of a batch. `params` is the env's params struct (its seed included), `states`
/// its per-env state structs (for the platformer the finished states too), `extra` any other
/// per-env array the env keeps (the maze's views).
#[derive(Debug, Clone, PartialEq)]
pub struct EnvSnapshot {
    /// Which env wrote it.
    pub kind: EnvKind,
    /// The params struct's bytes.
    pub params: Vec<u8>,
    /// Per-env state structs' bytes.
    pub states: Vec<u8>,
    /// Env-specific per-env arrays.
    pub extra: Vec<u8>,
    /// Observations `[env][frame][y][x]`.
    pub obs: Vec<u8>,
    /// Final observations.
    pub final_obs: Vec<u8>,
    /// Rewards of the last step.
    pub rewards: Vec<f32>,
    /// Terminated flags of the last step.
    pub terminated: Vec<u32>,
    /// Truncated flags of the last step.
    pub truncated: Vec<u32>,
    /// Summaries not yet taken.
    pub pending: Vec<EpisodeSummary>,
}

impl EnvSnapshot {
    /// Serialise.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut c = Container::default();
        c.put("kind", self.kind.to_string().into_bytes());
        c.put("params", self.params.clone());
        c.put("states", self.states.clone());
        c.put("extra", self.extra.clone());
        c.put("obs", self.obs.clone());
        c.put("final_obs", self.final_obs.clone());
        c.put("rewards", bytemuck::cast_slice(&self.rewards).to_vec());
        c.put(
            "terminated",
            bytemuck::cast_slice(&self.terminated).to_vec(),
        );
        c.put("truncated", bytemuck::cast_slice(&self.truncated).to_vec());
        c.put("pending", bytemuck::cast_slice(&self.pending).to_vec());
        c.to_bytes()
    }

    /// Parse a snapshot of a `kind` batch of `n` envs whose params must equal `params` except
    /// for the 4-byte seed at `seed_offset`; the sizes of the per-env arrays are checked too
    /// (`state_bytes` and `extra_bytes` per env).
    pub fn from_bytes(
        bytes: &[u8],
        kind: EnvKind,
        n: usize,
        params: &[u8],
        seed_offset: usize,
        state_bytes: usize,
        extra_bytes: usize,
    ) -> Result<EnvSnapshot> {
        let here = Path::new("<env state>");
        let c = Container::from_bytes(bytes, here)?;
        let saved_kind = String::from_utf8_lossy(c.require("kind", here)?).to_string();
        if saved_kind != kind.to_string() {
            return Err(Error::config(format!(
                "the saved env state is a {saved_kind}'s, not a {kind}'s"
            )));
        }
        let saved = c.require("params", here)?;
        let strip = |p: &[u8]| {
            let mut v = p.to_vec();
            if v.len() >= seed_offset + 4 {
                v[seed_offset..seed_offset + 4].fill(0);
            }
            v
        };
        if strip(saved) != strip(params) {
            return Err(Error::config(format!(
                "the saved {kind} state was made with other env settings (map/level, task, repeat, \
                 time limit, rewards or number of envs differ)"
            )));
        }
        let sized = |name: &str, unit: usize| -> Result<&[u8]> {
            let b = c.require(name, here)?;
            if b.len() != n * unit {
                return Err(Error::config(format!(
                    "saved {kind} {name}: {} bytes, expected {} for {n} envs",
                    b.len(),
                    n * unit
                )));
            }
            Ok(b)
        };
        Ok(EnvSnapshot {
            kind,
            params: saved.to_vec(),
            states: sized("states", state_bytes)?.to_vec(),
            extra: sized("extra", extra_bytes)?.to_vec(),
            obs: sized("obs", OBS_BYTES)?.to_vec(),
            final_obs: sized("final_obs", OBS_BYTES)?.to_vec(),
            rewards: bytemuck::pod_collect_to_vec(sized("rewards", 4)?),
            terminated: bytemuck::pod_collect_to_vec(sized("terminated", 4)?),
            truncated: bytemuck::pod_collect_to_vec(sized("truncated", 4)?),
            pending: bytemuck::pod_collect_to_vec(c.require("pending", here)?),
        })
    }
}
