//! Rust ↔ WGSL struct layouts shared by every env.

use gpucur::env::EpisodeSummary;

const IO: &str = include_str!("../../shaders/common/io.wgsl");

#[test]
fn episode_summary_matches_io_wgsl() {
    crate::assert_layout!(
        EpisodeSummary,
        IO,
        "EpisodeSummary",
        [
            env,
            episode,
            episode_return,
            length,
            flags,
            visited,
            metric,
            cause
        ]
    );
}
