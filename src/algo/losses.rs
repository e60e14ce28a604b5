//! A2C, PPO and ICM loss terms, each as a *sum* over the rows it is given (so that an update split
//! into env chunks adds them up exactly); the learner divides by the batch's counts.

use burn::tensor::activation::log_softmax;
use burn::tensor::{Int, Tensor};

use crate::model::total_sum;

/// Sums over a batch of policy rows.
#[derive(Debug, Clone)]
pub struct PolicySums {
    /// `Σ −log π(a_t) · A_t`.
    pub policy: Tensor<1>,
    /// `Σ ½ (R_t − V_t)²`.
    pub value: Tensor<1>,
    /// `Σ H(π(·|s_t))`.
    pub entropy: Tensor<1>,
}

/// Policy-gradient, value and entropy sums for logits `[B, A]`, values `[B]`, actions `[B]`,
/// advantages `[B]` and value targets `[B]` (advantages and targets carry no gradient).
pub fn policy_sums(
    logits: Tensor<2>,
    values: Tensor<1>,
    actions: Tensor<1, Int>,
    advantages: Tensor<1>,
    returns: Tensor<1>,
) -> PolicySums {
    let b = values.dims()[0];
    let logp = log_softmax(logits, 1);
    let logp_a = logp.clone().gather(1, actions.reshape([b, 1])).reshape([b]);
    let policy = total_sum(logp_a * advantages).neg();
    let value = total_sum((returns - values).square()).mul_scalar(0.5);
    let entropy = total_sum(logp.clone().exp() * logp).neg();
    PolicySums {
        policy,
        value,
        entropy,
    }
}

/// Inverse-model cross-entropy summed over the rows where `mask` (`[B]`, 1.0 / 0.0) is set,
/// and the number of those rows whose arg-max prediction is the action taken.
pub fn inverse_sums(
    logits: Tensor<2>,
    actions: Tensor<1, Int>,
    mask: Tensor<1>,
) -> (Tensor<1>, Tensor<1>) {
    let b = mask.dims()[0];
    let logp = log_softmax(logits.clone(), 1);
    let a = actions.reshape([b, 1]);
    let nll = logp.gather(1, a.clone()).reshape([b]).neg();
    let loss = total_sum(nll * mask.clone());
    let pred = logits.detach().argmax(1);
    let correct = pred.equal(a).float().reshape([b]) * mask;
    (loss, total_sum(correct))
}

/// `½ Σ_features (pred − target)²` per row: `[B, F]` → `[B]` (the per-transition forward
/// loss of the ICM).
pub fn forward_error(pred: Tensor<2>, target: Tensor<2>) -> Tensor<1> {
    let b = pred.dims()[0];
    (pred - target)
        .square()
        .sum_dim(1)
        .reshape([b])
        .mul_scalar(0.5)
}

/// `½ mean_pixels (pred − target)²` per row: `[B, C, H, W]` → `[B]` (ICM-pixels).
pub fn pixel_error(pred: Tensor<4>, target: Tensor<4>) -> Tensor<1> {
    let [b, c, h, w] = pred.dims();
    (pred - target)
        .square()
        .reshape([b, c * h * w])
        .sum_dim(1)
        .reshape([b])
        .mul_scalar(0.5 / (c * h * w) as f32)
}

/// `Σ ½ (R_t − V_t)²` over `[B]` rows; with `clip = Some((old, ε))` PPO's clipped form,
/// `Σ ½ max((R − V)², (R − V_clip)²)` with `V_clip = old + clamp(V − old, −ε, ε)`.
pub fn value_sum(
    values: Tensor<1>,
    returns: Tensor<1>,
    clip: Option<(Tensor<1>, f32)>,
) -> Tensor<1> {
    let plain = (returns.clone() - values.clone()).square();
    let sq = match clip {
        None => plain,
        Some((old, eps)) => {
            let clipped = old.clone() + (values - old).clamp(-eps, eps);
            plain.max_pair((returns - clipped).square())
        }
    };
    total_sum(sq).mul_scalar(0.5)
}

/// Sums over a minibatch of PPO rows.
#[derive(Debug, Clone)]
pub struct PpoSums {
    /// `Σ max(−A · ρ, −A · clamp(ρ, 1 − ε, 1 + ε))` with `ρ = π(a) / π_old(a)`.
    pub policy: Tensor<1>,
    /// `Σ H(π(·|s_t))`.
    pub entropy: Tensor<1>,
    /// `Σ ((ρ − 1) − log ρ)`, the low-variance KL(π_old ‖ π) estimate (detached).
    pub approx_kl: Tensor<1>,
    /// Rows with `|ρ − 1| > ε` (detached).
    pub clipped: Tensor<1>,
}

/// PPO's clipped surrogate for logits `[B, A]`, actions `[B]`, the rollout policy's
/// log-probabilities of those actions `[B]` and advantages `[B]` (the last two without
/// gradient).
pub fn ppo_sums(
    logits: Tensor<2>,
    actions: Tensor<1, Int>,
    old_logp: Tensor<1>,
    advantages: Tensor<1>,
    clip: f32,
) -> PpoSums {
    let b = advantages.dims()[0];
    let logp = log_softmax(logits, 1);
    let logp_a = logp.clone().gather(1, actions.reshape([b, 1])).reshape([b]);
    let log_ratio = logp_a - old_logp;
    let ratio = log_ratio.clone().exp();
    let unclipped = advantages.clone().neg() * ratio.clone();
    let clipped = advantages.neg() * ratio.clone().clamp(1.0 - clip, 1.0 + clip);
    let policy = total_sum(unclipped.max_pair(clipped));
    let entropy = total_sum(logp.clone().exp() * logp).neg();
    let ratio_d = ratio.detach();
    let approx_kl = total_sum(ratio_d.clone().sub_scalar(1.0) - log_ratio.detach());
    let clipped = total_sum(ratio_d.sub_scalar(1.0).abs().greater_elem(clip).float());
    PpoSums {
        policy,
        entropy,
        approx_kl,
        clipped,
    }
}

/// `[B]` log-probabilities of `actions` `[B]` under logits `[B, A]`.
pub fn log_prob(logits: Tensor<2>, actions: Tensor<1, Int>) -> Tensor<1> {
    let b = actions.dims()[0];
    log_softmax(logits, 1)
        .gather(1, actions.reshape([b, 1]))
        .reshape([b])
}

/// Sums over a batch of self-imitation rows ([`crate::algo::sil`]).
#[derive(Debug, Clone)]
pub struct SilSums {
    /// `Σ −log π(a) · w · (R − V)₊`, the last two factors held fixed.
    pub policy: Tensor<1>,
    /// `Σ ½ w · (R − V)₊²`.
    pub value: Tensor<1>,
    /// Rows with `R > V` (detached).
    pub positive: Tensor<1>,
    /// Each row's `(R − V)₊`, `[B]` (detached): the priorities of prioritised draws.
    pub gap: Tensor<1>,
}

/// Self-imitation sums for logits `[B, A]`, values `[B]`, actions `[B]`, the returns the
/// rows led to `[B]` (no gradient) and optional importance weights `w` `[B]` (none: 1): only
/// rows whose return beats their value count.
pub fn sil_sums(
    logits: Tensor<2>,
    values: Tensor<1>,
    actions: Tensor<1, Int>,
    returns: Tensor<1>,
    weights: Option<Tensor<1>>,
) -> SilSums {
    let gap = (returns - values).clamp_min(0.0);
    let detached = gap.clone().detach();
    let (weight, square) = match weights {
        Some(w) => (detached.clone() * w.clone(), gap.square() * w),
        None => (detached.clone(), gap.square()),
    };
    let policy = total_sum(log_prob(logits, actions) * weight).neg();
    let value = total_sum(square).mul_scalar(0.5);
    let positive = total_sum(detached.clone().greater_elem(0.0).float());
    SilSums {
        policy,
        value,
        positive,
        gap: detached,
    }
}
