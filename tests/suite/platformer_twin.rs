//! The platformer's WGSL shaders against their CPU twin (lavapipe in CI), determinism, and the
//! reset / auto-reset / final-observation contract.

use gpucur::env::platformer::{self, PlatState};
use gpucur::env::{EnvConfig, EnvKind, OBS_BYTES, make_env, rng};
use gpucur::gpu::Backend;

pub fn cfg(level: &str) -> EnvConfig {
    EnvConfig {
        kind: EnvKind::Platformer,
        level: level.into(),
        ..EnvConfig::default()
    }
}

/// The actions of the twin tests: env e % 3 == 0 plays uniformly random actions (each held
/// for 3 steps), e % 3 == 1 random actions biased to the right, and e % 3 == 2 the level's
/// known route, taking a random action instead with probability 1/16..1/64 (per env) at each
/// step, so that episodes reach the pipes, the pits, the enemies further on and the flag.
pub struct Policy {
    route: Vec<u32>,
    step_in_episode: Vec<u32>,
    seed: u32,
}

impl Policy {
    pub fn new(level: &str, n: usize, seed: u32) -> Policy {
        Policy {
            route: crate::platformer_script::route(level),
            step_in_episode: vec![0; n],
            seed,
        }
    }
    pub fn actions(&self, t: u32, out: &mut [u32]) {
        for (e, a) in out.iter_mut().enumerate() {
            let e32 = e as u32;
            let key = rng::rng_key(self.seed ^ 0xacce55, e32, 0, t);
            let held = rng::rng_key(self.seed ^ 0xacce55, e32, 1, t / 3);
            *a = match e % 3 {
                0 => rng::rng_below(held, 0, 14),
                1 if rng::rng_below(held, 1, 4) != 0 => 7 + rng::rng_below(held, 2, 4),
                1 => rng::rng_below(held, 3, 14),
                _ => {
                    let k = self.step_in_episode[e] as usize;
                    if rng::rng_below(key, 4, 16 << (e32 / 3 % 3)) == 0 || k >= self.route.len() {
                        rng::rng_below(key, 5, 14)
                    } else {
                        self.route[k]
                    }
                }
            };
        }
    }
    /// Count steps within episodes (after `terminated | truncated` of the last step).
    pub fn advance(&mut self, ended: &[bool]) {
        for (k, &d) in self.step_in_episode.iter_mut().zip(ended) {
            *k = if d { 0 } else { *k + 1 };
        }
    }
}

fn states(bytes: &[u8]) -> Vec<PlatState> {
    bytemuck::pod_collect_to_vec(bytes)
}

/// What a comparison run saw.
#[derive(Debug, Default)]
pub struct Seen {
    pub episodes: u32,
    pub successes: u32,
    pub truncations: u32,
    pub causes: [u32; 4],
    pub max_x: i32,
    pub stomps: u32,
}

/// Step both paths with the same actions for `steps` steps of `n` envs and compare the step
/// outputs every step, states and observations every `full_every` steps (every frame of the
/// 4-frame stacks when 4), final observations of ended episodes, and summaries.
pub fn compare(cfg: &EnvConfig, n: usize, steps: u32, full_every: u32, seed: u32) -> Seen {
    let ctx = crate::common::gpu();
    let mut cpu = make_env(cfg, &Backend::Cpu, n).unwrap();
    let mut gpu = make_env(cfg, &Backend::Wgpu(ctx), n).unwrap();
    gpu.reset(seed).unwrap();
    cpu.reset(seed).unwrap();
    assert_eq!(
        cpu.state_bytes().unwrap(),
        gpu.state_bytes().unwrap(),
        "after reset"
    );
    assert!(
        cpu.observations().unwrap() == gpu.observations().unwrap(),
        "obs after reset"
    );
    let mut seen = Seen::default();
    let mut actions = vec![0u32; n];
    let mut policy = Policy::new(&cfg.level, n, seed);
    for t in 0..steps {
        policy.actions(t, &mut actions);
        gpu.step(&actions).unwrap();
        cpu.step(&actions).unwrap();
        let (a, b) = (cpu.step_view().unwrap(), gpu.step_view().unwrap());
        assert!(a.rewards == b.rewards, "rewards at step {t}");
        assert!(a.terminated == b.terminated, "terminated at step {t}");
        assert!(a.truncated == b.truncated, "truncated at step {t}");
        let ended: Vec<usize> = (0..n)
            .filter(|&e| a.terminated[e] | a.truncated[e] != 0)
            .collect();
        let done: Vec<bool> = (0..n)
            .map(|e| a.terminated[e] | a.truncated[e] != 0)
            .collect();
        policy.advance(&done);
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
            seen.stomps += states(&sa)
                .iter()
                .filter(|s| {
                    s.enemies
                        .iter()
                        .any(|en| en.mode == platformer::MODE_SQUASHED)
                })
                .count() as u32;
            let oa = cpu.observations().unwrap().into_owned();
            let ob = gpu.observations().unwrap();
            if oa[..] != ob[..] {
                let i = (0..oa.len()).find(|&i| oa[i] != ob[i]).unwrap();
                panic!(
                    "observation byte {i} (env {}) differs at step {t}: cpu {} gpu {}",
                    i / OBS_BYTES,
                    oa[i],
                    ob[i]
                );
            }
        }
        // Final observations of up to 4 of the episodes that ended this step.
        for &e in ended.iter().step_by(ended.len().div_ceil(4).max(1)) {
            assert!(
                cpu.final_observation(e).unwrap() == gpu.final_observation(e).unwrap(),
                "final obs of env {e} at step {t}"
            );
        }
        if (t + 1) % 64 == 0 || t + 1 == steps {
            let (fa, fb) = (cpu.take_finished().unwrap(), gpu.take_finished().unwrap());
            assert!(fa == fb, "summaries up to step {t}");
            for s in &fa {
                seen.episodes += 1;
                seen.successes += s.success() as u32;
                seen.truncations += s.truncated() as u32;
                seen.causes[s.cause as usize] += 1;
                seen.max_x = seen.max_x.max(s.metric);
            }
        }
    }
    seen
}

/// ≥ 1024 envs × 2000 steps on each level, each under a different configuration.
fn twin_level(c: EnvConfig) -> Seen {
    let t0 = std::time::Instant::now();
    let seen = compare(&c, 1024, 2000, 4, 7);
    eprintln!(
        "level {} ({:?}): {seen:?} in {:.1} s",
        c.level,
        c.reward,
        t0.elapsed().as_secs_f64()
    );
    assert!(seen.episodes > 1024 && seen.stomps > 0, "{seen:?}");
    assert!(
        seen.causes[platformer::CAUSE_PIT as usize] > 0
            && seen.causes[platformer::CAUSE_GOOMBA as usize] > 0,
        "{seen:?}"
    );
    seen
}

#[test]
fn wgsl_equals_cpu_twin_level_1() {
    // Distance reward, the level's own timer.
    let seen = twin_level(EnvConfig {
        reward: "distance".into(),
        ..cfg("1")
    });
    assert!(
        seen.successes > 0 && seen.max_x > 3200,
        "episodes reached the flag: {seen:?}"
    );
}

#[test]
fn wgsl_equals_cpu_twin_level_2() {
    // Night palette, a living penalty, a short timer (truncations).
    let seen = twin_level(EnvConfig {
        living_penalty: -0.01,
        timeout_tics: Some(2400),
        ..cfg("2")
    });
    assert!(seen.truncations > 0 && seen.max_x > 1500, "{seen:?}");
}

#[test]
fn wgsl_equals_cpu_twin_level_3() {
    // Koopas; extrinsic reward off.
    let seen = twin_level(EnvConfig {
        no_reward: true,
        reward: "distance".into(),
        ..cfg("3")
    });
    assert!(
        seen.causes[platformer::CAUSE_KOOPA as usize] > 0 && seen.max_x > 2000,
        "{seen:?}"
    );
}

#[test]
fn wgsl_equals_cpu_twin_every_step_on_a_small_batch() {
    // Every state and every observation after every step, on each level, with action
    // repeats 1, 4 and the default 6.
    for (level, repeat) in [("1", Some(1)), ("2", Some(4)), ("3", None)] {
        let c = EnvConfig {
            action_repeat: repeat,
            ..cfg(level)
        };
        let seen = compare(&c, 96, 300, 1, 3);
        assert!(seen.episodes > 0, "level {level}: {seen:?}");
    }
}
