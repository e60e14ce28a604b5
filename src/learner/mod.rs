//! The [`Learner`]: the actor-critic and the curiosity module with their optimisers, the
//! inference call the rollout loop makes every step ([`Learner::act`]) and the update it makes
//! every rollout ([`Learner::update`], which hands the rollout to the configured rule:
//! [`crate::algo::a2c`] or [`crate::algo::ppo`]); rollouts ([`rollout`]); checkpoints
//! ([`checkpoint`]: [`Learner::save`], [`Learner::load`], [`Learner::load_parts`]).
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

pub mod checkpoint;
pub mod rollout;

use burn::module::Module;
use burn::tensor::activation::softmax;
use burn::tensor::{Device, Int, IntDType, Tensor, TensorData};

use crate::algo::adam::{Adam, Grads};
use crate::algo::episodic::EpisodicMemory;
use crate::algo::reward_norm::RewardNorm;
use crate::algo::rewards::{Models, OwnedModels};
use crate::algo::{Algo, Curiosity, LearnerConfig};
use crate::env::rng::{rng_key, rng_u32};
use crate::error::{Error, Result};
use crate::model::icm::{Icm, PixelIcm};
use crate::model::init::Init;
use crate::model::obs::{OBS_WORDS, unpack};
use crate::model::policy::{ActorCritic, PolicyOut, PolicyState};
use crate::model::rnd::Rnd;

pub use crate::model::policy::PolicyKind;
pub use rollout::{Rollout, RolloutBuilder, episode_starts};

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
    /// PPO: mean `(ρ − 1) − log ρ` over the update's minibatch passes (0 for A2C).
    #[serde(default)]
    pub approx_kl: f32,
    /// PPO: share of rows whose ratio left `[1 − ε, 1 + ε]` (0 for A2C).
    #[serde(default)]
    pub clip_frac: f32,
    /// The intrinsic-reward normaliser's running std after this update (0 without
    /// normalisation).
    #[serde(default)]
    pub int_reward_std: f32,
    /// Gradient steps this update took (A2C 1, PPO epochs × minibatches).
    #[serde(default)]
    pub optimizer_steps: u64,
    /// Std over the rollout of the extrinsic advantage term `ext_coef · A_e`, before any
    /// advantage normalisation (0 with one value head, where the terms are not apart).
    #[serde(default)]
    pub adv_ext_std: f32,
    /// The same for the intrinsic term `int_coef · A_i`.
    #[serde(default)]
    pub adv_int_std: f32,
    /// Self-imitation ([`crate::algo::sil`]): `mean −log π(a) · (R − V)₊` over its batches (0
    /// when off or while its buffer is empty).
    #[serde(default)]
    pub sil_policy: f32,
    /// Self-imitation: `mean ½ (R − V)₊²`.
    #[serde(default)]
    pub sil_value: f32,
    /// Self-imitation: share of its drawn transitions with `R > V`.
    #[serde(default)]
    pub sil_positive: f32,
    /// Self-imitation: transitions in its buffer after this update.
    #[serde(default)]
    pub sil_buffer: u64,
}

/// Which parts of a checkpoint to load for fine-tuning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Part {
    /// The actor-critic's weights.
    Policy,
    /// The curiosity network's weights (ICM, ICM-pixels or RND).
    Icm,
}

/// The learner: networks, optimisers, counters. The update rules ([`crate::algo::a2c`],
/// [`crate::algo::ppo`]) work on its fields directly.
pub struct Learner {
    pub(crate) cfg: LearnerConfig,
    pub(crate) num_actions: usize,
    pub(crate) seed: u64,
    pub(crate) device: Device,
    pub(crate) policy: ActorCritic,
    pub(crate) icm: Option<Icm>,
    pub(crate) pixels: Option<PixelIcm>,
    pub(crate) rnd: Option<Rnd>,
    pub(crate) policy_infer: ActorCritic,
    pub(crate) adam_policy: Adam,
    pub(crate) adam_icm: Adam,
    pub(crate) updates: u64,
    pub(crate) transitions: u64,
    /// The intrinsic-reward normaliser (used with `int_reward_norm`; saved in checkpoints).
    pub(crate) norm: RewardNorm,
    /// The episodic memories (used with `episodic`; saved in checkpoints).
    pub(crate) episodic: EpisodicMemory,
    /// The self-imitation buffer (used with `sil_coef > 0`; saved in checkpoints).
    pub(crate) sil: crate::algo::sil::SilBuffer,
    /// Learning-rate multiplier for the next update (1 unless annealed by the loop).
    pub(crate) lr_frac: f64,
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
        let policy = ActorCritic::new(
            cfg.policy,
            &cfg.model,
            num_actions,
            !cfg.int_episodic,
            &mut init,
        );
        let mut init = Init::new(seed, ICM_SALT, &ad);
        let (icm, pixels, rnd) = match cfg.curiosity {
            Curiosity::Icm => (
                Some(Icm::new(&cfg.model, num_actions, &mut init)),
                None,
                None,
            ),
            Curiosity::Pixels => (
                None,
                Some(PixelIcm::new(&cfg.model, num_actions, &mut init)),
                None,
            ),
            Curiosity::Rnd => (None, None, Some(Rnd::new(&cfg.model, &mut init))),
            _ => (None, None, None),
        };
        let adam = || Adam::new(cfg.adam_beta1, cfg.adam_beta2, cfg.adam_eps);
        Ok(Learner {
            policy_infer: policy.valid(),
            policy,
            icm,
            pixels,
            rnd,
            adam_policy: adam(),
            adam_icm: adam(),
            cfg,
            num_actions,
            seed,
            norm: RewardNorm::new(&device),
            episodic: EpisodicMemory::default(),
            sil: Default::default(),
            device,
            updates: 0,
            transitions: 0,
            lr_frac: 1.0,
        })
    }

    /// Scale the learning rate of the following updates by `frac` (linear annealing: the loop
    /// passes `1 − updates done / updates in all`).
    pub fn set_lr_frac(&mut self, frac: f64) {
        self.lr_frac = frac.clamp(0.0, 1.0);
    }

    /// The learning rate the next update uses.
    pub fn current_lr(&self) -> f64 {
        self.cfg.lr * self.lr_frac
    }

    /// Add one backward pass's gradients to the policy's and the curiosity network's sums.
    pub(crate) fn collect_grads(
        &self,
        grads: &burn::tensor::Gradients,
        g_policy: &mut Grads,
        g_icm: &mut Grads,
    ) {
        g_policy.accumulate(Grads::collect(&self.policy, grads));
        self.collect_curiosity_grads(grads, g_icm);
    }

    /// Add one backward pass's gradients to the curiosity network's sum only.
    pub(crate) fn collect_curiosity_grads(
        &self,
        grads: &burn::tensor::Gradients,
        g_icm: &mut Grads,
    ) {
        if let Some(icm) = &self.icm {
            g_icm.accumulate(Grads::collect(icm, grads));
        }
        if let Some(px) = &self.pixels {
            g_icm.accumulate(Grads::collect(px, grads));
        }
        if let Some(rnd) = &self.rnd {
            g_icm.accumulate(Grads::collect(rnd, grads));
        }
    }

    /// The curiosity models (at most one is present).
    pub(crate) fn models(&self) -> Models<'_> {
        Models(self.icm.as_ref(), self.pixels.as_ref(), self.rnd.as_ref())
    }

    /// Copies of the curiosity models without autodiff (for rewards alone).
    pub(crate) fn models_valid(&self) -> OwnedModels {
        use burn::module::Module as _;
        OwnedModels(
            self.icm.as_ref().map(|m| m.valid()),
            self.pixels.as_ref().map(|m| m.valid()),
            self.rnd.as_ref().map(|m| m.valid()),
        )
    }

    /// The curiosity models, owned (to restore them after a failed update).
    pub(crate) fn models_owned(&self) -> OwnedModels {
        OwnedModels(self.icm.clone(), self.pixels.clone(), self.rnd.clone())
    }

    /// Put back models taken with [`Learner::models_owned`].
    pub(crate) fn restore_models(&mut self, m: OwnedModels) {
        (self.icm, self.pixels, self.rnd) = (m.0, m.1, m.2);
    }

    /// One Adam step of the policy and of the curiosity network with rate `lr`.
    pub(crate) fn adam_step(&mut self, g_policy: &Grads, g_icm: &Grads, lr: f64) {
        let policy = self.policy.clone();
        self.policy = self.adam_policy.step(policy, g_policy, lr);
        self.adam_step_curiosity(g_icm, lr);
    }

    /// One Adam step of the curiosity network alone with rate `lr` (none if `g_icm` is empty).
    pub(crate) fn adam_step_curiosity(&mut self, g_icm: &Grads, lr: f64) {
        if g_icm.is_empty() {
            // A PPO epoch past `icm_epochs`, or `icm_minibatches` > 0: the curiosity network
            // sat this minibatch out.
            return;
        }
        if let Some(icm) = self.icm.take() {
            self.icm = Some(self.adam_icm.step(icm, g_icm, lr));
        }
        if let Some(px) = self.pixels.take() {
            self.pixels = Some(self.adam_icm.step(px, g_icm, lr));
        }
        if let Some(rnd) = self.rnd.take() {
            self.rnd = Some(self.adam_icm.step(rnd, g_icm, lr));
        }
    }

    /// The intrinsic-reward normaliser's state.
    pub fn reward_norm(&self) -> &RewardNorm {
        &self.norm
    }

    /// The self-imitation buffer (empty unless `sil_coef > 0` and a success has been seen).
    pub fn sil_buffer(&self) -> &crate::algo::sil::SilBuffer {
        &self.sil
    }

    /// The episodic memories (empty unless `episodic` is on and an update has run).
    pub fn episodic_memory(&self) -> &EpisodicMemory {
        &self.episodic
    }

    /// One update on `rollout` with the configured rule ([`crate::algo::a2c::update`] or
    /// [`crate::algo::ppo::update`]). Intrinsic rewards come from the curiosity network as it is
    /// before this update. Reads back one vector of scalars; a non-finite loss is
    /// [`Error::Diverged`] and leaves the weights unchanged.
    pub fn update(&mut self, rollout: &Rollout) -> Result<UpdateStats> {
        // RND whitens its inputs by statistics that include this rollout's frames; a failed
        // update leaves them as they were, with the weights.
        let rnd_before = self.rnd.clone();
        if let Some(mut rnd) = self.rnd.take() {
            let [t1, n, w] = rollout.obs.dims();
            let next = rollout
                .obs
                .clone()
                .narrow(0, 1, t1 - 1)
                .reshape([(t1 - 1) * n, w]);
            // At most 16,384 frames (115 MB of floats) at a time.
            let rows = (t1 - 1) * n;
            for r0 in (0..rows).step_by(16_384) {
                let part = next.clone().narrow(0, r0, 16_384.min(rows - r0));
                rnd = rnd.observe(crate::model::obs::unpack_newest(part));
            }
            self.rnd = Some(rnd);
        }
        let stats = match self.cfg.algo {
            Algo::A2c => crate::algo::a2c::update(self, rollout),
            Algo::Ppo => crate::algo::ppo::update(self, rollout),
        };
        let mut stats = match stats {
            Ok(s) => s,
            Err(e) => {
                self.rnd = rnd_before;
                return Err(e);
            }
        };
        if self.cfg.sil_coef > 0.0 {
            let s = crate::algo::sil::update(self, rollout)?;
            stats.sil_policy = s.policy;
            stats.sil_value = s.value;
            stats.sil_positive = s.positive;
            stats.sil_buffer = s.buffered;
        }
        self.policy_infer = self.policy.valid();
        self.updates += 1;
        self.transitions += stats.transitions;
        Ok(stats)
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

    /// Adam steps taken so far: the policy's and the curiosity network's.
    pub fn adam_steps(&self) -> (u64, u64) {
        (self.adam_policy.step, self.adam_icm.step)
    }

    /// The ICM, when `curiosity = icm`.
    pub fn icm(&self) -> Option<&Icm> {
        self.icm.as_ref()
    }

    /// The ICM-pixels model, when `curiosity = pixels`.
    pub fn pixel_icm(&self) -> Option<&PixelIcm> {
        self.pixels.as_ref()
    }

    /// The RND target and predictor, when `curiosity = rnd`.
    pub fn rnd(&self) -> Option<&Rnd> {
        self.rnd.as_ref()
    }

    /// Trainable parameters of the policy.
    pub fn policy_params(&self) -> usize {
        self.policy.num_params()
    }

    /// Trainable parameters of the curiosity network (0 without one).
    pub fn icm_params(&self) -> usize {
        self.icm.as_ref().map_or(0, |m| m.num_params())
            + self.pixels.as_ref().map_or(0, |m| m.num_params())
            + self.rnd.as_ref().map_or(0, |m| m.predictor_params())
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

    pub(crate) fn check_rollout(&self, r: &Rollout) -> Result<(usize, usize)> {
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
        if self.cfg.algo == Algo::Ppo && self.cfg.minibatches > n {
            return Err(Error::config(format!(
                "ppo: {} minibatches of whole env sequences need at least that many envs, got \
                 {n} (lower --minibatches or raise --envs)",
                self.cfg.minibatches
            )));
        }
        Ok((t, n))
    }
}
