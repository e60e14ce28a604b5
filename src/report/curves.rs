//! The curve math of reports: each run's samples averaged on a common step grid, then a
//! group's runs averaged bin by bin with a standard error.
//!
//! The binning, exactly. With a window of `W` agent steps:
//!
//! - bin `k` (k = 0, 1, …) holds a run's samples whose `global_step` `s` has
//!   `k·W < s ≤ (k+1)·W`, i.e. `k = ⌈s/W⌉ − 1` (a sample at step 0 goes to bin 0), and is
//!   drawn at `x = (k+1)·W`: a point is the trailing window that ends at its x;
//! - a run's value in a bin is the weighted mean `Σ wᵢ·vᵢ / Σ wᵢ` of its samples there
//!   (`wᵢ` = the row's `charts/episodes` for episode metrics, else 1; `null` rows were
//!   dropped before); a bin without samples has no value for that run;
//! - a group's point in bin `k` is the plain mean over the `n` runs that have a value there
//!   (every run counts once, however many episodes it had), with standard error `sd/√n`, `sd`
//!   the sample standard deviation (denominator `n − 1`); 0 when `n = 1`. Bins where no run
//!   has a value are left out, so a line joins its neighbours across them.

use std::collections::BTreeMap;

use super::runs::{Run, Sample};
use crate::eval::mean_stderr;

/// Bins of the default window over the longest run.
pub const DEFAULT_BINS: u64 = 50;

/// One point of a curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    /// Agent steps (x).
    pub step: f64,
    /// Mean over the runs that have a value here.
    pub mean: f64,
    /// Standard error of that mean (0 with one run).
    pub stderr: f64,
    /// How many runs have a value here.
    pub runs: usize,
}

/// A curve to draw: one line with its ± stderr band, one legend entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The legend's text.
    pub label: String,
    /// Runs behind the curve (the legend shows it; 0 leaves it out).
    pub runs: usize,
    /// Points in increasing `step`.
    pub points: Vec<CurvePoint>,
}

/// The bin of a sample at `step`: `⌈step / window⌉ − 1`, and 0 for step 0.
pub fn bin_index(step: u64, window: u64) -> u64 {
    step.saturating_sub(1) / window.max(1)
}

/// The x of bin `k`: its window's end, `(k+1)·window`.
pub fn bin_step(k: u64, window: u64) -> f64 {
    ((k + 1) * window.max(1)) as f64
}

/// A run's samples averaged per bin (weighted by [`Sample::weight`]): bin → value.
pub fn bin_samples(samples: &[Sample], window: u64) -> BTreeMap<u64, f64> {
    let mut sums: BTreeMap<u64, (f64, f64)> = BTreeMap::new();
    for s in samples {
        let e = sums.entry(bin_index(s.step, window)).or_default();
        e.0 += s.weight * s.value;
        e.1 += s.weight;
    }
    sums.into_iter()
        .filter(|(_, (_, w))| *w > 0.0)
        .map(|(k, (sw, w))| (k, sw / w))
        .collect()
}

/// A group's curve from its runs' binned values ([`bin_samples`]): per bin, the mean and
/// standard error over the runs that have a value there.
pub fn mean_curve(binned: &[BTreeMap<u64, f64>], window: u64) -> Vec<CurvePoint> {
    let mut per_bin: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
    for run in binned {
        for (k, v) in run {
            per_bin.entry(*k).or_default().push(*v);
        }
    }
    per_bin
        .into_iter()
        .map(|(k, vals)| {
            let (mean, stderr) = mean_stderr(&vals);
            CurvePoint {
                step: bin_step(k, window),
                mean,
                stderr,
                runs: vals.len(),
            }
        })
        .collect()
}

/// The default window: the longest run's last step over [`DEFAULT_BINS`], rounded to the
/// nearest [`nice_step`] (2.6M steps give 50k), but at least the widest step between two rows
/// of any run (so that each bin of a run holds a row), and at least 1.
pub fn default_window(runs: &[Run]) -> u64 {
    let longest = runs.iter().map(Run::last_step).max().unwrap_or(0);
    let widest_gap = runs
        .iter()
        .flat_map(|r| {
            let steps = r.rows.iter().map(|row| row.step);
            std::iter::once(0).chain(steps.clone()).zip(steps)
        })
        .map(|(a, b)| b.saturating_sub(a))
        .max()
        .unwrap_or(0);
    nice_step(longest.div_ceil(DEFAULT_BINS))
        .max(widest_gap)
        .max(1)
}

/// The number of the form 1, 2, 2.5 or 5 × 10^k (integers only) nearest to `x` on a log
/// scale: 4 → 5, 51 937 → 50 000, 70 000 → 50 000, 0 → 1.
pub fn nice_step(x: u64) -> u64 {
    if x <= 1 {
        return 1;
    }
    let xf = x as f64;
    let e = 10f64.powi(xf.log10().floor() as i32);
    [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * e)
        .filter(|c| c.fract() == 0.0)
        .min_by(|a, b| {
            let da = (a / xf).ln().abs();
            let db = (b / xf).ln().abs();
            da.total_cmp(&db)
        })
        .map_or(x, |c| c as u64)
}
