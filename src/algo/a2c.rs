//! Synchronous A2C (+ curiosity): one gradient step per rollout, the paper's update rule with
//! its 20 asynchronous workers replaced by one batch of envs.
//!
//! For each chunk of envs (gradients are accumulated, so the chunking changes only the float
//! rounding): the policy runs over the `T + 1` observations (the last gives the bootstrap
//! value), the curiosity network over the same frames gives the intrinsic rewards and its
//! losses, [`crate::algo::rewards::targets`] turns the rewards into advantages and value
//! targets, and the loss of [`crate::algo::LearnerConfig`] is back-propagated. Then each module's
//! gradient is clipped to its global norm and Adam takes one step.
//!
//! With `int_reward_norm`, rewards are divided by the normaliser's std as it was before this
//! rollout (A2C computes its rewards inside the gradient pass, chunk by chunk), and the
//! rollout's returns are merged into it afterwards.

use burn::tensor::Tensor;

use crate::algo::adam::Grads;
use crate::algo::losses::{policy_sums, value_sum};
use crate::algo::rewards::{
    ChunkInputs, CuriosityNet, Envs, Episodes, Sums, ValueTarget, col, curiosity,
    observe_intrinsic, targets,
};
use crate::error::Result;
use crate::learner::{Learner, Rollout, UpdateStats};
use crate::model::total_sum;

/// One A2C update of `l` on `r` (the caller, [`Learner::update`], counts it).
pub fn update(l: &mut Learner, r: &Rollout) -> Result<UpdateStats> {
    let (t_len, n) = l.check_rollout(r)?;
    let cfg = l.cfg.clone();
    let dev = l.device.clone();
    let ep = Episodes::new(&cfg, r, l.seed, l.updates);
    let inv_tn = 1.0 / (t_len * n) as f32;
    let scale = cfg.int_reward_norm.then(|| l.norm.scale());
    let mut pending = None;

    let chunk = env_chunk(l, n, t_len);
    let mut g_policy = Grads::default();
    let mut g_icm = Grads::default();
    let mut sums = Sums::default();
    for n0 in (0..n).step_by(chunk) {
        let nc = chunk.min(n - n0);
        let cols = |x: &Tensor<2>| x.clone().narrow(1, n0, nc);
        let rows = t_len * nc;
        let ChunkInputs {
            frames,
            actions,
            mask,
            state,
            starts,
        } = ChunkInputs::of(r, &ep, &Envs::Range(n0, nc));
        let (pout, _) = l
            .policy
            .sequence(frames.clone(), state, starts, cfg.encoder_chunk);
        let det2 = |v: &Tensor<1>| {
            v.clone()
                .reshape([t_len + 1, nc])
                .detach()
                .without_autodiff()
        };
        let values = det2(&pout.value);
        let values_int = pout.value_int.as_ref().map(det2);

        let noise = ep.noise.as_ref().map(|x| cols(x).reshape([rows]));
        let net = CuriosityNet::of(l.models(), noise);
        let cur = curiosity(
            &net,
            &cfg,
            frames,
            nc,
            rows,
            actions.clone(),
            mask,
            l.num_actions,
        );
        let raw = cur.reward.clone().reshape([t_len, nc]);
        let int = match &scale {
            Some(s) => {
                pending = Some(observe_intrinsic(
                    &mut l.norm,
                    &cfg,
                    raw.clone(),
                    cols(&ep.dones),
                    n0,
                    n,
                    pending,
                ));
                raw.clone() * s.clone().reshape([1, 1])
            }
            None => raw.clone(),
        };
        let ext = cols(&r.rewards);
        let tg = targets(
            &cfg,
            ext.clone(),
            int,
            values.clone(),
            values_int,
            cols(&ep.dones),
            ep.cut.as_ref().map(cols),
            ValueTarget::Discounted,
        );
        let parts = tg.part_sums();
        let ps = policy_sums(
            pout.logits.narrow(0, 0, rows),
            pout.value.narrow(0, 0, rows),
            actions,
            tg.advantages.reshape([rows]),
            tg.returns.reshape([rows]),
        );
        let mut value = ps.value;
        if let (Some(vi), Some(ri)) = (pout.value_int, tg.returns_int) {
            value = value + value_sum(vi.narrow(0, 0, rows), ri.reshape([rows]), None);
        }
        let policy_term = (ps.policy.clone() + value.clone().mul_scalar(cfg.value_coef)
            - ps.entropy.clone().mul_scalar(cfg.entropy_coef))
        .mul_scalar(cfg.policy_weight * inv_tn);
        let mut loss = policy_term;
        if let Some(c) = cur.loss {
            loss = loss + (c * ep.inv_count.clone()).mul_scalar(cfg.icm_scale);
        }
        let loss = loss.mul_scalar(cfg.loss_scale);
        let total = loss.clone().detach().without_autodiff();
        let grads = loss.backward();
        l.collect_grads(&grads, &mut g_policy, &mut g_icm);
        let det = |x: Tensor<1>| x.detach().without_autodiff();
        let mut row = vec![
            (col::TOTAL, total),
            (col::POLICY, det(ps.policy)),
            (col::VALUE, det(value)),
            (col::ENTROPY, det(ps.entropy)),
            (col::INVERSE, det(cur.inverse)),
            (col::FORWARD, det(cur.forward)),
            (col::CORRECT, det(cur.correct)),
            (col::INTRINSIC, total_sum(raw)),
            (col::EXTRINSIC, total_sum(ext)),
            (col::VALUE_MEAN, total_sum(values.narrow(0, 0, t_len))),
        ];
        row.extend(parts);
        sums.push(row);
    }
    if let Some(p) = pending {
        l.norm.commit(p, cfg.int_norm_window);
    }
    let norm_p = g_policy.clip_global_norm(cfg.grad_clip);
    let norm_i = g_icm.clip_global_norm(cfg.grad_clip);
    let zero = || Tensor::<1>::zeros([1], &dev);
    let std = if cfg.int_reward_norm {
        l.norm.std()
    } else {
        zero()
    };
    let (c, extra) = sums.read(vec![
        total_sum(ep.in_episode.clone()),
        norm_p.unwrap_or_else(zero),
        norm_i.unwrap_or_else(zero),
        std,
    ])?;
    let tn = (t_len * n) as f64;
    let count = (extra[0] as f64).max(1.0);
    let (adv_ext_std, adv_int_std) = col::advantage_stds(&c, tn);
    let stats = UpdateStats {
        total_loss: c[col::TOTAL] as f32,
        policy_loss: (c[col::POLICY] / tn) as f32,
        value_loss: (c[col::VALUE] / tn) as f32,
        entropy: (c[col::ENTROPY] / tn) as f32,
        inverse_loss: (c[col::INVERSE] / count) as f32,
        forward_loss: (c[col::FORWARD] / count) as f32,
        inverse_accuracy: (c[col::CORRECT] / count) as f32,
        intrinsic_reward: (c[col::INTRINSIC] / tn) as f32,
        extrinsic_reward: (c[col::EXTRINSIC] / tn) as f32,
        value_mean: (c[col::VALUE_MEAN] / tn) as f32,
        grad_norm_policy: extra[1],
        grad_norm_icm: extra[2],
        transitions: (t_len * n) as u64,
        approx_kl: 0.0,
        clip_frac: 0.0,
        int_reward_std: extra[3],
        optimizer_steps: 1,
        adv_ext_std,
        adv_int_std,
        ..Default::default()
    };
    check_finite(&stats, l.updates)?;
    let lr = l.current_lr();
    l.adam_step(&g_policy, &g_icm, lr);
    Ok(stats)
}

/// Envs per forward/backward pass: `update_env_chunk`, or when it is 0 the CPU rule
/// ([`crate::learner::cpu_update_env_chunk`]) on Flex and the whole batch on a GPU.
pub(crate) fn env_chunk(l: &Learner, n: usize, t_len: usize) -> usize {
    match l.cfg.update_env_chunk {
        0 if crate::model::fastconv::is_flex(&l.device) => {
            crate::learner::cpu_update_env_chunk(t_len).min(n)
        }
        0 => n,
        c => c.min(n),
    }
}

/// A non-finite loss or gradient norm is [`crate::Error::Diverged`].
pub(crate) fn check_finite(stats: &UpdateStats, update: u64) -> Result<()> {
    let finite = [
        stats.total_loss,
        stats.policy_loss,
        stats.value_loss,
        stats.inverse_loss,
        stats.forward_loss,
        stats.grad_norm_policy,
        stats.grad_norm_icm,
    ]
    .iter()
    .all(|v| v.is_finite());
    if finite {
        Ok(())
    } else {
        Err(crate::Error::Diverged(format!(
            "update {update}: non-finite loss or gradient ({stats:?}); weights left unchanged"
        )))
    }
}
