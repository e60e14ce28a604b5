//! The platformer's WGSL shaders against their CPU twin, and determinism.

use gpucur::env::platformer::{self, PlatState};
use gpucur::env::{EnvConfig, EnvKind, VecEnv, make_env, rng};
use gpucur::gpu::Backend;

pub fn cfg(level: &str) -> EnvConfig {
    EnvConfig {
        kind: EnvKind::Platformer,
        level: level.into(),
        ..EnvConfig::default()
    }
}

/// Random actions: env e's action at step t; a third of the envs favour the right-moving
/// actions so that episodes reach the pipes, the pit and beyond.
pub fn random_action(e: u32, t: u32, seed: u32) -> u32 {
    let key = rng::rng_key(seed ^ 0xacce55, e, 0, t / 3);
    if e % 3 == 0 && rng::rng_below(key, 0, 4) != 0 {
        7 + rng::rng_below(key, 1, 4)
    } else {
        rng::rng_below(key, 2, 14)
    }
}

fn states(bytes: &[u8]) -> Vec<PlatState> {
    bytemuck::pod_collect_to_vec(bytes)
}

/// Step both paths with the same actions and compare everything.
pub fn compare(cfg: &EnvConfig, n: usize, steps: u32, full_every: u32) -> (u32, [u32; 4], u32) {
    let ctx = crate::common::gpu();
    let mut cpu = make_env(cfg, &Backend::Cpu, n).unwrap();
    let mut gpu = make_env(cfg, &Backend::Wgpu(ctx), n).unwrap();
    cpu.reset(7).unwrap();
    gpu.reset(7).unwrap();
    assert_eq!(
        cpu.state_bytes().unwrap(),
        gpu.state_bytes().unwrap(),
        "after reset"
    );
    assert!(
        cpu.observations().unwrap() == gpu.observations().unwrap(),
        "obs after reset"
    );
    let mut episodes = 0;
    let mut causes = [0u32; 4];
    let mut successes = 0;
    let mut actions = vec![0u32; n];
    for t in 0..steps {
        for (e, a) in actions.iter_mut().enumerate() {
            *a = random_action(e as u32, t, 0);
        }
        cpu.step(&actions).unwrap();
        gpu.step(&actions).unwrap();
        let (a, b) = (cpu.step_view().unwrap(), gpu.step_view().unwrap());
        assert_eq!(a.rewards, b.rewards, "rewards at step {t}");
        assert_eq!(a.terminated, b.terminated, "terminated at step {t}");
        assert_eq!(a.truncated, b.truncated, "truncated at step {t}");
        let ended: Vec<usize> = (0..n)
            .filter(|&e| a.terminated[e] | a.truncated[e] != 0)
            .collect();
        drop((a, b));
        if (t + 1) % full_every == 0 || t + 1 == steps {
            let (sa, sb) = (cpu.state_bytes().unwrap(), gpu.state_bytes().unwrap());
            if sa != sb {
                let (xa, xb) = (states(&sa), states(&sb));
                let e = (0..n).find(|&e| xa[e] != xb[e]).unwrap();
                panic!(
                    "state of env {e} differs at step {t}:\ncpu {:?}\ngpu {:?}",
                    xa[e], xb[e]
                );
            }
            let (oa, ob) = (
                cpu.observations().unwrap().into_owned(),
                gpu.observations().unwrap().into_owned(),
            );
            if oa != ob {
                let i = (0..oa.len()).find(|&i| oa[i] != ob[i]).unwrap();
                panic!(
                    "observation byte {i} (env {}) differs at step {t}: cpu {} gpu {}",
                    i / gpucur::env::OBS_BYTES,
                    oa[i],
                    ob[i]
                );
            }
        }
        for &e in ended.iter().take(4) {
            assert_eq!(
                cpu.final_observation(e).unwrap(),
                gpu.final_observation(e).unwrap(),
                "final obs env {e} step {t}"
            );
        }
        if (t + 1) % 50 == 0 || t + 1 == steps {
            let (fa, fb) = (cpu.take_finished().unwrap(), gpu.take_finished().unwrap());
            assert_eq!(fa, fb, "summaries up to step {t}");
            for s in &fa {
                episodes += 1;
                if s.success() {
                    successes += 1;
                }
                causes[s.cause as usize] += s.truncated() as u32 * 0 + 1;
            }
        }
    }
    let _ = platformer::NUM_ACTIONS;
    (episodes, causes, successes)
}

#[test]
fn small_twin_check() {
    for l in ["1", "2", "3"] {
        let r = compare(&cfg(l), 64, 300, 10);
        eprintln!("level {l}: {r:?}");
    }
}
