//! `gpucur eval`: run a policy as it is (no learning) for a number of episodes and report the
//! paper's metrics: success rate, return, length, rooms visited (maze), and Table 1's distance
//! statistics (platformer).
//!
//! Unbiased episode counting: with `E` envs and `K` episodes wanted, env `e` contributes its
//! first `K / E` episodes (one more for the first `K % E` envs). Taking the first `K` episodes
//! to finish would favour short ones.

use burn::tensor::{DType, Int, Tensor, TensorData};

use crate::env::{EnvConfig, EnvKind, EpisodeSummary, make_env, rng};
use crate::error::{Error, Result};
use crate::gpu::Backend;
use crate::learner::Learner;
use crate::train::trainer::{EnvDriver, burn_device};

/// What drives the envs.
pub enum EvalPolicy {
    /// A trained learner, sampling from its softmax (or its argmax with `greedy`).
    Learner {
        /// The learner.
        learner: Box<Learner>,
        /// Take the most probable action instead of sampling.
        greedy: bool,
    },
    /// Uniformly random actions (the baseline the paper compares exploration against).
    Random,
}

/// The report of `gpucur eval` (`--json` prints it as one object).
#[derive(Debug, Clone, serde::Serialize)]
pub struct EvalReport {
    /// `checkpoint PATH` or `random`.
    pub policy: String,
    /// Env and task.
    pub env: String,
    /// Task or level.
    pub task: String,
    /// Episodes counted.
    pub episodes: usize,
    /// Share of episodes that reached the goal.
    pub success_rate: f64,
    /// Standard error of the success rate.
    pub success_stderr: f64,
    /// Mean extrinsic return.
    pub return_mean: f64,
    /// Standard error of the mean return.
    pub return_stderr: f64,
    /// Mean length in agent steps.
    pub length_mean: f64,
    /// Mean number of rooms visited per episode (maze).
    pub rooms_visited_mean: Option<f64>,
    /// Mean of the maximum distance reached (platformer, Table 1).
    pub distance_mean: Option<f64>,
    /// Standard error of that mean.
    pub distance_stderr: Option<f64>,
    /// % of episodes whose distance exceeds 200, 400 and 600 units (platformer, Table 1).
    pub distance_beyond_pct: Option<[f64; 3]>,
    /// Agent steps taken in all.
    pub agent_steps: u64,
    /// Share of all agent steps taken with each action, in the env's action order (`action_names`).
    pub action_freq: Vec<f64>,
    /// The env's action names, in order.
    pub action_names: Vec<String>,
}

fn mean_stderr(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    if xs.len() < 2 {
        return (m, 0.0);
    }
    let var = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// Summarise counted episodes.
pub fn report(
    eps: &[EpisodeSummary],
    kind: EnvKind,
    policy: String,
    env: &EnvConfig,
    steps: u64,
    action_counts: &[u64],
    action_names: &[String],
) -> EvalReport {
    let total = action_counts.iter().sum::<u64>().max(1) as f64;
    let col = |f: &dyn Fn(&EpisodeSummary) -> f64| eps.iter().map(f).collect::<Vec<f64>>();
    let (success_rate, success_stderr) = mean_stderr(&col(&|e| e.success() as u8 as f64));
    let (return_mean, return_stderr) = mean_stderr(&col(&|e| e.episode_return as f64));
    let (length_mean, _) = mean_stderr(&col(&|e| e.length as f64));
    let metric = col(&|e| e.metric as f64);
    let (rooms, dist, dist_se, beyond) = match kind {
        EnvKind::Maze => (Some(mean_stderr(&metric).0), None, None, None),
        EnvKind::Platformer => {
            let (m, se) = mean_stderr(&metric);
            let pct = |d: f64| {
                100.0 * metric.iter().filter(|x| **x > d).count() as f64 / metric.len() as f64
            };
            (
                None,
                Some(m),
                Some(se),
                Some([pct(200.0), pct(400.0), pct(600.0)]),
            )
        }
    };
    EvalReport {
        policy,
        env: kind.to_string(),
        task: env.task_label(),
        episodes: eps.len(),
        success_rate,
        success_stderr,
        return_mean,
        return_stderr,
        length_mean,
        rooms_visited_mean: rooms,
        distance_mean: dist,
        distance_stderr: dist_se,
        distance_beyond_pct: beyond,
        agent_steps: steps,
        action_freq: action_counts.iter().map(|c| *c as f64 / total).collect(),
        action_names: action_names.to_vec(),
    }
}

/// Run `policy` on `envs` envs of `cfg` until `episodes` episodes are counted.
pub fn evaluate(
    policy: &EvalPolicy,
    label: String,
    cfg: &EnvConfig,
    backend: &Backend,
    episodes: usize,
    envs: usize,
    seed: u32,
) -> Result<EvalReport> {
    if episodes == 0 {
        return Err(Error::config("--episodes must be at least 1"));
    }
    let envs = envs.clamp(1, episodes);
    let env = make_env(cfg, backend, envs)?;
    let num_actions = env.spec().num_actions;
    let action_names: Vec<String> = env
        .spec()
        .action_names
        .iter()
        .map(|n| n.to_string())
        .collect();
    let device = match policy {
        EvalPolicy::Learner { learner, .. } => {
            if learner.num_actions() != num_actions {
                return Err(Error::config(format!(
                    "the checkpoint's policy has {} actions but the {} env has {num_actions}",
                    learner.num_actions(),
                    cfg.kind
                )));
            }
            learner.device().clone()
        }
        EvalPolicy::Random => burn_device(backend)?,
    };
    let mut d = EnvDriver::new(env, device.clone());
    d.env.reset(seed)?;
    let quota: Vec<usize> = (0..envs)
        .map(|e| episodes / envs + usize::from(e < episodes % envs))
        .collect();
    let mut counted: Vec<Vec<EpisodeSummary>> = vec![Vec::new(); envs];
    let mut obs = d.read_obs()?;
    let mut state = match policy {
        EvalPolicy::Learner { learner, .. } => Some(learner.initial_state(envs)),
        EvalPolicy::Random => None,
    };
    let mut steps = 0u64;
    let cap = 32u64;
    // Per-action counts stay on burn's device and are read once at the end.
    let mut hist = Tensor::<1, Int>::zeros([num_actions], (&device, DType::I32));
    while counted.iter().zip(&quota).any(|(c, q)| c.len() < *q) {
        let (actions, next_state) = match policy {
            EvalPolicy::Learner { learner, greedy } => {
                let s = state.take().expect("learner state");
                let out = if *greedy {
                    learner.act_greedy(obs.clone(), s)?
                } else {
                    learner.act(
                        obs.clone(),
                        s,
                        crate::train::trainer::sample_seed(seed ^ 0xe7a1, steps, 0),
                    )?
                };
                (out.actions, Some(out.state))
            }
            EvalPolicy::Random => {
                let a: Vec<i32> = (0..envs as u32)
                    .map(|e| {
                        rng::rng_below(
                            rng::rng_key(seed ^ 0x7a4d, e, steps as u32, 1),
                            0,
                            num_actions as u32,
                        ) as i32
                    })
                    .collect();
                (
                    Tensor::<1, Int>::from_data(TensorData::new(a, [envs]), (&device, DType::I32)),
                    None,
                )
            }
        };
        hist = hist
            + actions
                .clone()
                .one_hot::<2>(num_actions)
                .sum_dim(0)
                .squeeze_dim(0);
        let (_rew, term, trunc, next) = d.env_step(&actions)?;
        obs = next;
        state = next_state.map(|s| s.reset_where(crate::learner::episode_starts(term, trunc)));
        steps += 1;
        if steps % cap == 0 {
            for s in d.env.take_finished()? {
                let e = s.env as usize;
                if counted[e].len() < quota[e] {
                    counted[e].push(s);
                }
            }
        }
    }
    let all: Vec<EpisodeSummary> = counted.into_iter().flatten().collect();
    let counts: Vec<u64> = hist
        .into_data()
        .try_into_vec_as::<i64>()
        .map_err(|e| Error::Usage(format!("action counts: {e:?}")))?
        .into_iter()
        .map(|c| c as u64)
        .collect();
    Ok(report(
        &all,
        cfg.kind,
        label,
        cfg,
        steps * envs as u64,
        &counts,
        &action_names,
    ))
}
