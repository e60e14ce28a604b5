//! The [`Learner`]: the actor-critic and the curiosity module with their optimisers, the
//! inference call the rollout loop makes every step ([`Learner::act`]) and the update it makes
//! every rollout ([`Learner::update`]); checkpoints ([`Learner::save`], [`Learner::load`],
//! [`Learner::load_parts`]).
//!
//! Everything stays on the learner's device: observations arrive as the env's packed words
//! (an Int tensor the loop can fill with a GPU-to-GPU copy), actions leave as an Int tensor the
//! loop can copy into the env's action buffer, and an update reads back one small vector of
//! scalars ([`UpdateStats`]).
//!
//! Episode ends inside a rollout: a step `t` with `terminated` or `truncated` set ends its
//! episode; the observation at `t + 1` is the first of the next one (the envs auto-reset). So
//! - the LSTM state is zeroed before step `t + 1` (as [`Learner::act`]'s caller does with
//!   [`PolicyState::reset_where`]);
//! - the return does not bootstrap across it: by default (the reference code) a time-limit
//!   truncation is terminal like a goal; with `bootstrap_truncated` the value of the final
//!   observation ([`Rollout::final_values`]) stands in for the future;
//! - the transition `(s_t, a_t, s_t+1)` is not a real one, so it is left out of the ICM losses
//!   and its intrinsic reward is 0 (the reference code computed the bonus against the terminal
//!   frame, which the auto-resetting envs do not keep on the device).

use std::io::{Read, Write};
use std::path::Path;

use burn::module::Module;
use burn::tensor::activation::softmax;
use burn::tensor::{DType, Device, Int, IntDType, Tensor, TensorData};

use crate::algo::adam::{Adam, Grads};
use crate::algo::losses::{forward_error, inverse_sums, pixel_error, policy_sums};
use crate::algo::noise::noise_rewards;
use crate::algo::returns::advantages;
use crate::algo::{Curiosity, LearnerConfig};
use crate::env::rng::{rng_key, rng_u32};
use crate::error::{Error, Result};
use crate::model::icm::{Icm, PixelIcm, one_hot};
use crate::model::init::Init;
use crate::model::obs::{OBS_WORDS, unpack};
use crate::model::params::{NamedParam, load_params, named_params};
use crate::model::policy::{ActorCritic, PolicyOut, PolicyState};

pub use crate::model::policy::PolicyKind;

/// What [`Learner::act`] returns, all on the device.
#[derive(Debug, Clone)]
pub struct ActOut {
    /// `[N]` sampled (or greedy) actions, 32-bit Int.
    pub actions: Tensor<1, Int>,
    /// `[N]` state values.
    pub value: Tensor<1>,
    /// `[N, A]` logits (unnormalised log-probabilities).
    pub logits: Tensor<2>,
    /// The state after this step (pass it to the next call, after
    /// [`PolicyState::reset_where`] for the envs whose episode ended).
    pub state: PolicyState,
}

/// One synchronous rollout of `T` steps of `N` envs, on the learner's device.
#[derive(Debug, Clone)]
pub struct Rollout {
    /// `[T + 1, N, 1764]` packed observations (row `T`: the observation after the last step).
    pub obs: Tensor<3, Int>,
    /// `[T, N]` actions taken.
    pub actions: Tensor<2, Int>,
    /// `[T, N]` extrinsic rewards.
    pub rewards: Tensor<2>,
    /// `[T, N]` nonzero where the episode ended in a terminal state at this step.
    pub terminated: Tensor<2, Int>,
    /// `[T, N]` nonzero where the episode hit its time limit at this step.
    pub truncated: Tensor<2, Int>,
    /// The policy state given to [`Learner::act`] at step 0 (already reset where episodes
    /// started).
    pub initial_state: PolicyState,
    /// `[T, N]` value of the final observation where `truncated` is set (only read with
    /// `bootstrap_truncated`).
    pub final_values: Option<Tensor<2>>,
}

/// Collects a [`Rollout`] step by step (the loop's side).
#[derive(Debug, Default)]
pub struct RolloutBuilder {
    obs: Vec<Tensor<2, Int>>,
    actions: Vec<Tensor<1, Int>>,
    rewards: Vec<Tensor<1>>,
    terminated: Vec<Tensor<1, Int>>,
    truncated: Vec<Tensor<1, Int>>,
    final_values: Vec<Tensor<1>>,
    initial_state: Option<PolicyState>,
}

impl RolloutBuilder {
    /// An empty rollout starting from `state` (the state passed to the first `act`).
    pub fn new(initial_state: PolicyState) -> RolloutBuilder {
        RolloutBuilder {
            initial_state: Some(initial_state),
            ..Default::default()
        }
    }

    /// Record one step: the observation the action was chosen on, the action, and the env's
    /// reward / terminated / truncated outputs for that step.
    pub fn push(
        &mut self,
        obs: Tensor<2, Int>,
        actions: Tensor<1, Int>,
        rewards: Tensor<1>,
        terminated: Tensor<1, Int>,
        truncated: Tensor<1, Int>,
    ) {
        self.obs.push(obs);
        self.actions.push(actions);
        self.rewards.push(rewards);
        self.terminated.push(terminated);
        self.truncated.push(truncated);
    }

    /// Record the value of the final observation of this step's truncated episodes (for
    /// `bootstrap_truncated`; push one per step or none).
    pub fn push_final_values(&mut self, values: Tensor<1>) {
        self.final_values.push(values);
    }

    /// Steps recorded so far.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// No step recorded yet.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// The rollout, with `last_obs` the observation after the last step.
    pub fn finish(mut self, last_obs: Tensor<2, Int>) -> Result<Rollout> {
        if self.actions.is_empty() {
            return Err(Error::Usage("a rollout needs at least one step".into()));
        }
        if !self.final_values.is_empty() && self.final_values.len() != self.actions.len() {
            return Err(Error::Usage(format!(
                "final values for {} of {} steps",
                self.final_values.len(),
                self.actions.len()
            )));
        }
        self.obs.push(last_obs);
        Ok(Rollout {
            obs: Tensor::stack(self.obs, 0),
            actions: Tensor::stack(self.actions, 0),
            rewards: Tensor::stack(self.rewards, 0),
            terminated: Tensor::stack(self.terminated, 0),
            truncated: Tensor::stack(self.truncated, 0),
            initial_state: self.initial_state.take().expect("set in new"),
            final_values: if self.final_values.is_empty() {
                None
            } else {
                Some(Tensor::stack(self.final_values, 0))
            },
        })
    }
}

/// `[N]` float mask, 1.0 where an episode ended at the last step (so the next observation
/// starts one): `terminated | truncated`.
pub fn episode_starts(terminated: Tensor<1, Int>, truncated: Tensor<1, Int>) -> Tensor<1> {
    let t = terminated.not_equal_elem(0).float();
    let u = truncated.not_equal_elem(0).float();
    (t + u).clamp_max(1.0)
}

/// Scalars of one update (read back once).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct UpdateStats {
    /// `L_pi = −mean log π(a) · A`.
    pub policy_loss: f32,
    /// `L_v = ½ mean (R − V)²`.
    pub value_loss: f32,
    /// Mean policy entropy (nats).
    pub entropy: f32,
    /// Inverse-model cross-entropy (0 without an ICM).
    pub inverse_loss: f32,
    /// Forward-model loss (ICM: `½ mean Σ_features`; pixels: `½ mean_pixels`; 0 without).
    pub forward_loss: f32,
    /// The loss minimised (see [`LearnerConfig`]), including `loss_scale`.
    pub total_loss: f32,
    /// Mean intrinsic reward per transition (before clipping).
    pub intrinsic_reward: f32,
    /// Mean extrinsic reward per transition.
    pub extrinsic_reward: f32,
    /// Share of in-episode transitions whose action the inverse model predicts (0 without).
    pub inverse_accuracy: f32,
    /// Global gradient norm of the policy before clipping.
    pub grad_norm_policy: f32,
    /// Global gradient norm of the curiosity network before clipping (0 without).
    pub grad_norm_icm: f32,
    /// Mean value estimate over the rollout.
    pub value_mean: f32,
    /// Transitions in this update (`T × N`).
    pub transitions: u64,
}

/// Which parts of a checkpoint to load for fine-tuning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Part {
    /// The actor-critic's weights.
    Policy,
    /// The curiosity network's weights (ICM or ICM-pixels).
    Icm,
}

/// The learner: networks, optimisers, counters.
pub struct Learner {
    cfg: LearnerConfig,
    num_actions: usize,
    seed: u64,
    device: Device,
    policy: ActorCritic,
    icm: Option<Icm>,
    pixels: Option<PixelIcm>,
    policy_infer: ActorCritic,
    adam_policy: Adam,
    adam_icm: Adam,
    updates: u64,
    transitions: u64,
}

/// Keep freed memory in the process instead of returning it to the kernel at once (glibc only;
/// called once by [`Learner::new`]). Every update allocates and frees the same few hundred
/// megabytes of activations; with glibc's defaults each large block is a fresh `mmap`, and the
/// page faults of touching it again cost a quarter of an update on the CPU path (measured with
/// `perf`). `M_MMAP_MAX = 0` serves every block from the heap, `M_TRIM_THRESHOLD = 1 GiB`
/// keeps up to 1 GiB of free heap for the next update.
pub fn tune_allocator() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        // SAFETY: mallopt only changes glibc's allocation thresholds; it is thread-safe and
        // takes plain integers.
        unsafe {
            libc::mallopt(libc::M_MMAP_MAX, 0);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
        }
    });
}

/// Transitions per forward/backward pass on the CPU backend when `update_env_chunk` is 0: at 256
/// envs × 20 steps a whole-batch pass spends 18% more CPU time than four passes of 64 envs
/// (activations of 5,376 frames no longer fit the caches; measured with `gpucur bench learn
/// --update-env-chunk`; 256 envs: 5.3 s vs 9.0 s per update). Also bounds memory: one pass
/// holds ≈450 KB per transition, so 4096 envs × 20 steps in one pass would need > 24 GB.
pub const CPU_TRANSITIONS_PER_PASS: usize = 1280;

/// Envs per forward/backward pass of an update on the CPU backend with rollouts of `rollout`
/// steps, when `update_env_chunk` is 0: `⌈CPU_TRANSITIONS_PER_PASS / T⌉` (64 at T = 20). The one
/// rule both the learner and [`crate::train::TrainConfig::resolve_chunks`] apply.
pub fn cpu_update_env_chunk(rollout: usize) -> usize {
    CPU_TRANSITIONS_PER_PASS.div_ceil(rollout.max(1)).max(1)
}

const POLICY_SALT: u64 = 0x706f_6c69;
const ICM_SALT: u64 = 0x0069_636d;

impl Learner {
    /// A learner for an env with `num_actions` actions on `device` (`Device::flex()`, or the
    /// shared wgpu device from [`crate::gpu::GpuContext::burn_device`]); `seed` draws the initial
    /// weights (the same on every backend).
    pub fn new(
        cfg: LearnerConfig,
        num_actions: usize,
        device: Device,
        seed: u64,
    ) -> Result<Learner> {
        cfg.validate()?;
        LearnerConfig::validate_actions(num_actions)?;
        tune_allocator();
        let device = device.without_autodiff();
        let ad = device.clone().autodiff();
        let mut init = Init::new(seed, POLICY_SALT, &ad);
        let policy = ActorCritic::new(cfg.policy, &cfg.model, num_actions, &mut init);
        let mut init = Init::new(seed, ICM_SALT, &ad);
        let (icm, pixels) = match cfg.curiosity {
            Curiosity::Icm => (Some(Icm::new(&cfg.model, num_actions, &mut init)), None),
            Curiosity::Pixels => (
                None,
                Some(PixelIcm::new(&cfg.model, num_actions, &mut init)),
            ),
            _ => (None, None),
        };
        let adam = || Adam::new(cfg.adam_beta1, cfg.adam_beta2, cfg.adam_eps);
        Ok(Learner {
            policy_infer: policy.valid(),
            policy,
            icm,
            pixels,
            adam_policy: adam(),
            adam_icm: adam(),
            cfg,
            num_actions,
            seed,
            device,
            updates: 0,
            transitions: 0,
        })
    }

    /// Wait until the device has finished all work queued so far (an update returns once its
    /// statistics are read, with the optimiser step still queued on a GPU). Call it before
    /// the process exits: lavapipe crashes when `exit` runs while its queue thread is still
    /// compiling a kernel.
    pub fn sync(&self) -> Result<()> {
        self.device
            .sync()
            .map_err(|e| Error::Gpu(format!("waiting for the learner's device: {e:?}")))
    }

    /// The configuration.
    pub fn config(&self) -> &LearnerConfig {
        &self.cfg
    }

    /// Number of actions.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// The (plain, non-autodiff) device everything lives on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The seed the weights were drawn from.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Updates done so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Transitions trained on so far (sum of `T × N`).
    pub fn transitions(&self) -> u64 {
        self.transitions
    }

    /// The actor-critic (autodiff parameters).
    pub fn policy(&self) -> &ActorCritic {
        &self.policy
    }

    /// The ICM, when `curiosity = icm`.
    pub fn icm(&self) -> Option<&Icm> {
        self.icm.as_ref()
    }

    /// The ICM-pixels model, when `curiosity = pixels`.
    pub fn pixel_icm(&self) -> Option<&PixelIcm> {
        self.pixels.as_ref()
    }

    /// Trainable parameters of the policy.
    pub fn policy_params(&self) -> usize {
        self.policy.num_params()
    }

    /// Trainable parameters of the curiosity network (0 without one).
    pub fn icm_params(&self) -> usize {
        self.icm.as_ref().map_or(0, |m| m.num_params())
            + self.pixels.as_ref().map_or(0, |m| m.num_params())
    }

    /// Zero policy state for `n` envs (every episode starting).
    pub fn initial_state(&self, n: usize) -> PolicyState {
        PolicyState::zeros(self.cfg.policy, &self.cfg.model, n, &self.device)
    }

    /// Packed observations `[N, 1764]` on this learner's device from host bytes.
    pub fn obs_from_bytes(&self, bytes: &[u8], n: usize) -> Result<Tensor<2, Int>> {
        crate::model::obs::packed_from_bytes(bytes, n, &self.device)
    }

    fn check_obs(&self, obs: &Tensor<2, Int>, state: &PolicyState) -> Result<usize> {
        let [n, w] = obs.dims();
        if w != OBS_WORDS {
            return Err(Error::Usage(format!(
                "act: observations must be [N, {OBS_WORDS}] packed words, got [{n}, {w}]"
            )));
        }
        if state.lstm.is_some() != (self.cfg.policy == PolicyKind::Lstm) {
            return Err(Error::Usage(format!(
                "act: a {} policy needs {} state",
                self.cfg.policy,
                if self.cfg.policy == PolicyKind::Lstm {
                    "an LSTM"
                } else {
                    "an empty"
                }
            )));
        }
        if state.lstm.is_some() && state.rows() != n {
            return Err(Error::Usage(format!(
                "act: {n} observations but a state for {} envs",
                state.rows()
            )));
        }
        Ok(n)
    }

    /// Policy outputs without sampling (inference only).
    pub fn evaluate(
        &self,
        obs: Tensor<2, Int>,
        state: PolicyState,
    ) -> Result<(PolicyOut, PolicyState)> {
        self.check_obs(&obs, &state)?;
        let x = unpack(obs.without_autodiff());
        Ok(self
            .policy_infer
            .step(x, state.detach(), self.cfg.encoder_chunk))
    }

    /// One inference step for `N` envs: packed observations `[N, 1764]` and the state (reset
    /// where episodes start) → actions sampled from the softmax with uniforms drawn from
    /// `sample_seed` (deterministic for given weights, inputs and seed on one backend), values,
    /// logits and the next state. No autodiff graph; nothing leaves the device.
    pub fn act(&self, obs: Tensor<2, Int>, state: PolicyState, sample_seed: u64) -> Result<ActOut> {
        let n = self.check_obs(&obs, &state)?;
        let (out, state) = self.evaluate(obs, state)?;
        let a = self.num_actions;
        let (lo, hi) = (sample_seed as u32, (sample_seed >> 32) as u32);
        let u: Vec<f32> = (0..n as u32)
            .map(|e| {
                let bits = rng_u32(rng_key(lo ^ 0x6163_7421, e, hi, 0), 0);
                ((bits >> 8) as f32 + 0.5) / (1u32 << 24) as f32
            })
            .collect();
        let u = Tensor::<2>::from_data(TensorData::new(u, [n, 1]), &self.device);
        let cdf = softmax(out.logits.clone(), 1).cumsum(1);
        let total = cdf.clone().narrow(1, a - 1, 1);
        let threshold = (u * total).expand([n, a]);
        let below = cdf.lower(threshold).int().sum_dim(1).reshape([n]);
        let actions = below.clamp_max(a as i64 - 1).cast(IntDType::I32);
        Ok(ActOut {
            actions,
            value: out.value,
            logits: out.logits,
            state,
        })
    }

    /// Like [`Learner::act`] but taking the most probable action.
    pub fn act_greedy(&self, obs: Tensor<2, Int>, state: PolicyState) -> Result<ActOut> {
        let n = self.check_obs(&obs, &state)?;
        let (out, state) = self.evaluate(obs, state)?;
        let actions = out
            .logits
            .clone()
            .argmax(1)
            .reshape([n])
            .cast(IntDType::I32);
        Ok(ActOut {
            actions,
            value: out.value,
            logits: out.logits,
            state,
        })
    }

    fn check_rollout(&self, r: &Rollout) -> Result<(usize, usize)> {
        let [t1, n, w] = r.obs.dims();
        if t1 < 2 || w != OBS_WORDS {
            return Err(Error::Usage(format!(
                "update: obs must be [T + 1, N, {OBS_WORDS}] with T >= 1, got [{t1}, {n}, {w}]"
            )));
        }
        let t = t1 - 1;
        for (name, dims) in [
            ("actions", r.actions.dims()),
            ("rewards", r.rewards.dims()),
            ("terminated", r.terminated.dims()),
            ("truncated", r.truncated.dims()),
        ] {
            if dims != [t, n] {
                return Err(Error::Usage(format!(
                    "update: {name} must be [T, N] = [{t}, {n}], got {dims:?}"
                )));
            }
        }
        if self.cfg.policy == PolicyKind::Lstm && r.initial_state.rows() != n {
            return Err(Error::Usage(format!(
                "update: the initial LSTM state has {} rows for {n} envs",
                r.initial_state.rows()
            )));
        }
        if self.cfg.bootstrap_truncated {
            match &r.final_values {
                Some(v) if v.dims() == [t, n] => {}
                Some(v) => {
                    return Err(Error::Usage(format!(
                        "update: final_values must be [{t}, {n}], got {:?}",
                        v.dims()
                    )));
                }
                None => {
                    return Err(Error::Usage(
                        "update: bootstrap_truncated needs Rollout::final_values".into(),
                    ));
                }
            }
        }
        Ok((t, n))
    }

    /// One A2C (+ curiosity) update on `rollout`. Intrinsic rewards come from the curiosity
    /// network as it is before this update (its weights do not change during a synchronous
    /// rollout, so this is the reference code's per-step bonus). Reads back one vector of
    /// scalars; a non-finite loss is [`Error::Diverged`] and leaves the weights unchanged.
    pub fn update(&mut self, rollout: &Rollout) -> Result<UpdateStats> {
        let (t_len, n) = self.check_rollout(rollout)?;
        let cfg = self.cfg.clone();
        let dev = self.device.clone();
        let a = self.num_actions;
        let r = rollout;

        let term = r.terminated.clone().not_equal_elem(0).float();
        let trunc = r.truncated.clone().not_equal_elem(0).float();
        let ended = (term.clone() + trunc.clone()).clamp_max(1.0); // [T, N]
        let in_episode = ended.clone().neg().add_scalar(1.0); // ICM mask [T, N]
        let (dones, cut) = if cfg.bootstrap_truncated {
            let fv = r.final_values.clone().expect("checked");
            (ended.clone(), Some(trunc.clone() * fv))
        } else {
            (ended.clone(), None)
        };
        let inv_count = crate::model::total_sum(in_episode.clone())
            .clamp_min(1.0)
            .recip();
        let inv_tn = 1.0 / (t_len * n) as f32;
        let noise = if cfg.curiosity.is_noise() {
            let v = noise_rewards(
                cfg.curiosity,
                cfg.noise_loc,
                cfg.noise_scale,
                self.seed,
                self.updates,
                t_len,
                n,
            );
            Some(Tensor::<2>::from_data(TensorData::new(v, [t_len, n]), &dev))
        } else {
            None
        };

        let chunk = match cfg.update_env_chunk {
            0 if crate::model::fastconv::is_flex(&dev) => cpu_update_env_chunk(t_len).min(n),
            0 => n,
            c => c.min(n),
        };
        let mut g_policy = Grads::default();
        let mut g_icm = Grads::default();
        let mut sums: Vec<Tensor<1>> = Vec::new();
        let zero = || Tensor::<1>::zeros([1], &dev);
        for n0 in (0..n).step_by(chunk) {
            let nc = chunk.min(n - n0);
            let cols = |x: &Tensor<2>| x.clone().narrow(1, n0, nc);
            let obs = unpack(
                r.obs
                    .clone()
                    .narrow(1, n0, nc)
                    .reshape([(t_len + 1) * nc, OBS_WORDS])
                    .without_autodiff(),
            );
            let actions = r.actions.clone().narrow(1, n0, nc).reshape([t_len * nc]);
            let ended_c = cols(&ended);
            let mask_c = cols(&in_episode).reshape([t_len * nc]);
            let state = slice_state(&r.initial_state, n0, nc);
            // Policy over T + 1 steps (the last gives the bootstrap value).
            let starts = Tensor::cat(vec![Tensor::zeros([1, nc], &dev), ended_c.clone()], 0);
            let (pout, _) = self
                .policy
                .sequence(obs.clone(), state, starts, cfg.encoder_chunk);
            let values_all = pout.value.clone().reshape([t_len + 1, nc]);
            let values_det = values_all.clone().detach().without_autodiff();

            // Curiosity.
            let onehot = || one_hot(actions.clone(), a);
            let mut icm_loss: Option<Tensor<1>> = None;
            let (intrinsic, inv_sum, fwd_sum, correct) = if let Some(icm) = &self.icm {
                let phi = icm.encoder.forward(obs.clone(), cfg.encoder_chunk);
                let phi_t = phi.clone().narrow(0, 0, t_len * nc);
                let phi_n = phi.narrow(0, nc, t_len * nc);
                let (phi_tf, phi_nf) = if cfg.forward_trains_encoder {
                    (phi_t.clone(), phi_n.clone())
                } else {
                    (phi_t.clone().detach(), phi_n.clone().detach())
                };
                let pred = icm.forward_model(phi_tf, onehot());
                let err = forward_error(pred, phi_nf) * mask_c.clone();
                let (inv, correct) =
                    inverse_sums(icm.inverse(phi_t, phi_n), actions.clone(), mask_c.clone());
                let fwd = crate::model::total_sum(err.clone());
                icm_loss = Some(
                    (inv.clone().mul_scalar(1.0 - cfg.beta) + fwd.clone().mul_scalar(cfg.beta))
                        * inv_count.clone(),
                );
                let ri = err.detach().without_autodiff().mul_scalar(cfg.eta);
                (ri, inv.detach(), fwd.detach(), correct)
            } else if let Some(px) = &self.pixels {
                let frames_t = obs.clone().narrow(0, 0, t_len * nc);
                let frames_n = obs.clone().narrow(0, nc, t_len * nc);
                let phi_t = px.encoder.forward(frames_t, cfg.encoder_chunk);
                let pred = px.predict(phi_t, onehot());
                let err = pixel_error(pred, frames_n) * mask_c.clone();
                let fwd = crate::model::total_sum(err.clone());
                icm_loss = Some(fwd.clone() * inv_count.clone());
                let ri = err.detach().without_autodiff().mul_scalar(cfg.eta);
                (ri, zero(), fwd.detach(), zero())
            } else if let Some(noise) = &noise {
                (cols(noise).reshape([t_len * nc]), zero(), zero(), zero())
            } else {
                (Tensor::zeros([t_len * nc], &dev), zero(), zero(), zero())
            };

            // Returns and advantages (no gradient).
            let ext = cols(&r.rewards);
            let mut rew = ext.clone() + intrinsic.clone().reshape([t_len, nc]);
            if let Some(c) = cfg.reward_clip {
                rew = rew.clamp(-c, c);
            }
            let ret = advantages(
                rew,
                values_det.clone(),
                cols(&dones),
                cut.as_ref().map(cols),
                cfg.gamma,
                cfg.gae_lambda,
            );
            let rows = t_len * nc;
            let ps = policy_sums(
                pout.logits.narrow(0, 0, rows),
                pout.value.narrow(0, 0, rows),
                actions,
                ret.advantages.reshape([rows]),
                ret.returns.reshape([rows]),
            );
            let policy_term = (ps.policy.clone() + ps.value.clone().mul_scalar(cfg.value_coef)
                - ps.entropy.clone().mul_scalar(cfg.entropy_coef))
            .mul_scalar(cfg.policy_weight * inv_tn);
            let mut loss = policy_term;
            if let Some(l) = icm_loss {
                loss = loss + l.mul_scalar(cfg.icm_scale);
            }
            let loss = loss.mul_scalar(cfg.loss_scale);
            sums.push(loss.clone().detach().without_autodiff());
            let grads = loss.backward();
            g_policy.accumulate(Grads::collect(&self.policy, &grads));
            if let Some(icm) = &self.icm {
                g_icm.accumulate(Grads::collect(icm, &grads));
            }
            if let Some(px) = &self.pixels {
                g_icm.accumulate(Grads::collect(px, &grads));
            }
            let det = |x: Tensor<1>| x.detach().without_autodiff();
            sums.extend([
                det(ps.policy),
                det(ps.value),
                det(ps.entropy),
                det(inv_sum),
                det(fwd_sum),
                det(correct),
                crate::model::total_sum(intrinsic),
                crate::model::total_sum(ext),
                crate::model::total_sum(values_det.narrow(0, 0, t_len)),
            ]);
        }
        let norm_p = g_policy.clip_global_norm(cfg.grad_clip);
        let norm_i = g_icm.clip_global_norm(cfg.grad_clip);

        // One read-back: per-chunk sums (10 per chunk), the ICM count, the two norms.
        let per = 10;
        let chunks = sums.len() / per;
        let mut all = sums;
        all.push(crate::model::total_sum(in_episode));
        all.push(norm_p.unwrap_or_else(zero));
        all.push(norm_i.unwrap_or_else(zero));
        let host: Vec<f32> = Tensor::cat(all, 0)
            .into_data()
            .try_into_vec_as::<f32>()
            .map_err(|e| Error::Usage(format!("reading update statistics: {e:?}")))?;
        let col = |k: usize| (0..chunks).map(|c| host[c * per + k] as f64).sum::<f64>();
        let count = host[chunks * per].max(1.0) as f64;
        let tn = (t_len * n) as f64;
        let stats = UpdateStats {
            total_loss: col(0) as f32,
            policy_loss: (col(1) / tn) as f32,
            value_loss: (col(2) / tn) as f32,
            entropy: (col(3) / tn) as f32,
            inverse_loss: (col(4) / count) as f32,
            forward_loss: (col(5) / count) as f32,
            inverse_accuracy: (col(6) / count) as f32,
            intrinsic_reward: (col(7) / tn) as f32,
            extrinsic_reward: (col(8) / tn) as f32,
            value_mean: (col(9) / tn) as f32,
            grad_norm_policy: host[chunks * per + 1],
            grad_norm_icm: host[chunks * per + 2],
            transitions: (t_len * n) as u64,
        };
        let finite = [
            stats.total_loss,
            stats.policy_loss,
            stats.value_loss,
            stats.inverse_loss,
            stats.forward_loss,
            stats.grad_norm_policy,
            stats.grad_norm_icm,
        ]
        .iter()
        .all(|v| v.is_finite());
        if !finite {
            return Err(Error::Diverged(format!(
                "update {}: non-finite loss or gradient ({stats:?}); weights left unchanged",
                self.updates
            )));
        }
        let policy = self.policy.clone();
        self.policy = self.adam_policy.step(policy, &g_policy, cfg.lr);
        if let Some(icm) = self.icm.take() {
            self.icm = Some(self.adam_icm.step(icm, &g_icm, cfg.lr));
        }
        if let Some(px) = self.pixels.take() {
            self.pixels = Some(self.adam_icm.step(px, &g_icm, cfg.lr));
        }
        self.policy_infer = self.policy.valid();
        self.updates += 1;
        self.transitions += (t_len * n) as u64;
        Ok(stats)
    }
}

fn slice_state(state: &PolicyState, n0: usize, nc: usize) -> PolicyState {
    PolicyState {
        lstm: state.lstm.as_ref().map(|(h, c)| {
            (
                h.clone().narrow(0, n0, nc).without_autodiff(),
                c.clone().narrow(0, n0, nc).without_autodiff(),
            )
        }),
    }
}

// ---------------------------------------------------------------------------------------------
// Checkpoints.

const MAGIC: &[u8; 8] = b"GPUCURLN";
const FORMAT: u32 = 1;

#[derive(serde::Serialize, serde::Deserialize)]
struct TensorEntry {
    name: String,
    shape: Vec<usize>,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Header {
    format: u32,
    crate_version: String,
    config: LearnerConfig,
    num_actions: usize,
    seed: u64,
    updates: u64,
    transitions: u64,
    adam_policy_step: u64,
    adam_icm_step: u64,
    tensors: Vec<TensorEntry>,
}

fn adam_params(adam: &Adam, prefix: &str) -> Result<Vec<NamedParam>> {
    let mut out = Vec::new();
    for (kind, map) in [("m", &adam.m), ("v", &adam.v)] {
        for (path, t) in map {
            let values = t
                .clone()
                .into_data()
                .try_into_vec_as::<f32>()
                .map_err(|e| Error::Usage(format!("reading optimiser state {path}: {e:?}")))?;
            out.push(NamedParam {
                path: format!("{prefix}/{kind}/{path}"),
                shape: vec![values.len()],
                values,
            });
        }
    }
    Ok(out)
}

struct Loaded {
    header: Header,
    tensors: Vec<NamedParam>,
}

fn read_checkpoint(path: &Path) -> Result<Loaded> {
    let io = |e| Error::io(path, e);
    let mut f = std::fs::File::open(path).map_err(io)?;
    let mut magic = [0u8; 8];
    f.read_exact(&mut magic).map_err(io)?;
    if &magic != MAGIC {
        return Err(Error::Usage(format!(
            "{}: not a gpucur learner checkpoint (bad magic bytes)",
            path.display()
        )));
    }
    let mut b4 = [0u8; 4];
    f.read_exact(&mut b4).map_err(io)?;
    let format = u32::from_le_bytes(b4);
    if format != FORMAT {
        return Err(Error::Usage(format!(
            "{}: checkpoint format {format}, this build reads format {FORMAT}",
            path.display()
        )));
    }
    let mut b8 = [0u8; 8];
    f.read_exact(&mut b8).map_err(io)?;
    let hlen = u64::from_le_bytes(b8) as usize;
    if hlen > 64 << 20 {
        return Err(Error::Usage(format!(
            "{}: checkpoint header of {hlen} bytes is implausible (corrupt file?)",
            path.display()
        )));
    }
    let mut hbuf = vec![0u8; hlen];
    f.read_exact(&mut hbuf).map_err(io)?;
    let header: Header = serde_json::from_slice(&hbuf).map_err(|source| Error::Json {
        path: path.to_path_buf(),
        source,
    })?;
    let mut tensors = Vec::with_capacity(header.tensors.len());
    for e in &header.tensors {
        let n: usize = e.shape.iter().product();
        let mut buf = vec![0u8; n * 4];
        f.read_exact(&mut buf).map_err(|err| {
            Error::Usage(format!(
                "{}: checkpoint truncated while reading {}: {err}",
                path.display(),
                e.name
            ))
        })?;
        tensors.push(NamedParam {
            path: e.name.clone(),
            shape: e.shape.clone(),
            values: buf
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        });
    }
    let mut rest = Vec::new();
    f.read_to_end(&mut rest).map_err(io)?;
    if !rest.is_empty() {
        return Err(Error::Usage(format!(
            "{}: {} unexpected bytes after the last tensor",
            path.display(),
            rest.len()
        )));
    }
    Ok(Loaded { header, tensors })
}

/// The parameters under `prefix/` with the prefix removed.
fn strip(tensors: &[NamedParam], prefix: &str) -> Vec<NamedParam> {
    let p = format!("{prefix}/");
    tensors
        .iter()
        .filter_map(|t| {
            t.path.strip_prefix(&p).map(|rest| NamedParam {
                path: rest.to_string(),
                shape: t.shape.clone(),
                values: t.values.clone(),
            })
        })
        .collect()
}

fn restore_adam(adam: &mut Adam, tensors: &[NamedParam], prefix: &str, step: u64, device: &Device) {
    adam.step = step;
    adam.m.clear();
    adam.v.clear();
    for (kind, map) in [("m", &mut adam.m), ("v", &mut adam.v)] {
        for t in strip(tensors, &format!("{prefix}/{kind}")) {
            let n = t.values.len();
            map.insert(
                t.path,
                Tensor::from_data(TensorData::new(t.values, [n]), (device, DType::F32)),
            );
        }
    }
}

impl Learner {
    /// Write the complete learner (config, weights, optimiser state, counters) to `path`,
    /// atomically (a temporary file next to it, then a rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut tensors: Vec<NamedParam> = Vec::new();
        let mut add = |prefix: &str, v: Vec<NamedParam>| {
            tensors.extend(v.into_iter().map(|mut p| {
                p.path = format!("{prefix}/{}", p.path);
                p
            }))
        };
        add("policy", named_params(&self.policy)?);
        if let Some(icm) = &self.icm {
            add("icm", named_params(icm)?);
        }
        if let Some(px) = &self.pixels {
            add("icm", named_params(px)?);
        }
        tensors.extend(adam_params(&self.adam_policy, "adam/policy")?);
        tensors.extend(adam_params(&self.adam_icm, "adam/icm")?);
        let header = Header {
            format: FORMAT,
            crate_version: crate::VERSION.to_string(),
            config: self.cfg.clone(),
            num_actions: self.num_actions,
            seed: self.seed,
            updates: self.updates,
            transitions: self.transitions,
            adam_policy_step: self.adam_policy.step,
            adam_icm_step: self.adam_icm.step,
            tensors: tensors
                .iter()
                .map(|t| TensorEntry {
                    name: t.path.clone(),
                    shape: t.shape.clone(),
                })
                .collect(),
        };
        let hbytes = serde_json::to_vec(&header).map_err(|source| Error::Json {
            path: path.to_path_buf(),
            source,
        })?;
        let tmp = path.with_extension(format!("tmp{}", std::process::id()));
        let io = |e| Error::io(&tmp, e);
        {
            let f = std::fs::File::create(&tmp).map_err(io)?;
            let mut w = std::io::BufWriter::new(f);
            w.write_all(MAGIC).map_err(io)?;
            w.write_all(&FORMAT.to_le_bytes()).map_err(io)?;
            w.write_all(&(hbytes.len() as u64).to_le_bytes())
                .map_err(io)?;
            w.write_all(&hbytes).map_err(io)?;
            for t in &tensors {
                let bytes: Vec<u8> = t.values.iter().flat_map(|v| v.to_le_bytes()).collect();
                w.write_all(&bytes).map_err(io)?;
            }
            let f = w
                .into_inner()
                .map_err(|e| Error::io(&tmp, e.into_error()))?;
            f.sync_all().map_err(io)?;
        }
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))?;
        Ok(())
    }

    /// A learner exactly as it was saved (config, weights, optimiser state, counters), on
    /// `device`. Continuing it gives the same updates as the uninterrupted learner.
    pub fn load(path: &Path, device: Device) -> Result<Learner> {
        let Loaded { header, tensors } = read_checkpoint(path)?;
        let mut l = Learner::new(
            header.config.clone(),
            header.num_actions,
            device,
            header.seed,
        )?;
        let what = |w: &str| format!("{}: {w}", path.display());
        l.policy = load_params(l.policy, &strip(&tensors, "policy"), &what("policy"))?;
        if let Some(icm) = l.icm.take() {
            l.icm = Some(load_params(icm, &strip(&tensors, "icm"), &what("icm"))?);
        }
        if let Some(px) = l.pixels.take() {
            l.pixels = Some(load_params(px, &strip(&tensors, "icm"), &what("icm"))?);
        }
        let dev = l.device.clone();
        restore_adam(
            &mut l.adam_policy,
            &tensors,
            "adam/policy",
            header.adam_policy_step,
            &dev,
        );
        restore_adam(
            &mut l.adam_icm,
            &tensors,
            "adam/icm",
            header.adam_icm_step,
            &dev,
        );
        l.updates = header.updates;
        l.transitions = header.transitions;
        l.policy_infer = l.policy.valid();
        Ok(l)
    }

    /// Replace the weights of `parts` with a checkpoint's (fine-tuning: optimiser state and
    /// counters stay this learner's). The networks must have the same shapes.
    pub fn load_parts(&mut self, path: &Path, parts: &[Part]) -> Result<()> {
        let Loaded { header, tensors } = read_checkpoint(path)?;
        let what = |w: &str| format!("{}: {w}", path.display());
        for part in parts {
            match part {
                Part::Policy => {
                    let p = self.policy.clone();
                    self.policy = load_params(p, &strip(&tensors, "policy"), &what("policy"))?;
                    self.policy_infer = self.policy.valid();
                }
                Part::Icm => {
                    let src = strip(&tensors, "icm");
                    if src.is_empty() {
                        return Err(Error::Usage(format!(
                            "{}: the checkpoint has no curiosity network (its curiosity is {})",
                            path.display(),
                            header.config.curiosity
                        )));
                    }
                    if let Some(icm) = self.icm.take() {
                        self.icm = Some(load_params(icm, &src, &what("icm"))?);
                    } else if let Some(px) = self.pixels.take() {
                        self.pixels = Some(load_params(px, &src, &what("icm"))?);
                    } else {
                        return Err(Error::Usage(format!(
                            "this learner has no curiosity network (curiosity {}), so it cannot \
                             load the icm part of {}",
                            self.cfg.curiosity,
                            path.display()
                        )));
                    }
                }
            }
        }
        Ok(())
    }
}
