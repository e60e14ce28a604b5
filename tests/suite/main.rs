//! The integration test suite, one binary (linking burn + wgpu once keeps CI's build short).
//! WGSL tests run on whatever adapter wgpu finds — lavapipe in CI — and fail, never skip,
//! when there is none.

mod common;
mod experiment;
mod fuzz;
mod interop;
mod layout;
mod learner;
mod learner_wgpu;
mod maze;
mod maze_equiv;
mod platformer_contract;
mod platformer_golden;
mod platformer_layout;
mod platformer_level;
mod platformer_script;
mod platformer_twin;
mod plot;
mod ppo;
mod reliability;
mod rng;
mod sil;
mod train;
mod viz;
