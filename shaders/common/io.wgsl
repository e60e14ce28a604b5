// Per-env IO shared by every env shader. Twins: `EpisodeSummary` in src/env/mod.rs.

const FLAG_SUCCESS: u32 = 1u;
const FLAG_TERMINATED: u32 = 2u;
const FLAG_TRUNCATED: u32 = 4u;

struct EpisodeSummary {
    env: u32,
    episode: u32,
    episode_return: f32,
    length: u32,
    flags: u32,
    visited: u32,
    metric: i32,
    cause: u32,
}
