//! The training loop (issue 4): run directories, checkpoints, resume, the device path's
//! host reads, eval, and the CLI's bad-input cases.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;

use burn::tensor::{Int, Tensor};
use gpucur::algo::{Curiosity, LearnerConfig, Preset};
use gpucur::env::{EnvConfig, EnvKind};
use gpucur::gpu::{Backend, BackendChoice};
use gpucur::model::ModelConfig;
use gpucur::model::policy::PolicyKind;
use gpucur::train::run_dir::{self, Container, RunDir};
use gpucur::train::{self, TrainConfig, Trainer};

fn tmp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("gpucur-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

/// A small but complete configuration: the maze's dense task, a narrow network.
fn small(num_envs: usize, rollout: usize, updates: u64) -> TrainConfig {
    let mut learner = LearnerConfig::preset_with(Preset::Reference, EnvKind::Maze, Curiosity::Icm);
    learner.policy = PolicyKind::Lstm;
    learner.model = ModelConfig {
        channels: 8,
        lstm_hidden: 32,
        ff_hidden: 32,
        icm_hidden: 32,
    };
    TrainConfig {
        env: EnvConfig {
            task: "dense".into(),
            timeout_tics: Some(120),
            ..EnvConfig::default()
        },
        num_envs,
        total_steps: updates * (num_envs * rollout) as u64,
        rollout,
        seed: 7,
        backend: BackendChoice::Cpu,
        preset: Preset::Reference,
        learner,
        checkpoint_every: 0,
        checkpoint_minutes: 0.0,
    }
}

/// The policy's logits and values on a fixed batch of observations (the current ones).
fn outputs(t: &mut Trainer) -> Vec<f32> {
    let obs = t.driver.read_obs().unwrap();
    let n = t.cfg.num_envs;
    let state = t.learner.initial_state(n);
    let (out, _) = t.learner.evaluate(obs, state).unwrap();
    let mut v: Vec<f32> = out.logits.into_data().try_into_vec_as::<f32>().unwrap();
    v.extend(out.value.into_data().try_into_vec_as::<f32>().unwrap());
    v
}

fn stats_key(r: &train::UpdateReport) -> Vec<u32> {
    let s = &r.stats;
    [
        s.total_loss,
        s.policy_loss,
        s.value_loss,
        s.inverse_loss,
        s.forward_loss,
        s.entropy,
        s.intrinsic_reward,
        s.approx_kl,
        s.int_reward_std,
    ]
    .iter()
    .map(|x| x.to_bits())
    .collect()
}

#[test]
fn short_cpu_run_writes_config_metrics_and_a_checkpoint_eval_loads() {
    let dir = tmp("run");
    let mut t = Trainer::new(small(4, 5, 4), Backend::Cpu).unwrap();
    let mut rd = RunDir::create(&dir, &train::config_json(&t)).unwrap();
    let stop = AtomicBool::new(false);
    let mut seen = 0;
    let outcome = train::run(&mut t, &mut rd, &stop, &mut |_, _| seen += 1).unwrap();
    assert_eq!(outcome, train::Outcome::Finished);
    assert_eq!(seen, 4);

    // config.json: the resolved config, version, backend, adapter.
    let cfg = config_json(&dir);
    for key in ["gpucur_version", "backend", "adapter", "config", "env_spec"] {
        assert!(cfg.get(key).is_some(), "config.json lacks {key}");
    }
    let back = train::config_from_json(&cfg, &dir).unwrap();
    assert_eq!(back, t.cfg);

    // metrics.jsonl: one row per update, the stable names, increasing global_step.
    let rows = crate::common::jsonl(&dir.join("metrics.jsonl"));
    assert_eq!(rows.len(), 4);
    for (i, row) in rows.iter().enumerate() {
        for name in train::METRIC_NAMES {
            assert!(row.get(*name).is_some(), "row {i} lacks {name}");
        }
        assert_eq!(row["global_step"].as_u64().unwrap(), (i as u64 + 1) * 20);
        assert!(row["losses/inverse"].as_f64().unwrap() > 0.0);
    }

    // Checkpoints: the initial one and the final one; save → load gives identical outputs.
    let ckpts = run_dir::list_checkpoints(&dir).unwrap();
    assert_eq!(ckpts.len(), 2, "{ckpts:?}");
    let latest = run_dir::resolve_checkpoint(&dir).unwrap();
    assert_eq!(latest, rd.checkpoint_path(4));
    let c = Container::read(&latest).unwrap();
    let mut back = Trainer::restore(&c, &latest, Backend::Cpu).unwrap();
    assert_eq!(back.progress, t.progress);
    assert_eq!(outputs(&mut back), outputs(&mut t));
    assert_eq!(
        back.driver.env.state_bytes().unwrap(),
        t.driver.env.state_bytes().unwrap()
    );

    // eval loads the run directory (its latest checkpoint).
    let learner =
        gpucur::train::trainer::load_learner(&c, &latest, burn::tensor::Device::flex()).unwrap();
    let policy = gpucur::eval::EvalPolicy::Learner {
        learner: Box::new(learner),
        greedy: false,
    };
    let r =
        gpucur::eval::evaluate(&policy, "test".into(), &t.cfg.env, &Backend::Cpu, 6, 3, 1).unwrap();
    assert_eq!(r.episodes, 6);
    assert!(
        r.length_mean > 0.0 && r.length_mean <= 30.0,
        "{}",
        r.length_mean
    );
    assert!(r.rooms_visited_mean.unwrap() >= 1.0);
    // One frequency per action, in the env's order, over every step taken.
    assert_eq!(
        r.action_names,
        ["NOOP", "MOVE_FORWARD", "TURN_RIGHT", "TURN_LEFT"]
    );
    assert_eq!(r.action_freq.len(), 4);
    assert!(
        (r.action_freq.iter().sum::<f64>() - 1.0).abs() < 1e-9,
        "{:?}",
        r.action_freq
    );
    let counts: Vec<f64> = r
        .action_freq
        .iter()
        .map(|f| f * r.agent_steps as f64)
        .collect();
    assert!(
        counts.iter().all(|c| (c - c.round()).abs() < 1e-6),
        "{counts:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn resume_equals_uninterrupted() {
    let mut cfg = small(3, 4, 6);
    cfg.env.timeout_tics = Some(40);
    resume_matches(cfg);
}

/// The `fast` preset (PPO + ICM, intrinsic-reward normaliser, two value heads, lr annealing)
/// trains and resumes exactly.
#[test]
fn ppo_icm_run_trains_and_resumes_exactly() {
    let mut cfg = small(4, 6, 6);
    cfg.env.timeout_tics = Some(40);
    let model = cfg.learner.model.clone();
    cfg.preset = Preset::Fast;
    cfg.learner = LearnerConfig::preset_with(Preset::Fast, EnvKind::Maze, Curiosity::Icm);
    cfg.learner.model = model;
    cfg.learner.minibatches = 2;
    cfg.learner.anneal_lr = true;
    resume_matches(cfg);
}

fn resume_matches(cfg: TrainConfig) {
    // Uninterrupted: six updates.
    let mut a = Trainer::new(cfg.clone(), Backend::Cpu).unwrap();
    let ra: Vec<_> = (0..6).map(|_| a.update_once().unwrap()).collect();
    // Interrupted after three: checkpoint to bytes, drop everything, restore, three more.
    let mut b = Trainer::new(cfg, Backend::Cpu).unwrap();
    let mut rb: Vec<_> = (0..3).map(|_| b.update_once().unwrap()).collect();
    let bytes = b.checkpoint().unwrap().to_bytes();
    drop(b);
    let c = Container::from_bytes(&bytes, Path::new("mem")).unwrap();
    let mut b = Trainer::restore(&c, Path::new("mem"), Backend::Cpu).unwrap();
    rb.extend((0..3).map(|_| b.update_once().unwrap()));
    for (i, (x, y)) in ra.iter().zip(&rb).enumerate() {
        assert_eq!(stats_key(x), stats_key(y), "update {i}");
        assert_eq!(x.finished, y.finished, "episodes of update {i}");
        assert_eq!(x.progress.global_step, y.progress.global_step);
    }
    assert!(
        ra.iter().any(|r| !r.finished.is_empty()),
        "no episode ended: the test would not cover resets"
    );
    assert_eq!(
        a.driver.env.state_bytes().unwrap(),
        b.driver.env.state_bytes().unwrap()
    );
    assert_eq!(outputs(&mut a), outputs(&mut b));
}

#[test]
fn wgpu_loop_reads_nothing_per_step() {
    let ctx = crate::common::gpu();
    let backend = Backend::Wgpu(ctx.clone());
    // Two rollout lengths: host reads per update must not grow with T.
    let mut reads = Vec::new();
    for rollout in [2usize, 6] {
        let mut cfg = small(4, rollout, 2);
        cfg.learner.model.channels = 4;
        let mut t = Trainer::new(cfg, backend.clone()).unwrap();
        assert_eq!(t.backend.name(), "wgpu");
        let before = gpucur::gpu::GpuContext::thread_reads();
        for _ in 0..2 {
            t.update_once().unwrap();
        }
        let after = gpucur::gpu::GpuContext::thread_reads();
        reads.push((after.0 - before.0, after.1 - before.1));
        t.learner.sync().unwrap();
    }
    // Per update: the summary ring's counter (and its entries when episodes ended).
    for (r, bytes) in &reads {
        assert!(*r <= 2 * 2, "{r} host reads in 2 updates");
        assert!(
            *bytes < 4 * 1024,
            "{bytes} bytes read back: observations came to the host"
        );
    }
    assert_eq!(
        reads[0].0, reads[1].0,
        "host reads grew with the rollout length: {reads:?}"
    );
}

#[test]
fn burn_sees_what_the_env_shader_wrote_step_after_step() {
    // The device loop's observation tensors equal the CPU twin's observations.
    let ctx = crate::common::gpu();
    let cfg = small(8, 1, 1);
    let mut env_cpu = gpucur::env::make_env(&cfg.env, &Backend::Cpu, 8).unwrap();
    let dev = ctx.burn_device().unwrap();
    let env_gpu = gpucur::env::make_env(&cfg.env, &Backend::Wgpu(ctx.clone()), 8).unwrap();
    let mut d = gpucur::train::trainer::EnvDriver::new(env_gpu, dev.clone());
    env_cpu.reset(3).unwrap();
    d.env.reset(3).unwrap();
    let mut obs = d.read_obs().unwrap();
    for step in 0..40u32 {
        let words: Vec<i32> = obs.clone().into_data().try_into_vec_as::<i32>().unwrap();
        let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
        assert_eq!(
            bytes,
            env_cpu.observations().unwrap().to_vec(),
            "step {step}"
        );
        let a: Vec<u32> = (0..8).map(|e| (e + step) % 4).collect();
        let at = Tensor::<1, Int>::from_data(
            burn::tensor::TensorData::new(a.iter().map(|x| *x as i32).collect::<Vec<_>>(), [8]),
            (&dev, burn::tensor::DType::I32),
        );
        let (rew, term, trunc, next) = d.env_step(&at).unwrap();
        env_cpu.step(&a).unwrap();
        let view = env_cpu.step_view().unwrap();
        assert_eq!(
            rew.into_data().try_into_vec_as::<f32>().unwrap(),
            view.rewards.to_vec()
        );
        let ints = |t: Tensor<1, Int>| {
            t.into_data()
                .try_into_vec_as::<i32>()
                .unwrap()
                .iter()
                .map(|x| *x as u32)
                .collect::<Vec<_>>()
        };
        assert_eq!(ints(term), view.terminated.to_vec());
        assert_eq!(ints(trunc), view.truncated.to_vec());
        obs = next;
    }
}

fn gpucur(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_gpucur"))
        .args(args)
        .output()
        .unwrap();
    let err =
        String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    assert!(
        !err.contains("panicked"),
        "gpucur {args:?} panicked:\n{err}"
    );
    (out.status.success(), err)
}

#[test]
fn cli_rejects_bad_input_with_clear_messages() {
    let dir = tmp("cli");
    let out = dir.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["train", "--steps", "1.5"], "\"1.5\" is not a count"),
        (&["train", "--steps", "lots"], "is not a count"),
        (
            &["train", "--envs", "0", "--backend", "cpu", "--out", out],
            "--envs must be at least 1",
        ),
        (&["train", "--curiosity", "magic"], "invalid value 'magic'"),
        (&["train", "--preset", "turbo"], "invalid value 'turbo'"),
        (&["train", "--algo", "sgd"], "invalid value 'sgd'"),
        (
            &[
                "train",
                "--envs",
                "2",
                "--minibatches",
                "3",
                "--backend",
                "cpu",
                "--out",
                out,
            ],
            "--minibatches 3",
        ),
        (
            &[
                "train",
                "--algo",
                "a2c",
                "--preset",
                "reference",
                "--norm-adv",
                "true",
                "--backend",
                "cpu",
                "--out",
                out,
            ],
            "norm_adv applies to ppo only",
        ),
        (
            &["train", "--beta", "1.5", "--backend", "cpu", "--out", out],
            "beta",
        ),
        (
            &["train", "--lr", "-1", "--backend", "cpu", "--out", out],
            "lr",
        ),
        (
            &["train", "--reward-clip", "x", "--backend", "cpu"],
            "--reward-clip",
        ),
        (
            &[
                "train",
                "--task",
                "nowhere",
                "--backend",
                "cpu",
                "--out",
                out,
            ],
            "nowhere",
        ),
        (
            &[
                "train",
                "--map",
                "/no/such.map",
                "--backend",
                "cpu",
                "--out",
                out,
            ],
            "/no/such.map",
        ),
        (
            &["train", "--channels", "0", "--backend", "cpu", "--out", out],
            "model.channels must be at least 1",
        ),
        (&["train", "--resume", "/no/such/run"], "/no/such/run"),
        (
            &["train", "--resume", out, "--lr", "0.1"],
            "--lr cannot be changed",
        ),
        (
            &[
                "train",
                "--init",
                "/no/ckpt.bin",
                "--backend",
                "cpu",
                "--out",
                out,
            ],
            "/no/ckpt.bin",
        ),
        (&["eval"], "--checkpoint"),
        (&["eval", "--checkpoint", "/no/such/run"], "/no/such/run"),
        (
            &["eval", "--random", "--episodes", "0", "--backend", "cpu"],
            "--episodes must be at least 1",
        ),
        (&["bench", "env", "--envs", "1,x"], "--envs"),
    ];
    for (args, want) in cases {
        let (ok, msg) = gpucur(args);
        assert!(!ok, "gpucur {args:?} succeeded:\n{msg}");
        assert!(
            msg.contains(want),
            "gpucur {args:?}: expected {want:?} in:\n{msg}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cli_trains_resumes_and_evaluates() {
    let dir = tmp("cli-run");
    let out = dir.to_str().unwrap();
    let common = [
        "--backend",
        "cpu",
        "--envs",
        "2",
        "--minibatches",
        "2",
        "--rollout",
        "5",
        "--task",
        "dense",
        "--timeout-tics",
        "80",
    ];
    let mut args = vec!["train", "--steps", "20", "--out", out];
    args.extend(common);
    let (ok, msg) = gpucur(&args);
    assert!(ok, "{msg}");
    // Without --preset, dense trains with the recommended `fast`.
    assert_eq!(saved_preset(&dir), "fast");
    let (ok, msg) = gpucur(&["train", "--out", out, "--backend", "cpu", "--steps", "20"]);
    assert!(!ok && msg.contains("already holds a run"), "{msg}");
    let (ok, msg) = gpucur(&[
        "train",
        "--resume",
        out,
        "--steps",
        "40",
        "--backend",
        "cpu",
    ]);
    assert!(ok, "{msg}");
    let rows = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap();
    let steps: Vec<u64> = rows
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["global_step"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert_eq!(steps, vec![10, 20, 30, 40]);
    let (ok, msg) = gpucur(&[
        "eval",
        "--checkpoint",
        out,
        "--episodes",
        "2",
        "--backend",
        "cpu",
        "--json",
    ]);
    assert!(ok, "{msg}");
    let v: serde_json::Value = serde_json::from_str(msg.lines().last().unwrap()).unwrap();
    for key in [
        "episodes",
        "success_rate",
        "return_mean",
        "return_stderr",
        "length_mean",
        "rooms_visited_mean",
    ] {
        assert!(v.get(key).is_some(), "eval --json lacks {key}: {v}");
    }
    assert_eq!(v["episodes"], 2);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run directory's config.json.
fn config_json(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("config.json")).unwrap()).unwrap()
}

/// The preset a run directory's config.json records.
fn saved_preset(dir: &std::path::Path) -> String {
    config_json(dir)["config"]["preset"]
        .as_str()
        .unwrap()
        .to_string()
}

/// `gpucur train` without `--preset` picks `explore-sil` on maze sparse and very sparse; an
/// explicit `--preset` wins.
#[test]
fn cli_default_preset_follows_the_task() {
    for (task, preset, want) in [
        ("sparse", None, "explore-sil"),
        ("very-sparse", None, "explore-sil"),
        ("sparse", Some("explore"), "explore"),
        ("sparse", Some("fast"), "fast"),
    ] {
        let dir = tmp(&format!("cli-preset-{task}-{want}"));
        let out = dir.to_str().unwrap();
        let mut args = vec![
            "train",
            "--backend",
            "cpu",
            "--envs",
            "2",
            "--rollout",
            "5",
            "--steps",
            "10",
            "--timeout-tics",
            "80",
            "--task",
            task,
            "--out",
            out,
        ];
        if let Some(p) = preset {
            args.extend(["--preset", p]);
        }
        let (ok, msg) = gpucur(&args);
        assert!(ok, "{msg}");
        assert_eq!(
            saved_preset(&dir),
            want,
            "--task {task}, --preset {preset:?}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// An env batch saved mid-run continues exactly, on either path, and a CPU batch's state
/// loads on the device (both hold the same bytes).
#[test]
fn env_checkpoints_continue_exactly_on_both_paths() {
    let ctx = crate::common::gpu();
    let gpu = Backend::Wgpu(ctx);
    for kind in [EnvKind::Maze, EnvKind::Platformer] {
        let cfg = EnvConfig {
            kind,
            task: if kind == EnvKind::Maze {
                "dense"
            } else {
                "sparse"
            }
            .into(),
            timeout_tics: Some(60),
            ..EnvConfig::default()
        };
        let acts = |s: u32| -> Vec<u32> {
            (0..16u32)
                .map(|e| {
                    gpucur::env::rng::rng_below(
                        gpucur::env::rng::rng_key(9, e, s, 0),
                        0,
                        if kind == EnvKind::Maze { 4 } else { 14 },
                    )
                })
                .collect()
        };
        let mut a = gpucur::env::make_env(&cfg, &Backend::Cpu, 16).unwrap();
        a.reset(5).unwrap();
        for s in 0..20 {
            a.step(&acts(s)).unwrap();
        }
        let saved = a.save_state().unwrap();
        for s in 20..40 {
            a.step(&acts(s)).unwrap();
        }
        let want_state = a.state_bytes().unwrap();
        let want_obs = a.observations().unwrap().to_vec();
        let want_eps = a.take_finished().unwrap();
        assert!(!want_eps.is_empty(), "{kind}: no episode ended");
        for backend in [Backend::Cpu, gpu.clone()] {
            let mut b = gpucur::env::make_env(&cfg, &backend, 16).unwrap();
            b.load_state(&saved).unwrap();
            for s in 20..40 {
                b.step(&acts(s)).unwrap();
            }
            assert_eq!(
                b.state_bytes().unwrap(),
                want_state,
                "{kind} on {}",
                backend.name()
            );
            assert_eq!(
                b.observations().unwrap().to_vec(),
                want_obs,
                "{kind} on {}",
                backend.name()
            );
            assert_eq!(
                b.take_finished().unwrap(),
                want_eps,
                "{kind} on {}",
                backend.name()
            );
            // And the device's own snapshot goes back to the CPU.
            let again = b.save_state().unwrap();
            let mut c = gpucur::env::make_env(&cfg, &Backend::Cpu, 16).unwrap();
            c.load_state(&again).unwrap();
            assert_eq!(c.state_bytes().unwrap(), want_state);
        }
        // A state from other settings is refused with a message.
        let other = EnvConfig {
            timeout_tics: Some(80),
            ..cfg.clone()
        };
        let mut d = gpucur::env::make_env(&other, &Backend::Cpu, 16).unwrap();
        let e = d.load_state(&saved).unwrap_err().to_string();
        assert!(e.contains("other env settings"), "{e}");
    }
}

/// A diverging run stops with `Diverged` and leaves its last checkpoint and its metrics.
#[test]
fn divergence_stops_the_run_and_keeps_the_last_checkpoint() {
    let dir = tmp("nan");
    let mut cfg = small(2, 5, 20);
    cfg.learner.lr = 1e30;
    cfg.learner.grad_clip = 0.0;
    let mut t = Trainer::new(cfg, Backend::Cpu).unwrap();
    let mut rd = RunDir::create(&dir, &train::config_json(&t)).unwrap();
    let stop = AtomicBool::new(false);
    let err = train::run(&mut t, &mut rd, &stop, &mut |_, _| {}).unwrap_err();
    assert!(matches!(err, gpucur::Error::Diverged(_)), "{err}");
    let ckpts = run_dir::list_checkpoints(&dir).unwrap();
    assert_eq!(ckpts, vec![rd.checkpoint_path(0)]);
    let c = Container::read(&ckpts[0]).unwrap();
    Trainer::restore(&c, &ckpts[0], Backend::Cpu).unwrap();
    let rows = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap();
    assert!(rows.lines().count() < 20);
    for l in rows.lines() {
        serde_json::from_str::<serde_json::Value>(l).unwrap();
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A stop request (Ctrl-C) ends the run after the current update with a checkpoint, and
/// `resume` continues from it to the end.
#[test]
fn stop_request_checkpoints_and_resume_finishes() {
    let dir = tmp("stop");
    let mut t = Trainer::new(small(2, 5, 5), Backend::Cpu).unwrap();
    let mut rd = RunDir::create(&dir, &train::config_json(&t)).unwrap();
    let stop = AtomicBool::new(false);
    let out = train::run(&mut t, &mut rd, &stop, &mut |_, r| {
        if r.progress.update == 2 {
            stop.store(true, std::sync::atomic::Ordering::SeqCst);
        }
    })
    .unwrap();
    assert_eq!(out, train::Outcome::Stopped);
    assert_eq!(
        run_dir::resolve_checkpoint(&dir).unwrap(),
        rd.checkpoint_path(2)
    );
    drop((t, rd));
    let r = train::resume(&dir, Backend::Cpu).unwrap();
    assert!(r.checkpoint.skipped.is_empty());
    let (mut t, mut rd) = (r.trainer, r.dir);
    assert_eq!(t.progress.update, 2);
    let stop = AtomicBool::new(false);
    assert_eq!(
        train::run(&mut t, &mut rd, &stop, &mut |_, _| {}).unwrap(),
        train::Outcome::Finished
    );
    let rows = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap();
    assert_eq!(rows.lines().count(), 5);
    // Each session (the start, the resume) leaves one line naming its first step, the
    // binary's commit and the host; config.json names them for the run's start.
    let sessions = crate::common::jsonl(&dir.join("sessions.jsonl"));
    assert_eq!(sessions.len(), 2);
    assert_eq!(sessions[0]["update"], 0);
    assert_eq!(sessions[1]["update"], 2);
    assert_eq!(sessions[1]["global_step"], 20);
    let config = run_dir::read_run_config(&dir).unwrap();
    for s in sessions.iter().chain([&config]) {
        assert_eq!(s["build"]["commit"], gpucur::provenance::COMMIT, "{s}");
        assert!(s["host"]["logical_cpus"].as_u64().unwrap() >= 1, "{s}");
        assert!(
            s["host"]["cpu"].as_str().is_some_and(|c| !c.is_empty()),
            "{s}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The platformer trains and evaluates through the same loop; eval reports Table 1's metrics.
#[test]
fn platformer_trains_and_eval_reports_table_1_metrics() {
    let dir = tmp("plat-run");
    let out = dir.to_str().unwrap();
    let (ok, msg) = gpucur(&[
        "train",
        "--env",
        "platformer",
        "--level",
        "1",
        "--backend",
        "cpu",
        "--envs",
        "2",
        "--rollout",
        "5",
        "--steps",
        "20",
        "--out",
        out,
    ]);
    assert!(ok, "{msg}");
    let (ok, msg) = gpucur(&[
        "eval",
        "--checkpoint",
        out,
        "--episodes",
        "2",
        "--backend",
        "cpu",
        "--timeout-tics",
        "120",
        "--json",
    ]);
    assert!(ok, "{msg}");
    let v: serde_json::Value = serde_json::from_str(msg.lines().last().unwrap()).unwrap();
    assert_eq!(v["env"], "platformer");
    let d = v["distance_mean"].as_f64().unwrap();
    assert!((0.0..=3500.0).contains(&d), "{v}");
    assert!(v["distance_stderr"].as_f64().is_some());
    assert_eq!(v["distance_beyond_pct"].as_array().unwrap().len(), 3);
    // A platformer checkpoint cannot drive the maze (14 vs 4 actions).
    let (ok, msg) = gpucur(&[
        "eval",
        "--checkpoint",
        out,
        "--env",
        "maze",
        "--episodes",
        "2",
        "--backend",
        "cpu",
    ]);
    assert!(
        !ok && msg.contains("14 actions but the maze env has 4"),
        "{msg}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cpu_update_chunk_follows_one_rule_of_the_rollout_length() {
    // The learner's automatic chunk and the one the loop records in config.json are the same
    // function of T: ⌈1280 / T⌉ envs per pass, and no chunking when the batch already fits.
    for (t, chunk) in [
        (20, 64),
        (10, 128),
        (5, 256),
        (7, 183),
        (1280, 1),
        (2000, 1),
    ] {
        assert_eq!(gpucur::learner::cpu_update_env_chunk(t), chunk, "T = {t}");
        let mut cfg = small(4096, t, 1);
        cfg.resolve_chunks(&Backend::Cpu);
        assert_eq!(cfg.learner.update_env_chunk, chunk, "4096 envs, T = {t}");
        let mut cfg = small(chunk, t, 1);
        cfg.resolve_chunks(&Backend::Cpu);
        assert_eq!(
            cfg.learner.update_env_chunk, 0,
            "{chunk} envs, T = {t}: one pass"
        );
    }
    // A chunk the user chose is kept.
    let mut cfg = small(4096, 20, 1);
    cfg.learner.update_env_chunk = 3;
    cfg.resolve_chunks(&Backend::Cpu);
    assert_eq!(cfg.learner.update_env_chunk, 3);
}
