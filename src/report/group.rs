//! Grouping runs by their settings: the runs of a group are repeats (seeds) of one setting,
//! and a report draws one curve per group.

use std::collections::{BTreeMap, BTreeSet};

use serde_json::Value;

use super::runs::{Run, resolve_key, show_value};
use crate::error::Result;

/// Config paths that never split runs into groups by default: the seed (runs that differ
/// only in it are repeats of one setting) and checkpoint bookkeeping.
pub const NOT_GROUPED: &[&str] = &[
    "config.seed",
    "config.checkpoint_every",
    "config.checkpoint_minutes",
];

/// Paths whose values name a single group when nothing else tells the runs apart.
const DESCRIBE: &[&str] = &[
    "config.env.kind",
    "config.env.task",
    "config.learner.curiosity",
    "config.learner.algo",
];

/// Runs that share the values of the grouping keys.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Group {
    /// `key=value, key=value` of the grouping keys (or, with no key, the env, task,
    /// curiosity and algorithm the runs share).
    pub label: String,
    /// Indices into the runs, in the order given.
    pub runs: Vec<usize>,
}

/// Split `runs` into groups, in the order of each group's first run.
///
/// `keys` are short names or dotted paths ([`super::runs::KEY_PREFIXES`] says where they are
/// looked for); an unknown key is an error. With no keys, the groups are by every scalar of
/// `config.json`'s `"config"` whose value differs between the runs, except [`NOT_GROUPED`];
/// runs that differ only in those make one group.
pub fn group_runs(runs: &[Run], keys: &[String]) -> Result<Vec<Group>> {
    let named: Vec<(String, String)> = if keys.is_empty() {
        differing_keys(runs)
    } else {
        keys.iter()
            .map(|k| Ok((k.clone(), resolve_key(runs, k)?)))
            .collect::<Result<_>>()?
    };
    let mut groups: Vec<Group> = Vec::new();
    for (i, run) in runs.iter().enumerate() {
        let label = if named.is_empty() {
            describe(run)
        } else {
            let parts: Vec<String> = named
                .iter()
                .map(|(name, path)| format!("{name}={}", show_value(run.get(path))))
                .collect();
            parts.join(", ")
        };
        match groups.iter_mut().find(|g| g.label == label) {
            Some(g) => g.runs.push(i),
            None => groups.push(Group {
                label,
                runs: vec![i],
            }),
        }
    }
    Ok(groups)
}

/// (name, path) of every scalar under `"config"` whose value differs between the runs,
/// except [`NOT_GROUPED`]. The name is the last path segment, or the path below `config.`
/// where two differing keys share a last segment.
fn differing_keys(runs: &[Run]) -> Vec<(String, String)> {
    let flat: Vec<BTreeMap<String, String>> = runs
        .iter()
        .map(|r| {
            let mut out = BTreeMap::new();
            if let Some(c) = r.config.get("config") {
                flatten(c, "config", &mut out);
            }
            out
        })
        .collect();
    let all: BTreeSet<&String> = flat.iter().flat_map(|m| m.keys()).collect();
    let missing = "-".to_string();
    let paths: Vec<String> = all
        .into_iter()
        .filter(|p| !NOT_GROUPED.contains(&p.as_str()))
        .filter(|p| {
            let vals: BTreeSet<&String> =
                flat.iter().map(|m| m.get(*p).unwrap_or(&missing)).collect();
            vals.len() > 1
        })
        .cloned()
        .collect();
    let leaf = |p: &str| p.rsplit('.').next().unwrap_or(p).to_string();
    paths
        .iter()
        .map(|p| {
            let shared = paths.iter().filter(|q| leaf(q) == leaf(p)).count() > 1;
            let name = if shared {
                p.strip_prefix("config.").unwrap_or(p).to_string()
            } else {
                leaf(p)
            };
            (name, p.clone())
        })
        .collect()
}

/// Every non-object value below `v`, by dotted path, as [`show_value`] shows it.
fn flatten(v: &Value, path: &str, out: &mut BTreeMap<String, String>) {
    match v {
        Value::Object(m) => {
            for (k, child) in m {
                flatten(child, &format!("{path}.{k}"), out);
            }
        }
        other => {
            out.insert(path.to_string(), show_value(Some(other)));
        }
    }
}

/// A run's env, task, curiosity and algorithm (those it has), e.g. `maze dense icm ppo`.
fn describe(run: &Run) -> String {
    let parts: Vec<String> = DESCRIBE
        .iter()
        .filter_map(|p| run.get(p).map(|v| show_value(Some(v))))
        .collect();
    if parts.is_empty() {
        "all runs".to_string()
    } else {
        parts.join(" ")
    }
}
