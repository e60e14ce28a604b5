//! Random Network Distillation (Burda et al. 2018), the state-novelty comparison arm of the ICM.
//!
//! A fixed, randomly initialised target network `f` (an [`Encoder`] and one linear layer) maps an
//! observation to `H` features; a predictor `f̂` (its own encoder, a ReLU layer and a linear
//! layer) is trained to match them. The intrinsic reward of a transition is the predictor's error
//! on the observation it leads to, `η · ½ Σ_features (f̂(s_t+1) − f(s_t+1))²`: high for views the
//! predictor has rarely been trained on, falling as they are revisited. Unlike the ICM's forward
//! error it does not depend on the action, so a view that is reached often (turning in place in
//! one room) stops paying whichever action reaches it.
//!
//! Left out against the RND paper: the per-pixel observation normalisation of the target's and
//! predictor's inputs (the frames go in as `[0, 1]` floats, as for the ICM), and training the
//! predictor on a random subset of the transitions.

use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::Tensor;
use burn::tensor::activation::relu;

use super::ModelConfig;
use super::encoder::Encoder;
use super::init::Init;

/// The RND target and predictor. Only the predictor gets gradients: the target's output is
/// computed from a copy without autodiff, so no optimiser step ever moves it.
#[derive(Module, Debug)]
pub struct Rnd {
    /// The target's encoder (fixed).
    pub target_encoder: Encoder,
    /// The target's output layer `[F → H]` (fixed).
    pub target_out: Linear,
    /// The predictor's encoder.
    pub encoder: Encoder,
    /// The predictor's hidden layer `[F → H]`, ReLU.
    pub hidden: Linear,
    /// The predictor's output layer `[H → H]`.
    pub out: Linear,
}

impl Rnd {
    /// A freshly initialised target and predictor (the target's output columns have unit norm,
    /// so its features are of the order of the encoder's; the predictor starts near zero).
    pub fn new(cfg: &ModelConfig, init: &mut Init) -> Rnd {
        let f = cfg.features();
        let h = cfg.icm_hidden;
        Rnd {
            target_encoder: Encoder::new(cfg, init),
            target_out: init.linear(f, h, 1.0),
            encoder: Encoder::new(cfg, init),
            hidden: init.linear(f, h, 1.0),
            out: init.linear(h, h, 0.01),
        }
    }

    /// Parameters of the predictor (the trained part; the target's are fixed).
    pub fn predictor_params(&self) -> usize {
        self.encoder.num_params() + self.hidden.num_params() + self.out.num_params()
    }

    /// Target features `[B, 4, 42, 42]` → `[B, H]`, without autodiff (a constant for the loss).
    pub fn target(&self, x: Tensor<4>, chunk: usize) -> Tensor<2> {
        let enc = self.target_encoder.valid();
        let out = self.target_out.valid();
        out.forward(enc.forward(x.without_autodiff(), chunk))
    }

    /// Predicted features `[B, 4, 42, 42]` → `[B, H]`, with the predictor's graph.
    pub fn predict(&self, x: Tensor<4>, chunk: usize) -> Tensor<2> {
        let phi = self.encoder.forward(x, chunk);
        self.out.forward(relu(self.hidden.forward(phi)))
    }
}
