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
//! As in the RND paper, both networks see only the newest frame of the observation, whitened
//! per pixel by running statistics of the frames seen so far and clipped to `[-5, 5]`
//! (`(x − μ) / σ`). The statistics are part of the module, so checkpoints carry them; they
//! take no gradient. Left out: initialising them from random-policy steps before training
//! (the first rollout sets them), and training the predictor on a random subset of the
//! transitions.

use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::tensor::Tensor;
use burn::tensor::activation::relu;

use crate::env::{FRAME, STACK};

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
    /// Running per-pixel mean of the newest frame `[42 · 42]` (no gradient).
    pub obs_mean: Param<Tensor<1>>,
    /// Running per-pixel variance `[42 · 42]` (no gradient).
    pub obs_var: Param<Tensor<1>>,
    /// Frames the statistics summarise, `[1]` (no gradient).
    pub obs_count: Param<Tensor<1>>,
}

/// Whitened inputs are clipped to `±OBS_CLIP` (RND's 5).
pub const OBS_CLIP: f32 = 5.0;

impl Rnd {
    /// A freshly initialised target and predictor (the target's output columns have unit norm,
    /// so its features are of the order of the encoder's; the predictor starts near zero).
    pub fn new(cfg: &ModelConfig, init: &mut Init) -> Rnd {
        let f = cfg.features();
        let h = cfg.icm_hidden;
        Rnd {
            target_encoder: Encoder::with_input(cfg, 1, init),
            target_out: init.linear(f, h, 1.0),
            encoder: Encoder::with_input(cfg, 1, init),
            hidden: init.linear(f, h, 1.0),
            out: init.linear(h, h, 0.01),
            obs_mean: init.zeros([FRAME * FRAME]),
            obs_var: init.param(vec![1.0; FRAME * FRAME], [FRAME * FRAME]),
            obs_count: init.zeros([1]),
        }
    }

    /// The networks' input: the newest frame of `[B, 4, 42, 42]` observations, whitened by the
    /// running statistics and clipped, `[B, 1, 42, 42]`, without autodiff.
    pub fn input(&self, frames: Tensor<4>) -> Tensor<4> {
        let b = frames.dims()[0];
        let px = FRAME * FRAME;
        let mean = self
            .obs_mean
            .val()
            .detach()
            .without_autodiff()
            .reshape([1, px]);
        let std = self
            .obs_var
            .val()
            .detach()
            .without_autodiff()
            .clamp_min(1e-8)
            .sqrt()
            .reshape([1, px]);
        let x = frames
            .without_autodiff()
            .narrow(1, STACK - 1, 1)
            .reshape([b, px]);
        ((x - mean) / std)
            .clamp(-OBS_CLIP, OBS_CLIP)
            .reshape([b, 1, FRAME, FRAME])
    }

    /// Fold newest frames `x` (`[M, 42 · 42]`, see [`crate::model::obs::unpack_newest`]) into
    /// the running statistics (Chan et al.'s parallel update of the mean and the population
    /// variance).
    pub fn observe(self, x: Tensor<2>) -> Rnd {
        let m = x.dims()[0];
        if m == 0 {
            return self;
        }
        let px = FRAME * FRAME;
        let dev = self.obs_mean.val().device();
        let x = x.without_autodiff();
        let bmean = x.clone().mean_dim(0).reshape([px]);
        let bvar = (x - bmean.clone().reshape([1, px]))
            .square()
            .mean_dim(0)
            .reshape([px]);
        let plain = |p: &Param<Tensor<1>>| p.val().detach().without_autodiff();
        let (mean, var, count) = (
            plain(&self.obs_mean),
            plain(&self.obs_var),
            plain(&self.obs_count),
        );
        let nb = m as f32;
        let tot = count.clone().add_scalar(nb);
        let wb = tot.clone().recip().mul_scalar(nb);
        let delta = bmean - mean.clone();
        let new_mean = mean + delta.clone() * wb.clone();
        // M2 = var_a n_a + var_b n_b + δ² n_a n_b / n, divided by n.
        let wa = count.clone() / tot.clone();
        let new_var = var * wa.clone() + bvar * wb.clone() + delta.square() * wa * wb;
        let param = |t: Tensor<1>| Param::from_tensor(t.to_device(&dev));
        Rnd {
            obs_mean: param(new_mean),
            obs_var: param(new_var),
            obs_count: param(tot),
            ..self
        }
    }

    /// Parameters of the predictor (the trained part; the target's are fixed).
    pub fn predictor_params(&self) -> usize {
        self.encoder.num_params() + self.hidden.num_params() + self.out.num_params()
    }

    /// Target features of [`Rnd::input`]s `[B, 1, 42, 42]` → `[B, H]`, without autodiff (a
    /// constant for the loss).
    pub fn target(&self, x: Tensor<4>, chunk: usize) -> Tensor<2> {
        let enc = self.target_encoder.valid();
        let out = self.target_out.valid();
        out.forward(enc.forward(x.without_autodiff(), chunk))
    }

    /// Predicted features of [`Rnd::input`]s `[B, 1, 42, 42]` → `[B, H]`, with the predictor's
    /// graph.
    pub fn predict(&self, x: Tensor<4>, chunk: usize) -> Tensor<2> {
        let phi = self.encoder.forward(x, chunk);
        self.out.forward(relu(self.hidden.forward(phi)))
    }
}
