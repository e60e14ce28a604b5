//! Reports about finished or running training runs: learning curves (`gpucur plot`).
//!
//! - [`runs`]: reading a run directory (`config.json`, `metrics.jsonl`) and a metric's
//!   samples.
//! - [`group`]: grouping runs by their settings (repeats of a setting are one group).
//! - [`curves`]: the step grid, per-run bin means, and group mean ± stderr.
//! - [`plot`]: [`plot_runs`] (directories in, PNG out) and [`draw_curves`] (curves in).

pub mod curves;
pub mod group;
pub mod plot;
pub mod runs;

pub use curves::{CurvePoint, Series};
pub use plot::{Chart, GroupSummary, PlotOptions, PlotSummary, draw_curves, plot_runs};
pub use runs::{Run, Sample, load_run};
