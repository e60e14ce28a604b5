//! `cargo bench --bench learn`: the learner's update and inference on burn Flex (CPU), the
//! same measurement as `gpucur bench learn --backend cpu` (one JSON object per row).
//! `GPUCUR_BENCH_WGPU=1` adds rows on the shared wgpu device; `GPUCUR_BENCH_ENVS=16,64`
//! changes the env counts (default 16,64,256).

use burn::tensor::Device;
use gpucur::algo::{Curiosity, LearnerConfig, Preset};
use gpucur::bench::learn::{bench_act, bench_update};
use gpucur::env::EnvKind;
use gpucur::model::policy::PolicyKind;

fn main() -> gpucur::Result<()> {
    let envs = gpucur::bench::parse_list(
        &std::env::var("GPUCUR_BENCH_ENVS").unwrap_or_else(|_| "16,64,256".into()),
    )?;
    let mut devices = vec![("cpu", Device::flex(), "cpu (burn Flex)".to_string())];
    if std::env::var("GPUCUR_BENCH_WGPU").is_ok_and(|v| v == "1") {
        let ctx = gpucur::gpu::GpuContext::shared()?;
        devices.push(("wgpu", ctx.burn_device()?, ctx.describe()));
    }
    for (backend, device, describe) in &devices {
        for policy in [PolicyKind::Lstm, PolicyKind::Ff] {
            let mut cfg =
                LearnerConfig::preset_with(Preset::Reference, EnvKind::Maze, Curiosity::Icm);
            cfg.policy = policy;
            for &n in &envs {
                let row = bench_update(&cfg, 4, device, describe, backend, n, 20, 3)?;
                println!("{}", serde_json::to_string(&row).expect("serialisable"));
            }
            for &n in &envs {
                let row = bench_act(&cfg, 4, device, describe, backend, n, 30)?;
                println!("{}", serde_json::to_string(&row).expect("serialisable"));
            }
        }
        device
            .sync()
            .map_err(|e| gpucur::Error::Gpu(format!("{e:?}")))?;
    }
    Ok(())
}
