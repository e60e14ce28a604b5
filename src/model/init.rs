//! Initialisers of the reference code (universe-starter-agent / noreward-rl), drawn on the host
//! from an explicit seed so that a learner built with the same seed has the same weights on
//! every backend (Flex and wgpu can then be compared output for output).
//!
//! - Convolutions: uniform in `±sqrt(6 / (fan_in + fan_out))` with
//!   `fan_in = in * kh * kw`, `fan_out = out * kh * kw`; biases 0.
//! - Linear layers: "normalized columns": Gaussian entries, each output column rescaled to the
//!   Euclidean norm `std` (0.01 for hidden layers and logits, 1.0 for the value head); biases 0.
//! - LSTM: Glorot-uniform over the stacked `[input + hidden, 4 * hidden]` matrix (TensorFlow's
//!   default for `BasicLSTMCell`), biases 0 except the forget gate's input bias, 1.0 (the cell's
//!   `forget_bias`).

use burn::module::Param;
use burn::nn::conv::{Conv2d, ConvTranspose2d};
use burn::nn::{Linear, PaddingConfig2d};
use burn::tensor::{Device, Tensor, TensorData};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// A deterministic source of initial weights.
pub struct Init {
    rng: StdRng,
    device: Device,
}

impl Init {
    /// Weights for one network, from `seed` and a per-network `salt`, placed on `device`
    /// (an autodiff device for trainable networks).
    pub fn new(seed: u64, salt: u64, device: &Device) -> Init {
        let mixed = seed
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(salt.wrapping_mul(0xD1B5_4A32_D192_ED03));
        Init {
            rng: StdRng::seed_from_u64(mixed),
            device: device.clone(),
        }
    }

    /// The device the parameters are created on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    fn uniform(&mut self, n: usize, bound: f32) -> Vec<f32> {
        (0..n)
            .map(|_| (self.rng.random::<f32>() * 2.0 - 1.0) * bound)
            .collect()
    }

    fn gaussian(&mut self, n: usize) -> Vec<f32> {
        // Box-Muller on (0, 1] × [0, 1).
        let mut out = Vec::with_capacity(n + 1);
        while out.len() < n {
            let u1: f64 = 1.0 - self.rng.random::<f64>();
            let u2: f64 = self.rng.random::<f64>();
            let r = (-2.0 * u1.ln()).sqrt();
            let t = std::f64::consts::TAU * u2;
            out.push((r * t.cos()) as f32);
            out.push((r * t.sin()) as f32);
        }
        out.truncate(n);
        out
    }

    /// A trainable parameter holding `data` with `shape`.
    pub fn param<const D: usize>(&self, data: Vec<f32>, shape: [usize; D]) -> Param<Tensor<D>> {
        let t = Tensor::<D>::from_data(TensorData::new(data, shape), &self.device);
        Param::from_tensor(t.require_grad())
    }

    /// A zero-filled trainable parameter.
    pub fn zeros<const D: usize>(&self, shape: [usize; D]) -> Param<Tensor<D>> {
        let n = shape.iter().product();
        self.param(vec![0.0; n], shape)
    }

    /// A 3×3, stride-2, padding-1 convolution `cin → cout` with a bias.
    pub fn conv3x3s2(&mut self, cin: usize, cout: usize) -> Conv2d {
        let fan_in = (cin * 9) as f32;
        let fan_out = (cout * 9) as f32;
        let bound = (6.0 / (fan_in + fan_out)).sqrt();
        let w = self.uniform(cout * cin * 9, bound);
        Conv2d {
            weight: self.param(w, [cout, cin, 3, 3]),
            bias: Some(self.zeros([cout])),
            stride: [2, 2],
            kernel_size: [3, 3],
            dilation: [1, 1],
            groups: 1,
            padding: PaddingConfig2d::Explicit(1, 1, 1, 1),
        }
    }

    /// A 3×3, stride-2, padding-1 transposed convolution `cin → cout` (no bias, as in the
    /// reference decoder) whose output is `2 * in - 1 + padding_out`.
    pub fn deconv3x3s2(&mut self, cin: usize, cout: usize, padding_out: usize) -> ConvTranspose2d {
        let fan_in = (cin * 9) as f32;
        let fan_out = (cout * 9) as f32;
        let bound = (6.0 / (fan_in + fan_out)).sqrt();
        let w = self.uniform(cin * cout * 9, bound);
        ConvTranspose2d {
            weight: self.param(w, [cin, cout, 3, 3]),
            bias: None,
            stride: [2, 2],
            kernel_size: [3, 3],
            dilation: [1, 1],
            groups: 1,
            padding: [1, 1],
            padding_out: [padding_out, padding_out],
            channels: [cin, cout],
        }
    }

    /// A linear layer `din → dout` with normalized-column weights of norm `std` and zero bias.
    pub fn linear(&mut self, din: usize, dout: usize, std: f32) -> Linear {
        let mut w = self.gaussian(din * dout);
        for col in 0..dout {
            let norm: f64 = (0..din)
                .map(|r| (w[r * dout + col] as f64).powi(2))
                .sum::<f64>()
                .sqrt();
            let scale = if norm > 0.0 { std as f64 / norm } else { 0.0 };
            for r in 0..din {
                w[r * dout + col] = (w[r * dout + col] as f64 * scale) as f32;
            }
        }
        Linear {
            weight: self.param(w, [din, dout]),
            bias: Some(self.zeros([dout])),
        }
    }

    /// The two linear maps of an LSTM (`input: din → 4h`, `hidden: h → 4h`, gates in the order
    /// input, forget, cell, output), Glorot-uniform over the stacked matrix, forget bias 1.
    pub fn lstm(&mut self, din: usize, hidden: usize) -> (Linear, Linear) {
        let bound = (6.0 / ((din + hidden) as f32 + (4 * hidden) as f32)).sqrt();
        let wi = self.uniform(din * 4 * hidden, bound);
        let wh = self.uniform(hidden * 4 * hidden, bound);
        let mut bi = vec![0.0; 4 * hidden];
        for b in &mut bi[hidden..2 * hidden] {
            *b = 1.0;
        }
        (
            Linear {
                weight: self.param(wi, [din, 4 * hidden]),
                bias: Some(self.param(bi, [4 * hidden])),
            },
            Linear {
                weight: self.param(wh, [hidden, 4 * hidden]),
                bias: Some(self.zeros([4 * hidden])),
            },
        )
    }
}
