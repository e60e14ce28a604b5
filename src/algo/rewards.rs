//! The rollout's reward and advantage pass that both update rules share ([`crate::algo::a2c`],
//! [`crate::algo::ppo`]): the intrinsic reward of each transition and the curiosity losses
//! ([`curiosity`]), the running normalisation of the intrinsic reward ([`observe_intrinsic`],
//! [`crate::algo::reward_norm`]), and the combination of both rewards into advantages and value
//! targets ([`targets`]).
//!
//! Transitions come as a stack of frames: rows `0 .. B` are the observations `s_t` the actions
//! were taken in, rows `next .. next + B` the observations `s_t+1` after them. A rollout chunk of
//! `nc` envs is `T + 1` time-major steps, so `next = nc` and every frame is encoded once.

use burn::tensor::kind::Basic;
use burn::tensor::{Int, Tensor};

use crate::algo::LearnerConfig;
use crate::algo::episodic::{Episodic, EpisodicMemory, EpisodicParams};
use crate::algo::losses::{forward_error, inverse_sums, pixel_error};
use crate::algo::returns::advantages;
use crate::algo::reward_norm::{Pending, RewardNorm};
use crate::learner::Rollout;
use crate::model::icm::{Icm, PixelIcm, one_hot};
use crate::model::obs::{OBS_WORDS, unpack};
use crate::model::policy::PolicyState;
use crate::model::rnd::Rnd;
use crate::model::total_sum;

/// Where intrinsic rewards come from, for one call of [`curiosity`].
pub enum CuriosityNet<'a> {
    /// The ICM (its autodiff module to train it, its `valid()` copy for rewards alone).
    Icm(&'a Icm),
    /// ICM-pixels.
    Pixels(&'a PixelIcm),
    /// Random Network Distillation.
    Rnd(&'a Rnd),
    /// Random-noise rewards `[B]`, already drawn.
    Noise(Tensor<1>),
    /// No intrinsic reward.
    None,
}

impl<'a> CuriosityNet<'a> {
    /// The learner's source: its ICM, ICM-pixels or RND model, else the noise rewards `[B]` of
    /// this chunk, else none.
    pub fn of(models: Models<'a>, noise: Option<Tensor<1>>) -> Self {
        match (models, noise) {
            (Models(Some(icm), _, _), _) => CuriosityNet::Icm(icm),
            (Models(_, Some(px), _), _) => CuriosityNet::Pixels(px),
            (Models(_, _, Some(rnd)), _) => CuriosityNet::Rnd(rnd),
            (_, Some(noise)) => CuriosityNet::Noise(noise),
            _ => CuriosityNet::None,
        }
    }
}

/// The learner's curiosity models, at most one of them present.
#[derive(Debug, Clone, Copy)]
pub struct Models<'a>(
    pub Option<&'a Icm>,
    pub Option<&'a PixelIcm>,
    pub Option<&'a Rnd>,
);

/// The learner's curiosity models, owned (e.g. their copies without autodiff).
#[derive(Debug, Clone)]
pub struct OwnedModels(pub Option<Icm>, pub Option<PixelIcm>, pub Option<Rnd>);

impl OwnedModels {
    /// Borrow them.
    pub fn as_ref(&self) -> Models<'_> {
        Models(self.0.as_ref(), self.1.as_ref(), self.2.as_ref())
    }
}

/// Which envs of a rollout one pass takes: a contiguous range (the update's memory chunks) or
/// any set by index (PPO's minibatches).
#[derive(Debug, Clone)]
pub enum Envs {
    /// Envs `n0 .. n0 + nc`.
    Range(usize, usize),
    /// The envs listed (`[nc]` indices).
    Index(Tensor<1, Int>),
}

impl Envs {
    /// Number of envs taken.
    pub fn len(&self) -> usize {
        match self {
            Envs::Range(_, nc) => *nc,
            Envs::Index(idx) => idx.dims()[0],
        }
    }

    /// True when no env is taken.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Those envs of `x`, whose env axis is `dim`.
    pub fn take<const D: usize, K: Basic>(&self, x: Tensor<D, K>, dim: usize) -> Tensor<D, K> {
        match self {
            Envs::Range(n0, nc) => x.narrow(dim, *n0, *nc),
            Envs::Index(idx) => x.select(dim, idx.clone()),
        }
    }
}

/// Some envs of a rollout, laid out for the networks (time-major rows).
pub struct ChunkInputs {
    /// `[(T + 1) · nc, 4, 42, 42]` every observation of the chunk, without autodiff.
    pub frames: Tensor<4>,
    /// `[T · nc]` actions.
    pub actions: Tensor<1, Int>,
    /// `[T · nc]` 1.0 for transitions inside an episode.
    pub mask: Tensor<1>,
    /// The policy state before step 0, without autodiff.
    pub state: PolicyState,
    /// `[T + 1, nc]` 1.0 where the LSTM state is zeroed before a step.
    pub starts: Tensor<2>,
}

impl ChunkInputs {
    /// The envs `envs` of the rollout `r` with episode structure `ep`.
    pub fn of(r: &Rollout, ep: &Episodes, envs: &Envs) -> ChunkInputs {
        let [t_len, _] = r.actions.dims();
        let dev = r.rewards.device();
        let nc = envs.len();
        let rows = t_len * nc;
        let cols = |x: &Tensor<2>| envs.take(x.clone(), 1);
        ChunkInputs {
            frames: unpack(
                envs.take(r.obs.clone(), 1)
                    .reshape([(t_len + 1) * nc, OBS_WORDS])
                    .without_autodiff(),
            ),
            actions: envs.take(r.actions.clone(), 1).reshape([rows]),
            mask: cols(&ep.in_episode).reshape([rows]),
            state: PolicyState {
                lstm: r.initial_state.lstm.as_ref().map(|(h, c)| {
                    (
                        envs.take(h.clone(), 0).without_autodiff(),
                        envs.take(c.clone(), 0).without_autodiff(),
                    )
                }),
            },
            starts: Tensor::cat(vec![Tensor::zeros([1, nc], &dev), cols(&ep.ended)], 0),
        }
    }
}

/// The curiosity terms of `B` transitions.
#[derive(Debug, Clone)]
pub struct CuriosityOut {
    /// `[B]` intrinsic reward `η · L_F` of each transition (0 where the mask is 0), without
    /// autodiff.
    pub reward: Tensor<1>,
    /// `[1]` the curiosity loss summed over the masked rows, `(1 − β) Σ CE + β Σ L_F` (ICM) or
    /// `Σ L_F` (pixels, RND: the predictor's error), with its graph; `None` without a model.
    pub loss: Option<Tensor<1>>,
    /// `[1]` inverse cross-entropy sum (detached; 0 without an ICM).
    pub inverse: Tensor<1>,
    /// `[1]` forward-loss sum (detached; 0 without a model).
    pub forward: Tensor<1>,
    /// `[1]` rows whose action the inverse model predicts (0 without an ICM).
    pub correct: Tensor<1>,
    /// `[R, D]` the episodic bonus's embedding of every frame (the ICM's features, RND's
    /// target features), without autodiff; only when the bonus is on.
    pub embed: Option<Tensor<2>>,
}

impl CuriosityOut {
    /// A model without an inverse part (ICM-pixels, RND): its masked per-row prediction error
    /// `err` `[B]` is the loss (summed) and, times `eta`, the reward; the inverse terms are
    /// zeros on `dev`.
    fn of_error(err: Tensor<1>, eta: f32, dev: &burn::tensor::Device) -> CuriosityOut {
        let zero = Tensor::<1>::zeros([1], dev);
        let fwd = total_sum(err.clone());
        CuriosityOut {
            reward: err.detach().without_autodiff().mul_scalar(eta),
            loss: Some(fwd.clone()),
            inverse: zero.clone(),
            forward: fwd.detach(),
            correct: zero,
            embed: None,
        }
    }
}

/// Intrinsic rewards and curiosity losses for `b` transitions: `frames` `[R, 4, 42, 42]` (see
/// the module docs for the layout), `actions` `[b]`, `mask` `[b]` (1.0 for transitions inside
/// an episode; the others get no loss and no reward).
pub fn curiosity(
    net: &CuriosityNet,
    cfg: &LearnerConfig,
    frames: Tensor<4>,
    next: usize,
    b: usize,
    actions: Tensor<1, Int>,
    mask: Tensor<1>,
    num_actions: usize,
) -> CuriosityOut {
    let dev = mask.device();
    let zero = || Tensor::<1>::zeros([1], &dev);
    let onehot = || one_hot(actions.clone(), num_actions);
    match net {
        CuriosityNet::Icm(icm) => {
            let phi = icm.encoder.forward(frames, cfg.encoder_chunk);
            let embed =
                (cfg.episodic != Episodic::Off).then(|| phi.clone().detach().without_autodiff());
            let phi_t = phi.clone().narrow(0, 0, b);
            let phi_n = phi.narrow(0, next, b);
            let (phi_tf, phi_nf) = if cfg.forward_trains_encoder {
                (phi_t.clone(), phi_n.clone())
            } else {
                (phi_t.clone().detach(), phi_n.clone().detach())
            };
            let err = forward_error(icm.forward_model(phi_tf, onehot()), phi_nf) * mask.clone();
            let (inv, correct) = inverse_sums(icm.inverse(phi_t, phi_n), actions.clone(), mask);
            let fwd = total_sum(err.clone());
            let loss = inv.clone().mul_scalar(1.0 - cfg.beta) + fwd.clone().mul_scalar(cfg.beta);
            CuriosityOut {
                reward: err.detach().without_autodiff().mul_scalar(cfg.eta),
                loss: Some(loss),
                inverse: inv.detach(),
                forward: fwd.detach(),
                correct,
                embed,
            }
        }
        CuriosityNet::Pixels(px) => {
            let frames_n = frames.clone().narrow(0, next, b);
            let phi_t = px
                .encoder
                .forward(frames.narrow(0, 0, b), cfg.encoder_chunk);
            let err = pixel_error(px.predict(phi_t, onehot()), frames_n) * mask;
            CuriosityOut::of_error(err, cfg.eta, &dev)
        }
        CuriosityNet::Rnd(rnd) if cfg.episodic != Episodic::Off => {
            // The target network's features of every frame are the episodic embedding.
            let x = rnd.input(frames);
            let target = rnd.target(x.clone(), cfg.encoder_chunk);
            let pred = rnd.predict(x.narrow(0, next, b), cfg.encoder_chunk);
            let err = forward_error(pred, target.clone().narrow(0, next, b)) * mask;
            CuriosityOut {
                embed: Some(target),
                ..CuriosityOut::of_error(err, cfg.eta, &dev)
            }
        }
        CuriosityNet::Rnd(rnd) => {
            let x = rnd.input(frames.narrow(0, next, b));
            let target = rnd.target(x.clone(), cfg.encoder_chunk);
            let err = forward_error(rnd.predict(x, cfg.encoder_chunk), target) * mask;
            CuriosityOut::of_error(err, cfg.eta, &dev)
        }
        CuriosityNet::Noise(noise) => CuriosityOut {
            reward: noise.clone(),
            loss: None,
            inverse: zero(),
            forward: zero(),
            correct: zero(),
            embed: None,
        },
        CuriosityNet::None => CuriosityOut {
            reward: Tensor::zeros([b], &dev),
            loss: None,
            inverse: zero(),
            forward: zero(),
            correct: zero(),
            embed: None,
        },
    }
}

/// The episodic bonuses `[T, N]` of a rollout whose episode ends are `ended` `[T, N]`:
/// `embeds` the embeddings `[(T + 1) · nc, D]` of each env chunk in env order (time-major
/// within a chunk), settings `p`; see [`crate::algo::episodic`]. Reads them to the host.
pub fn episodic_bonus(
    mem: &mut EpisodicMemory,
    p: &EpisodicParams,
    embeds: Vec<Tensor<2>>,
    ended: &Tensor<2>,
) -> crate::error::Result<Tensor<2>> {
    let [t_len, n] = ended.dims();
    let read = |t: Tensor<2>| {
        t.into_data().try_into_vec_as::<f32>().map_err(|e| {
            crate::error::Error::Usage(format!("reading the episodic embeddings: {e:?}"))
        })
    };
    let d = embeds.first().map_or(0, |e| e.dims()[1]);
    let mut phi = vec![0.0f32; (t_len + 1) * n * d];
    let mut n0 = 0;
    for e in embeds {
        let nc = e.dims()[0] / (t_len + 1);
        let v = read(e)?;
        for t in 0..=t_len {
            let (src, dst) = (t * nc * d, (t * n + n0) * d);
            phi[dst..dst + nc * d].copy_from_slice(&v[src..src + nc * d]);
        }
        n0 += nc;
    }
    let bonus = mem.rollout(&phi, &read(ended.clone())?, t_len, n, p)?;
    Ok(Tensor::from_data(
        burn::tensor::TensorData::new(bonus, [t_len, n]),
        &ended.device(),
    ))
}

/// Intrinsic rewards `raw` `[T, N]` less the mean reward of their action: for each action `a`,
/// `r − mean{r_s : a_s = a, s inside an episode}` over the rollout (`actions` `[T, N]`,
/// `in_episode` `[T, N]` 1.0 / 0.0; transitions outside an episode stay 0). Every action then
/// pays 0 on average in each rollout, so a policy gains nothing from the kind of action it
/// takes (a turn changes a first-person view more than a step, so every frame-based curiosity
/// pays more for it) and only from the states its actions reach.
pub fn action_centred(
    raw: Tensor<2>,
    actions: &Tensor<2, Int>,
    in_episode: &Tensor<2>,
    num_actions: usize,
) -> Tensor<2> {
    let mut base = raw.zeros_like();
    for a in 0..num_actions {
        let m = actions.clone().equal_elem(a as i64).float() * in_episode.clone();
        let count = m.clone().sum().clamp_min(1.0);
        let mean = (raw.clone() * m.clone()).sum() / count;
        base = base + m * mean.reshape([1, 1]);
    }
    (raw - base) * in_episode.clone()
}

/// Feed raw intrinsic rewards `[T, nc]` of envs `n0 .. n0 + nc` (of `n`) to the normaliser: its
/// running sum is discounted by `gamma_int` and ignores episode ends for a non-episodic
/// intrinsic return; otherwise it is discounted by `gamma` and restarts after `dones`.
pub fn observe_intrinsic(
    norm: &mut RewardNorm,
    cfg: &LearnerConfig,
    raw: Tensor<2>,
    dones: Tensor<2>,
    n0: usize,
    n: usize,
    pending: Option<Pending>,
) -> Pending {
    if cfg.int_episodic {
        norm.observe(raw, Some(dones), cfg.gamma, n0, n, pending)
    } else {
        norm.observe(raw, None, cfg.gamma_int, n0, n, pending)
    }
}

/// Which value target the rule regresses on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValueTarget {
    /// The bootstrapped discounted reward sum `R_t` (the reference code's A3C; independent of λ).
    Discounted,
    /// The λ-return `A_t + V_t` (PPO, as CleanRL and large-scale-curiosity).
    LambdaReturn,
}

/// Advantages and value targets of a rollout (chunk), without autodiff.
#[derive(Debug, Clone)]
pub struct Targets {
    /// `[T, N]` the advantage the policy follows (`ext_coef · A_e + int_coef · A_i` with two
    /// heads).
    pub advantages: Tensor<2>,
    /// `[T, N]` target of the (extrinsic, with two heads) value head.
    pub returns: Tensor<2>,
    /// `[T, N]` target of the intrinsic value head (two heads only).
    pub returns_int: Option<Tensor<2>>,
    /// `[T, N]` each: the two terms of `advantages`, `ext_coef · A_e` and `int_coef · A_i` (two
    /// heads only), for the metrics that show which of them the policy follows.
    pub parts: Option<(Tensor<2>, Tensor<2>)>,
}

impl Targets {
    /// The sums and sums of squares of the two advantage terms ([`col::ADV_EXT`] ..
    /// [`col::ADV_INT_SQ`]); none with one value head.
    pub fn part_sums(&self) -> Vec<(usize, Tensor<1>)> {
        match &self.parts {
            None => vec![],
            Some((e, i)) => vec![
                (col::ADV_EXT, total_sum(e.clone())),
                (col::ADV_EXT_SQ, total_sum(e.clone().square())),
                (col::ADV_INT, total_sum(i.clone())),
                (col::ADV_INT_SQ, total_sum(i.clone().square())),
            ],
        }
    }
}

/// Combine extrinsic rewards `ext` `[T, N]` and (normalised) intrinsic rewards `int` `[T, N]`
/// with values `[T + 1, N]` (and intrinsic values, with two heads), `dones` `[T, N]` and the
/// optional cut bootstrap (see [`crate::algo::returns`]) into [`Targets`], as
/// [`LearnerConfig`]'s docs describe.
#[allow(clippy::too_many_arguments)]
pub fn targets(
    cfg: &LearnerConfig,
    ext: Tensor<2>,
    int: Tensor<2>,
    values: Tensor<2>,
    values_int: Option<Tensor<2>>,
    dones: Tensor<2>,
    cut: Option<Tensor<2>>,
    target: ValueTarget,
) -> Targets {
    let clip = |r: Tensor<2>| match cfg.reward_clip {
        Some(c) => r.clamp(-c, c),
        None => r,
    };
    let value_target = |ret: crate::algo::returns::Returns, v: &Tensor<2>| match target {
        ValueTarget::Discounted => ret.returns,
        ValueTarget::LambdaReturn => {
            let t_len = ret.advantages.dims()[0];
            ret.advantages.clone() + v.clone().narrow(0, 0, t_len)
        }
    };
    match values_int {
        None => {
            let r = clip(ext.mul_scalar(cfg.ext_coef) + int.mul_scalar(cfg.int_coef));
            let ret = advantages(r, values.clone(), dones, cut, cfg.gamma, cfg.gae_lambda);
            Targets {
                advantages: ret.advantages.clone(),
                returns: value_target(ret, &values),
                returns_int: None,
                parts: None,
            }
        }
        Some(vi) => {
            let re = advantages(
                clip(ext),
                values.clone(),
                dones.clone(),
                cut,
                cfg.gamma,
                cfg.gae_lambda,
            );
            let ri = advantages(
                int,
                vi.clone(),
                dones.zeros_like(),
                None,
                cfg.gamma_int,
                cfg.gae_lambda,
            );
            let (ae, ai) = (
                re.advantages.clone().mul_scalar(cfg.ext_coef),
                ri.advantages.clone().mul_scalar(cfg.int_coef),
            );
            Targets {
                advantages: ae.clone() + ai.clone(),
                returns: value_target(re, &values),
                returns_int: Some(value_target(ri, &vi)),
                parts: Some((ae, ai)),
            }
        }
    }
}

/// The episode structure of a rollout `[T, N]` and its noise rewards, as both rules need them.
#[derive(Debug, Clone)]
pub struct Episodes {
    /// 1.0 where the episode ended at this step (terminated or truncated).
    pub ended: Tensor<2>,
    /// 1.0 for transitions inside an episode (the ICM's mask).
    pub in_episode: Tensor<2>,
    /// Where returns stop (every episode end: the reference code treats truncation as terminal).
    pub dones: Tensor<2>,
    /// With `bootstrap_truncated`: `V(final observation)` where truncated, else 0.
    pub cut: Option<Tensor<2>>,
    /// The random-noise rewards of the noise baselines.
    pub noise: Option<Tensor<2>>,
    /// `[1]` `1 / max(1, Σ in_episode)`.
    pub inv_count: Tensor<1>,
}

impl Episodes {
    /// From a checked rollout of `T` steps of `N` envs; `seed` and `update` key the noise draws.
    pub fn new(cfg: &LearnerConfig, r: &Rollout, seed: u64, update: u64) -> Episodes {
        let [t_len, n] = r.actions.dims();
        let dev = r.rewards.device();
        let term = r.terminated.clone().not_equal_elem(0).float();
        let trunc = r.truncated.clone().not_equal_elem(0).float();
        let ended = (term + trunc.clone()).clamp_max(1.0);
        let in_episode = ended.clone().neg().add_scalar(1.0);
        let cut = if cfg.bootstrap_truncated {
            r.final_values.clone().map(|fv| trunc * fv)
        } else {
            None
        };
        let noise = cfg.curiosity.is_noise().then(|| {
            let v = crate::algo::noise::noise_rewards(
                cfg.curiosity,
                cfg.noise_loc,
                cfg.noise_scale,
                seed,
                update,
                t_len,
                n,
            );
            Tensor::<2>::from_data(burn::tensor::TensorData::new(v, [t_len, n]), &dev)
        });
        Episodes {
            inv_count: total_sum(in_episode.clone()).clamp_min(1.0).recip(),
            dones: ended.clone(),
            ended,
            in_episode,
            cut,
            noise,
        }
    }
}

/// Columns of the per-pass sums both rules read back once per update.
pub mod col {
    /// The minimised loss.
    pub const TOTAL: usize = 0;
    /// Policy-gradient (or surrogate) sum.
    pub const POLICY: usize = 1;
    /// Value-loss sum.
    pub const VALUE: usize = 2;
    /// Entropy sum.
    pub const ENTROPY: usize = 3;
    /// Inverse cross-entropy sum.
    pub const INVERSE: usize = 4;
    /// Forward-loss sum.
    pub const FORWARD: usize = 5;
    /// Inverse-model hits.
    pub const CORRECT: usize = 6;
    /// Raw intrinsic reward sum.
    pub const INTRINSIC: usize = 7;
    /// Extrinsic reward sum.
    pub const EXTRINSIC: usize = 8;
    /// Value sum.
    pub const VALUE_MEAN: usize = 9;
    /// PPO's approximate-KL sum.
    pub const APPROX_KL: usize = 10;
    /// PPO's clipped-row count.
    pub const CLIPPED: usize = 11;
    /// Sum of the extrinsic advantage term (two heads).
    pub const ADV_EXT: usize = 12;
    /// Sum of its squares.
    pub const ADV_EXT_SQ: usize = 13;
    /// Sum of the intrinsic advantage term (two heads).
    pub const ADV_INT: usize = 14;
    /// Sum of its squares.
    pub const ADV_INT_SQ: usize = 15;
    /// Number of columns.
    pub const COUNT: usize = 16;

    /// The population std of `n` values from their sum and sum of squares in `c`.
    pub fn std(c: &[f64], sum: usize, sq: usize, n: f64) -> f32 {
        let mean = c[sum] / n;
        (c[sq] / n - mean * mean).max(0.0).sqrt() as f32
    }

    /// The stds of the extrinsic and intrinsic advantage terms over `n` transitions, from the
    /// column sums of [`super::Targets::part_sums`] (0 and 0 with one value head).
    pub fn advantage_stds(c: &[f64], n: f64) -> (f32, f32) {
        (
            std(c, ADV_EXT, ADV_EXT_SQ, n),
            std(c, ADV_INT, ADV_INT_SQ, n),
        )
    }
}

/// Device scalars gathered over an update's passes, read back in one transfer.
#[derive(Debug, Default)]
pub struct Sums {
    rows: Vec<Tensor<1>>,
}

impl Sums {
    /// Add one pass's row of [`col::COUNT`] `[1]` tensors (missing columns: zeros).
    pub fn push(&mut self, row: Vec<(usize, Tensor<1>)>) {
        let dev = row[0].1.device();
        let mut full: Vec<Tensor<1>> = (0..col::COUNT).map(|_| Tensor::zeros([1], &dev)).collect();
        for (c, t) in row {
            full[c] = t;
        }
        self.rows.extend(full);
    }

    /// Read everything: the column sums over the passes, then `extra` as they are.
    pub fn read(self, extra: Vec<Tensor<1>>) -> crate::error::Result<(Vec<f64>, Vec<f32>)> {
        let passes = self.rows.len() / col::COUNT;
        let mut all = self.rows;
        let n_extra = extra.len();
        all.extend(extra);
        let host: Vec<f32> = Tensor::cat(all, 0)
            .into_data()
            .try_into_vec_as::<f32>()
            .map_err(|e| crate::error::Error::Usage(format!("reading update statistics: {e:?}")))?;
        let cols = (0..col::COUNT)
            .map(|k| (0..passes).map(|p| host[p * col::COUNT + k] as f64).sum())
            .collect();
        let base = passes * col::COUNT;
        Ok((cols, host[base..base + n_extra].to_vec()))
    }
}
