//! The intrinsic-reward normaliser of RND and large-scale-curiosity: each env keeps a running
//! discounted sum of its intrinsic rewards, `q_t = γ · q_t−1 + r_t` (not cut at episode ends
//! when the intrinsic return is non-episodic; cut at them otherwise), and rewards are divided
//! by the running standard deviation of every `q_t` seen so far (no mean is subtracted, so the
//! reward keeps its sign and its zero).
//!
//! The moments merge batch by batch (Chan et al.'s parallel update):
//!
//! ```text
//! δ = mean_b − mean     c' = c + c_b
//! mean' = mean + δ · c_b / c'
//! var'  = (var · c + var_b · c_b + δ² · c · c_b / c') / c'
//! ```
//!
//! With a window `W > 0` the running moments weigh at most `W` values: before each merge the
//! count is capped at `W`, so older batches fade geometrically (an exponential average with
//! weight `c_b / (W + c_b)` per batch). The ICM's first rewards, from untrained networks, are
//! 10-100× its later ones; without a window they set the std for millions of steps.
//!
//! Everything but the count stays on the learner's device (no read-back per update); the batch
//! moments are taken around the running mean, which keeps them accurate in `f32`. The state is
//! part of the learner's checkpoint, so a resumed run divides by exactly the same numbers.

use burn::tensor::{Device, Tensor};

use crate::model::total_sum;

/// Running std of the discounted intrinsic return.
#[derive(Debug, Clone)]
pub struct RewardNorm {
    /// `[N]` each env's running discounted sum `q` (absent before the first batch).
    pub ret: Option<Tensor<1>>,
    /// `[1]` running mean of `q`.
    pub mean: Tensor<1>,
    /// `[1]` running (population) variance of `q`.
    pub var: Tensor<1>,
    /// Values of `q` seen so far.
    pub count: f64,
}

/// What [`RewardNorm::observe`] gathers from one batch before [`RewardNorm::commit`].
#[derive(Debug, Clone)]
pub struct Pending {
    /// `[1]` `Σ (q − mean)` over the batch.
    sum: Tensor<1>,
    /// `[1]` `Σ (q − mean)²`.
    sum_sq: Tensor<1>,
    /// Values in the batch.
    count: f64,
}

impl RewardNorm {
    /// A normaliser that has seen nothing.
    pub fn new(device: &Device) -> RewardNorm {
        RewardNorm {
            ret: None,
            mean: Tensor::zeros([1], device),
            var: Tensor::ones([1], device),
            count: 0.0,
        }
    }

    /// `[1]` the factor rewards are multiplied by: `1 / sqrt(var)` (1 before any batch).
    pub fn scale(&self) -> Tensor<1> {
        if self.count == 0.0 {
            return Tensor::ones([1], &self.mean.device());
        }
        self.var.clone().clamp_min(1e-8).sqrt().recip()
    }

    /// The running std (1 before any batch).
    pub fn std(&self) -> Tensor<1> {
        if self.count == 0.0 {
            return Tensor::ones([1], &self.mean.device());
        }
        self.var.clone().clamp_min(0.0).sqrt()
    }

    /// Advance the running sums of envs `n0 .. n0 + nc` (of `n`) over raw rewards `[T, nc]`;
    /// `resets` `[T, nc]` (1.0 / 0.0) zeroes the sum after a step, or `None` for a non-episodic
    /// sum. The batch's moments are added to `pending` (start with `None`).
    #[allow(clippy::too_many_arguments)]
    pub fn observe(
        &mut self,
        rewards: Tensor<2>,
        resets: Option<Tensor<2>>,
        gamma: f32,
        n0: usize,
        n: usize,
        pending: Option<Pending>,
    ) -> Pending {
        let [t_len, nc] = rewards.dims();
        let dev = rewards.device();
        let ret = self
            .ret
            .get_or_insert_with(|| Tensor::zeros([n], &dev))
            .clone();
        let mut q = ret.clone().narrow(0, n0, nc);
        let mut rows = Vec::with_capacity(t_len);
        for t in 0..t_len {
            q = q.mul_scalar(gamma) + rewards.clone().narrow(0, t, 1).reshape([nc]);
            rows.push(q.clone());
            if let Some(r) = &resets {
                q = q * r
                    .clone()
                    .narrow(0, t, 1)
                    .reshape([nc])
                    .neg()
                    .add_scalar(1.0);
            }
        }
        self.ret = Some(ret.slice_assign([n0..n0 + nc], q));
        let stacked: Tensor<2> = Tensor::stack(rows, 0);
        let centred = stacked - self.mean.clone().reshape([1, 1]);
        let sum = total_sum(centred.clone());
        let sum_sq = total_sum(centred.square());
        let count = (t_len * nc) as f64;
        match pending {
            None => Pending { sum, sum_sq, count },
            Some(p) => Pending {
                sum: p.sum + sum,
                sum_sq: p.sum_sq + sum_sq,
                count: p.count + count,
            },
        }
    }

    /// Merge a batch's moments into the running ones, which weigh at most `window` values
    /// (0: all of them).
    pub fn commit(&mut self, p: Pending, window: u64) {
        if p.count == 0.0 {
            return;
        }
        let c = if window > 0 {
            self.count.min(window as f64)
        } else {
            self.count
        };
        let cb = p.count;
        let tot = c + cb;
        // Moments of the batch around the running mean m: d = mean_b − m, var_b = E[(q−m)²] − d².
        let d = p.sum.div_scalar(cb as f32);
        let var_b = p.sum_sq.div_scalar(cb as f32) - d.clone().square();
        let var_old = if c == 0.0 {
            Tensor::zeros([1], &d.device())
        } else {
            self.var.clone()
        };
        self.mean = self.mean.clone() + d.clone().mul_scalar((cb / tot) as f32);
        self.var = (var_old.mul_scalar((c / tot) as f32)
            + var_b.mul_scalar((cb / tot) as f32)
            + d.square().mul_scalar((c * cb / (tot * tot)) as f32))
        .clamp_min(0.0);
        self.count = tot;
    }
}
