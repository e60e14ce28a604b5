//! The "universe head": 4 × [Conv2d(C, 3×3, stride 2, pad 1) → ELU] on `[B, 4, 42, 42]`,
//! flattened to `[B, 9 C]` (C = 32: 288 features). Shapes: 42 → 21 → 11 → 6 → 3.

use burn::module::Module;
use burn::nn::conv::Conv2d;
use burn::tensor::Tensor;

use super::fastconv::is_flex;
use super::fastenc::encoder4;
use super::init::Init;
use super::{ModelConfig, elu};
use crate::env::STACK;

/// How the encoder computes its convolutions (the same weights and the same function).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvPath {
    /// [`super::fastconv`] on Flex devices, burn's `conv2d` elsewhere (the default).
    Auto,
    /// burn's `conv2d` + ELU on every backend (the reference the fast path is tested against).
    Burn,
}

/// The convolutional encoder shared in design (not in weights) by the policy and the ICM.
#[derive(Module, Debug)]
pub struct Encoder {
    /// The four convolutions, input first.
    pub convs: Vec<Conv2d>,
}

impl Encoder {
    /// A freshly initialised encoder.
    pub fn new(cfg: &ModelConfig, init: &mut Init) -> Encoder {
        Self::with_input(cfg, STACK, init)
    }

    /// A freshly initialised encoder of `[B, cin, 42, 42]` inputs (RND reads one frame).
    pub fn with_input(cfg: &ModelConfig, cin: usize, init: &mut Init) -> Encoder {
        let c = cfg.channels;
        let convs = (0..4)
            .map(|i| init.conv3x3s2(if i == 0 { cin } else { c }, c))
            .collect();
        Encoder { convs }
    }

    /// `[B, 4, 42, 42]` → `[B, 9 C]`. With `chunk > 0` the batch goes through the convolutions
    /// `chunk` frames at a time (bounds the size of one allocation, e.g. for lavapipe's 128 MiB
    /// cap); the result is the same.
    pub fn forward(&self, x: Tensor<4>, chunk: usize) -> Tensor<2> {
        self.forward_with(x, chunk, ConvPath::Auto)
    }

    /// [`Encoder::forward`] through a chosen [`ConvPath`].
    pub fn forward_with(&self, x: Tensor<4>, chunk: usize, path: ConvPath) -> Tensor<2> {
        let b = x.dims()[0];
        if chunk == 0 || b <= chunk {
            return self.forward_all(x, path);
        }
        let parts: Vec<Tensor<2>> = (0..b)
            .step_by(chunk)
            .map(|s| self.forward_all(x.clone().narrow(0, s, chunk.min(b - s)), path))
            .collect();
        Tensor::cat(parts, 0)
    }

    fn forward_all(&self, x: Tensor<4>, path: ConvPath) -> Tensor<2> {
        if path == ConvPath::Auto && is_flex(&x.device()) {
            return self.forward_fast(x);
        }
        let mut h = x;
        for conv in &self.convs {
            h = elu(conv.forward(h));
        }
        let [b, c, hh, ww] = h.dims();
        h.reshape([b, c * hh * ww])
    }

    /// NHWC through the fused CPU layers; features flattened in the same `(c, y, x)` order as
    /// the burn path.
    fn forward_fast(&self, x: Tensor<4>) -> Tensor<2> {
        let h = x.permute([0, 2, 3, 1]);
        let bias = |conv: &Conv2d, h: &Tensor<4>| match &conv.bias {
            Some(b) => b.val(),
            None => Tensor::zeros([conv.weight.dims()[0]], &h.device()),
        };
        // All four layers depth-first in one operation (super::fastenc).
        assert_eq!(self.convs.len(), 4, "the encoder has four convolutions");
        let w = std::array::from_fn(|l| self.convs[l].weight.val());
        let b = std::array::from_fn(|l| bias(&self.convs[l], &h));
        encoder4(h, w, b)
    }
}
