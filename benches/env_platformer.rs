//! `cargo bench --bench env_platformer`: agent steps per second of the platformer under random
//! actions, through `gpucur::bench::env::bench_env` (the same measurement as
//! `gpucur bench env --env platformer`). One JSON object per row.
//!
//! Environment: `GPUCUR_BENCH_ENVS` (default `1,64,1024`), `GPUCUR_BENCH_STEPS` (default 200),
//! `GPUCUR_BENCH_LEVELS` (default `1,2,3`), `GPUCUR_BENCH_BACKENDS` (default `cpu,wgpu`; wgpu
//! rows are skipped with a note when no adapter exists).

use gpucur::env::{EnvConfig, EnvKind, make_env};
use gpucur::gpu::{Backend, BackendChoice};

fn var(name: &str, default: &str) -> String {
    std::env::var(name).unwrap_or_else(|_| default.to_string())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let envs = gpucur::bench::parse_list(&var("GPUCUR_BENCH_ENVS", "1,64,1024"))?;
    let steps: usize = var("GPUCUR_BENCH_STEPS", "200").parse()?;
    for backend in var("GPUCUR_BENCH_BACKENDS", "cpu,wgpu").split(',') {
        let choice = match backend {
            "cpu" => BackendChoice::Cpu,
            "wgpu" => BackendChoice::Wgpu,
            other => return Err(format!("unknown backend {other:?} (cpu, wgpu)").into()),
        };
        let b = match Backend::resolve(choice, true) {
            Ok(b) => b,
            Err(e) => {
                eprintln!("skipping {backend}: {e}");
                continue;
            }
        };
        for level in var("GPUCUR_BENCH_LEVELS", "1,2,3").split(',') {
            let cfg = EnvConfig {
                kind: EnvKind::Platformer,
                level: level.to_string(),
                ..EnvConfig::default()
            };
            for &n in &envs {
                let mut env = make_env(&cfg, &b, n)?;
                let row = gpucur::bench::env::bench_env(
                    env.as_mut(),
                    &cfg.task_label(),
                    &b.describe(),
                    steps,
                    10,
                )?;
                println!("{}", serde_json::to_string(&row)?);
            }
        }
    }
    Ok(())
}
