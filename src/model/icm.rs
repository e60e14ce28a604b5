//! The Intrinsic Curiosity Module and the ICM-pixels baseline.
//!
//! ICM: its own [`Encoder`] → φ; inverse model `[φ_t, φ_t+1] → 256 ReLU → A logits`; forward
//! model `[φ_t, onehot(a_t)] → 256 ReLU → 288`. ICM-pixels: no inverse model; the forward model
//! maps `[φ_t, onehot(a_t)] → 288 ReLU`, reshapes to `[C, 3, 3]` and decodes through four
//! stride-2 transposed convolutions (3 → 6 → 11 → 21 → 42, ELU between them) to the next
//! observation `[4, 42, 42]`.

use burn::module::Module;
use burn::nn::Linear;
use burn::nn::conv::ConvTranspose2d;
use burn::tensor::activation::relu;
use burn::tensor::{Int, Tensor};

use super::encoder::Encoder;
use super::init::Init;
use super::{ModelConfig, elu};

/// `[B]` action indices → `[B, A]` one-hot floats.
pub fn one_hot(actions: Tensor<1, Int>, num_actions: usize) -> Tensor<2> {
    actions.one_hot::<2>(num_actions).float()
}

/// The ICM (features variant, the paper's).
#[derive(Module, Debug)]
pub struct Icm {
    /// φ: observation encoder (its own weights, not the policy's).
    pub encoder: Encoder,
    /// Inverse model hidden layer `[2F → H]`.
    pub inv_hidden: Linear,
    /// Inverse model output `[H → A]`.
    pub inv_out: Linear,
    /// Forward model hidden layer `[F + A → H]`.
    pub fwd_hidden: Linear,
    /// Forward model output `[H → F]`.
    pub fwd_out: Linear,
}

impl Icm {
    /// A freshly initialised ICM.
    pub fn new(cfg: &ModelConfig, num_actions: usize, init: &mut Init) -> Icm {
        let f = cfg.features();
        let h = cfg.icm_hidden;
        Icm {
            encoder: Encoder::new(cfg, init),
            inv_hidden: init.linear(2 * f, h, 0.01),
            inv_out: init.linear(h, num_actions, 0.01),
            fwd_hidden: init.linear(f + num_actions, h, 0.01),
            fwd_out: init.linear(h, f, 0.01),
        }
    }

    /// Inverse model: `φ_t, φ_t+1` (`[B, F]` each) → action logits `[B, A]`.
    pub fn inverse(&self, phi: Tensor<2>, phi_next: Tensor<2>) -> Tensor<2> {
        let x = Tensor::cat(vec![phi, phi_next], 1);
        self.inv_out.forward(relu(self.inv_hidden.forward(x)))
    }

    /// Forward model: `φ_t` `[B, F]` and one-hot actions `[B, A]` → predicted `φ_t+1` `[B, F]`.
    pub fn forward_model(&self, phi: Tensor<2>, action: Tensor<2>) -> Tensor<2> {
        let x = Tensor::cat(vec![phi, action], 1);
        self.fwd_out.forward(relu(self.fwd_hidden.forward(x)))
    }
}

/// The ICM-pixels baseline: predicts the next frame from φ(s_t) and a_t.
#[derive(Module, Debug)]
pub struct PixelIcm {
    /// φ: observation encoder.
    pub encoder: Encoder,
    /// `[F + A → F]`, ReLU.
    pub fwd_hidden: Linear,
    /// Transposed convolutions, input first (C→C, C→C, C→C, C→4).
    pub deconvs: Vec<ConvTranspose2d>,
}

impl PixelIcm {
    /// A freshly initialised ICM-pixels model.
    pub fn new(cfg: &ModelConfig, num_actions: usize, init: &mut Init) -> PixelIcm {
        let f = cfg.features();
        let c = cfg.channels;
        PixelIcm {
            encoder: Encoder::new(cfg, init),
            fwd_hidden: init.linear(f + num_actions, f, 0.01),
            deconvs: vec![
                init.deconv3x3s2(c, c, 1),
                init.deconv3x3s2(c, c, 0),
                init.deconv3x3s2(c, c, 0),
                init.deconv3x3s2(c, crate::env::STACK, 1),
            ],
        }
    }

    /// `φ_t` `[B, F]`, one-hot actions `[B, A]` → predicted next observation `[B, 4, 42, 42]`.
    pub fn predict(&self, phi: Tensor<2>, action: Tensor<2>) -> Tensor<4> {
        let b = phi.dims()[0];
        let f = phi.dims()[1];
        let x = relu(self.fwd_hidden.forward(Tensor::cat(vec![phi, action], 1)));
        let mut h = x.reshape([b, f / 9, 3, 3]);
        let last = self.deconvs.len() - 1;
        for (i, d) in self.deconvs.iter().enumerate() {
            h = d.forward(h);
            if i < last {
                h = elu(h);
            }
        }
        h
    }
}
