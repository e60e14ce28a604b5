//! WGSL (on the shared device: lavapipe in CI) versus the CPU twin: every state byte, every
//! observation byte, rewards, episode ends, summaries and final observations, step by step
//! under random actions.

use gpucur::env::maze::gpu::RenderShape;
use gpucur::env::maze::{MazeEnv, MazeState, MazeView};
use gpucur::env::rng::{rng_below, rng_key};
use gpucur::env::{EnvConfig, OBS_BYTES, VecEnv};
use gpucur::gpu::Backend;

/// Run `n` envs of `cfg` for `steps` steps on both paths and compare everything each step.
/// Returns (episodes finished, successes) so callers can check the run was not trivial.
pub fn compare(cfg: &EnvConfig, n: usize, steps: usize, seed: u32) -> (usize, usize) {
    compare_in(cfg, n, steps, seed, None)
}

/// [`compare`] with the WGSL path in render shape `shape` (default: the adapter's).
pub fn compare_in(
    cfg: &EnvConfig,
    n: usize,
    steps: usize,
    seed: u32,
    shape: Option<RenderShape>,
) -> (usize, usize) {
    let ctx = crate::common::gpu();
    let mut cpu = MazeEnv::new(cfg, &Backend::Cpu, n).unwrap();
    let mut gpu = match shape {
        Some(s) => MazeEnv::with_render_shape(cfg, ctx, n, s).unwrap(),
        None => MazeEnv::new(cfg, &Backend::Wgpu(ctx), n).unwrap(),
    };
    cpu.reset(seed).unwrap();
    gpu.reset(seed).unwrap();
    let (mut episodes, mut successes) = (0, 0);
    let mut finals_checked = 0;
    for t in 0..=steps {
        if t > 0 {
            // Random actions with runs (an agent that walks somewhere), including
            // out-of-range values on purpose only through the device path's contract.
            let actions: Vec<u32> = (0..n as u32)
                .map(|e| {
                    let k = rng_key(seed ^ 0xacde, e, (t / 3) as u32, 0);
                    let r = rng_below(k, 0, 8);
                    if r < 4 { 1 } else { r - 4 }
                })
                .collect();
            // Submit the device step first: lavapipe runs it on its own threads while the
            // twin steps here.
            gpu.step(&actions).unwrap();
            cpu.step(&actions).unwrap();
        }
        let sc = cpu.state_bytes().unwrap();
        let sg = gpu.state_bytes().unwrap();
        if sc != sg {
            let a: Vec<MazeState> = bytemuck::pod_collect_to_vec(&sc);
            let b: Vec<MazeState> = bytemuck::pod_collect_to_vec(&sg);
            let e = (0..n).find(|&e| a[e] != b[e]).unwrap();
            panic!(
                "step {t}: state of env {e} differs:\ncpu {:?}\ngpu {:?}",
                a[e], b[e]
            );
        }
        let oc = cpu.observations().unwrap().into_owned();
        let og = gpu.observations().unwrap().into_owned();
        if oc != og {
            let i = (0..oc.len()).find(|&i| oc[i] != og[i]).unwrap();
            let e = i / OBS_BYTES;
            let views: Vec<MazeView> = bytemuck::pod_collect_to_vec(&sc);
            let _ = views;
            panic!(
                "step {t}: observation byte {i} (env {e}, frame {}, pixel {}) differs: cpu {} gpu {}",
                (i % OBS_BYTES) / 1764,
                i % 1764,
                oc[i],
                og[i]
            );
        }
        let vc = cpu.step_view().unwrap();
        let (rc, tc, uc) = (
            vc.rewards.to_vec(),
            vc.terminated.to_vec(),
            vc.truncated.to_vec(),
        );
        let vg = gpu.step_view().unwrap();
        assert_eq!(
            rc.iter().map(|r| r.to_bits()).collect::<Vec<_>>(),
            vg.rewards.iter().map(|r| r.to_bits()).collect::<Vec<_>>(),
            "step {t}: rewards"
        );
        assert_eq!(tc, vg.terminated.to_vec(), "step {t}: terminated");
        assert_eq!(uc, vg.truncated.to_vec(), "step {t}: truncated");
        // Final observations of the envs that just finished (a few per step: reads cost).
        for e in (0..n).filter(|&e| tc[e] != 0 || uc[e] != 0).take(2) {
            assert_eq!(
                cpu.final_observation(e).unwrap(),
                gpu.final_observation(e).unwrap(),
                "step {t}: final observation of env {e}"
            );
            finals_checked += 1;
        }
        if t % 50 == 0 || t == steps {
            let fc = cpu.take_finished().unwrap();
            let fg = gpu.take_finished().unwrap();
            assert_eq!(fc, fg, "step {t}: finished-episode summaries");
            episodes += fc.len();
            successes += fc.iter().filter(|s| s.success()).count();
        }
    }
    if episodes > 0 {
        assert!(finals_checked > 0);
    }
    (episodes, successes)
}

// Sizes: 1024 envs x 2000 steps per task (short time limits make every env finish and
// restart episodes many times), plus one long run of 64 envs x 2100 steps at the default
// limit. Lavapipe runs the WGSL path at ~24k agent steps per CPU-second and the twin does
// ~75k, so one task costs ~140 CPU-seconds (docs/maze.md, Tests).

#[test]
fn wgsl_equals_cpu_twin_dense_with_noise_1024_envs() {
    let cfg = EnvConfig {
        task: "dense".into(),
        noise: true,
        timeout_tics: Some(200),
        ..EnvConfig::default()
    };
    let (eps, wins) = compare(&cfg, 1024, 2000, 11);
    assert!(
        eps >= 3 * 1024 && wins > 0,
        "{eps} episodes, {wins} successes"
    );
}

#[test]
fn wgsl_equals_cpu_twin_sparse_1024_envs() {
    let cfg = EnvConfig {
        task: "sparse".into(),
        timeout_tics: Some(200),
        living_penalty: -0.0001,
        ..EnvConfig::default()
    };
    let (eps, _) = compare(&cfg, 1024, 2000, 12);
    assert!(eps >= 3 * 1024, "{eps} episodes");
}

#[test]
fn wgsl_equals_cpu_twin_very_sparse_no_reward_1024_envs() {
    let cfg = EnvConfig {
        task: "very-sparse".into(),
        timeout_tics: Some(200),
        no_reward: true,
        ..EnvConfig::default()
    };
    let (eps, wins) = compare(&cfg, 1024, 2000, 13);
    assert!(
        eps >= 3 * 1024 && wins == 0,
        "{eps} episodes, {wins} successes"
    );
}

#[test]
fn wgsl_equals_cpu_twin_pretrain_repeat_3_and_repeat_1() {
    for (repeat, steps) in [(3, 100), (1, 120)] {
        let cfg = EnvConfig {
            task: "dense".into(),
            map: "pretrain".into(),
            action_repeat: Some(repeat),
            timeout_tics: Some(if repeat == 1 { 100 } else { 150 }),
            noise: repeat == 1,
            ..EnvConfig::default()
        };
        let (eps, _) = compare(&cfg, 256, steps, 14);
        assert!(eps >= 256, "{eps} episodes");
    }
}

#[test]
fn wgsl_equals_cpu_twin_2100_steps_default_time_limit() {
    let cfg = EnvConfig {
        task: "dense".into(),
        noise: true,
        ..EnvConfig::default()
    };
    let (eps, wins) = compare(&cfg, 64, 2100, 15);
    assert!(
        eps >= 4 * 64 - 1 && wins > 0,
        "{eps} episodes, {wins} successes"
    );
}

#[test]
fn maze_structs_match_the_wgsl_layouts() {
    use gpucur::env::maze::MazeParams;
    use gpucur::env::maze::gpu::{render_source, step_source};
    let step = step_source();
    crate::assert_layout!(
        MazeParams,
        &step,
        "MazeParams",
        [
            num_envs,
            seed,
            repeat,
            timeout,
            no_reward,
            noise,
            living_penalty,
            room_mask,
            cols,
            rows,
            origin_x,
            origin_y,
            goal_x,
            goal_y,
            num_spots,
            heading_lo,
            heading_n,
            has_heading,
            off_cells,
            off_spots,
            off_tex,
            ring_capacity,
            _pad0,
            _pad1
        ]
    );
    crate::assert_layout!(
        MazeState,
        &step,
        "MazeState",
        [
            x, y, mom_x, mom_y, heading, turn_held, tic, episode, length, ret, area, visited,
            success, spot, _pad0, _pad1
        ]
    );
    for src in [&step, &render_source()] {
        crate::assert_layout!(
            MazeView,
            src,
            "MazeView",
            [
                ax, ay, ah, bx, by, bh, nviews, spawn, sx, sy, sh, key_frame, key_spawn, _pad0,
                _pad1, _pad2
            ]
        );
    }
    // The ring's items start after a 16-byte header.
    let (_, members) = crate::common::wgsl_struct(&step, "Ring");
    assert_eq!(members.last().unwrap(), &("items".to_string(), 16));
}

#[test]
fn encode_step_refuses_to_overflow_the_summary_ring() {
    let ctx = crate::common::gpu();
    let cfg = EnvConfig {
        timeout_tics: Some(4),
        ..EnvConfig::default()
    };
    let mut env = MazeEnv::new(&cfg, &Backend::Wgpu(ctx.clone()), 8).unwrap();
    env.reset(0).unwrap();
    let acts = ctx.storage_init("acts", bytemuck::cast_slice(&[1u32; 8]));
    let cap = env.as_device().unwrap().summary_capacity_steps();
    for _ in 0..cap {
        let dev = env.as_device().unwrap();
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        dev.encode_step(&mut enc, acts.as_entire_buffer_binding())
            .unwrap();
        ctx.queue.submit([enc.finish()]);
    }
    let dev = env.as_device().unwrap();
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    let e = dev
        .encode_step(&mut enc, acts.as_entire_buffer_binding())
        .unwrap_err();
    assert!(e.to_string().contains("take_finished"), "{e}");
    // Every step ended every episode (4-tic limit): 64 steps x 8 envs summaries.
    let done = env.take_finished().unwrap();
    assert_eq!(done.len(), cap as usize * 8);
    assert!(
        done.windows(2)
            .all(|w| (w[0].env, w[0].episode) < (w[1].env, w[1].episode))
    );
    // Host steps drain the ring by themselves.
    for _ in 0..(cap + 10) {
        env.step(&[0; 8]).unwrap();
    }
    assert_eq!(env.take_finished().unwrap().len(), (cap as usize + 10) * 8);
}

#[test]
fn wgsl_equals_cpu_twin_in_the_gpu_render_shape() {
    // The shape a hardware GPU gets (texture banks in storage buffers, the stack shift in the
    // render kernel), run on this adapter.
    let cfg = EnvConfig {
        task: "dense".into(),
        noise: true,
        timeout_tics: Some(200),
        ..EnvConfig::default()
    };
    let env = MazeEnv::with_render_shape(&cfg, crate::common::gpu(), 4, RenderShape::HARDWARE);
    assert_eq!(env.unwrap().render_shape(), Some(RenderShape::HARDWARE));
    let (eps, wins) = compare_in(&cfg, 256, 400, 16, Some(RenderShape::HARDWARE));
    assert!(
        eps >= 3 * 256 && wins > 0,
        "{eps} episodes, {wins} successes"
    );
}

/// A map of one room cut into 21 strips, one per built-in texture (21 texture slots: three
/// 8-slot banks), or, with `textures = 2`, two strips (one bank).
fn strip_map(textures: usize) -> std::path::PathBuf {
    use gpucur::env::maze::map::TEXTURES;
    let w = 2 * TEXTURES.len();
    let mut s = String::from("name strips\norigin 0 0\ncell 16\n");
    for k in 0..TEXTURES.len() {
        let l = (b'A' + k as u8) as char;
        let kind = if k % 2 == 0 { "room" } else { "corridor" };
        s += &format!("area {l} s{k} {kind} {}\n", TEXTURES[k % textures]);
    }
    s += "grid\n";
    s += &"#".repeat(w + 2);
    s += "\n";
    for row in 0..10 {
        s += "#";
        for c in 0..w {
            // A few pillars, so that rays stop at different depths.
            let pillar = row % 4 == 2 && c % 6 == 3;
            s.push(if pillar {
                '#'
            } else {
                (b'A' + (c / 2) as u8) as char
            });
        }
        s += "#\n";
    }
    s += &"#".repeat(w + 2);
    s += "\nend\n";
    s += "spot 1 40 -40 0\nspot 2 360 -88 90\nspot 3 600 -136 180\n";
    s += "goal 200 -88\ntask t spots=1..3 heading=0..360\n";
    let dir = std::env::temp_dir().join(format!("gpucur-banks-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join(format!("strips{textures}.map"));
    std::fs::write(&f, s).unwrap();
    f
}

#[test]
fn wgsl_equals_cpu_twin_with_one_and_three_texture_banks() {
    for (textures, shape) in [(2, None), (21, None), (21, Some(RenderShape::HARDWARE))] {
        let cfg = EnvConfig {
            task: "t".into(),
            map: strip_map(textures).to_str().unwrap().into(),
            noise: textures == 2,
            timeout_tics: Some(120),
            ..EnvConfig::default()
        };
        let (eps, _) = compare_in(&cfg, 96, 120, 17, shape);
        assert!(eps >= 96, "{textures} textures: {eps} episodes");
    }
}
