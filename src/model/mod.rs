//! The networks of the ICM paper, in burn (no backend type parameter: the backend is the
//! [`Device`](burn::tensor::Device) the parameters live on).
//!
//! - [`encoder`]: 4 × [Conv2d 32, 3×3, stride 2, pad 1 → ELU] on `[B, 4, 42, 42]` → `[B, 288]`.
//! - [`policy`]: the actor-critic (encoder → LSTM 256 or Linear 256 + ELU → value, logits).
//! - [`icm`]: the Intrinsic Curiosity Module (own encoder, inverse and forward models) and the
//!   ICM-pixels baseline (forward model through transposed convolutions to the next frame).
//! - [`rnd`]: Random Network Distillation (fixed random target, trained predictor), the
//!   state-novelty comparison arm.
//! - [`obs`]: packed `u8` observations (4 pixels per 32-bit word) → floats in `[0, 1]`.
//! - [`init`]: the reference code's initialisers, drawn on the host from an explicit seed so
//!   that every backend starts from the same weights.

use burn::tensor::Tensor;

pub mod encoder;
pub mod fastconv;
pub mod fastenc;
pub mod fastlstm;
#[cfg(target_arch = "x86_64")]
pub mod gemm512;
pub mod icm;
pub mod init;
pub mod obs;
pub mod params;
pub mod policy;
pub mod rnd;

/// Layer sizes. The defaults are the paper's; tests shrink them (a finite-difference gradient
/// check needs a tiny network). The input is always `[4, 42, 42]` and the encoder always has
/// four stride-2 convolutions (42 → 21 → 11 → 6 → 3), so its output is `channels * 9`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    /// Output channels of every encoder convolution (default 32, giving 288 features).
    pub channels: usize,
    /// LSTM state size of the recurrent policy (default 256).
    pub lstm_hidden: usize,
    /// Hidden layer of the feed-forward policy (default 256).
    pub ff_hidden: usize,
    /// Hidden layer of the ICM inverse and forward models (default 256).
    pub icm_hidden: usize,
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            channels: 32,
            lstm_hidden: 256,
            ff_hidden: 256,
            icm_hidden: 256,
        }
    }
}

impl ModelConfig {
    /// Features out of the encoder (`channels * 3 * 3`; 288 by default).
    pub fn features(&self) -> usize {
        self.channels * 9
    }
}

/// ELU with α = 1: `x` for `x > 0`, `exp(x) - 1` otherwise, written as
/// `max(x, 0) + exp(min(x, 0)) - 1` so that its backward pass is two masks and one product.
pub fn elu<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    let pos = x.clone().clamp_min(0.0);
    let neg = x.clamp_max(0.0).exp().sub_scalar(1.0);
    pos + neg
}

/// The sum of all elements of `x` as a `[1]` tensor, computed as two `sum_dim`s over a 2-D
/// view. burn-wgpu on lavapipe returns wrong values for a whole-tensor `sum()` of a 1-D tensor
/// with 262,144 or more elements (see `tests/suite/learner_wgpu.rs`); this form avoids it.
pub fn total_sum<const D: usize>(x: Tensor<D>) -> Tensor<1> {
    let n = x.shape().num_elements();
    // Rows of at most 4096 elements: the smallest divisor of n that is >= n / 4096.
    let cols = largest_divisor_at_most(n, 4096);
    x.reshape([n / cols, cols])
        .sum_dim(1)
        .sum_dim(0)
        .reshape([1])
}

fn largest_divisor_at_most(n: usize, cap: usize) -> usize {
    if n <= cap {
        return n.max(1);
    }
    (1..=cap).rev().find(|d| n % d == 0).unwrap_or(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn divisor_helper() {
        assert_eq!(largest_divisor_at_most(10, 4096), 10);
        assert_eq!(largest_divisor_at_most(294_912, 4096), 4096);
        assert_eq!(largest_divisor_at_most(8191 * 2, 4096), 2);
        assert_eq!(largest_divisor_at_most(0, 4096), 1);
    }
}
