//! Reading run directories for reports: `config.json` (the settings), `metrics.jsonl` (one
//! row per update), the samples of one metric, and config keys looked up by short name.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use crate::error::{Error, Result};

/// Metrics that are means over the episodes that ended during an update (`null` when none
/// did). Binning weights their rows by the row's `charts/episodes`, so that a window's value
/// is the mean over the window's episodes, not over its updates.
pub const EPISODE_METRICS: &[&str] = &[
    "charts/episodic_return",
    "charts/success_rate",
    "charts/episode_length",
    "charts/rooms_visited",
    "charts/distance",
];

/// The metric that holds each row's count of finished episodes (the weight of
/// [`EPISODE_METRICS`]).
pub const EPISODES_KEY: &str = "charts/episodes";

/// Where a short config key is looked for, in this order, from the root of `config.json`:
/// `curiosity` is `config.learner.curiosity`, `task` is `config.env.task`, `seed` is
/// `config.seed`, `gpucur_version` is the file's own top-level key. A dotted key
/// (`model.channels`, `config.env.noise`) is tried under the same prefixes.
pub const KEY_PREFIXES: &[&str] = &["config.learner.", "config.env.", "config.", ""];

/// One `metrics.jsonl` row: its `global_step` and the whole object.
#[derive(Debug, Clone)]
pub struct Row {
    /// Agent steps so far, summed over envs.
    pub step: u64,
    /// All keys of the row.
    pub values: Map<String, Value>,
}

/// One value of a metric in one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The row's `global_step`.
    pub step: u64,
    /// The metric's value in the row.
    pub value: f64,
    /// The row's weight: its `charts/episodes` for [`EPISODE_METRICS`], else 1.
    pub weight: f64,
}

/// A run directory as written by `gpucur train`.
#[derive(Debug, Clone)]
pub struct Run {
    /// The directory.
    pub path: PathBuf,
    /// The whole `config.json`.
    pub config: Value,
    /// The rows of `metrics.jsonl`, in file order.
    pub rows: Vec<Row>,
}

/// Read a run directory: `config.json` and `metrics.jsonl`.
///
/// Errors name the directory and the problem: not a directory, empty, no `config.json`, no
/// `metrics.jsonl`, no rows; a bad row is reported as `metrics.jsonl:LINE:COL`. A last line
/// without its newline that does not parse is skipped: a running `gpucur train` may be
/// writing it.
pub fn load_run(dir: &Path) -> Result<Run> {
    check_run_dir(dir)?;
    let cfg_path = dir.join("config.json");
    let text = fs::read_to_string(&cfg_path).map_err(|e| Error::io(&cfg_path, e))?;
    let config: Value = serde_json::from_str(&text).map_err(|source| Error::Json {
        path: cfg_path.clone(),
        source,
    })?;
    let rows = read_metrics(&dir.join("metrics.jsonl"))?;
    Ok(Run {
        path: dir.to_path_buf(),
        config,
        rows,
    })
}

/// That `dir` is a directory holding `config.json` and `metrics.jsonl`.
fn check_run_dir(dir: &Path) -> Result<()> {
    let expect = "expected a run directory of `gpucur train`, with config.json and metrics.jsonl";
    if !dir.exists() {
        return Err(Error::report(dir, format!("no such directory; {expect}")));
    }
    if !dir.is_dir() {
        return Err(Error::report(dir, format!("not a directory; {expect}")));
    }
    let mut entries = fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    if entries.next().is_none() {
        return Err(Error::report(dir, format!("empty directory; {expect}")));
    }
    if !dir.join("config.json").is_file() {
        return Err(Error::report(
            dir,
            format!("not a run directory: no config.json; {expect}"),
        ));
    }
    if !dir.join("metrics.jsonl").is_file() {
        return Err(Error::report(
            dir,
            "no metrics.jsonl (a run writes its first row after its first update)",
        ));
    }
    Ok(())
}

/// Parse `metrics.jsonl`: one JSON object with a numeric `global_step` per non-empty line.
fn read_metrics(path: &Path) -> Result<Vec<Row>> {
    let text = fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let lines: Vec<&str> = text.lines().collect();
    let mut rows = Vec::with_capacity(lines.len());
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let value: Value = match serde_json::from_str(line) {
            Ok(v) => v,
            Err(_) if i + 1 == lines.len() && !text.ends_with('\n') => break,
            Err(e) => {
                let msg = format!("not a JSON object: {e}");
                return Err(Error::parse(path, i + 1, e.column().max(1), msg));
            }
        };
        let Value::Object(values) = value else {
            return Err(Error::parse(path, i + 1, 1, "not a JSON object"));
        };
        let step = values
            .get("global_step")
            .and_then(as_step)
            .ok_or_else(|| Error::parse(path, i + 1, 1, "no numeric \"global_step\" in the row"))?;
        rows.push(Row { step, values });
    }
    if rows.is_empty() {
        return Err(Error::report(
            path,
            "no rows yet (one is written per update)",
        ));
    }
    Ok(rows)
}

/// A `global_step` as an integer (written as one; a float with no fraction is accepted).
fn as_step(v: &Value) -> Option<u64> {
    v.as_u64().or_else(|| {
        v.as_f64()
            .filter(|f| *f >= 0.0 && f.fract() == 0.0)
            .map(|f| f as u64)
    })
}

impl Run {
    /// The samples of `metric`: one per row where it is a number (rows where it is `null`
    /// are skipped), weighted as [`Sample::weight`] says. Rows of an episode metric whose
    /// `charts/episodes` is 0 are skipped too.
    ///
    /// Errors when no row has the key at all, naming the metric and a few that the run has.
    pub fn samples(&self, metric: &str) -> Result<Vec<Sample>> {
        if !self.rows.iter().any(|r| r.values.contains_key(metric)) {
            return Err(Error::report(
                &self.path,
                format!(
                    "no metric {metric:?} in any row of metrics.jsonl (it has e.g. {})",
                    self.metric_names(8).join(", ")
                ),
            ));
        }
        let weighted = EPISODE_METRICS.contains(&metric);
        let samples = self.rows.iter().filter_map(|r| {
            let value = r.values.get(metric)?.as_f64()?;
            let weight = match r.values.get(EPISODES_KEY).and_then(Value::as_f64) {
                Some(n) if weighted => n,
                _ => 1.0,
            };
            (weight > 0.0 && value.is_finite()).then_some(Sample {
                step: r.step,
                value,
                weight,
            })
        });
        Ok(samples.collect())
    }

    /// Up to `n` metric names of the run (numeric keys of its first rows, sorted; the
    /// bookkeeping keys `global_step`, `update` and `time` left out).
    pub fn metric_names(&self, n: usize) -> Vec<String> {
        let skip = ["global_step", "update", "time"];
        let names: BTreeSet<&String> = self
            .rows
            .iter()
            .take(50)
            .flat_map(|r| r.values.keys())
            .filter(|k| !skip.contains(&k.as_str()))
            .collect();
        names.into_iter().take(n).cloned().collect()
    }

    /// The last row's `global_step`.
    pub fn last_step(&self) -> u64 {
        self.rows.last().map_or(0, |r| r.step)
    }

    /// The value at a dotted path from the root of `config.json` (`config.learner.algo`).
    pub fn get(&self, path: &str) -> Option<&Value> {
        path.split('.').try_fold(&self.config, |v, k| v.get(k))
    }
}

/// The full dotted path that `key` names in these runs: the first of [`KEY_PREFIXES`]
/// `+ key` that exists in any run. Errors when none does, listing short names that exist.
pub fn resolve_key(runs: &[Run], key: &str) -> Result<String> {
    for prefix in KEY_PREFIXES {
        let path = format!("{prefix}{key}");
        if runs.iter().any(|r| r.get(&path).is_some()) {
            return Ok(path);
        }
    }
    let known = runs.first().map(short_names).unwrap_or_default();
    Err(Error::config(format!(
        "unknown group-by key {key:?}: no run's config.json has config.learner.{key}, \
         config.env.{key}, config.{key} or {key} (short names: {})",
        known.join(", ")
    )))
}

/// The short names a run's config has: the scalar keys of `config.learner`, `config.env`
/// and `config`, sorted.
fn short_names(run: &Run) -> Vec<String> {
    let mut names = BTreeSet::new();
    for path in ["config.learner", "config.env", "config"] {
        if let Some(Value::Object(m)) = run.get(path) {
            names.extend(
                m.iter()
                    .filter(|(_, v)| !v.is_object())
                    .map(|(k, _)| k.clone()),
            );
        }
    }
    names.into_iter().collect()
}

/// A config value as a legend shows it: strings bare, floats that are widened `f32`s in
/// their shortest `f32` form (`0.1`, not `0.10000000149011612`), a missing key as `-`.
pub fn show_value(v: Option<&Value>) -> String {
    match v {
        None => "-".to_string(),
        Some(Value::String(s)) => s.clone(),
        Some(Value::Number(n)) if n.is_f64() => {
            let f = n.as_f64().unwrap_or(f64::NAN);
            let narrow = f as f32;
            // Within a few f64 ulps, not equal: serde_json's default float parsing is not
            // always correctly rounded (0.03f32 came back one ulp off and showed in full).
            if (f64::from(narrow) - f).abs() <= f.abs() * 1e-15 {
                narrow.to_string()
            } else {
                f.to_string()
            }
        }
        Some(other) => other.to_string(),
    }
}

#[cfg(test)]
mod show_value_tests {
    use super::show_value;

    #[test]
    fn widened_f32s_show_short_even_when_parsed_an_ulp_off() {
        for (json, want) in [
            ("0.029999999329447743", "0.03"),
            ("0.10000000149011612", "0.1"),
            ("2.0", "2"),
            ("0.123456789012", "0.123456789012"),
        ] {
            let v: serde_json::Value = serde_json::from_str(json).unwrap();
            assert_eq!(show_value(Some(&v)), want, "{json}");
        }
    }
}
