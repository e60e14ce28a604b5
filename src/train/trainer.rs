//! The synchronous batched loop: envs step on the device → observation buffer → policy forward
//! (burn, same device) → sampled actions → env step, `T` times; then one ICM + A2C update.
//!
//! On the wgpu path nothing per step comes back to the host: the sampled actions are an Int
//! tensor whose wgpu storage the env's step shader binds directly, and the env's observation,
//! reward and episode-end buffers are copied GPU-to-GPU into fresh burn tensors that the
//! rollout keeps. The host reads the update's scalars and the finished-episode summaries once
//! per update. The CPU path runs the same loop with the Rust twin and burn's Flex backend.

use std::collections::VecDeque;
use std::path::Path;
use std::time::Instant;

use burn::tensor::{DType, Device, Int, Tensor, TensorData};

use crate::env::{EpisodeSummary, VecEnv, make_env, rng};
use crate::error::{Error, Result};
use crate::gpu::Backend;
use crate::interop;
use crate::learner::{Learner, Part, RolloutBuilder, UpdateStats, episode_starts};
use crate::model::obs::{OBS_WORDS, packed_from_bytes};
use crate::model::policy::PolicyState;
use crate::train::config::TrainConfig;
use crate::train::run_dir::Container;

/// The loop's counters, saved in every checkpoint.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Progress {
    /// Updates done.
    pub update: u64,
    /// Agent steps done, summed over envs.
    pub global_step: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Wall seconds spent training so far (as of the last checkpoint, across resumes).
    pub elapsed: f64,
}

/// Seconds spent in each phase of the loop. Exact only with [`Trainer::profile`] on (it waits
/// for the device after each phase); otherwise the GPU's asynchrony blurs the split.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Timing {
    /// Env steps (including the copies into burn tensors).
    pub env: f64,
    /// Policy inference and sampling.
    pub inference: f64,
    /// The update (returns, losses, backward, Adam) including its read-back.
    pub update: f64,
}

/// What one update produced.
#[derive(Debug, Clone)]
pub struct UpdateReport {
    /// The learner's scalars.
    pub stats: UpdateStats,
    /// Episodes that ended during this rollout.
    pub finished: Vec<EpisodeSummary>,
    /// Counters after this update.
    pub progress: Progress,
    /// Time split of this update.
    pub timing: Timing,
    /// The learning rate this update used (after annealing).
    pub learning_rate: f64,
}

/// Steps a batch of envs with actions that live on burn's device and hands back everything
/// as burn tensors on that device (GPU-to-GPU on the wgpu path, see the module docs).
pub struct EnvDriver {
    /// The envs.
    pub env: Box<dyn VecEnv>,
    /// burn's device.
    pub device: Device,
    /// Number of envs.
    pub n: usize,
}

impl EnvDriver {
    /// Drive `env` with tensors on `device`.
    pub fn new(env: Box<dyn VecEnv>, device: Device) -> EnvDriver {
        let n = env.spec().num_envs;
        EnvDriver { env, device, n }
    }

    /// The env's current observations as a packed Int tensor `[N, 1764]` on burn's device.
    pub fn read_obs(&mut self) -> Result<Tensor<2, Int>> {
        let n = self.n;
        if let Some(dev) = self.env.as_device() {
            let ctx = dev.ctx().clone();
            let obs = Tensor::<2, Int>::zeros([n, OBS_WORDS], (&self.device, DType::I32));
            let ob = interop::int_buffer(&obs)?;
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            interop::copy_into(&mut enc, dev.obs_buffer(), 0, &ob, ob.len)?;
            interop::submit(&ctx, enc);
            Ok(obs)
        } else {
            let bytes = self.env.observations()?;
            packed_from_bytes(&bytes, n, &self.device)
        }
    }

    /// One env step with `actions` (on burn's device): rewards `[N]`, terminated `[N]`,
    /// truncated `[N]` and the next observations, all on burn's device.
    pub fn env_step(
        &mut self,
        actions: &Tensor<1, Int>,
    ) -> Result<(Tensor<1>, Tensor<1, Int>, Tensor<1, Int>, Tensor<2, Int>)> {
        let n = self.n;
        let dev = self.device.clone();
        if let Some(denv) = self.env.as_device() {
            let ctx = denv.ctx().clone();
            let act = interop::int_buffer(actions)?;
            let obs = Tensor::<2, Int>::zeros([n, OBS_WORDS], (&dev, DType::I32));
            let rew = Tensor::<1>::zeros([n], (&dev, DType::F32));
            let term = Tensor::<1, Int>::zeros([n], (&dev, DType::I32));
            let trunc = Tensor::<1, Int>::zeros([n], (&dev, DType::I32));
            let (ob, rb) = (interop::int_buffer(&obs)?, interop::float_buffer(&rew)?);
            let (tb, ub) = (interop::int_buffer(&term)?, interop::int_buffer(&trunc)?);
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            denv.encode_step(&mut enc, act.binding())?;
            interop::copy_into(&mut enc, denv.obs_buffer(), 0, &ob, ob.len)?;
            interop::copy_into(&mut enc, denv.reward_buffer(), 0, &rb, rb.len)?;
            interop::copy_into(&mut enc, denv.terminated_buffer(), 0, &tb, tb.len)?;
            interop::copy_into(&mut enc, denv.truncated_buffer(), 0, &ub, ub.len)?;
            interop::submit(&ctx, enc);
            Ok((rew, term, trunc, obs))
        } else {
            let a: Vec<i32> = actions
                .clone()
                .into_data()
                .convert::<i32>()
                .try_into_vec()
                .map_err(|e| Error::Usage(format!("actions: {e:?}")))?;
            let a: Vec<u32> = a.into_iter().map(|v| v as u32).collect();
            self.env.step(&a)?;
            let view = self.env.step_view()?;
            let rew = Tensor::<1>::from_data(
                TensorData::new(view.rewards.to_vec(), [n]),
                (&dev, DType::F32),
            );
            let to_int = |v: &[u32]| {
                Tensor::<1, Int>::from_data(
                    TensorData::new(v.iter().map(|x| *x as i32).collect::<Vec<i32>>(), [n]),
                    (&dev, DType::I32),
                )
            };
            let term = to_int(&view.terminated);
            let trunc = to_int(&view.truncated);
            let obs = self.read_obs()?;
            Ok((rew, term, trunc, obs))
        }
    }
}

/// Rollout collection and updates for one run.
pub struct Trainer {
    /// The run's configuration.
    pub cfg: TrainConfig,
    /// Where it runs.
    pub backend: Backend,
    /// burn's device (Flex, or the shared wgpu device).
    pub device: Device,
    /// The envs and their hand-off to burn.
    pub driver: EnvDriver,
    /// Networks and optimisers.
    pub learner: Learner,
    /// Counters.
    pub progress: Progress,
    /// Wait for the device after each phase so [`Timing`] is exact (benchmarks).
    pub profile: bool,
    state: PolicyState,
    obs: Tensor<2, Int>,
    recent: VecDeque<EpisodeSummary>,
}

/// Episodes kept for the progress bar's running means.
pub const RECENT_EPISODES: usize = 100;

/// burn's device for a backend.
pub fn burn_device(backend: &Backend) -> Result<Device> {
    match backend {
        Backend::Cpu => Ok(Device::flex()),
        Backend::Wgpu(ctx) => ctx.burn_device(),
    }
}

/// The seed of the action sampling at step `t` of update `update` (one stream per step).
pub fn sample_seed(seed: u32, update: u64, t: usize) -> u64 {
    let k = rng::rng_key(seed, 0x5a4d, update as u32, t as u32);
    ((rng::rng_u32(k, (update >> 32) as u32) as u64) << 32) | rng::rng_u32(k, 1) as u64
}

impl Trainer {
    /// A fresh run: envs reset with `cfg.seed`, weights drawn from `cfg.seed`.
    pub fn new(mut cfg: TrainConfig, backend: Backend) -> Result<Trainer> {
        cfg.validate()?;
        cfg.resolve_chunks(&backend);
        let env = make_env(&cfg.env, &backend, cfg.num_envs)?;
        let device = burn_device(&backend)?;
        let num_actions = env.spec().num_actions;
        let learner = Learner::new(
            cfg.learner.clone(),
            num_actions,
            device.clone(),
            cfg.seed as u64,
        )?;
        let mut t = Trainer::assemble(cfg, backend, device, env, learner)?;
        t.driver.env.reset(t.cfg.seed)?;
        t.obs = t.driver.read_obs()?;
        Ok(t)
    }

    fn assemble(
        cfg: TrainConfig,
        backend: Backend,
        device: Device,
        mut env: Box<dyn VecEnv>,
        learner: Learner,
    ) -> Result<Trainer> {
        if let Some(cap) = env.as_device().map(|d| d.summary_capacity_steps()) {
            if cfg.rollout as u32 > cap {
                return Err(Error::config(format!(
                    "--rollout {} exceeds the env's summary ring ({cap} steps)",
                    cfg.rollout
                )));
            }
        }
        if cfg.learner.bootstrap_truncated {
            return Err(Error::config(
                "bootstrap_truncated is not supported by the training loop yet (it needs the \
                 final observations of truncated episodes on the device); leave it off",
            ));
        }
        let state = learner.initial_state(cfg.num_envs);
        let obs = Tensor::<2, Int>::zeros([cfg.num_envs, OBS_WORDS], (&device, DType::I32));
        Ok(Trainer {
            cfg,
            backend,
            device: device.clone(),
            driver: EnvDriver::new(env, device),
            learner,
            progress: Progress::default(),
            profile: false,
            state,
            obs,
            recent: VecDeque::new(),
        })
    }

    /// Start from another run's weights (`parts` of its learner), e.g. curiosity-only
    /// pre-training followed by fine-tuning with the extrinsic reward.
    pub fn init_from(&mut self, checkpoint: &Path, parts: &[Part]) -> Result<()> {
        let c = Container::read(checkpoint)?;
        let bytes = c.require("learner", checkpoint)?;
        self.learner.load_parts_from_bytes(bytes, checkpoint, parts)
    }

    /// Recent finished episodes (at most [`RECENT_EPISODES`]).
    pub fn recent(&self) -> &VecDeque<EpisodeSummary> {
        &self.recent
    }

    fn sync(&self) -> Result<()> {
        if self.profile {
            self.device
                .sync()
                .map_err(|e| Error::Gpu(format!("device sync: {e:?}")))?;
        }
        Ok(())
    }

    /// Collect one rollout of `T` steps and make one update.
    pub fn update_once(&mut self) -> Result<UpdateReport> {
        let t_len = self.cfg.rollout;
        let mut timing = Timing::default();
        let mut rb = RolloutBuilder::new(self.state.clone());
        for t in 0..t_len {
            let t0 = Instant::now();
            let seed = sample_seed(self.cfg.seed, self.progress.update, t);
            let out = self
                .learner
                .act(self.obs.clone(), self.state.clone(), seed)?;
            self.sync()?;
            let t1 = Instant::now();
            let (rew, term, trunc, next) = self.driver.env_step(&out.actions)?;
            self.sync()?;
            timing.inference += (t1 - t0).as_secs_f64();
            timing.env += t1.elapsed().as_secs_f64();
            let starts = episode_starts(term.clone(), trunc.clone());
            let obs = std::mem::replace(&mut self.obs, next);
            rb.push(obs, out.actions, rew, term, trunc);
            self.state = out.state.reset_where(starts);
        }
        let rollout = rb.finish(self.obs.clone())?;
        if self.cfg.learner.anneal_lr {
            let total = self.cfg.total_updates().max(1);
            self.learner
                .set_lr_frac(1.0 - self.progress.update as f64 / total as f64);
        }
        let learning_rate = self.learner.current_lr();
        let t0 = Instant::now();
        let stats = self.learner.update(&rollout)?;
        timing.update = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let finished = self.driver.env.take_finished()?;
        timing.env += t0.elapsed().as_secs_f64();
        self.progress.update += 1;
        self.progress.global_step += self.cfg.steps_per_update();
        self.progress.episodes += finished.len() as u64;
        for s in &finished {
            if self.recent.len() == RECENT_EPISODES {
                self.recent.pop_front();
            }
            self.recent.push_back(*s);
        }
        Ok(UpdateReport {
            stats,
            finished,
            progress: self.progress.clone(),
            timing,
            learning_rate,
        })
    }

    /// Everything needed to continue this run exactly: config, counters, learner, envs,
    /// policy state.
    pub fn checkpoint(&mut self) -> Result<Container> {
        let mut c = Container::default();
        c.put(
            "config",
            serde_json::to_vec(&self.cfg).expect("config serialises"),
        );
        c.put(
            "progress",
            serde_json::to_vec(&self.progress).expect("progress serialises"),
        );
        c.put("learner", self.learner.to_bytes()?);
        c.put("env", self.driver.env.save_state()?);
        c.put("policy_state", policy_state_bytes(&self.state)?);
        Ok(c)
    }

    /// Continue from a checkpoint written by [`Trainer::checkpoint`], on `backend`.
    pub fn restore(c: &Container, path: &Path, backend: Backend) -> Result<Trainer> {
        let cfg = load_config(c, path)?;
        let progress: Progress =
            serde_json::from_slice(c.require("progress", path)?).map_err(|e| Error::Json {
                path: path.to_path_buf(),
                source: e,
            })?;
        let mut env = make_env(&cfg.env, &backend, cfg.num_envs)?;
        env.load_state(c.require("env", path)?)?;
        let device = burn_device(&backend)?;
        let learner = load_learner(c, path, device.clone())?;
        let mut t = Trainer::assemble(cfg, backend, device, env, learner)?;
        t.state =
            policy_state_from_bytes(c.require("policy_state", path)?, &t.state, &t.device, path)?;
        t.progress = progress;
        t.obs = t.driver.read_obs()?;
        Ok(t)
    }
}

/// The learner stored in a checkpoint, on `device`.
pub fn load_learner(c: &Container, path: &Path, device: Device) -> Result<Learner> {
    Learner::from_bytes(c.require("learner", path)?, path, device)
}

/// The training config stored in a checkpoint.
pub fn load_config(c: &Container, path: &Path) -> Result<TrainConfig> {
    let cfg: TrainConfig =
        serde_json::from_slice(c.require("config", path)?).map_err(|e| Error::Json {
            path: path.to_path_buf(),
            source: e,
        })?;
    cfg.validate()
        .map_err(|e| Error::config(format!("{}: {e}", path.display())))?;
    Ok(cfg)
}

/// `h` then `c`, little-endian f32 (empty for the feed-forward policy).
fn policy_state_bytes(s: &PolicyState) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    if let Some((h, c)) = &s.lstm {
        for t in [h, c] {
            let v: Vec<f32> = t
                .clone()
                .into_data()
                .convert::<f32>()
                .try_into_vec()
                .map_err(|e| Error::Usage(format!("policy state: {e:?}")))?;
            out.extend(v.iter().flat_map(|x| x.to_le_bytes()));
        }
    }
    Ok(out)
}

fn policy_state_from_bytes(
    bytes: &[u8],
    like: &PolicyState,
    device: &Device,
    path: &Path,
) -> Result<PolicyState> {
    match &like.lstm {
        None if bytes.is_empty() => Ok(PolicyState { lstm: None }),
        Some((h, _)) => {
            let [n, d] = h.dims();
            if bytes.len() != 2 * n * d * 4 {
                return Err(Error::config(format!(
                    "{}: policy state has {} bytes, expected {} for {n} envs × {d}",
                    path.display(),
                    bytes.len(),
                    2 * n * d * 4
                )));
            }
            let vals: Vec<f32> = bytes
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                .collect();
            let (hv, cv) = vals.split_at(n * d);
            let mk = |v: &[f32]| {
                Tensor::<2>::from_data(TensorData::new(v.to_vec(), [n, d]), (device, DType::F32))
            };
            Ok(PolicyState {
                lstm: Some((mk(hv), mk(cv))),
            })
        }
        None => Err(Error::config(format!(
            "{}: the checkpoint holds an LSTM state but the policy is feed-forward",
            path.display()
        ))),
    }
}
