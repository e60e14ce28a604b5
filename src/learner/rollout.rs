//! One synchronous rollout ([`Rollout`]) and its step-by-step builder ([`RolloutBuilder`]).

use burn::tensor::{Int, Tensor};

use crate::error::{Error, Result};
use crate::model::policy::PolicyState;

/// One synchronous rollout of `T` steps of `N` envs, on the learner's device.
#[derive(Debug, Clone)]
pub struct Rollout {
    /// `[T + 1, N, 1764]` packed observations (row `T`: the observation after the last step).
    pub obs: Tensor<3, Int>,
    /// `[T, N]` actions taken.
    pub actions: Tensor<2, Int>,
    /// `[T, N]` extrinsic rewards.
    pub rewards: Tensor<2>,
    /// `[T, N]` nonzero where the episode ended in a terminal state at this step.
    pub terminated: Tensor<2, Int>,
    /// `[T, N]` nonzero where the episode hit its time limit at this step.
    pub truncated: Tensor<2, Int>,
    /// The policy state given to [`Learner::act`] at step 0 (already reset where episodes
    /// started).
    pub initial_state: PolicyState,
    /// `[T, N]` value of the final observation where `truncated` is set (only read with
    /// `bootstrap_truncated`).
    pub final_values: Option<Tensor<2>>,
}

/// Collects a [`Rollout`] step by step (the loop's side).
#[derive(Debug, Default)]
pub struct RolloutBuilder {
    obs: Vec<Tensor<2, Int>>,
    actions: Vec<Tensor<1, Int>>,
    rewards: Vec<Tensor<1>>,
    terminated: Vec<Tensor<1, Int>>,
    truncated: Vec<Tensor<1, Int>>,
    final_values: Vec<Tensor<1>>,
    initial_state: Option<PolicyState>,
}

impl RolloutBuilder {
    /// An empty rollout starting from `state` (the state passed to the first `act`).
    pub fn new(initial_state: PolicyState) -> RolloutBuilder {
        RolloutBuilder {
            initial_state: Some(initial_state),
            ..Default::default()
        }
    }

    /// Record one step: the observation the action was chosen on, the action, and the env's
    /// reward / terminated / truncated outputs for that step.
    pub fn push(
        &mut self,
        obs: Tensor<2, Int>,
        actions: Tensor<1, Int>,
        rewards: Tensor<1>,
        terminated: Tensor<1, Int>,
        truncated: Tensor<1, Int>,
    ) {
        self.obs.push(obs);
        self.actions.push(actions);
        self.rewards.push(rewards);
        self.terminated.push(terminated);
        self.truncated.push(truncated);
    }

    /// Record the value of the final observation of this step's truncated episodes (for
    /// `bootstrap_truncated`; push one per step or none).
    pub fn push_final_values(&mut self, values: Tensor<1>) {
        self.final_values.push(values);
    }

    /// Steps recorded so far.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// No step recorded yet.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// The rollout, with `last_obs` the observation after the last step.
    pub fn finish(mut self, last_obs: Tensor<2, Int>) -> Result<Rollout> {
        if self.actions.is_empty() {
            return Err(Error::Usage("a rollout needs at least one step".into()));
        }
        if !self.final_values.is_empty() && self.final_values.len() != self.actions.len() {
            return Err(Error::Usage(format!(
                "final values for {} of {} steps",
                self.final_values.len(),
                self.actions.len()
            )));
        }
        self.obs.push(last_obs);
        Ok(Rollout {
            obs: Tensor::stack(self.obs, 0),
            actions: Tensor::stack(self.actions, 0),
            rewards: Tensor::stack(self.rewards, 0),
            terminated: Tensor::stack(self.terminated, 0),
            truncated: Tensor::stack(self.truncated, 0),
            initial_state: self.initial_state.take().expect("set in new"),
            final_values: if self.final_values.is_empty() {
                None
            } else {
                Some(Tensor::stack(self.final_values, 0))
            },
        })
    }
}

/// `[N]` float mask, 1.0 where an episode ended at the last step (so the next observation
/// starts one): `terminated | truncated`.
pub fn episode_starts(terminated: Tensor<1, Int>, truncated: Tensor<1, Int>) -> Tensor<1> {
    let t = terminated.not_equal_elem(0).float();
    let u = truncated.not_equal_elem(0).float();
    (t + u).clamp_max(1.0)
}
