//! Discounted returns and generalised advantage estimates over a rollout `[T, N]`, on the
//! device (a backward loop of `T` element-wise steps over `[N]` rows).
//!
//! With `done_t = 1` where the episode ended at step `t` (the next row belongs to a new
//! episode), `v` the values `[T + 1, N]` (row `T`: the bootstrap value) and `b_t` an optional
//! extra next-state value where the chain is cut (the value of the final observation at a
//! time-limit truncation, else 0):
//!
//! ```text
//! next_t = (1 − done_t) · v_t+1 + b_t
//! δ_t    = r_t + γ · next_t − v_t
//! A_t    = δ_t + γλ · (1 − done_t) · A_t+1                      (A_T = 0)
//! R_t    = r_t + γ · ((1 − done_t) · R_t+1 + b_t)               (R_T = v_T)
//! ```
//!
//! `R` is the reference code's value target (the discounted reward sum with bootstrap, which
//! does not depend on λ; it equals `A + V` when λ = 1).

use burn::tensor::Tensor;

/// Advantages and value targets.
#[derive(Debug, Clone)]
pub struct Returns {
    /// `[T, N]` advantages `A_t`.
    pub advantages: Tensor<2>,
    /// `[T, N]` value targets `R_t`.
    pub returns: Tensor<2>,
}

/// Compute [`Returns`] from rewards `[T, N]`, values `[T + 1, N]`, dones `[T, N]` (1.0 / 0.0)
/// and an optional cut-bootstrap `[T, N]` (see the module docs).
pub fn advantages(
    rewards: Tensor<2>,
    values: Tensor<2>,
    dones: Tensor<2>,
    cut_bootstrap: Option<Tensor<2>>,
    gamma: f32,
    lambda: f32,
) -> Returns {
    let [t_len, n] = rewards.dims();
    assert_eq!(values.dims(), [t_len + 1, n], "values must be [T + 1, N]");
    assert_eq!(dones.dims(), [t_len, n], "dones must be [T, N]");
    let row = |x: &Tensor<2>, t: usize| x.clone().narrow(0, t, 1).reshape([n]);
    let not_done = dones.neg().add_scalar(1.0);
    let mut adv_next: Tensor<1> = Tensor::zeros([n], &rewards.device());
    let mut ret_next: Tensor<1> = row(&values, t_len);
    let mut advs = Vec::with_capacity(t_len);
    let mut rets = Vec::with_capacity(t_len);
    for t in (0..t_len).rev() {
        let r = row(&rewards, t);
        let keep = row(&not_done, t);
        let v = row(&values, t);
        let v_next = row(&values, t + 1);
        let mut next = keep.clone() * v_next;
        let mut ret_tail = keep.clone() * ret_next;
        if let Some(b) = &cut_bootstrap {
            next = next + row(b, t);
            ret_tail = ret_tail + row(b, t);
        }
        let delta = r.clone() + next.mul_scalar(gamma) - v;
        let adv = delta + (keep * adv_next).mul_scalar(gamma * lambda);
        let ret = r + ret_tail.mul_scalar(gamma);
        advs.push(adv.clone());
        rets.push(ret.clone());
        adv_next = adv;
        ret_next = ret;
    }
    advs.reverse();
    rets.reverse();
    Returns {
        advantages: Tensor::stack(advs, 0),
        returns: Tensor::stack(rets, 0),
    }
}
