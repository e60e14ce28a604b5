//! The `gpucur` binary: parse, validate, run. All work is in the library; errors from it are
//! printed with their context and the process exits with status 1 (2 for usage errors).

mod cli;

use anyhow::{Context, Result};
use clap::Parser;
use cli::{BenchCommand, Cli, Command};
use gpucur::gpu::Backend;

fn main() {
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Bench(BenchCommand::Env(a)) => bench_env(a),
        Command::Bench(BenchCommand::Learn(a)) => bench_learn(a),
        Command::Render(a) => render(a),
    }
}

fn bench_env(a: cli::BenchEnvArgs) -> Result<()> {
    let cfg = a.env.to_config();
    let backend = Backend::resolve(a.backend, true)?;
    let envs = gpucur::bench::parse_list(&a.envs).context("--envs")?;
    if a.steps == 0 {
        anyhow::bail!("--steps must be at least 1");
    }
    let device = backend.describe();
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
    let backend = Backend::resolve(a.backend, true)?;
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
    let backend = Backend::resolve(a.backend, true)?;
    gpucur::env::render_episode(&cfg, &backend, a.seed, a.steps, &a.out)
        .with_context(|| format!("rendering into {}", a.out.display()))?;
    println!("wrote {}", a.out.display());
    Ok(())
}
