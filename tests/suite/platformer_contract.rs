//! The platformer's side of the `VecEnv` / `DeviceEnv` contract, on both paths: determinism,
//! zeros after a reset, auto-reset with the final observation kept, rewards, the time limit,
//! and encoding steps with actions already on the device.

use gpucur::env::platformer::{self, PlatState, render};
use gpucur::env::{EnvConfig, OBS_BYTES, VecEnv, make_env};
use gpucur::gpu::Backend;

use crate::platformer_script::{NOOP, RIGHT_B, route};
use crate::platformer_twin::{Policy, cfg};

const F: usize = 42 * 42;

fn backends() -> Vec<Backend> {
    vec![Backend::Cpu, Backend::Wgpu(crate::common::gpu())]
}

fn state(env: &mut dyn VecEnv, e: usize) -> PlatState {
    let s: Vec<PlatState> = bytemuck::pod_collect_to_vec(&env.state_bytes().unwrap());
    s[e]
}

/// Everything observable after `steps` steps of the twin tests' policy under `seed`.
fn run(
    backend: &Backend,
    seed: u32,
    steps: u32,
) -> (Vec<u8>, Vec<u8>, Vec<gpucur::env::EpisodeSummary>) {
    let n = 48;
    let mut env = make_env(&cfg("1"), backend, n).unwrap();
    env.reset(seed).unwrap();
    let mut policy = Policy::new("1", n, 11);
    let mut a = vec![0; n];
    let mut sums = Vec::new();
    for t in 0..steps {
        policy.actions(t, &mut a);
        env.step(&a).unwrap();
        let v = env.step_view().unwrap();
        let done: Vec<bool> = (0..n)
            .map(|e| v.terminated[e] | v.truncated[e] != 0)
            .collect();
        drop(v);
        policy.advance(&done);
        sums.extend(env.take_finished().unwrap());
    }
    (
        env.state_bytes().unwrap(),
        env.observations().unwrap().into_owned(),
        sums,
    )
}

#[test]
fn same_seed_same_everything_other_seed_differs() {
    for b in backends() {
        let a = run(&b, 0, 150);
        assert!(a == run(&b, 0, 150), "{}: seed 0 twice", b.name());
        let c = run(&b, 1, 150);
        assert!(
            a.0 != c.0 && a.1 != c.1,
            "{}: seed 1 gives other states and frames",
            b.name()
        );
        assert!(!a.2.is_empty());
    }
}

#[test]
fn reset_gives_zeros_then_the_first_frame_and_episodes_auto_reset_keeping_the_final_frame() {
    for b in backends() {
        let c = cfg("1");
        let mut env = make_env(&c, &b, 2).unwrap();
        env.reset(5).unwrap();
        let p = platformer::prepare(&c, 1).unwrap();
        let k = p.kernels();
        let first = state(env.as_mut(), 0);
        assert_eq!(
            (first.x_px(), first.episode, first.tic, first.length),
            (40, 0, 0, 0)
        );
        let obs = env.observations().unwrap().into_owned();
        assert!(
            obs[..3 * F].iter().all(|&v| v == 0),
            "{}: zeros before the first frame",
            b.name()
        );
        let frame0 = render::resize_42(&render::view_grey(&k, &first), 240, 204);
        assert_eq!(
            &obs[3 * F..4 * F],
            &frame0[..],
            "{}: the first frame",
            b.name()
        );
        assert_eq!(obs[..OBS_BYTES], obs[OBS_BYTES..], "both envs start alike");
        // Env 0 runs into the first goomba; env 1 waits. Check every step's stack shift.
        let mut prev = obs;
        let mut steps = 0;
        let summary = loop {
            env.step(&[RIGHT_B, NOOP]).unwrap();
            steps += 1;
            let v = env.step_view().unwrap();
            let (t0, t1) = (v.terminated[0], v.terminated[1] | v.truncated[1]);
            assert_eq!(v.rewards[0], 0.0, "reward none by default");
            drop(v);
            assert_eq!(t1, 0);
            let obs = env.observations().unwrap().into_owned();
            if t0 == 1 {
                let fin = env.final_observation(0).unwrap();
                assert_eq!(
                    &fin[..3 * F],
                    &prev[F..4 * F],
                    "{}: final stack = older frames + the last",
                    b.name()
                );
                assert_ne!(&fin[3 * F..], &prev[3 * F..4 * F]);
                assert!(
                    obs[..3 * F].iter().all(|&v| v == 0),
                    "{}: the new episode starts from zeros",
                    b.name()
                );
                assert_eq!(
                    &obs[3 * F..4 * F],
                    &frame0[..],
                    "{}: and its first frame",
                    b.name()
                );
                let s = state(env.as_mut(), 0);
                assert_eq!((s.episode, s.tic, s.length, s.x_px()), (1, 0, 0, 40));
                let sums = env.take_finished().unwrap();
                assert_eq!(sums.len(), 1);
                break sums[0];
            }
            assert_eq!(
                &obs[..3 * F],
                &prev[F..4 * F],
                "{}: the stack shifts by one frame",
                b.name()
            );
            prev = obs;
            assert!(steps < 200, "no goomba contact");
        };
        assert_eq!(
            (summary.env, summary.episode, summary.length),
            (0, 0, steps)
        );
        assert_eq!(summary.cause, platformer::CAUSE_GOOMBA);
        assert_eq!(summary.flags, gpucur::env::FLAG_TERMINATED);
        assert!(summary.metric > 200, "max x {}", summary.metric);
        assert_eq!(
            env.final_observation(1).unwrap(),
            vec![0; OBS_BYTES],
            "env 1 has not finished one"
        );
    }
}

#[test]
fn rewards_distance_none_living_penalty_and_the_time_limit() {
    for b in backends() {
        // Distance: Δx in pixels per step, summed in the episode's return.
        let c = EnvConfig {
            reward: "distance".into(),
            timeout_tics: Some(60 * 6),
            ..cfg("1")
        };
        let mut env = make_env(&c, &b, 1).unwrap();
        env.reset(0).unwrap();
        let mut x = 40;
        let mut total = 0.0f32;
        let r = route("1");
        for (t, &a) in r.iter().enumerate().take(60) {
            env.step(&[a]).unwrap();
            let v = env.step_view().unwrap();
            let (rw, tr) = (v.rewards[0], v.truncated[0]);
            drop(v);
            total += rw;
            if t < 59 {
                let s = state(env.as_mut(), 0);
                assert_eq!(rw, (s.x_px() - x) as f32, "{}: step {t}", b.name());
                x = s.x_px();
                assert_eq!(tr, 0);
            } else {
                assert_eq!(
                    tr,
                    1,
                    "{}: truncated at the time limit (60 steps × 6 tics)",
                    b.name()
                );
            }
        }
        let s = env.take_finished().unwrap();
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].flags, gpucur::env::FLAG_TRUNCATED);
        assert_eq!((s[0].length, s[0].cause), (60, platformer::CAUSE_NONE));
        assert_eq!(s[0].episode_return, total);
        assert!(total > 500.0, "{total}");
        // no_reward wins over distance; a living penalty adds up per tic.
        for (no_reward, lp) in [(true, -0.01f32), (false, -0.01)] {
            let c = EnvConfig {
                reward: "distance".into(),
                no_reward,
                living_penalty: lp,
                action_repeat: Some(3),
                ..cfg("1")
            };
            let mut env = make_env(&c, &b, 1).unwrap();
            env.reset(0).unwrap();
            env.step(&[NOOP]).unwrap();
            let want = if no_reward { 0.0 } else { lp + lp + lp };
            assert_eq!(
                env.step_view().unwrap().rewards[0],
                want,
                "{} no_reward {no_reward}",
                b.name()
            );
        }
    }
}

#[test]
fn encoded_steps_read_device_actions_and_stop_before_the_summary_ring_overflows() {
    let ctx = crate::common::gpu();
    let n = 16;
    let mut gpu = make_env(&cfg("2"), &Backend::Wgpu(ctx.clone()), n).unwrap();
    let mut cpu = make_env(&cfg("2"), &Backend::Cpu, n).unwrap();
    gpu.reset(3).unwrap();
    cpu.reset(3).unwrap();
    // Actions 14 and above act as NOOP on the device.
    let dev_actions: Vec<u32> = (0..n as u32)
        .map(|e| if e % 4 == 0 { 99 } else { 7 + e % 4 })
        .collect();
    let host_actions: Vec<u32> = dev_actions
        .iter()
        .map(|&a| if a >= 14 { 0 } else { a })
        .collect();
    let buf = ctx.storage_init("actions", bytemuck::cast_slice(&dev_actions));
    let cap = gpu.as_device().unwrap().summary_capacity_steps();
    assert_eq!(cap, platformer::SUMMARY_STEPS);
    for _ in 0..cap {
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        gpu.as_device()
            .unwrap()
            .encode_step(&mut enc, buf.as_entire_buffer_binding())
            .unwrap();
        ctx.queue.submit([enc.finish()]);
        cpu.step(&host_actions).unwrap();
    }
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    let e = gpu
        .as_device()
        .unwrap()
        .encode_step(&mut enc, buf.as_entire_buffer_binding())
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "platformer: 64 steps encoded since the last take_finished; the summary ring is full (call take_finished at least every 64 steps)"
    );
    assert_eq!(gpu.state_bytes().unwrap(), cpu.state_bytes().unwrap());
    assert!(gpu.observations().unwrap() == cpu.observations().unwrap());
    assert_eq!(gpu.take_finished().unwrap(), cpu.take_finished().unwrap());
    // After draining, encoding works again; a short action binding is refused.
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    gpu.as_device()
        .unwrap()
        .encode_step(&mut enc, buf.as_entire_buffer_binding())
        .unwrap();
    ctx.queue.submit([enc.finish()]);
    let small = ctx.storage("few actions", 8);
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    let e = gpu
        .as_device()
        .unwrap()
        .encode_step(&mut enc, small.as_entire_buffer_binding())
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "platformer encode_step: the action binding has 8 bytes, 64 needed (16 envs × 4)"
    );
    // The host-action path drains the ring itself, however long it runs.
    for _ in 0..3 * cap {
        gpu.step(&host_actions).unwrap();
    }
    assert!(!gpu.take_finished().unwrap().is_empty());
}
