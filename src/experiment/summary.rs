//! The results of an experiment's runs: per arm, the score of every seed's final evaluation,
//! their mean ± stderr over seeds, training steps and wall time, beside the paper's figure.
//! Written as `summary.json` and `summary.md` under `--out`.

use std::path::{Path, PathBuf};

use crate::experiment::plan::{COVERAGE_FILE, EVAL_FILE, Plan};
use crate::{Error, Result};

/// One seed's result.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SeedResult {
    /// The seed.
    pub seed: u32,
    /// Its run directory.
    pub dir: PathBuf,
    /// The score of its evaluation (`None` until evaluated).
    pub score: Option<f64>,
    /// The evaluation's standard error of that score, where it gives one.
    pub score_stderr: Option<f64>,
    /// Episodes evaluated.
    pub episodes: Option<u64>,
    /// Agent steps trained (last metrics row).
    pub steps: Option<u64>,
    /// Wall seconds of training, across resumes (last metrics row).
    pub wall_s: Option<f64>,
    /// Agent steps per second of the last training sitting.
    pub sps: Option<f64>,
}

/// One arm's results.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ArmResult {
    /// The arm.
    pub arm: String,
    /// Its seeds.
    pub seeds: Vec<SeedResult>,
    /// Mean of the seeds' scores (evaluated seeds only).
    pub mean: Option<f64>,
    /// Standard error of that mean over seeds (0 with one seed).
    pub stderr: Option<f64>,
    /// What the paper reports.
    pub paper: String,
}

/// The whole summary (`summary.json`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Summary {
    /// The experiment's name.
    pub experiment: String,
    /// The paper's figure or table.
    pub figure: String,
    /// What it shows.
    pub about: String,
    /// Which `gpucur eval` figure the scores are.
    pub score: String,
    /// The budget of a full arm, agent steps.
    pub steps: u64,
    /// The arms.
    pub arms: Vec<ArmResult>,
}

fn read_json(path: &Path) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| Error::Json {
        path: path.to_path_buf(),
        source: e,
    })
}

/// The last row of `dir/metrics.jsonl`, if any.
fn last_metrics(dir: &Path) -> Result<Option<serde_json::Value>> {
    let path = dir.join("metrics.jsonl");
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    let lines: Vec<&str> = text.lines().collect();
    let Some(i) = lines.iter().rposition(|l| !l.trim().is_empty()) else {
        return Ok(None);
    };
    serde_json::from_str(lines[i]).map(Some).map_err(|e| {
        Error::config(format!(
            "{}:{}: not a JSON object: {e}",
            path.display(),
            i + 1
        ))
    })
}

fn seed_result(plan: &Plan, seed: u32, dir: &Path) -> Result<SeedResult> {
    let field = plan.experiment.score.eval_field();
    let eval = dir.join(EVAL_FILE);
    let ev = if eval.exists() {
        Some(read_json(&eval)?)
    } else {
        None
    };
    let stderr_field = match field {
        "success_rate" => Some("success_stderr"),
        "distance_mean" => Some("distance_stderr"),
        _ => None,
    };
    let m = last_metrics(dir)?;
    Ok(SeedResult {
        seed,
        dir: dir.to_path_buf(),
        score: ev.as_ref().and_then(|v| v[field].as_f64()),
        score_stderr: ev
            .as_ref()
            .zip(stderr_field)
            .and_then(|(v, f)| v[f].as_f64()),
        episodes: ev.as_ref().and_then(|v| v["episodes"].as_u64()),
        steps: m.as_ref().and_then(|v| v["global_step"].as_u64()),
        wall_s: m.as_ref().and_then(|v| v["time"].as_f64()),
        sps: m.as_ref().and_then(|v| v["charts/SPS"].as_f64()),
    })
}

/// Gather what the runs of `plan` wrote.
pub fn summarise(plan: &Plan) -> Result<Summary> {
    let e = &plan.experiment;
    let mut arms = Vec::new();
    for arm in e
        .arms
        .iter()
        .filter(|a| plan.runs.iter().any(|r| r.arm == a.name))
    {
        let mut seeds = Vec::new();
        for r in plan.runs.iter().filter(|r| r.arm == arm.name) {
            seeds.push(seed_result(plan, r.seed, &r.dir)?);
        }
        let scores: Vec<f64> = seeds.iter().filter_map(|s| s.score).collect();
        let ms = (!scores.is_empty()).then(|| crate::eval::mean_stderr(&scores));
        arms.push(ArmResult {
            arm: arm.name.to_string(),
            seeds,
            mean: ms.map(|x| x.0),
            stderr: ms.map(|x| x.1),
            paper: arm.paper.to_string(),
        });
    }
    Ok(Summary {
        experiment: e.name.to_string(),
        figure: e.figure.to_string(),
        about: e.about.to_string(),
        score: e.score.eval_field().to_string(),
        steps: plan.options.steps.unwrap_or(e.steps),
        arms,
    })
}

fn fmt_opt(x: Option<f64>, digits: usize) -> String {
    x.map(|v| format!("{v:.digits$}"))
        .unwrap_or_else(|| "–".into())
}

/// Agent steps as 1.50M, 500k or 42.
pub fn fmt_steps(s: u64) -> String {
    if s >= 1_000_000 {
        format!("{:.2}M", s as f64 / 1e6)
    } else if s >= 1000 {
        format!("{:.0}k", s as f64 / 1e3)
    } else {
        s.to_string()
    }
}

/// `summary.md`: the table of arms, then every seed.
pub fn markdown(s: &Summary, command: &str, machine: &str) -> String {
    let digits = if s.score == "success_rate" { 3 } else { 1 };
    let mut md = format!(
        "# {} ({} of the ICM paper)\n\n{}.\n\n- command: `{command}`\n- machine: {machine}\n\
         - score: `gpucur eval` {} on each run's final checkpoint; mean ± stderr over seeds\n\
         - budget: {} agent steps per full arm\n\n",
        s.experiment,
        s.figure,
        s.about,
        s.score,
        fmt_steps(s.steps)
    );
    md.push_str("| arm | seeds evaluated | score, mean ± stderr | per seed | paper |\n");
    md.push_str("|---|---|---|---|---|\n");
    for a in &s.arms {
        let per: Vec<String> = a.seeds.iter().map(|x| fmt_opt(x.score, digits)).collect();
        let n = a.seeds.iter().filter(|x| x.score.is_some()).count();
        md.push_str(&format!(
            "| {} | {n}/{} | {} ± {} | {} | {} |\n",
            a.arm,
            a.seeds.len(),
            fmt_opt(a.mean, digits),
            fmt_opt(a.stderr, digits),
            per.join(", "),
            a.paper
        ));
    }
    md.push_str(
        "\n| run | steps | wall | SPS | score ± stderr (episodes) |\n|---|---|---|---|---|\n",
    );
    for a in &s.arms {
        for x in &a.seeds {
            md.push_str(&format!(
                "| {} | {} | {} | {} | {} ± {} ({}) | {} |\n",
                x.dir.file_name().unwrap_or_default().to_string_lossy(),
                x.steps.map(fmt_steps).unwrap_or_else(|| "–".into()),
                x.wall_s
                    .map(|w| format!("{:.1} min", w / 60.0))
                    .unwrap_or_else(|| "–".into()),
                fmt_opt(x.sps, 0),
                fmt_opt(x.score, digits),
                fmt_opt(x.score_stderr, digits),
                x.episodes
                    .map(|e| e.to_string())
                    .unwrap_or_else(|| "–".into()),
                if x.dir.join(COVERAGE_FILE).exists() {
                    format!(
                        "`{}/{COVERAGE_FILE}`",
                        x.dir.file_name().unwrap_or_default().to_string_lossy()
                    )
                } else {
                    "–".into()
                },
            ));
        }
    }
    md
}

/// `curves.png`: the experiment's training metric ([`crate::experiment::registry::Score`])
/// against agent steps, one line per trained arm with its mean ± stderr over seeds, through
/// [`crate::report::draw_curves`] on the same step grid as `gpucur plot`. `None` when no
/// trained run has a value of the metric yet (no episode has ended).
pub fn draw(plan: &Plan, out: &Path) -> Result<Option<PathBuf>> {
    use crate::report::curves::{bin_samples, default_window, mean_curve};
    use crate::report::runs::load_run;
    let metric = plan.experiment.score.metric();
    let mut arms: Vec<(String, Vec<crate::report::runs::Run>)> = Vec::new();
    for arm in &plan.experiment.arms {
        let runs = plan
            .runs
            .iter()
            .filter(|r| r.arm == arm.name && r.dir.join("metrics.jsonl").exists())
            .map(|r| load_run(&r.dir))
            .collect::<Result<Vec<_>>>()?;
        if !runs.is_empty() {
            arms.push((arm.name.to_string(), runs));
        }
    }
    let all: Vec<crate::report::runs::Run> = arms.iter().flat_map(|a| a.1.clone()).collect();
    if all.is_empty() {
        return Ok(None);
    }
    let window = default_window(&all);
    let mut series = Vec::new();
    for (label, runs) in &arms {
        let binned = runs
            .iter()
            .map(|r| Ok(bin_samples(&r.samples(metric)?, window)))
            .collect::<Result<Vec<_>>>()?;
        series.push(crate::report::Series {
            label: label.clone(),
            runs: runs.len(),
            points: mean_curve(&binned, window),
        });
    }
    if series.iter().all(|s| s.points.is_empty()) {
        // No episode has ended in any run yet: nothing to draw.
        return Ok(None);
    }
    let chart = crate::report::Chart {
        title: format!(
            "{} ({}): {metric}, mean ± stderr over seeds, {}-step windows",
            plan.experiment.name,
            plan.experiment.figure,
            crate::report::plot::format_steps(window as f64)
        ),
        x_label: "agent steps (summed over envs)".into(),
        y_label: crate::report::plot::metric_label(metric),
        size: (1200, 720),
    };
    let path = out.join("curves.png");
    crate::report::draw_curves(&series, &chart, &path)?;
    Ok(Some(path))
}
