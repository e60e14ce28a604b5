//! The `gpucur` binary: parse, validate, run. All work is in the library; errors from it are
//! printed with their context and the process exits with status 1 (2 for usage errors).

mod cli;
mod experiment_cmd;
mod signals;

use anyhow::{Context, Result, bail};
use clap::parser::ValueSource;
use clap::{ArgMatches, CommandFactory, FromArgMatches};
use cli::{BenchCommand, Cli, Command};
use gpucur::env::EnvKind;
use gpucur::gpu::Backend;
use gpucur::train::run_dir::{self, RunDir};
use gpucur::train::{Outcome, TrainConfig, Trainer};

fn main() {
    // SAFETY: first thing in main, before any thread is started.
    unsafe { gpucur::gpu::quiet_vulkan_layers() };
    let matches = Cli::command().get_matches();
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    if let Err(e) = run(cli, &matches) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli, m: &ArgMatches) -> Result<()> {
    let sub = |name: &str| m.subcommand_matches(name).cloned().unwrap_or_default();
    match cli.command {
        Command::Bench(BenchCommand::Env(a)) => bench_env(a),
        Command::Bench(BenchCommand::Train(a)) => bench_train(a),
        Command::Bench(BenchCommand::Learn(a)) => bench_learn(a),
        Command::Render(a) => render(a),
        Command::Train(a) => train(*a, &sub("train")),
        Command::Eval(a) => eval(a, &sub("eval")),
        Command::Experiment(a) => experiment_cmd::experiment(a),
        Command::Coverage(a) => coverage(a, &sub("coverage")),
        Command::Video(a) => video(a, &sub("video")),
        Command::Plot(a) => plot(a),
    }
}

/// Flags the user typed (not defaults).
fn given(m: &ArgMatches, ids: &[&str]) -> Vec<String> {
    ids.iter()
        .filter(|id| {
            matches!(m.try_get_raw(id), Ok(Some(_)))
                && m.value_source(id) == Some(ValueSource::CommandLine)
        })
        .map(|id| format!("--{}", id.replace('_', "-")))
        .collect()
}

/// The ids of every learner flag (all of them are fixed for a resumed run), read from clap's
/// own definition of [`cli::LearnerArgs`] so that a new flag cannot be forgotten here.
fn learner_ids() -> Vec<String> {
    use clap::Args;
    cli::LearnerArgs::augment_args(clap::Command::new("learner"))
        .get_arguments()
        .map(|a| a.get_id().to_string())
        .collect()
}

const ENV_IDS: &[&str] = &[
    "env",
    "task",
    "map",
    "level",
    "no_reward",
    "noise",
    "action_repeat",
    "living_penalty",
    "timeout_tics",
    "reward",
];

/// PPO's minibatches are sets of whole env sequences. Unless the user gave `--minibatches`, the
/// count follows the batch ([`gpucur::algo::LearnerConfig::minibatches_for`]): the preset's
/// count, or one minibatch per 8 envs when that is more (so optimiser steps grow with the
/// batch), and never more than the envs. A `--minibatches` above `--envs` stays an error.
fn fit_minibatches(c: &mut gpucur::algo::LearnerConfig, a: &cli::LearnerArgs, num_envs: usize) {
    if c.algo == gpucur::algo::Algo::Ppo && a.minibatches.is_none() {
        let m = c.minibatches_for(num_envs);
        if m < c.minibatches {
            eprintln!(
                "note: {num_envs} envs hold at most {num_envs} PPO minibatches of whole \
                 sequences; using {m} instead of the preset's {} (set --minibatches to choose)",
                c.minibatches
            );
        }
        c.minibatches = m;
    }
}

fn learner_config(
    a: &cli::LearnerArgs,
    preset: gpucur::algo::Preset,
    env: EnvKind,
) -> Result<gpucur::algo::LearnerConfig> {
    let mut c = gpucur::algo::LearnerConfig::preset_with(preset, env, a.curiosity);
    macro_rules! set {
        ($($f:ident),*) => { $( if let Some(v) = a.$f { c.$f = v; } )* };
    }
    set!(
        lr,
        adam_beta1,
        adam_beta2,
        adam_eps,
        gamma,
        gae_lambda,
        entropy_coef,
        value_coef,
        policy_weight,
        icm_scale,
        beta,
        eta,
        loss_scale,
        grad_clip,
        forward_trains_encoder,
        noise_loc,
        noise_scale,
        encoder_chunk,
        update_env_chunk,
        policy,
        algo,
        epochs,
        minibatches,
        minibatch_by,
        icm_epochs,
        icm_minibatches,
        clip_coef,
        clip_vloss,
        norm_adv,
        anneal_lr,
        int_reward_norm,
        int_norm_window,
        ext_coef,
        int_coef,
        int_episodic,
        gamma_int,
        episodic,
        episodic_k,
        episodic_recent,
        episodic_eps,
        int_action_baseline,
        sil_coef,
        sil_value_coef,
        sil_batches,
        sil_batch,
        sil_alpha,
        sil_beta,
        sil_capacity
    );
    if let Some(g) = a.sil_gamma {
        c.sil_gamma = Some(g);
    }
    macro_rules! set_model {
        ($($f:ident),*) => { $( if let Some(v) = a.$f { c.model.$f = v; } )* };
    }
    set_model!(channels, lstm_hidden, ff_hidden, icm_hidden);
    if let Some(rc) = &a.reward_clip {
        c.reward_clip = match rc.as_str() {
            "off" | "none" => None,
            v => Some(
                v.parse::<f32>()
                    .ok()
                    .filter(|x| *x > 0.0 && x.is_finite())
                    .with_context(|| {
                        format!("--reward-clip {v:?}: expected a positive number or \"off\"")
                    })?,
            ),
        };
    }
    c.validate()?;
    Ok(c)
}

fn train(a: cli::TrainArgs, m: &ArgMatches) -> Result<()> {
    let stop = signals::install(
        "stopping after this update; a checkpoint will be written and the run can be resumed",
    )?;
    let steps = gpucur::bench::parse_count(&a.steps).context("--steps")?;
    let (mut t, mut dir) = if let Some(resume) = &a.resume {
        let learner = learner_ids();
        let mut ids: Vec<&str> = ENV_IDS.to_vec();
        ids.extend(learner.iter().map(String::as_str));
        ids.extend(["envs", "rollout", "seed", "out", "init", "init_parts"]);
        let bad = given(m, &ids);
        if !bad.is_empty() {
            bail!(
                "--resume continues a run with its own settings; {} cannot be changed (only --steps, --backend, --checkpoint-every and --checkpoint-minutes can)",
                bad.join(", ")
            );
        }
        let backend = resume_backend(resume, a.backend, m)?;
        let r = gpucur::train::resume(resume, backend)
            .with_context(|| format!("resuming {}", resume.display()))?;
        for w in r.checkpoint.warnings() {
            eprintln!("{w}");
        }
        let (mut t, dir) = (r.trainer, r.dir);
        if !given(m, &["steps"]).is_empty() {
            t.cfg.total_steps = steps;
        }
        if !given(m, &["checkpoint_every"]).is_empty() {
            t.cfg.checkpoint_every = a.checkpoint_every;
        }
        if !given(m, &["checkpoint_minutes"]).is_empty() {
            t.cfg.checkpoint_minutes = a.checkpoint_minutes;
        }
        eprintln!(
            "resuming {} at update {} (step {}) on {}",
            resume.display(),
            t.progress.update,
            t.progress.global_step,
            t.backend.describe()
        );
        (t, dir)
    } else {
        let env = a.env.to_config();
        let preset = a.learner.preset_for(&env);
        let mut learner = learner_config(&a.learner, preset, env.kind)?;
        let backend = resolve_backend(a.backend, false)?;
        // 64 on the CPU: the envs at which the fast preset is measured to solve maze dense within
        // 30 minutes alone (docs/results.md).
        let num_envs = a.envs.unwrap_or(if matches!(backend, Backend::Wgpu(_)) {
            4096
        } else {
            64
        });
        fit_minibatches(&mut learner, &a.learner, num_envs);
        let cfg = TrainConfig {
            env,
            num_envs,
            total_steps: steps,
            rollout: a.rollout.unwrap_or(preset.rollout()),
            seed: a.seed,
            backend: a.backend,
            preset,
            learner,
            checkpoint_every: a.checkpoint_every,
            checkpoint_minutes: a.checkpoint_minutes,
        };
        let mut t = Trainer::new(cfg, backend)?;
        if let Some(init) = &a.init {
            let ckpt = run_dir::resolve_checkpoint(init)?;
            t.init_from(&ckpt, &a.init_parts)
                .with_context(|| format!("--init {}", ckpt.display()))?;
        }
        let out = a.out.clone().unwrap_or_else(|| {
            a.runs_dir.join(run_dir::default_run_name(
                &t.cfg.env.kind.to_string(),
                &t.cfg.env.task_label(),
                &t.cfg.curiosity_label(),
                t.cfg.seed,
            ))
        });
        let dir = RunDir::create(&out, &gpucur::train::config_json(&t))?;
        eprintln!(
            "training {} {} with {} on {} ({} envs, {} steps) → {}",
            t.cfg.env.kind,
            t.cfg.env.task_label(),
            t.cfg.curiosity_label(),
            t.backend.describe(),
            t.cfg.num_envs,
            t.cfg.total_steps,
            out.display()
        );
        (t, dir)
    };
    let pb = indicatif::ProgressBar::new(t.cfg.total_updates() * t.cfg.steps_per_update());
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {human_pos}/{human_len} steps  {msg}  ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    pb.set_position(t.progress.global_step);
    let kind = t.cfg.env.kind;
    let result = gpucur::train::run(&mut t, &mut dir, &stop.flag, &mut |t, r| {
        pb.set_position(r.progress.global_step);
        let recent: Vec<_> = t.recent().iter().copied().collect();
        let [ret, succ, _len, rooms, dist] = gpucur::train::episode_means(&recent, kind);
        let fmt = |x: Option<f64>| x.map(|v| format!("{v:.2}")).unwrap_or_else(|| "-".into());
        let extra = match kind {
            EnvKind::Maze => format!("rooms {}", fmt(rooms)),
            EnvKind::Platformer => format!("dist {}", fmt(dist)),
        };
        pb.set_message(format!(
            "SPS {:.0}  success {}  return {}  {}  r_i {:.4}",
            pb.per_sec(),
            fmt(succ),
            fmt(ret),
            extra,
            r.stats.intrinsic_reward
        ));
    });
    pb.finish_and_clear();
    let last = run_dir::list_checkpoints(&dir.path)?.pop();
    match result {
        Ok(Outcome::Finished) => {
            eprintln!(
                "finished {} steps; run directory {}",
                t.progress.global_step,
                dir.path.display()
            );
            Ok(())
        }
        Ok(Outcome::Stopped) => {
            eprintln!(
                "stopped by {} at step {} (checkpoint {}); continue with: gpucur train --resume {}",
                stop.signal_name(),
                t.progress.global_step,
                last.map_or_else(|| "none".into(), |p| p.display().to_string()),
                dir.path.display()
            );
            drop(dir);
            std::process::exit(stop.exit_code());
        }
        Err(e) => Err(anyhow::anyhow!(
            "{e}\n{}; metrics so far are in {}",
            match last {
                Some(p) => format!("the last good checkpoint is {}", p.display()),
                None => "no checkpoint was written".to_string(),
            },
            dir.path.join("metrics.jsonl").display()
        )),
    }
}

/// [`Backend::resolve`], printing on stderr what `auto` picked (one line).
fn resolve_backend(choice: gpucur::gpu::BackendChoice, allow_software: bool) -> Result<Backend> {
    let (backend, note) = Backend::resolve_explained(choice, allow_software)?;
    if let Some(n) = note {
        eprintln!("{n}");
    }
    Ok(backend)
}

/// The backend of a resumed run: `--backend` when given, else the kind its `config.json`
/// recorded (so a CPU run is not probed for a GPU, and a GPU run stays on one).
fn resume_backend(
    run: &std::path::Path,
    choice: gpucur::gpu::BackendChoice,
    m: &ArgMatches,
) -> Result<Backend> {
    if !given(m, &["backend"]).is_empty() {
        return resolve_backend(choice, false);
    }
    let cfg = run_dir::read_run_config(run)?;
    match gpucur::train::recorded_backend(&cfg) {
        Some(rec) => Backend::resolve(rec, true).with_context(|| {
            format!(
                "{} ran on {rec}, which is not available here; pass --backend to choose another",
                run.display()
            )
        }),
        None => resolve_backend(choice, false),
    }
}

/// The policy of `--checkpoint PATH` or `--random`, its label, and the env it runs on: the
/// checkpoint run's env with each env flag the user gave overriding it (or the flags alone
/// with `--random`), and `--repeat` on top.
fn load_policy(
    p: &cli::PolicyArgs,
    flags: &cli::EnvArgs,
    backend: &Backend,
    m: &ArgMatches,
) -> Result<(gpucur::eval::EvalPolicy, String, gpucur::env::EnvConfig)> {
    let (checkpoint, random, greedy, repeat) =
        (p.checkpoint.as_deref(), p.random, p.greedy, p.repeat);
    let (policy, label, mut env) = if random {
        (
            gpucur::eval::EvalPolicy::Random,
            "random".to_string(),
            flags.to_config(),
        )
    } else {
        let path = checkpoint.expect("clap requires --checkpoint without --random");
        let device = gpucur::train::trainer::burn_device(backend)?;
        let picked = run_dir::load_newest(path, |p, c| {
            let cfg = gpucur::train::trainer::load_config(&c, p)?;
            let learner = gpucur::train::trainer::load_learner(&c, p, device.clone())?;
            Ok((cfg, learner))
        })?;
        for w in picked.warnings() {
            eprintln!("{w}");
        }
        let (ckpt, (cfg, learner)) = (picked.path, picked.value);
        let flags = flags.to_config();
        let mut env = if flags.kind != cfg.env.kind && !given(m, &["env"]).is_empty() {
            // Another game: start from its defaults, not the checkpoint's other-game settings.
            gpucur::env::EnvConfig {
                kind: flags.kind,
                ..Default::default()
            }
        } else {
            cfg.env.clone()
        };
        for id in given(m, ENV_IDS) {
            match id.as_str() {
                "--env" => {}
                "--task" => env.task = flags.task.clone(),
                "--map" => env.map = flags.map.clone(),
                "--level" => env.level = flags.level.clone(),
                "--no-reward" => env.no_reward = flags.no_reward,
                "--noise" => env.noise = flags.noise,
                "--action-repeat" => env.action_repeat = flags.action_repeat,
                "--living-penalty" => env.living_penalty = flags.living_penalty,
                "--timeout-tics" => env.timeout_tics = flags.timeout_tics,
                "--reward" => env.reward = flags.reward.clone(),
                _ => {}
            }
        }
        (
            gpucur::eval::EvalPolicy::Learner {
                learner: Box::new(learner),
                greedy,
            },
            format!("checkpoint {}", ckpt.display()),
            env,
        )
    };
    if let Some(r) = repeat {
        env.action_repeat = Some(r);
    }
    Ok((policy, label, env))
}

fn eval(a: cli::EvalArgs, m: &ArgMatches) -> Result<()> {
    let backend = resolve_backend(a.policy.backend, false)?;
    let (policy, label, env) = load_policy(&a.policy, &a.env, &backend, m)?;
    let envs = a.envs.unwrap_or(a.episodes.min(32));
    let r = gpucur::eval::evaluate(
        &policy,
        label,
        &env,
        &backend,
        a.episodes,
        envs,
        a.policy.seed,
    )?;
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    println!("policy           {}", r.policy);
    println!("env / task       {} / {}", r.env, r.task);
    println!("episodes         {}", r.episodes);
    println!(
        "success rate     {:.3} ± {:.3}",
        r.success_rate, r.success_stderr
    );
    println!(
        "return           {:.3} ± {:.3}",
        r.return_mean, r.return_stderr
    );
    println!("length (steps)   {:.1}", r.length_mean);
    let freq: Vec<String> = r
        .action_names
        .iter()
        .zip(&r.action_freq)
        .map(|(n, f)| format!("{n} {f:.3}"))
        .collect();
    println!("actions          {}", freq.join(", "));
    if let Some(v) = r.rooms_visited_mean {
        println!("rooms visited    {v:.2}");
    }
    if let (Some(names), Some(visits)) = (&r.room_names, &r.room_visits) {
        let per: Vec<String> = names
            .iter()
            .zip(visits)
            .map(|(n, v)| format!("{n} {v}"))
            .collect();
        println!("room visits      {}", per.join(", "));
    }
    if let (Some(m), Some(se), Some(b)) =
        (r.distance_mean, r.distance_stderr, r.distance_beyond_pct)
    {
        println!("distance         {m:.1} ± {se:.1}");
        println!(
            "beyond 200/400/600   {:.1}% / {:.1}% / {:.1}%",
            b[0], b[1], b[2]
        );
    }
    Ok(())
}

/// The binary's commit and the host, first line of every `gpucur bench` (on stderr under
/// `--json`, so stdout stays one JSON object per line): bench numbers depend on both.
fn print_provenance(json: bool) {
    let b = gpucur::provenance::build();
    let line = format!(
        "build {} ({}) · host {}",
        b.commit,
        b.profile,
        gpucur::provenance::host()
    );
    if json {
        eprintln!("{line}");
    } else {
        println!("{line}");
    }
}

fn bench_train(a: cli::BenchTrainArgs) -> Result<()> {
    let env = a.env.to_config();
    let preset = a.learner.preset_for(&env);
    let learner = learner_config(&a.learner, preset, env.kind)?;
    let backend = resolve_backend(a.backend, false)?;
    let counts = gpucur::bench::parse_list(&a.envs).context("--envs")?;
    if a.updates == 0 {
        bail!("--updates must be at least 1");
    }
    print_provenance(a.json);
    if !a.json {
        println!(
            "bench train: {} {} on {}",
            env.kind,
            env.task_label(),
            backend.describe()
        );
        println!(
            "{:>6} {:>4} {:>9} {:>14} {:>8} {:>10} {:>8}",
            "envs", "T", "seconds", "agent_steps/s", "env %", "infer %", "update %"
        );
    }
    for n in counts {
        let mut learner = learner.clone();
        fit_minibatches(&mut learner, &a.learner, n);
        let cfg = TrainConfig {
            env: env.clone(),
            num_envs: n,
            total_steps: u64::MAX / 2,
            rollout: a.rollout.unwrap_or(preset.rollout()),
            seed: 0,
            backend: a.backend,
            preset,
            learner,
            checkpoint_every: 0,
            checkpoint_minutes: 0.0,
        };
        let row = gpucur::bench::train::bench_train(cfg, backend.clone(), a.updates)?;
        if a.json {
            println!("{}", serde_json::to_string(&row)?);
        } else {
            let tot = row.env_s + row.inference_s + row.update_s;
            println!(
                "{:>6} {:>4} {:>9.2} {:>14.0} {:>7.1}% {:>9.1}% {:>7.1}%",
                row.envs,
                row.rollout,
                row.seconds,
                row.agent_steps_per_s,
                100.0 * row.env_s / tot,
                100.0 * row.inference_s / tot,
                100.0 * row.update_s / tot
            );
        }
    }
    Ok(())
}

fn bench_env(a: cli::BenchEnvArgs) -> Result<()> {
    let cfg = a.env.to_config();
    let backend = resolve_backend(a.backend, true)?;
    let envs = gpucur::bench::parse_list(&a.envs).context("--envs")?;
    if a.steps == 0 {
        anyhow::bail!("--steps must be at least 1");
    }
    let device = backend.describe();
    print_provenance(a.json);
    if !a.json {
        println!("env {} task {} on {}", cfg.kind, cfg.task_label(), device);
        println!(
            "{:>8} {:>7} {:>9} {:>9} {:>15} {:>18} {:>13}",
            "envs", "steps", "seconds", "cpu_s", "agent_steps/s", "agent_steps/cpu_s", "frames/s"
        );
    }
    for n in envs {
        let mut env = gpucur::env::make_env(&cfg, &backend, n)?;
        let row = gpucur::bench::env::bench_env(
            env.as_mut(),
            &cfg.task_label(),
            &device,
            a.steps,
            a.warmup,
        )?;
        if a.json {
            println!("{}", serde_json::to_string(&row)?);
        } else {
            println!(
                "{:>8} {:>7} {:>9.3} {:>9.3} {:>15.0} {:>18.0} {:>13.0}",
                row.envs,
                row.steps,
                row.seconds,
                row.cpu_seconds,
                row.agent_steps_per_s,
                row.agent_steps_per_cpu_s,
                row.frames_per_s
            );
        }
    }
    Ok(())
}

fn bench_learn(a: cli::BenchLearnArgs) -> Result<()> {
    use cli::LearnBenchKind;
    let envs = gpucur::bench::parse_list(&a.envs).context("--envs")?;
    if envs.contains(&0) {
        anyhow::bail!("--envs: every env count must be at least 1");
    }
    if a.rollout == 0 {
        anyhow::bail!("--rollout must be at least 1");
    }
    if a.iters == 0 || a.act_iters == 0 {
        anyhow::bail!("--iters and --act-iters must be at least 1");
    }
    let mut cfg =
        gpucur::algo::LearnerConfig::preset_with(a.preset, gpucur::env::EnvKind::Maze, a.curiosity);
    cfg.policy = a.policy;
    cfg.update_env_chunk = a.update_env_chunk;
    cfg.validate()?;
    gpucur::algo::LearnerConfig::validate_actions(a.actions)?;
    let backend = resolve_backend(a.backend, true)?;
    let device = match &backend {
        Backend::Cpu => burn::tensor::Device::flex(),
        Backend::Wgpu(ctx) => ctx.burn_device()?,
    };
    let describe = match &backend {
        Backend::Cpu => format!(
            "cpu (burn Flex, {} threads available)",
            std::thread::available_parallelism().map_or(1, |n| n.get())
        ),
        Backend::Wgpu(ctx) => ctx.describe(),
    };
    print_provenance(a.json);
    if !a.json {
        println!(
            "learner {} policy, {} curiosity, {} actions on {}",
            cfg.policy, cfg.curiosity, a.actions, describe
        );
        println!(
            "{:>7} {:>6} {:>4} {:>6} {:>9} {:>9} {:>14} {:>10}",
            "kind", "envs", "T", "iters", "seconds", "cpu_s", "transitions/s", "first_s"
        );
    }
    let mut rows = Vec::new();
    for &n in &envs {
        if a.kind != LearnBenchKind::Act {
            rows.push(gpucur::bench::learn::bench_update(
                &cfg,
                a.actions,
                &device,
                &describe,
                backend.name(),
                n,
                a.rollout,
                a.iters,
            )?);
            print_row(rows.last().expect("pushed"), a.json)?;
        }
    }
    for &n in &envs {
        if a.kind != LearnBenchKind::Update {
            rows.push(gpucur::bench::learn::bench_act(
                &cfg,
                a.actions,
                &device,
                &describe,
                backend.name(),
                n,
                a.act_iters,
            )?);
            print_row(rows.last().expect("pushed"), a.json)?;
        }
    }
    Ok(())
}

fn print_row(row: &gpucur::bench::learn::LearnBenchRow, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string(row)?);
    } else {
        println!(
            "{:>7} {:>6} {:>4} {:>6} {:>9.3} {:>9.3} {:>14.0} {:>10.2}",
            row.kind,
            row.envs,
            row.rollout,
            row.iters,
            row.seconds,
            row.cpu_seconds,
            row.transitions_per_s,
            row.first_seconds
        );
    }
    Ok(())
}

fn render(a: cli::RenderArgs) -> Result<()> {
    let cfg = a.env.to_config();
    let backend = resolve_backend(a.backend, true)?;
    gpucur::env::render_episode(&cfg, &backend, a.seed, a.steps, &a.out)
        .with_context(|| format!("rendering into {}", a.out.display()))?;
    println!("wrote {}", a.out.display());
    Ok(())
}

fn coverage(a: cli::CoverageArgs, m: &ArgMatches) -> Result<()> {
    if a.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let p = &a.policy;
    let backend = resolve_backend(p.backend, false)?;
    let (policy, label, env) = load_policy(p, &a.env, &backend, m)?;
    let spec = gpucur::viz::RunSpec {
        policy: &policy,
        label,
        cfg: &env,
        backend: &backend,
        episodes: a.episodes,
        envs: a.envs.unwrap_or(a.episodes.min(32)),
        seed: p.seed,
    };
    let cov = gpucur::viz::coverage::coverage(&spec)?;
    cov.draw(&env)?
        .save(&a.out)
        .with_context(|| format!("writing {}", a.out.display()))?;
    let s = cov.summary();
    if a.json {
        println!("{}", serde_json::to_string(&s)?);
    } else {
        println!("policy           {}", s.report.policy);
        println!("env / task       {} / {}", s.report.env, s.report.task);
        println!("episodes         {}", s.report.episodes);
        println!("success rate     {:.3}", s.report.success_rate);
        if let (Some(names), Some(visits)) = (&s.area_names, &s.area_visits) {
            println!("{:<12} {:>8} {:>7}", "area", "episodes", "share");
            let n = s.report.episodes.max(1) as f64;
            for (name, v) in names.iter().zip(visits) {
                println!("{name:<12} {v:>8} {:>6.1}%", 100.0 * *v as f64 / n);
            }
        }
        if let (Some(bin), Some(hist)) = (s.distance_bin, &s.distance_hist) {
            println!("distance histogram (bins of {bin} px, from 0): {hist:?}");
        }
    }
    eprintln!("wrote {}", a.out.display());
    Ok(())
}

fn video(a: cli::VideoArgs, m: &ArgMatches) -> Result<()> {
    if a.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    if a.max_steps == Some(0) {
        bail!("--max-steps must be at least 1");
    }
    let p = &a.policy;
    let backend = resolve_backend(p.backend, false)?;
    let (policy, label, env) = load_policy(p, &a.env, &backend, m)?;
    let spec = gpucur::viz::RunSpec {
        policy: &policy,
        label,
        cfg: &env,
        backend: &backend,
        episodes: a.episodes,
        envs: 1,
        seed: p.seed,
    };
    let s = gpucur::viz::video::record(&spec, a.max_steps, a.frame_ms, &a.out)
        .with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "wrote {} ({} frames of {}x{}, {} episodes finished, {} bytes)",
        a.out.display(),
        s.frames,
        s.width,
        s.height,
        s.episodes,
        s.bytes
    );
    Ok(())
}

fn plot(a: cli::PlotArgs) -> Result<()> {
    let smooth = a.smooth.as_deref().map(gpucur::bench::parse_count);
    let opts = gpucur::report::PlotOptions {
        metric: a.metric,
        group_by: a.group_by,
        smooth: smooth.transpose()?,
        title: a.title,
        size: (a.width, a.height),
    };
    let s = gpucur::report::plot_runs(&a.runs, &opts, &a.out)
        .with_context(|| format!("plotting into {}", a.out.display()))?;
    let window = gpucur::report::plot::format_steps(s.window as f64);
    println!("{} in {window}-step windows:", s.metric);
    for g in &s.groups {
        let n = g.runs.len();
        match g.last {
            Some(p) => println!(
                "  {}: {n} run(s); last window (to {} steps, {} run(s)): {:.4} ± {:.4}",
                g.label,
                gpucur::report::plot::format_steps(p.step),
                p.runs,
                p.mean,
                p.stderr
            ),
            None => println!("  {}: {n} run(s); no values", g.label),
        }
    }
    println!("wrote {}", a.out.display());
    Ok(())
}
