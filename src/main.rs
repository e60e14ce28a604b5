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

fn render(a: cli::RenderArgs) -> Result<()> {
    let cfg = a.env.to_config();
    let backend = Backend::resolve(a.backend, true)?;
    gpucur::env::render_episode(&cfg, &backend, a.seed, a.steps, &a.out)
        .with_context(|| format!("rendering into {}", a.out.display()))?;
    println!("wrote {}", a.out.display());
    Ok(())
}
