//! A2C and ICM loss terms, each as a *sum* over the rows it is given (so that an update split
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
