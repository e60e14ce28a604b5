//! `gpucur experiment`: plan (library), then run each run's commands as child `gpucur`
//! processes, `--jobs` at a time with the CPU threads split between them, then summarise.
//!
//! A child's stdout and stderr go to `{run}/{train,resume,eval}.log`; an evaluation's JSON line
//! becomes `{run}/eval.json`. The children run in their own process group; a Ctrl-C, SIGINT or
//! SIGTERM to the experiment (to its pid alone, as a scheduler sends it) is passed on to them as
//! one SIGTERM: a training child checkpoints and stops, and the experiment stops after it;
//! running it again resumes.

use std::collections::HashMap;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Parser;
use gpucur::experiment::plan::{EVAL_FILE, PlanOptions};
use gpucur::experiment::summary::{draw, markdown, summarise};
use gpucur::experiment::{Plan, PlannedRun, experiment as find_experiment, experiments};
use gpucur::train::run_dir::write_atomic;

use crate::cli::{self, ExperimentArgs};

/// Flags the experiment sets itself, refused after `--`.
const MANAGED: [&str; 7] = [
    "--seed",
    "--steps",
    "--out",
    "--resume",
    "--init",
    "--backend",
    "--runs-dir",
];

pub fn experiment(a: ExperimentArgs) -> Result<()> {
    if a.list {
        list();
        return Ok(());
    }
    let name = a.name.clone().expect("clap requires NAME without --list");
    let e = find_experiment(&name)?;
    check_train_flags(&a.train_flags)?;
    if a.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    let steps = a
        .steps
        .as_deref()
        .map(gpucur::bench::parse_count)
        .transpose()
        .context("--steps")?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(&name));
    let opts = PlanOptions {
        seeds: a.seeds,
        steps,
        out: out.clone(),
        backend: a.backend.to_string(),
        eval_episodes: a.eval_episodes,
        train_flags: a.train_flags.clone(),
        arms: a.arms.clone(),
    };
    let plan = Plan::new(&e, &opts)?;
    print_plan(&plan);
    if a.dry_run {
        return Ok(());
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let t0 = Instant::now();
    execute(&plan, a.jobs)?;
    // Read the directories again: what the runs wrote is the record.
    let plan = Plan::new(&e, &opts)?;
    let s = summarise(&plan)?;
    let json = serde_json::to_string_pretty(&s)?;
    write_atomic(&out.join("summary.json"), json.as_bytes())?;
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let mut md = markdown(&s, &command, &machine(&a));
    if let Some(png) = draw(&plan, &out)? {
        md.push_str(&format!(
            "\nTraining curves ({}, from each run's metrics.jsonl): `{}`\n",
            e.score.metric(),
            png.file_name().unwrap_or_default().to_string_lossy()
        ));
    }
    write_atomic(&out.join("summary.md"), md.as_bytes())?;
    println!("{md}");
    eprintln!(
        "experiment {name}: {} runs in {:.1} min; summary in {}",
        plan.runs.len(),
        t0.elapsed().as_secs_f64() / 60.0,
        out.join("summary.md").display()
    );
    Ok(())
}

fn machine(a: &ExperimentArgs) -> String {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!(
        "{threads} CPU threads, backend {}, {} job(s) at a time",
        a.backend, a.jobs
    )
}

fn list() {
    for e in experiments() {
        println!(
            "{:<18} {:<9} {} agent steps per arm\n  {}",
            e.name,
            e.figure,
            gpucur::experiment::summary::fmt_steps(e.steps),
            e.about
        );
        for arm in &e.arms {
            let flags = [e.common, arm.flags].concat().join(" ");
            let from = match (arm.kind, arm.init_from) {
                (gpucur::experiment::registry::ArmKind::Random, _) => " (random policy)".into(),
                (gpucur::experiment::registry::ArmKind::EvalOf(s), _) => format!(" ({s} as is)"),
                (_, Some(s)) => format!(" (from {s})"),
                _ => String::new(),
            };
            println!("    {:<18} {flags}{from}  — paper: {}", arm.name, arm.paper);
        }
    }
}

/// Refuse the flags the experiment sets, and anything `gpucur train` would refuse to parse.
fn check_train_flags(flags: &[String]) -> Result<()> {
    for f in flags {
        let key = f.split('=').next().unwrap_or(f);
        if MANAGED.contains(&key) {
            bail!("{key} is set by the experiment for each run; drop it from the flags after --");
        }
    }
    let argv = ["gpucur", "train"]
        .into_iter()
        .map(String::from)
        .chain(flags.iter().cloned());
    cli::Cli::try_parse_from(argv).map(|_| ()).map_err(|e| {
        anyhow::anyhow!(
            "the train flags after --: {}",
            e.render().to_string().trim()
        )
    })
}

fn print_plan(plan: &Plan) {
    eprintln!(
        "experiment {} ({}): {} runs, {} already done, under {}",
        plan.experiment.name,
        plan.experiment.figure,
        plan.runs.len(),
        plan.done(),
        plan.options.out.display()
    );
    for r in &plan.runs {
        eprintln!("  {}: {}", r.dir.display(), r.state);
        for s in &r.steps_to_do {
            eprintln!("    gpucur {}", s.args.join(" "));
        }
    }
}

/// What the workers share.
#[derive(Default)]
struct Board {
    pending: Vec<usize>,
    running: usize,
    done: Vec<usize>,
    failed: Vec<(usize, String)>,
}

/// Run every run's steps, `jobs` runs at a time; a run waits for the one it needs.
fn execute(plan: &Plan, jobs: usize) -> Result<()> {
    let by_dir: HashMap<&Path, usize> = plan
        .runs
        .iter()
        .enumerate()
        .map(|(i, r)| (r.dir.as_path(), i))
        .collect();
    let dep: Vec<Option<usize>> = plan
        .runs
        .iter()
        .map(|r| r.needs.as_deref().and_then(|d| by_dir.get(d).copied()))
        .collect();
    let board = Mutex::new(Board {
        pending: (0..plan.runs.len()).collect(),
        ..Board::default()
    });
    let wake = Condvar::new();
    let stop = crate::signals::install(
        "stopping the running trainings after their update (each writes a checkpoint)",
    )?
    .flag;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = (cores / jobs).max(1);
    std::thread::scope(|sc| {
        for _ in 0..jobs.min(plan.runs.len()) {
            sc.spawn(|| worker(plan, &dep, &board, &wake, &stop, threads));
        }
    });
    let b = board.into_inner().expect("no worker panicked");
    if stop.load(Ordering::SeqCst) {
        bail!("interrupted; run the same command again to resume");
    }
    if !b.failed.is_empty() {
        let lines: Vec<String> = b
            .failed
            .iter()
            .map(|(i, why)| format!("{}: {why}", plan.runs[*i].dir.display()))
            .collect();
        bail!("{} run(s) failed:\n  {}", lines.len(), lines.join("\n  "));
    }
    Ok(())
}

fn worker(
    plan: &Plan,
    dep: &[Option<usize>],
    board: &Mutex<Board>,
    wake: &Condvar,
    stop: &AtomicBool,
    threads: usize,
) {
    loop {
        let i = {
            let mut b = board.lock().expect("board lock");
            loop {
                if stop.load(Ordering::SeqCst) || b.pending.is_empty() {
                    return;
                }
                // A run whose dependency failed fails too.
                let failed: Vec<usize> = b.failed.iter().map(|f| f.0).collect();
                if let Some(k) = b
                    .pending
                    .iter()
                    .position(|&i| dep[i].is_some_and(|d| failed.contains(&d)))
                {
                    let i = b.pending.remove(k);
                    b.failed.push((i, "the run it starts from failed".into()));
                    wake.notify_all();
                    continue;
                }
                let ready = b
                    .pending
                    .iter()
                    .position(|&i| dep[i].is_none_or(|d| b.done.contains(&d)));
                match ready {
                    Some(k) => {
                        b.running += 1;
                        break b.pending.remove(k);
                    }
                    None => b = wake.wait(b).expect("board lock"),
                }
            }
        };
        let result = run_one(&plan.runs[i], threads, stop);
        let mut b = board.lock().expect("board lock");
        b.running -= 1;
        match result {
            Ok(()) => b.done.push(i),
            Err(e) => b.failed.push((i, format!("{e:#}"))),
        }
        wake.notify_all();
    }
}

/// Run one run's steps in order, each a child `gpucur` with its log in the run directory.
fn run_one(r: &PlannedRun, threads: usize, stop: &AtomicBool) -> Result<()> {
    std::fs::create_dir_all(&r.dir).with_context(|| format!("creating {}", r.dir.display()))?;
    let exe = std::env::current_exe().context("finding the gpucur binary")?;
    for s in &r.steps_to_do {
        if stop.load(Ordering::SeqCst) {
            bail!("interrupted");
        }
        let log_path = r.dir.join(format!("{}.log", s.what));
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .with_context(|| format!("opening {}", log_path.display()))?;
        let t0 = Instant::now();
        eprintln!(
            "{} {}: {} (log {})",
            stamp(),
            r.dir.display(),
            s.what,
            log_path.display()
        );
        let stdout = if s.what == "eval" {
            Stdio::piped()
        } else {
            Stdio::from(log.try_clone()?)
        };
        // Its own process group: a terminal's Ctrl-C reaches only this process, which passes
        // one SIGTERM on (below), so the child checkpoints instead of seeing two signals.
        let child = Command::new(&exe)
            .args(&s.args)
            .env("RAYON_NUM_THREADS", threads.to_string())
            .stdout(stdout)
            .stderr(Stdio::from(log))
            .process_group(0)
            .spawn()
            .with_context(|| format!("starting gpucur {}", s.what))?;
        let out = wait_passing_stop(child, stop)?;
        if stop.load(Ordering::SeqCst) {
            bail!("interrupted");
        }
        if !out.status.success() {
            bail!(
                "gpucur {} exited with {}; see {}",
                s.what,
                out.status,
                log_path.display()
            );
        }
        if stop.load(Ordering::SeqCst) {
            bail!("interrupted");
        }
        if s.what == "eval" {
            save_eval(&r.dir, &out.stdout)?;
        }
        eprintln!(
            "{} {}: {} done in {:.1} min",
            stamp(),
            r.dir.display(),
            s.what,
            t0.elapsed().as_secs_f64() / 60.0
        );
    }
    Ok(())
}

/// Wait for `child`, sending it one SIGTERM if a stop is requested meanwhile.
fn wait_passing_stop(
    child: std::process::Child,
    stop: &AtomicBool,
) -> Result<std::process::Output> {
    let pid = child.id() as libc::pid_t;
    let done = AtomicBool::new(false);
    let out = std::thread::scope(|sc| {
        sc.spawn(|| {
            while !done.load(Ordering::SeqCst) {
                if stop.load(Ordering::SeqCst) {
                    // SAFETY: kill(2) on the pid of our child, which is unreaped, or reaped an instant ago
                    // (too soon for the kernel to hand the pid out again).
                    unsafe { libc::kill(pid, libc::SIGTERM) };
                    return;
                }
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
        });
        let out = child.wait_with_output();
        done.store(true, Ordering::SeqCst);
        out
    })?;
    Ok(out)
}

fn save_eval(dir: &Path, stdout: &[u8]) -> Result<()> {
    let text = String::from_utf8_lossy(stdout);
    let line = text
        .lines()
        .rfind(|l| l.trim_start().starts_with('{'))
        .context("gpucur eval printed no JSON")?;
    let v: serde_json::Value = serde_json::from_str(line).context("gpucur eval's JSON")?;
    let pretty = serde_json::to_string_pretty(&v)?;
    write_atomic(&dir.join(EVAL_FILE), pretty.as_bytes())?;
    Ok(())
}

fn stamp() -> String {
    let s = gpucur::provenance::unix_secs();
    format!("[{:02}:{:02}:{:02}]", s / 3600 % 24, s / 60 % 60, s % 60)
}
