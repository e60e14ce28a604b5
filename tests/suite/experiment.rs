//! `gpucur experiment`: the plan (runs per arm and seed, the commands each needs, dependencies),
//! a tiny experiment end to end (run dirs, evaluations, summary; a second run skips all), and
//! clear errors for bad input.

use std::path::{Path, PathBuf};
use std::process::Command;

use gpucur::experiment::plan::PlanOptions;
use gpucur::experiment::{Plan, experiment, experiments};

fn tmp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("gpucur-exp-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

fn opts(out: &Path, seeds: u32, steps: Option<u64>) -> PlanOptions {
    PlanOptions {
        seeds,
        steps,
        out: out.to_path_buf(),
        backend: "cpu".into(),
        eval_episodes: 4,
        train_flags: vec!["--channels".into(), "4".into()],
        arms: vec![],
    }
}

fn gpucur(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_gpucur"))
        .args(args)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    assert!(
        !text.contains("panicked"),
        "gpucur {args:?} panicked:\n{text}"
    );
    (out.status.success(), text)
}

#[test]
fn the_plan_has_one_run_per_arm_and_seed_with_its_commands() {
    let out = tmp("plan");
    let e = experiment("fig9-transfer").unwrap();
    let p = Plan::new(&e, &opts(&out, 2, Some(1_000_000))).unwrap();
    let names: Vec<String> = p
        .runs
        .iter()
        .map(|r| format!("{}/{}", r.arm, r.seed))
        .collect();
    assert_eq!(
        names,
        [
            "pretrain/0",
            "pretrain/1",
            "fine-tuned/0",
            "fine-tuned/1",
            "scratch/0",
            "scratch/1"
        ]
    );
    let pre = &p.runs[0];
    assert_eq!(pre.steps, 500_000, "pre-training is half the budget");
    assert_eq!(pre.steps_to_do.len(), 2);
    let train = pre.steps_to_do[0].args.join(" ");
    assert!(train.starts_with("train --map pretrain --task dense --no-reward --channels 4"));
    assert!(
        train.contains("--seed 0 --steps 500000 --backend cpu"),
        "{train}"
    );
    assert!(train.ends_with(&format!("--out {}", out.join("pretrain__s0").display())));
    assert_eq!(pre.steps_to_do[1].what, "eval");
    let tuned = &p.runs[3];
    assert_eq!(
        tuned.needs.as_deref(),
        Some(out.join("pretrain__s1").as_path())
    );
    let t = tuned.steps_to_do[0].args.join(" ");
    assert!(
        t.contains(&format!("--init {}", out.join("pretrain__s1").display())),
        "{t}"
    );
    assert!(t.contains("--seed 1 --steps 1000000"), "{t}");
    assert!(p.runs[4].needs.is_none());

    // Random and as-is arms are evaluated only (coverage experiments also draw the map).
    let f8 = Plan::new(&experiment("fig8-coverage").unwrap(), &opts(&out, 1, None)).unwrap();
    let random = f8.runs.iter().find(|r| r.arm == "random").unwrap();
    assert_eq!(random.steps_to_do.len(), 2, "eval, then the coverage map");
    let cov = random.steps_to_do[1].args.join(" ");
    assert!(
        cov.starts_with("coverage --random --task sparse --no-reward"),
        "{cov}"
    );
    assert!(cov.ends_with(&format!(
        "--out {}",
        out.join("random__s0/coverage.png").display()
    )));
    let ev = random.steps_to_do[0].args.join(" ");
    assert!(
        ev.starts_with("eval --random --task sparse --no-reward --episodes 4"),
        "{ev}"
    );
    let mut o = opts(&out, 1, None);
    o.arms = vec!["level2-as-is".into()];
    let t1 = Plan::new(&experiment("table1-mario").unwrap(), &o).unwrap();
    let arms: Vec<&str> = t1.runs.iter().map(|r| r.arm.as_str()).collect();
    assert_eq!(
        arms,
        ["level1", "level2-as-is"],
        "--arms brings the arm it needs"
    );
    let ev = t1.runs[1].steps_to_do[0].args.join(" ");
    assert!(ev.contains("--env platformer --level 2"), "{ev}");
    assert!(ev.contains(&format!(
        "--checkpoint {}",
        out.join("level1__s0").display()
    )));

    // Every experiment plans, and every train command parses as `gpucur train` flags.
    for e in experiments() {
        let p = Plan::new(&e, &opts(&out, 1, Some(1000))).unwrap();
        assert_eq!(p.runs.len(), e.arms.len(), "{}", e.name);
        for r in &p.runs {
            for s in r.steps_to_do.iter().filter(|s| s.what == "train") {
                let mut args: Vec<&str> = s.args.iter().map(String::as_str).collect();
                args.push("--dry-run-parse-only");
                let (_, text) = gpucur(&args);
                assert!(
                    text.contains("--dry-run-parse-only"),
                    "{}: {:?} does not parse up to the end:\n{text}",
                    e.name,
                    s.args
                );
            }
        }
    }
}

#[test]
fn a_tiny_experiment_trains_evaluates_summarises_and_skips_when_run_again() {
    let out = tmp("tiny");
    let o = out.to_str().unwrap();
    let args = [
        "experiment",
        "fig5-dense",
        "--arms",
        "icm,none",
        "--seeds",
        "2",
        "--steps",
        "256",
        "--eval-episodes",
        "4",
        "--backend",
        "cpu",
        "--jobs",
        "2",
        "--out",
        o,
        "--",
        "--envs",
        "2",
        "--rollout",
        "16",
        "--channels",
        "4",
        "--ff-hidden",
        "16",
        "--icm-hidden",
        "16",
        "--timeout-tics",
        "40",
    ];
    let (ok, text) = gpucur(&args);
    assert!(ok, "{text}");
    for run in ["icm__s0", "icm__s1", "none__s0", "none__s1"] {
        let d = out.join(run);
        for f in [
            "config.json",
            "metrics.jsonl",
            "eval.json",
            "train.log",
            "eval.log",
        ] {
            assert!(d.join(f).exists(), "{run}/{f} missing:\n{text}");
        }
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["experiment"], "fig5-dense");
    let arms = s["arms"].as_array().unwrap();
    assert_eq!(arms.len(), 2);
    for a in arms {
        let seeds = a["seeds"].as_array().unwrap();
        assert_eq!(seeds.len(), 2);
        for x in seeds {
            assert_eq!(x["steps"], 256);
            assert_eq!(x["episodes"], 4);
            assert!(x["score"].as_f64().is_some());
        }
    }
    let (w, h, ch, px) = gpucur::env::canvas::read_png(&out.join("curves.png")).unwrap();
    assert_eq!((w, h, ch), (1200, 720, 3));
    let colours: std::collections::HashSet<&[u8]> = px.chunks(3).collect();
    assert!(colours.len() > 8, "curves.png looks blank");
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        md.contains("| icm | 2/2 |") && md.contains("| none | 2/2 |"),
        "{md}"
    );

    let stamp = |p: &Path| std::fs::metadata(p).unwrap().modified().unwrap();
    let eval0 = stamp(&out.join("icm__s0/eval.json"));
    let log0 = std::fs::read_to_string(out.join("icm__s0/train.log")).unwrap();
    let (ok, text) = gpucur(&args);
    assert!(ok, "{text}");
    assert!(text.contains("4 runs, 4 already done"), "{text}");
    assert_eq!(stamp(&out.join("icm__s0/eval.json")), eval0);
    assert_eq!(
        std::fs::read_to_string(out.join("icm__s0/train.log")).unwrap(),
        log0
    );

    // A bigger budget resumes the runs instead of starting them again.
    let mut more = args.to_vec();
    more[7] = "512";
    more[3] = "icm";
    more[5] = "1";
    let (ok, text) = gpucur(&more);
    assert!(ok, "{text}");
    assert!(
        text.contains(&format!("train --resume {}", out.join("icm__s0").display())),
        "{text}"
    );
    assert!(out.join("icm__s0/resume.log").exists());
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn experiment_refuses_bad_input_with_clear_messages() {
    let out = tmp("bad");
    let o = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["experiment", "fig7"], "unknown experiment \"fig7\""),
        (
            &["experiment", "fig5-dense", "--arms", "icm,rnd", "--dry-run"],
            "no arm \"rnd\"",
        ),
        (
            &["experiment", "fig5-dense", "--dry-run", "--", "--seed", "3"],
            "--seed is set by the experiment",
        ),
        (
            &[
                "experiment",
                "fig5-dense",
                "--dry-run",
                "--",
                "--chanels",
                "3",
            ],
            "unexpected argument '--chanels'",
        ),
        (
            &["experiment", "fig5-dense", "--seeds", "0", "--dry-run"],
            "--seeds must be at least 1",
        ),
        (
            &["experiment", "fig5-dense", "--steps", "many", "--dry-run"],
            "is not a count",
        ),
        (
            &["experiment", "fig5-dense", "--jobs", "0"],
            "--jobs must be at least 1",
        ),
    ];
    for (args, want) in cases {
        let (ok, text) = gpucur(args);
        assert!(
            !ok && text.contains(want),
            "{args:?}: want {want:?}, got:\n{text}"
        );
    }
    // A run directory with a config but no checkpoint is named, not silently redone.
    let broken = out.join("icm__s0");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("config.json"), "{}").unwrap();
    let (ok, text) = gpucur(&[
        "experiment",
        "fig5-dense",
        "--arms",
        "icm",
        "--seeds",
        "1",
        "--out",
        o,
        "--dry-run",
    ]);
    assert!(
        !ok && text.contains("holds a config.json but no checkpoint"),
        "{text}"
    );
    std::fs::remove_dir_all(&out).ok();
}

/// A signal to the experiment's pid alone (a scheduler's, or `kill -INT`), not to its process
/// group, reaches the training child: it checkpoints at the update it is in and the experiment
/// exits in seconds, saying how to resume.
#[test]
fn sigint_to_the_experiment_alone_checkpoints_its_training_child() {
    let out = tmp("sigint");
    let o = out.to_str().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_gpucur"))
        .args([
            "experiment",
            "fig5-dense",
            "--arms",
            "icm",
            "--seeds",
            "1",
            "--steps",
            "100M",
            "--backend",
            "cpu",
            "--jobs",
            "1",
            "--out",
            o,
            "--",
            "--envs",
            "2",
            "--rollout",
            "16",
            "--channels",
            "4",
            "--ff-hidden",
            "16",
            "--icm-hidden",
            "16",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let metrics = out.join("icm__s0").join("metrics.jsonl");
    let t0 = std::time::Instant::now();
    // Wait until the child has finished a few updates.
    while std::fs::read_to_string(&metrics).map_or(0, |m| m.lines().count()) < 3 {
        assert!(
            t0.elapsed().as_secs() < 120,
            "the training child never logged an update"
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    // SAFETY: kill(2) with the pid of our own child process.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let t1 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t1.elapsed().as_secs() < 30,
            "the experiment did not stop after SIGINT"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert!(
        !status.success(),
        "an interrupted experiment exits non-zero"
    );
    assert!(err.contains("interrupted"), "{err}");
    let log = std::fs::read_to_string(out.join("icm__s0").join("train.log")).unwrap();
    assert!(
        log.contains("stopped by") && log.contains("at step"),
        "the child did not checkpoint:\n{log}"
    );
    let ckpts = std::fs::read_dir(out.join("icm__s0").join("checkpoints"))
        .unwrap()
        .count();
    assert!(ckpts >= 1, "no checkpoint written");
    std::fs::remove_dir_all(&out).ok();
}
