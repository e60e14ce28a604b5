//! What a run survives: corrupt checkpoints (checksum, fallback on resume), SIGTERM, failed
//! checkpoint writes, and a default backend that is quiet on a machine without a GPU.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use gpucur::algo::{Curiosity, LearnerConfig, Preset};
use gpucur::env::{EnvConfig, EnvKind};
use gpucur::gpu::{Backend, BackendChoice};
use gpucur::model::ModelConfig;
use gpucur::model::policy::PolicyKind;
use gpucur::train::run_dir::{self, Container, RunDir, TmpFile};
use gpucur::train::{self, TrainConfig, Trainer};

pub fn tmp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("gpucur-rel-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

/// A tiny maze run on the CPU: `updates` updates of `envs × rollout` steps.
pub fn tiny(envs: usize, rollout: usize, updates: u64) -> TrainConfig {
    let mut learner = LearnerConfig::preset_with(Preset::Reference, EnvKind::Maze, Curiosity::Icm);
    learner.policy = PolicyKind::Lstm;
    learner.model = ModelConfig {
        channels: 4,
        lstm_hidden: 16,
        ff_hidden: 16,
        icm_hidden: 16,
    };
    TrainConfig {
        env: EnvConfig {
            task: "dense".into(),
            timeout_tics: Some(40),
            ..EnvConfig::default()
        },
        num_envs: envs,
        total_steps: updates * (envs * rollout) as u64,
        rollout,
        seed: 3,
        backend: BackendChoice::Cpu,
        preset: Preset::Reference,
        learner,
        checkpoint_every: 1,
        checkpoint_minutes: 0.0,
    }
}

/// The same tiny model as CLI flags.
const TINY_FLAGS: &[&str] = &[
    "--envs",
    "2",
    "--rollout",
    "5",
    "--channels",
    "4",
    "--lstm-hidden",
    "16",
    "--ff-hidden",
    "16",
    "--icm-hidden",
    "16",
    "--task",
    "dense",
];

fn metrics_without_time(dir: &Path) -> Vec<serde_json::Value> {
    crate::common::jsonl(&dir.join("metrics.jsonl"))
        .into_iter()
        .map(|mut v| {
            let o = v.as_object_mut().unwrap();
            o.remove("time");
            o.remove("charts/SPS");
            v
        })
        .collect()
}

/// A flipped byte anywhere in a checkpoint (header, learner, envs' state, checksum) is an
/// error naming the file; on disk, `eval` of that file fails with the same message.
#[test]
fn flipped_byte_anywhere_in_a_checkpoint_is_detected() {
    let mut t = Trainer::new(tiny(2, 5, 1), Backend::Cpu).unwrap();
    t.update_once().unwrap();
    let bytes = t.checkpoint().unwrap().to_bytes();
    let name = Path::new("run/checkpoints/ckpt_000000001.bin");
    assert!(Container::from_bytes(&bytes, name).is_ok());
    // Every byte of the first and last 2 KiB, and 3000 more spread over the file, each with
    // three different flips.
    let n = bytes.len();
    let mut positions: Vec<usize> = (0..2048.min(n)).chain(n.saturating_sub(2048)..n).collect();
    positions.extend((0..3000).map(|i| i * n / 3000));
    for (k, &i) in positions.iter().enumerate() {
        for x in [0x01u8, 0x80, (k as u8) | 1] {
            let mut b = bytes.clone();
            b[i] ^= x;
            let e = Container::from_bytes(&b, name).expect_err("a flipped byte loaded");
            assert!(e.to_string().contains("ckpt_000000001.bin"), "{e}");
        }
    }
    let dir = tmp("flip");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("ckpt.bin");
    let mut b = bytes.clone();
    b[n / 2] ^= 0x10;
    std::fs::write(&file, &b).unwrap();
    let out = gpucur_cmd(&["eval", "--backend", "cpu", "--episodes", "1"], &file);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("checkpoint is corrupt") && err.contains("ckpt.bin"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

fn gpucur_cmd(args: &[&str], checkpoint: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gpucur"))
        .args(args)
        .arg("--checkpoint")
        .arg(checkpoint)
        .output()
        .unwrap()
}

/// The newest checkpoint corrupt: resume warns, continues from the one before, and the run's
/// metrics and weights equal an uninterrupted run's.
#[test]
fn resume_falls_back_past_a_corrupt_newest_checkpoint_and_equals_uninterrupted() {
    let (da, db) = (tmp("fallback-a"), tmp("fallback-b"));
    let stop = AtomicBool::new(false);
    let mut a = Trainer::new(tiny(2, 5, 6), Backend::Cpu).unwrap();
    let mut ra = RunDir::create(&da, &train::config_json(&a)).unwrap();
    train::run(&mut a, &mut ra, &stop, &mut |_, _| {}).unwrap();

    let mut b = Trainer::new(tiny(2, 5, 6), Backend::Cpu).unwrap();
    let mut rb = RunDir::create(&db, &train::config_json(&b)).unwrap();
    let out = train::run(&mut b, &mut rb, &stop, &mut |_, r| {
        if r.progress.update == 4 {
            stop.store(true, Ordering::SeqCst);
        }
    })
    .unwrap();
    assert_eq!(out, train::Outcome::Stopped);
    drop((b, rb));
    let newest = run_dir::list_checkpoints(&db).unwrap().pop().unwrap();
    assert!(newest.ends_with("ckpt_000000004.bin"), "{newest:?}");
    let mut bytes = std::fs::read(&newest).unwrap();
    let mid = bytes.len() / 3;
    bytes[mid] ^= 0x04;
    std::fs::write(&newest, bytes).unwrap();

    let r = train::resume(&db, Backend::Cpu).unwrap();
    assert_eq!(r.trainer.progress.update, 3);
    let w = r.checkpoint.warnings();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].starts_with("warning: skipping checkpoint")
            && w[0].contains("ckpt_000000004.bin")
            && w[0].contains("checkpoint is corrupt")
            && w[0].contains("ckpt_000000003.bin"),
        "{}",
        w[0]
    );
    let (mut b, mut rb) = (r.trainer, r.dir);
    stop.store(false, Ordering::SeqCst);
    assert_eq!(
        train::run(&mut b, &mut rb, &stop, &mut |_, _| {}).unwrap(),
        train::Outcome::Finished
    );
    assert_eq!(metrics_without_time(&da), metrics_without_time(&db));
    assert_eq!(metrics_without_time(&db).len(), 6);
    assert_eq!(a.learner.to_bytes().unwrap(), b.learner.to_bytes().unwrap());
    std::fs::remove_dir_all(&da).unwrap();
    std::fs::remove_dir_all(&db).unwrap();
}

/// A temporary file on a disk that fills up after 1000 bytes.
struct FullDisk(std::fs::File, usize);

impl Write for FullDisk {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.1 == 0 {
            return Err(std::io::Error::from_raw_os_error(libc::ENOSPC));
        }
        let n = buf.len().min(self.1);
        self.1 -= n;
        self.0.write(&buf[..n])
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

impl TmpFile for FullDisk {
    fn sync(&mut self) -> std::io::Result<()> {
        self.0.sync_all()
    }
}

fn full_disk(p: &Path) -> std::io::Result<Box<dyn TmpFile>> {
    Ok(Box::new(FullDisk(std::fs::File::create(p)?, 1000)))
}

fn read_only(_: &Path) -> std::io::Result<Box<dyn TmpFile>> {
    Err(std::io::Error::from_raw_os_error(libc::EROFS))
}

/// A checkpoint write that fails (disk full mid-file, read-only directory) stops the run with
/// an error naming the checkpoint; the previous checkpoint is intact and restores, and no
/// temporary file is left behind.
#[test]
fn failed_checkpoint_write_stops_the_run_and_keeps_the_previous_one() {
    for (what, writer) in [
        ("full", full_disk as run_dir::OpenTmp),
        ("ro", read_only as run_dir::OpenTmp),
    ] {
        let dir = tmp(&format!("failwrite-{what}"));
        let stop = AtomicBool::new(false);
        // Two updates with checkpoints, then the disk fails: the next write is update 3's.
        let mut t = Trainer::new(tiny(2, 5, 2), Backend::Cpu).unwrap();
        let mut rd = RunDir::create(&dir, &train::config_json(&t)).unwrap();
        train::run(&mut t, &mut rd, &stop, &mut |_, _| {}).unwrap();
        let before = run_dir::list_checkpoints(&dir).unwrap();
        let last = before.last().unwrap().clone();
        let last_bytes = std::fs::read(&last).unwrap();
        t.cfg.total_steps *= 3;
        rd.set_checkpoint_writer(writer);
        let e = train::run(&mut t, &mut rd, &stop, &mut |_, _| {})
            .expect_err("a failing checkpoint write must stop the run");
        let msg = e.to_string();
        assert!(
            msg.contains("ckpt_000000003.bin")
                && msg.contains("writing the checkpoint failed")
                && msg.contains(&format!(
                    "the previous checkpoint {} is intact",
                    last.display()
                )),
            "{msg}"
        );
        assert_eq!(
            t.progress.update, 3,
            "the run went on after the failed write"
        );
        assert_eq!(run_dir::list_checkpoints(&dir).unwrap(), before);
        assert_eq!(std::fs::read(&last).unwrap(), last_bytes);
        let c = Container::read(&last).unwrap();
        Trainer::restore(&c, &last, Backend::Cpu).unwrap();
        let leftovers: Vec<_> = std::fs::read_dir(dir.join("checkpoints"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .filter(|n| n.to_string_lossy().contains(".tmp"))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

fn rows(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("metrics.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// SIGTERM to a training process: it finishes the update, writes a checkpoint at that update,
/// flushes the metrics and exits with 143 within seconds; the run resumes from there.
#[test]
fn sigterm_checkpoints_the_current_update_and_exits() {
    let dir = tmp("sigterm");
    let mut child = Command::new(env!("CARGO_BIN_EXE_gpucur"))
        .args(["train", "--backend", "cpu", "--steps", "100000000"])
        .args(TINY_FLAGS)
        .arg("--out")
        .arg(&dir)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while rows(&dir).len() < 2 {
        assert!(t0.elapsed() < Duration::from_secs(120), "no progress");
        std::thread::sleep(Duration::from_millis(50));
    }
    // SAFETY: kill(2) on our own, still running, child.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let t1 = Instant::now();
    let status = child.wait().unwrap();
    let took = t1.elapsed();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert!(took < Duration::from_secs(10), "took {took:?} to exit");
    assert_eq!(status.code(), Some(143), "{err}");
    assert!(err.contains("SIGTERM: stopping after this update"), "{err}");
    assert!(err.contains("stopped by SIGTERM at step"), "{err}");
    let last = rows(&dir).last().unwrap()["update"].as_u64().unwrap();
    let ckpt = run_dir::list_checkpoints(&dir).unwrap().pop().unwrap();
    let c = Container::read(&ckpt).unwrap();
    let p: train::Progress = serde_json::from_slice(c.require("progress", &ckpt).unwrap()).unwrap();
    assert_eq!(p.update, last, "checkpoint and metrics disagree");
    assert_eq!(ckpt, dir.join(format!("checkpoints/ckpt_{last:09}.bin")));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Ctrl-C (SIGINT) stops the same way with status 130. The same signal twice within
/// `REPEAT_GRACE` (1 s; GNU `timeout` sends its signal to the command and then to its process
/// group) is one stop request: the run still writes its checkpoint. A second signal 1.5 s after
/// the first, while the update runs, exits at once.
#[test]
fn sigint_stops_with_130_and_a_second_signal_exits_at_once() {
    // Short updates where the stop only has to finish one; for "twice", the `fast` preset at
    // 64 envs × 512 steps (32,768 transitions, about 10 s per rollout and update on 2 cores),
    // so that a signal 1.5 s after the first row lands while the update runs on a machine
    // several times faster too.
    let short = ["--envs", "32", "--rollout", "20", "--channels", "16"];
    let long = [
        "--preset",
        "fast",
        "--envs",
        "64",
        "--rollout",
        "512",
        "--channels",
        "16",
    ];
    // (case, size, delay before a second signal if any)
    let cases = [
        ("once", &short[..], None),
        ("repeat", &short[..], Some(Duration::from_millis(1))),
        ("twice", &long[..], Some(Duration::from_millis(1500))),
    ];
    for (case, size, second) in cases {
        let dir = tmp(&format!("sigint-{case}"));
        let mut child = Command::new(env!("CARGO_BIN_EXE_gpucur"))
            .args([
                "train",
                "--backend",
                "cpu",
                "--steps",
                "100000000",
                "--task",
                "dense",
            ])
            .args(size)
            .arg("--out")
            .arg(&dir)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let t0 = Instant::now();
        while rows(&dir).is_empty() {
            assert!(t0.elapsed() < Duration::from_secs(120), "no progress");
            std::thread::sleep(Duration::from_millis(20));
        }
        let pid = child.id() as libc::pid_t;
        // SAFETY: kill(2) on our own, still running, child.
        unsafe { libc::kill(pid, libc::SIGINT) };
        if let Some(d) = second {
            std::thread::sleep(d);
            // SAFETY: as above; a stopping child waits for its update to end.
            unsafe { libc::kill(pid, libc::SIGTERM) };
        }
        let status = child.wait().unwrap();
        let mut err = String::new();
        std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
        if case == "twice" {
            assert_eq!(status.code(), Some(143), "{err}");
            assert!(
                err.contains("second signal (SIGTERM): exiting at once"),
                "{err}"
            );
            assert!(!err.contains("stopped by"), "{err}");
        } else {
            assert_eq!(status.code(), Some(130), "{case}: {err}");
            assert!(
                err.contains("stopped by Ctrl-C (SIGINT) at step"),
                "{case}: {err}"
            );
            assert!(!err.contains("second signal"), "{case}: {err}");
            let last = rows(&dir).last().unwrap()["update"].as_u64().unwrap();
            let ckpt = run_dir::list_checkpoints(&dir).unwrap().pop().unwrap();
            assert_eq!(ckpt, dir.join(format!("checkpoints/ckpt_{last:09}.bin")));
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

fn error_lines(out: &Output) -> Vec<String> {
    String::from_utf8_lossy(&out.stderr)
        .lines()
        .filter(|l| l.trim_start().to_lowercase().starts_with("error"))
        .map(String::from)
        .collect()
}

fn quiet(args: &[&str], extra: &[&std::ffi::OsStr]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_gpucur"))
        .args(args)
        .args(extra)
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("NODEVICE_SELECT")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "gpucur {args:?}:\n{err}");
    assert_eq!(
        error_lines(&out),
        Vec::<String>::new(),
        "gpucur {args:?}:\n{err}"
    );
    out
}

/// With the default backend (`auto`) and no display (no `XDG_RUNTIME_DIR`, as on a server),
/// `train`, `eval` and `train --resume` print no stderr line starting with `error`; `auto` says
/// once what it picked, and `--resume` takes the run's recorded backend without probing.
#[test]
fn default_backend_is_quiet_without_a_display() {
    let dir = tmp("quiet");
    let d = dir.as_os_str();
    let mut args = vec!["train", "--steps", "20"];
    args.extend(TINY_FLAGS);
    args.push("--out");
    let out = quiet(&args, &[d]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("backend: auto picked").count(), 1, "{err}");
    let out = quiet(&["eval", "--episodes", "2", "--checkpoint"], &[d]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("backend: auto picked").count(), 1, "{err}");
    let out = quiet(&["train", "--steps", "30", "--resume"], &[d]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("backend: auto"), "resume probed:\n{err}");
    let cfg = run_dir::read_run_config(&dir).unwrap();
    let recorded = cfg["backend"].as_str().unwrap();
    assert!(
        err.contains(&format!("resuming {}", dir.display())),
        "{err}"
    );
    if recorded == "cpu" {
        assert!(err.contains("on cpu"), "{err}");
    }
    quiet(&["eval", "--random", "--episodes", "2"], &[]);
    std::fs::remove_dir_all(&dir).unwrap();
}
