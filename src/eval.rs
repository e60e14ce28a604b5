//! `gpucur eval`: run a policy as it is (no learning) for a number of episodes and report the
//! paper's metrics: success rate, return, length, rooms visited (maze), and Table 1's distance
//! statistics (platformer).
//!
//! Unbiased episode counting: with `E` envs and `K` episodes wanted, env `e` contributes its
//! first `K / E` episodes (one more for the first `K % E` envs). Taking the first `K` episodes
//! to finish would favour short ones.

use std::ops::ControlFlow;

use burn::tensor::{DType, Device, Int, Tensor, TensorData};

use crate::env::maze::MazeMap;
use crate::env::maze::map::AreaKind;
use crate::env::{EnvConfig, EnvKind, EpisodeSummary, VecEnv, make_env, rng};
use crate::error::{Error, Result};
use crate::gpu::Backend;
use crate::learner::Learner;
use crate::model::policy::PolicyState;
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
    /// Maze: the number of rooms of the map.
    pub rooms: Option<usize>,
    /// Maze: the rooms' names, in the map's area order (the order of `room_visits`).
    pub room_names: Option<Vec<String>>,
    /// Maze: for each room, in how many counted episodes it was visited.
    pub room_visits: Option<Vec<u64>>,
}

/// The areas of `map` that are rooms: (area index, name), in area order.
pub fn maze_rooms(map: &MazeMap) -> Vec<(usize, String)> {
    map.areas
        .iter()
        .enumerate()
        .filter(|(_, a)| a.kind == AreaKind::Room)
        .map(|(i, a)| (i, a.name.clone()))
        .collect()
}

/// For each area index in `areas`, in how many of `eps` it was visited (its bit in
/// [`EpisodeSummary::visited`]).
pub fn area_visits(eps: &[EpisodeSummary], areas: &[usize]) -> Vec<u64> {
    areas
        .iter()
        .map(|&a| eps.iter().filter(|e| e.visited >> a & 1 != 0).count() as u64)
        .collect()
}

/// Mean and standard error of the mean (`sd/√n`, `sd` with denominator `n − 1`; 0 for
/// `n ≤ 1`) of `xs`; NaN mean for an empty slice. Episodes here, seeds in the plots and
/// experiment summaries.
pub fn mean_stderr(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    if xs.len() < 2 {
        return (m, 0.0);
    }
    let var = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// Summarise counted episodes (`map`: the maze's map, for the per-room counts).
#[allow(clippy::too_many_arguments)]
pub fn report(
    eps: &[EpisodeSummary],
    kind: EnvKind,
    policy: String,
    env: &EnvConfig,
    steps: u64,
    action_counts: &[u64],
    action_names: &[String],
    map: Option<&MazeMap>,
) -> EvalReport {
    let total = action_counts.iter().sum::<u64>().max(1) as f64;
    let col = |f: &dyn Fn(&EpisodeSummary) -> f64| eps.iter().map(f).collect::<Vec<f64>>();
    let (success_rate, success_stderr) = mean_stderr(&col(&|e| e.success() as u8 as f64));
    let (return_mean, return_stderr) = mean_stderr(&col(&|e| e.episode_return as f64));
    let (length_mean, _) = mean_stderr(&col(&|e| e.length as f64));
    let metric = col(&|e| e.metric as f64);
    let rooms_of = match kind {
        EnvKind::Maze => map.map(maze_rooms),
        EnvKind::Platformer => None,
    };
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
        rooms: rooms_of.as_ref().map(|r| r.len()),
        room_names: rooms_of
            .as_ref()
            .map(|r| r.iter().map(|(_, n)| n.clone()).collect()),
        room_visits: rooms_of.as_ref().map(|r| {
            let idx: Vec<usize> = r.iter().map(|(i, _)| *i).collect();
            area_visits(eps, &idx)
        }),
    }
}

/// What [`drive`] ran: the counted episodes and the action statistics.
#[derive(Debug, Clone)]
pub struct Driven {
    /// Counted episodes, in env order (each env's first ones, see the module doc).
    pub episodes: Vec<EpisodeSummary>,
    /// Agent steps taken in all, summed over envs.
    pub agent_steps: u64,
    /// Agent steps taken with each action.
    pub action_counts: Vec<u64>,
    /// The env's action names, in order.
    pub action_names: Vec<String>,
    /// Episodes each env contributes.
    pub quota: Vec<usize>,
}

/// What [`drive`] shows its observer: the envs right after `reset` (`step` 0) and after each
/// agent step (`step` = steps taken so far), and how many episodes each env contributes.
pub struct Tick<'a> {
    /// The envs (read their state with [`VecEnv::state_bytes`]).
    pub env: &'a mut dyn VecEnv,
    /// Agent steps taken per env so far.
    pub step: u64,
    /// Episodes each env contributes: env `e`'s episodes `0..quota[e]` are the counted ones.
    pub quota: &'a [usize],
}

/// An observer of [`drive`]: `Break` stops the run early (the episodes counted so far stay).
pub type Observer<'o> = dyn FnMut(Tick<'_>) -> Result<ControlFlow<()>> + 'o;

/// The uniformly random actions of [`EvalPolicy::Random`] for `envs` envs at `step`.
pub fn random_actions(seed: u32, step: u64, envs: usize, num_actions: usize) -> Vec<i32> {
    (0..envs as u32)
        .map(|e| {
            rng::rng_below(
                rng::rng_key(seed ^ 0x7a4d, e, step as u32, 1),
                0,
                num_actions as u32,
            ) as i32
        })
        .collect()
}

/// The episodes env `e` of `envs` contributes when `episodes` are wanted.
pub fn quotas(episodes: usize, envs: usize) -> Vec<usize> {
    (0..envs)
        .map(|e| episodes / envs + usize::from(e < episodes % envs))
        .collect()
}

/// Check `policy` against the env's action count and give the device it runs on.
fn policy_device(
    policy: &EvalPolicy,
    cfg: &EnvConfig,
    backend: &Backend,
    num_actions: usize,
) -> Result<Device> {
    match policy {
        EvalPolicy::Learner { learner, .. } => {
            if learner.num_actions() != num_actions {
                return Err(Error::config(format!(
                    "the checkpoint's policy has {} actions but the {} env has {num_actions}",
                    learner.num_actions(),
                    cfg.kind
                )));
            }
            Ok(learner.device().clone())
        }
        EvalPolicy::Random => burn_device(backend),
    }
}

/// One batch of actions of `policy` (and the policy's next state).
fn act(
    policy: &EvalPolicy,
    obs: &Tensor<2, Int>,
    state: &mut Option<PolicyState>,
    seed: u32,
    step: u64,
    num_actions: usize,
    device: &Device,
) -> Result<Tensor<1, Int>> {
    match policy {
        EvalPolicy::Learner { learner, greedy } => {
            let s = state.take().expect("learner state");
            let out = if *greedy {
                learner.act_greedy(obs.clone(), s)?
            } else {
                learner.act(
                    obs.clone(),
                    s,
                    crate::train::trainer::sample_seed(seed ^ 0xe7a1, step, 0),
                )?
            };
            *state = Some(out.state);
            Ok(out.actions)
        }
        EvalPolicy::Random => {
            let envs = obs.dims()[0];
            let a = random_actions(seed, step, envs, num_actions);
            Ok(Tensor::<1, Int>::from_data(
                TensorData::new(a, [envs]),
                (device, DType::I32),
            ))
        }
    }
}

/// Run `policy` on `envs` envs of `cfg` (reset with `seed`) until `episodes` episodes are
/// counted or `observe` breaks, calling `observe` after the reset and after every step.
pub fn drive(
    policy: &EvalPolicy,
    cfg: &EnvConfig,
    backend: &Backend,
    episodes: usize,
    envs: usize,
    seed: u32,
    observe: &mut Observer<'_>,
) -> Result<Driven> {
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
    let device = policy_device(policy, cfg, backend, num_actions)?;
    let mut d = EnvDriver::new(env, device.clone());
    d.env.reset(seed)?;
    let quota = quotas(episodes, envs);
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
    let mut flow = observe(Tick {
        env: d.env.as_mut(),
        step: 0,
        quota: &quota,
    })?;
    while flow.is_continue() && counted.iter().zip(&quota).any(|(c, q)| c.len() < *q) {
        let actions = act(policy, &obs, &mut state, seed, steps, num_actions, &device)?;
        hist = hist
            + actions
                .clone()
                .one_hot::<2>(num_actions)
                .sum_dim(0)
                .squeeze_dim(0);
        let (_rew, term, trunc, next) = d.env_step(&actions)?;
        obs = next;
        state = state.map(|s| s.reset_where(crate::learner::episode_starts(term, trunc)));
        steps += 1;
        flow = observe(Tick {
            env: d.env.as_mut(),
            step: steps,
            quota: &quota,
        })?;
        if steps.is_multiple_of(cap) || flow.is_break() {
            for s in d.env.take_finished()? {
                let e = s.env as usize;
                if counted[e].len() < quota[e] {
                    counted[e].push(s);
                }
            }
        }
    }
    let action_counts: Vec<u64> = hist
        .into_data()
        .try_into_vec_as::<i64>()
        .map_err(|e| Error::Usage(format!("action counts: {e:?}")))?
        .into_iter()
        .map(|c| c as u64)
        .collect();
    Ok(Driven {
        episodes: counted.into_iter().flatten().collect(),
        agent_steps: steps * envs as u64,
        action_counts,
        action_names,
        quota,
    })
}

/// The maze map `cfg` names (`None` for the platformer).
pub fn maze_map(cfg: &EnvConfig) -> Result<Option<MazeMap>> {
    match cfg.kind {
        EnvKind::Maze => Ok(Some(MazeMap::load(&cfg.map)?)),
        EnvKind::Platformer => Ok(None),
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
    let r = drive(policy, cfg, backend, episodes, envs, seed, &mut |_| {
        Ok(ControlFlow::Continue(()))
    })?;
    let map = maze_map(cfg)?;
    Ok(report(
        &r.episodes,
        cfg.kind,
        label,
        cfg,
        r.agent_steps,
        &r.action_counts,
        &r.action_names,
        map.as_ref(),
    ))
}
