//! `cargo bench --bench env_maze`: agent steps per second of the maze (sparse task, random
//! actions) on the CPU twin and on wgpu (whatever adapter the machine has; lavapipe on CI),
//! the same measurement as `gpucur bench env --env maze`. Env counts: `GPUCUR_BENCH_ENVS`
//! (default 1,64,1024), steps per env: `GPUCUR_BENCH_STEPS` (default 200).

use gpucur::bench::env::bench_env;
use gpucur::env::{EnvConfig, make_env};
use gpucur::gpu::{Backend, BackendChoice};

fn main() {
    let envs = gpucur::bench::parse_list(
        &std::env::var("GPUCUR_BENCH_ENVS").unwrap_or_else(|_| "1,64,1024".into()),
    )
    .expect("GPUCUR_BENCH_ENVS");
    let steps: usize = std::env::var("GPUCUR_BENCH_STEPS")
        .ok()
        .map(|s| s.parse().expect("GPUCUR_BENCH_STEPS"))
        .unwrap_or(200);
    let cfg = EnvConfig::default();
    let mut backends = vec![Backend::Cpu];
    match Backend::resolve(BackendChoice::Wgpu, true) {
        Ok(b) => backends.push(b),
        Err(e) => eprintln!("skipping wgpu: {e}"),
    }
    println!(
        "{:>6} {:>8} {:>7} {:>9} {:>15} {:>18}  device",
        "path", "envs", "steps", "seconds", "agent_steps/s", "agent_steps/cpu_s"
    );
    for backend in &backends {
        for &n in &envs {
            let mut env = make_env(&cfg, backend, n).expect("maze env");
            let row =
                bench_env(env.as_mut(), "sparse", &backend.describe(), steps, 10).expect("bench");
            println!(
                "{:>6} {:>8} {:>7} {:>9.3} {:>15.0} {:>18.0}  {}",
                row.backend,
                row.envs,
                row.steps,
                row.seconds,
                row.agent_steps_per_s,
                row.agent_steps_per_cpu_s,
                row.device
            );
        }
    }
}
