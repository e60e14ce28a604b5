//! An experiment laid out as runs, each with the commands it still needs.
//!
//! Run `arm × seed` lives in `{out}/{arm}__s{seed}`. What it needs is read from that directory,
//! so running an experiment again skips what is finished and resumes what is not:
//! - no `config.json`: `train` (then `eval`);
//! - a checkpoint short of the budget: `train --resume DIR --steps BUDGET` (then `eval`);
//! - trained, but no `eval.json` for its latest checkpoint: `eval`;
//! - otherwise nothing.
//!
//! Untrained arms (the random policy, a checkpoint run "as is") only need `eval`. Coverage
//! experiments (score: rooms) also draw each run's map with `gpucur coverage` into
//! `{run}/coverage.png`, over the same episodes as its evaluation.

use std::path::{Path, PathBuf};

use crate::experiment::registry::{Arm, ArmKind, Experiment, Score};
use crate::train::run_dir;
use crate::{Error, Result};

/// The file each run's evaluation is written to.
pub const EVAL_FILE: &str = "eval.json";

/// The coverage map of a coverage experiment's run.
pub const COVERAGE_FILE: &str = "coverage.png";

/// What the experiment was asked for.
#[derive(Debug, Clone)]
pub struct PlanOptions {
    /// Seeds `0 .. seeds`.
    pub seeds: u32,
    /// Budget of a full arm in agent steps; `None`: the experiment's.
    pub steps: Option<u64>,
    /// Parent of the run directories.
    pub out: PathBuf,
    /// `--backend` for every child command.
    pub backend: String,
    /// Episodes per evaluation.
    pub eval_episodes: usize,
    /// Flags passed to every `train` (after the arm's).
    pub train_flags: Vec<String>,
    /// Only these arms and those they need; empty: all.
    pub arms: Vec<String>,
}

/// One command a run needs, as arguments of the `gpucur` binary.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Step {
    /// `train`, `resume` or `eval`.
    pub what: &'static str,
    /// The arguments (without the program).
    pub args: Vec<String>,
}

/// One arm × seed.
#[derive(Debug, Clone)]
pub struct PlannedRun {
    /// The arm's name.
    pub arm: String,
    /// The seed.
    pub seed: u32,
    /// Its run directory.
    pub dir: PathBuf,
    /// Its training budget (0: not trained).
    pub steps: u64,
    /// The run (same seed) that must finish first: `--init` or "as is".
    pub needs: Option<PathBuf>,
    /// What its directory holds now, in words.
    pub state: String,
    /// What it still needs, in order.
    pub steps_to_do: Vec<Step>,
}

/// Every run of an experiment.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The experiment.
    pub experiment: Experiment,
    /// The options it was planned with.
    pub options: PlanOptions,
    /// The runs, arms in the experiment's order, seeds within.
    pub runs: Vec<PlannedRun>,
}

/// The directory of `arm`'s run of `seed`.
pub fn run_dir_of(out: &Path, arm: &str, seed: u32) -> PathBuf {
    out.join(format!("{arm}__s{seed}"))
}

/// Where a trained run stands: `Ok(None)` when it has not started.
fn trained_state(dir: &Path) -> Result<Option<(u64, u64)>> {
    if !dir.join("config.json").exists() {
        return Ok(None);
    }
    if run_dir::list_checkpoints(dir)?.is_empty() {
        return Err(Error::config(format!(
            "{} holds a config.json but no checkpoint (its training died before the first \
             one); delete the directory and run the experiment again",
            dir.display()
        )));
    }
    // The checkpoint `train --resume` will continue from: the newest that loads.
    let picked = run_dir::load_newest(dir, |ckpt, c| {
        let cfg = crate::train::trainer::load_config(&c, ckpt)?;
        let progress: crate::train::trainer::Progress =
            serde_json::from_slice(c.require("progress", ckpt)?).map_err(|e| Error::Json {
                path: ckpt.to_path_buf(),
                source: e,
            })?;
        Ok((cfg, progress))
    })?;
    let (cfg, progress) = picked.value;
    Ok(Some((progress.global_step, cfg.steps_per_update())))
}

/// True when `dir/eval.json` evaluated `dir`'s latest checkpoint (or, untrained, exists).
fn evaluated(dir: &Path, of: Option<&Path>) -> Result<bool> {
    let path = dir.join(EVAL_FILE);
    if !path.exists() {
        return Ok(false);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Json {
        path: path.clone(),
        source: e,
    })?;
    let Some(run) = of else {
        return Ok(true);
    };
    let latest = run_dir::list_checkpoints(run)?.pop();
    let policy = v["policy"].as_str().unwrap_or_default();
    Ok(latest.is_some_and(|p| policy == format!("checkpoint {}", p.display())))
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

impl Plan {
    /// Lay out `e` with `o`, reading each run directory to see what it needs.
    pub fn new(e: &Experiment, o: &PlanOptions) -> Result<Plan> {
        if o.seeds == 0 {
            return Err(Error::config("--seeds must be at least 1"));
        }
        if o.eval_episodes == 0 {
            return Err(Error::config("--eval-episodes must be at least 1"));
        }
        let chosen = chosen_arms(e, &o.arms)?;
        let mut runs = Vec::new();
        for arm in e.arms.iter().filter(|a| chosen.contains(&a.name)) {
            for seed in 0..o.seeds {
                runs.push(plan_run(e, arm, seed, o)?);
            }
        }
        Ok(Plan {
            experiment: e.clone(),
            options: o.clone(),
            runs,
        })
    }

    /// Runs with nothing left to do.
    pub fn done(&self) -> usize {
        self.runs
            .iter()
            .filter(|r| r.steps_to_do.is_empty())
            .count()
    }
}

/// The arms `wanted` names and, transitively, those they need (all when `wanted` is empty).
fn chosen_arms(e: &Experiment, wanted: &[String]) -> Result<Vec<&'static str>> {
    if wanted.is_empty() {
        return Ok(e.arms.iter().map(|a| a.name).collect());
    }
    let mut out: Vec<&'static str> = Vec::new();
    for w in wanted {
        let mut arm = e.arm(w).ok_or_else(|| {
            let names: Vec<&str> = e.arms.iter().map(|a| a.name).collect();
            Error::config(format!(
                "--arms: {} has no arm {w:?}; its arms are {}",
                e.name,
                names.join(", ")
            ))
        })?;
        loop {
            if !out.contains(&arm.name) {
                out.push(arm.name);
            }
            match arm.needs().and_then(|d| e.arm(d)) {
                Some(d) => arm = d,
                None => break,
            }
        }
    }
    Ok(out)
}

/// `gpucur eval` of `policy` on `env`; with `coverage: Some(png)`, `gpucur coverage` of the
/// same episodes into `png` instead.
fn eval_step(
    o: &PlanOptions,
    seed: u32,
    policy: Vec<String>,
    env: Vec<String>,
    coverage: Option<&Path>,
) -> Step {
    let what = if coverage.is_some() {
        "coverage"
    } else {
        "eval"
    };
    let mut args = strings(&[what]);
    args.extend(policy);
    args.extend(env);
    args.extend([
        "--episodes".into(),
        o.eval_episodes.to_string(),
        "--seed".into(),
        (1_000_003 + seed).to_string(),
        "--backend".into(),
        o.backend.clone(),
    ]);
    match coverage {
        Some(png) => args.extend(["--out".into(), png.display().to_string()]),
        None => args.push("--json".into()),
    }
    Step { what, args }
}

fn plan_run(e: &Experiment, arm: &Arm, seed: u32, o: &PlanOptions) -> Result<PlannedRun> {
    let dir = run_dir_of(&o.out, arm.name, seed);
    let full = o.steps.unwrap_or(e.steps);
    let needs = arm.needs().map(|a| run_dir_of(&o.out, a, seed));
    let env_flags = || {
        let mut v = strings(e.common);
        v.extend(strings(arm.flags));
        v
    };
    let mut run = PlannedRun {
        arm: arm.name.to_string(),
        seed,
        dir: dir.clone(),
        steps: 0,
        needs: needs.clone(),
        state: String::new(),
        steps_to_do: Vec::new(),
    };
    // What is evaluated, on which env flags (a trained run: its own env).
    let checkpoint = |d: &Path| vec!["--checkpoint".to_string(), d.display().to_string()];
    let (policy, eval_env) = match (arm.kind, &needs) {
        (ArmKind::Random, _) => (strings(&["--random"]), env_flags()),
        (ArmKind::EvalOf(_), Some(src)) => (checkpoint(src), env_flags()),
        (ArmKind::EvalOf(_), None) => unreachable!("EvalOf names its run"),
        (ArmKind::Train, _) => (checkpoint(&dir), vec![]),
    };
    let eval_pending;
    match arm.kind {
        ArmKind::Random | ArmKind::EvalOf(_) => {
            eval_pending = match &needs {
                None => !evaluated(&dir, None)?,
                Some(src) => !src.join("config.json").exists() || !evaluated(&dir, Some(src))?,
            };
            run.state = if eval_pending {
                "to evaluate"
            } else {
                "evaluated"
            }
            .into();
            if eval_pending {
                run.steps_to_do
                    .push(eval_step(o, seed, policy.clone(), eval_env.clone(), None));
            }
        }
        ArmKind::Train => {
            run.steps = ((full as f64 * arm.steps_share).round() as u64).max(1);
            let state = trained_state(&dir)?;
            let finished = state.is_some_and(|(step, per)| step >= run.steps.div_ceil(per) * per);
            match state {
                None => {
                    let mut args = strings(&["train"]);
                    args.extend(env_flags());
                    if let Some(src) = &needs {
                        args.extend(["--init".into(), src.display().to_string()]);
                    }
                    args.extend(o.train_flags.iter().cloned());
                    args.extend(train_tail(o, seed, run.steps));
                    args.extend(["--out".into(), dir.display().to_string()]);
                    run.steps_to_do.push(Step {
                        what: "train",
                        args,
                    });
                    run.state = "not started".into();
                }
                Some((step, _)) if !finished => {
                    let mut args =
                        vec!["train".into(), "--resume".into(), dir.display().to_string()];
                    args.extend(["--steps".into(), run.steps.to_string()]);
                    args.extend(["--backend".into(), o.backend.clone()]);
                    run.steps_to_do.push(Step {
                        what: "resume",
                        args,
                    });
                    run.state = format!("at step {step}");
                }
                Some((step, _)) => run.state = format!("trained ({step} steps)"),
            }
            eval_pending = !finished || !evaluated(&dir, Some(&dir))?;
            if eval_pending {
                run.steps_to_do
                    .push(eval_step(o, seed, policy.clone(), eval_env.clone(), None));
            } else {
                run.state.push_str(", evaluated");
            }
        }
    }
    let png = dir.join(COVERAGE_FILE);
    if e.score == Score::Rooms && (eval_pending || !png.exists()) {
        run.steps_to_do
            .push(eval_step(o, seed, policy, eval_env, Some(&png)));
    }
    Ok(run)
}

fn train_tail(o: &PlanOptions, seed: u32, steps: u64) -> Vec<String> {
    vec![
        "--seed".into(),
        seed.to_string(),
        "--steps".into(),
        steps.to_string(),
        "--backend".into(),
        o.backend.clone(),
        "--checkpoint-minutes".into(),
        "5".into(),
    ]
}
