//! The actor-critic: encoder → LSTM (or Linear + ELU) → value (1) and logits (A).
//!
//! The LSTM follows PyTorch's `nn.LSTM` layout (gates input, forget, cell, output; an input
//! and a hidden bias), which is what reference.md's parameter counts are for. Its state is
//! zeroed where an episode starts ([`PolicyState::reset_where`]).

use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::activation::{sigmoid, tanh};
use burn::tensor::{Device, Tensor};

use super::encoder::Encoder;
use super::fastconv::is_flex;
use super::fastlstm::lstm_sequence;
use super::init::Init;
use super::{ModelConfig, elu};

/// Which policy network.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum PolicyKind {
    /// Encoder → LSTM 256 → heads (the paper's).
    Lstm,
    /// Encoder → Linear 256 + ELU → heads.
    Ff,
}

impl std::fmt::Display for PolicyKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PolicyKind::Lstm => "lstm",
            PolicyKind::Ff => "ff",
        })
    }
}

/// An LSTM cell: `gates = x W_i + b_i + h W_h + b_h`, split into input, forget, cell, output.
#[derive(Module, Debug)]
pub struct Lstm {
    /// `x → 4h` (weights `[din, 4h]`).
    pub input: Linear,
    /// `h → 4h` (weights `[h, 4h]`).
    pub hidden: Linear,
}

impl Lstm {
    /// One step from input projections `xw = x W_i + b_i` (`[N, 4h]`) and the state.
    pub fn step(&self, xw: Tensor<2>, h: Tensor<2>, c: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let gates = xw + self.hidden.forward(h);
        let mut g = gates.chunk(4, 1).into_iter();
        let (i, f, gc, o) = (
            g.next().expect("4 gates"),
            g.next().expect("4 gates"),
            g.next().expect("4 gates"),
            g.next().expect("4 gates"),
        );
        let c = sigmoid(f) * c + sigmoid(i) * tanh(gc);
        let h = sigmoid(o) * tanh(c.clone());
        (h, c)
    }
}

/// The recurrent state of a batch of policies: LSTM `(h, c)`, each `[N, hidden]`; empty for the
/// feed-forward policy.
#[derive(Debug, Clone)]
pub struct PolicyState {
    /// `(h, c)` for the LSTM policy, `None` for the feed-forward one.
    pub lstm: Option<(Tensor<2>, Tensor<2>)>,
}

impl PolicyState {
    /// The state at the start of every episode (zeros).
    pub fn zeros(kind: PolicyKind, cfg: &ModelConfig, n: usize, device: &Device) -> PolicyState {
        PolicyState {
            lstm: match kind {
                PolicyKind::Lstm => Some((
                    Tensor::zeros([n, cfg.lstm_hidden], device),
                    Tensor::zeros([n, cfg.lstm_hidden], device),
                )),
                PolicyKind::Ff => None,
            },
        }
    }

    /// Zero the rows where `starts` (`[N]`, 1.0 where an episode starts, else 0.0) is set.
    pub fn reset_where(self, starts: Tensor<1>) -> PolicyState {
        PolicyState {
            lstm: self.lstm.map(|(h, c)| {
                let keep = starts.neg().add_scalar(1.0).unsqueeze_dim(1);
                (h * keep.clone(), c * keep)
            }),
        }
    }

    /// Number of rows (envs); 0 for the feed-forward state.
    pub fn rows(&self) -> usize {
        self.lstm.as_ref().map_or(0, |(h, _)| h.dims()[0])
    }

    /// The same state without autodiff tracking.
    pub fn detach(self) -> PolicyState {
        PolicyState {
            lstm: self
                .lstm
                .map(|(h, c)| (h.detach().without_autodiff(), c.detach().without_autodiff())),
        }
    }
}

/// The actor-critic network.
#[derive(Module, Debug)]
pub struct ActorCritic {
    /// Observation encoder.
    pub encoder: Encoder,
    /// The LSTM (recurrent policy).
    pub lstm: Option<Lstm>,
    /// The hidden layer (feed-forward policy).
    pub fc: Option<Linear>,
    /// Value head (`hidden → 1`).
    pub value: Linear,
    /// Policy logits (`hidden → A`).
    pub logits: Linear,
    /// Value head of the non-episodic intrinsic return (`hidden → 1`), when the learner keeps
    /// two returns (`int_episodic = false`).
    pub value_int: Option<Linear>,
}

/// Outputs of the policy for a batch of observations.
#[derive(Debug, Clone)]
pub struct PolicyOut {
    /// `[B, A]` unnormalised log-probabilities.
    pub logits: Tensor<2>,
    /// `[B]` state values (of the extrinsic return, when there are two heads).
    pub value: Tensor<1>,
    /// `[B]` values of the intrinsic return (two-head policies only).
    pub value_int: Option<Tensor<1>>,
}

impl ActorCritic {
    /// A freshly initialised network for `num_actions` actions, with a second value head when
    /// `two_values` (drawn after every other weight, so the rest match a one-head network).
    pub fn new(
        kind: PolicyKind,
        cfg: &ModelConfig,
        num_actions: usize,
        two_values: bool,
        init: &mut Init,
    ) -> Self {
        let encoder = Encoder::new(cfg, init);
        let f = cfg.features();
        let (lstm, fc, hidden) = match kind {
            PolicyKind::Lstm => {
                let (input, hidden) = init.lstm(f, cfg.lstm_hidden);
                (Some(Lstm { input, hidden }), None, cfg.lstm_hidden)
            }
            PolicyKind::Ff => (
                None,
                Some(init.linear(f, cfg.ff_hidden, 0.01)),
                cfg.ff_hidden,
            ),
        };
        let value = init.linear(hidden, 1, 1.0);
        let logits = init.linear(hidden, num_actions, 0.01);
        let value_int = two_values.then(|| init.linear(hidden, 1, 1.0));
        ActorCritic {
            encoder,
            lstm,
            fc,
            value,
            logits,
            value_int,
        }
    }

    fn heads(&self, h: Tensor<2>) -> PolicyOut {
        let b = h.dims()[0];
        PolicyOut {
            logits: self.logits.forward(h.clone()),
            value_int: self
                .value_int
                .as_ref()
                .map(|v| v.forward(h.clone()).reshape([b])),
            value: self.value.forward(h).reshape([b]),
        }
    }

    /// One step for `N` envs: observations `[N, 4, 42, 42]` and the state (already reset where
    /// episodes start) → outputs and the next state.
    pub fn step(
        &self,
        obs: Tensor<4>,
        state: PolicyState,
        chunk: usize,
    ) -> (PolicyOut, PolicyState) {
        let feats = self.encoder.forward(obs, chunk);
        match (&self.lstm, &self.fc) {
            (Some(lstm), _) => {
                let (h, c) = state.lstm.expect("the LSTM policy needs an LSTM state");
                let xw = lstm.input.forward(feats);
                let (h, c) = lstm.step(xw, h, c);
                (self.heads(h.clone()), PolicyState { lstm: Some((h, c)) })
            }
            (None, Some(fc)) => (self.heads(elu(fc.forward(feats))), state),
            (None, None) => unreachable!("an actor-critic has an LSTM or a hidden layer"),
        }
    }

    /// A whole rollout: observations `[S * N, 4, 42, 42]` (time-major: rows `t * N .. (t+1) * N`
    /// are step `t`), the state before step 0, and `starts` `[S, N]` (1.0 where the LSTM state
    /// is zeroed before step `t`). The frames are encoded in one batch and the LSTM input
    /// projection is one matrix product; only `h W_h` runs step by step (on Flex, inside
    /// [`super::fastlstm`]'s fused recurrence).
    /// Returns outputs for all `S * N` rows and the state after the last step.
    pub fn sequence(
        &self,
        obs: Tensor<4>,
        state: PolicyState,
        starts: Tensor<2>,
        chunk: usize,
    ) -> (PolicyOut, PolicyState) {
        let [s, n] = starts.dims();
        let feats = self.encoder.forward(obs, chunk);
        match (&self.lstm, &self.fc) {
            (Some(lstm), _) => {
                let (mut h, mut c) = state.lstm.expect("the LSTM policy needs an LSTM state");
                let xw = lstm.input.forward(feats);
                let four_h = xw.dims()[1];
                let xw = xw.reshape([s, n, four_h]);
                let keep = starts.neg().add_scalar(1.0);
                if let (true, Some(bh)) = (is_flex(&xw.device()), &lstm.hidden.bias) {
                    let hd = four_h / 4;
                    let out = lstm_sequence(xw, lstm.hidden.weight.val(), bh.val(), keep, h, c);
                    let hidden = out.clone().narrow(0, 0, s).reshape([s * n, hd]);
                    let h = out.clone().narrow(0, s - 1, 1).reshape([n, hd]);
                    let c = out.narrow(0, s, 1).reshape([n, hd]);
                    return (self.heads(hidden), PolicyState { lstm: Some((h, c)) });
                }
                let mut hs = Vec::with_capacity(s);
                for t in 0..s {
                    let k = keep.clone().narrow(0, t, 1).reshape([n, 1]);
                    h = h * k.clone();
                    c = c * k;
                    let x_t = xw.clone().narrow(0, t, 1).reshape([n, four_h]);
                    (h, c) = lstm.step(x_t, h, c);
                    hs.push(h.clone());
                }
                let hidden = Tensor::cat(hs, 0);
                (self.heads(hidden), PolicyState { lstm: Some((h, c)) })
            }
            (None, Some(fc)) => (self.heads(elu(fc.forward(feats))), state),
            (None, None) => unreachable!("an actor-critic has an LSTM or a hidden layer"),
        }
    }
}
