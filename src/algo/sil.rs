//! Self-imitation (Oh et al. 2018, "Self-Imitation Learning"): replay the episodes that reached
//! an extrinsic reward, so that a goal found in a few episodes is not lost again before the
//! on-policy update has learnt the way (the sparse maze's find-then-lose, docs/results.md).
//!
//! 1. **The buffer** ([`SilBuffer::observe`]). Every rollout's transitions are appended, per
//!    env, to that env's episode so far. When an episode ends, it joins the buffer if its
//!    (clipped) extrinsic return is positive, each transition with its discounted extrinsic
//!    return `R_t = Σ_k γ^k r_{t+k}` (`sil_gamma`, else `gamma`; cut at the episode's end). The buffer is a ring
//!    of `sil_capacity` transitions; the oldest go first. Episodes with a return of 0 or less
//!    are left out: their `(R − V)₊` below is 0 wherever the value is not negative.
//! 2. **The update** ([`update`], after the rule's own update on the same rollout).
//!    `sil_batches` times: `sil_batch` transitions drawn uniformly with replacement, and one
//!    Adam step of the policy on
//!    ```text
//!    L_sil = sil_coef / B · Σ ( −log π(a|s) · (R − V(s))₊  +  sil_value_coef · ½ (R − V(s))₊² )
//!    ```
//!    with `V` the extrinsic value head (the only head with `int_episodic`), `(x)₊ = max(x, 0)`
//!    and the first factor of the policy term held fixed. A transition the value already
//!    expects pulls no more, so old successes stop counting once the policy repeats them.
//!
//!    With `sil_alpha > 0` the draws are prioritised as in the paper: slot `i` with
//!    probability `∝ p_i^α`, `p_i` its `(R − V)₊` when last drawn (new slots: the largest so
//!    far, at least 1), and each row's terms are weighted by `(len · P(i))^−β` over the
//!    largest such weight (`sil_beta`).
//!
//! Differences from the paper: sampling is uniform unless `sil_alpha > 0`; only successful
//! episodes are kept. Feed-forward policies only (a transition is replayed without
//! the LSTM state it was taken in). Host memory: 7 KB per buffered transition, plus each env's
//! episode so far. The buffer and the episodes in progress are saved in checkpoints, so
//! `--resume` continues exactly.

use burn::tensor::{DType, Int, Tensor, TensorData};

use crate::algo::adam::Grads;
use crate::algo::losses::sil_sums;
use crate::env::rng::{rng_key, rng_u32};
use crate::error::{Error, Result};
use crate::learner::{Learner, Rollout};
use crate::model::obs::{OBS_WORDS, unpack};
use crate::model::policy::PolicyState;

/// Added to every priority that a draw sets, so that no slot's chance falls to 0.
pub const PRIORITY_EPS: f32 = 1e-6;

/// The key of batch `k`'s draws in update `update`.
fn draw_key(seed: u64, update: u64, k: usize) -> u32 {
    rng_key(
        seed as u32 ^ 0x7369_6c21,
        (seed >> 32) as u32,
        update as u32,
        (k as u32) ^ (((update >> 32) as u32) << 16),
    )
}

/// One env's episode so far.
#[derive(Debug, Clone, Default, PartialEq)]
struct OpenEpisode {
    /// Packed observations, [`OBS_WORDS`] per step.
    obs: Vec<i32>,
    actions: Vec<i32>,
    /// Clipped extrinsic rewards.
    rewards: Vec<f32>,
}

/// The self-imitation buffer and each env's episode in progress.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SilBuffer {
    /// Packed observations, [`OBS_WORDS`] per slot.
    obs: Vec<i32>,
    actions: Vec<i32>,
    returns: Vec<f32>,
    /// Each slot's sampling priority ([`SilBuffer::draw_prioritized`]): its `(R − V)₊` when last
    /// drawn, plus [`PRIORITY_EPS`]; on arrival, the largest priority so far and at least 1.
    priority: Vec<f32>,
    /// The largest priority set so far (0 until the first is set).
    max_priority: f32,
    /// The slot written next once the ring is full (the length until then).
    head: usize,
    open: Vec<OpenEpisode>,
    /// Successful episodes taken in so far.
    episodes: u64,
}

/// What one self-imitation pass reports (means over its batches).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SilStats {
    /// `mean −log π(a|s) · (R − V)₊`.
    pub policy: f32,
    /// `mean ½ (R − V)₊²`.
    pub value: f32,
    /// Share of the drawn transitions with `R > V`.
    pub positive: f32,
    /// Transitions in the buffer after this rollout.
    pub buffered: u64,
}

impl SilBuffer {
    /// Transitions held.
    pub fn len(&self) -> usize {
        self.returns.len()
    }

    /// Nothing held.
    pub fn is_empty(&self) -> bool {
        self.returns.is_empty()
    }

    /// Successful episodes taken in so far.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// The held transitions' returns, oldest first.
    pub fn returns_oldest_first(&self) -> Vec<f32> {
        let (a, b) = self.returns.split_at(self.head.min(self.returns.len()));
        b.iter().chain(a).copied().collect()
    }

    /// Take in one rollout of `n` envs, step-major: `obs` `[T(+1), N, OBS_WORDS]` (a row `T`,
    /// if present, is not read), `actions`, `rewards` (clipped by the caller) and `ends`
    /// (terminated or truncated) `[T, N]`; `capacity` bounds the ring.
    #[allow(clippy::too_many_arguments)]
    pub fn observe(
        &mut self,
        obs: &[i32],
        actions: &[i32],
        rewards: &[f32],
        ends: &[bool],
        n: usize,
        gamma: f32,
        capacity: usize,
    ) {
        let t_len = actions.len() / n.max(1);
        if self.open.len() != n {
            self.open = vec![OpenEpisode::default(); n];
        }
        for e in 0..n {
            for t in 0..t_len {
                let i = t * n + e;
                let ep = &mut self.open[e];
                ep.obs
                    .extend_from_slice(&obs[i * OBS_WORDS..(i + 1) * OBS_WORDS]);
                ep.actions.push(actions[i]);
                ep.rewards.push(rewards[i]);
                if ends[i] {
                    let done = std::mem::take(&mut self.open[e]);
                    self.take_episode(done, gamma, capacity);
                } else if ep.actions.len() >= 2 * capacity.max(1) {
                    // Only the last `capacity` steps could be kept; their returns depend on
                    // what follows them alone.
                    let cut = ep.actions.len() - capacity.max(1);
                    ep.obs.drain(..cut * OBS_WORDS);
                    ep.actions.drain(..cut);
                    ep.rewards.drain(..cut);
                }
            }
        }
    }

    fn take_episode(&mut self, ep: OpenEpisode, gamma: f32, capacity: usize) {
        if ep.rewards.iter().sum::<f32>() <= 0.0 || capacity == 0 {
            return;
        }
        self.episodes += 1;
        let mut ret = vec![0.0f32; ep.rewards.len()];
        let mut acc = 0.0f32;
        for t in (0..ep.rewards.len()).rev() {
            acc = ep.rewards[t] + gamma * acc;
            ret[t] = acc;
        }
        let skip = ret.len().saturating_sub(capacity);
        let fresh = self.max_priority.max(1.0);
        for (t, &rt) in ret.iter().enumerate().skip(skip) {
            let row = &ep.obs[t * OBS_WORDS..(t + 1) * OBS_WORDS];
            if self.returns.len() < capacity {
                self.obs.extend_from_slice(row);
                self.actions.push(ep.actions[t]);
                self.returns.push(rt);
                self.priority.push(fresh);
                self.head = self.returns.len() % capacity;
            } else {
                let h = self.head;
                self.obs[h * OBS_WORDS..(h + 1) * OBS_WORDS].copy_from_slice(row);
                self.actions[h] = ep.actions[t];
                self.returns[h] = rt;
                self.priority[h] = fresh;
                self.head = (h + 1) % capacity;
            }
        }
    }

    /// `b` slots drawn uniformly with replacement for batch `k` of update `update`.
    pub fn draw(&self, seed: u64, update: u64, k: usize, b: usize) -> Vec<usize> {
        let len = self.len() as u64;
        let key = draw_key(seed, update, k);
        (0..b as u32)
            .map(|i| ((rng_u32(key, i) as u64 * len) >> 32) as usize)
            .collect()
    }

    /// `b` slots drawn with replacement for batch `k` of update `update`, slot `i` with
    /// probability `P(i) = p_i^α / Σ_j p_j^α` (`p` its priority), and each draw's
    /// importance weight `(len · P(i))^−β / max_j (len · P(j))^−β` (at most 1).
    pub fn draw_prioritized(
        &self,
        seed: u64,
        update: u64,
        k: usize,
        b: usize,
        alpha: f32,
        beta: f32,
    ) -> (Vec<usize>, Vec<f32>) {
        let mut cum = Vec::with_capacity(self.len());
        let (mut total, mut least) = (0.0f64, f64::INFINITY);
        for &p in &self.priority {
            let w = (p as f64).powf(alpha as f64);
            total += w;
            least = least.min(w);
            cum.push(total);
        }
        let key = draw_key(seed, update, k);
        let len = self.len() as f64;
        let max_w = (len * least / total).powf(-(beta as f64));
        (0..b as u32)
            .map(|i| {
                let u = (rng_u32(key, i) as f64 + 0.5) / 4_294_967_296.0 * total;
                let slot = cum.partition_point(|&c| c <= u).min(self.len() - 1);
                let p = (cum[slot] - if slot > 0 { cum[slot - 1] } else { 0.0 }) / total;
                (slot, ((len * p).powf(-(beta as f64)) / max_w) as f32)
            })
            .unzip()
    }

    /// Set the drawn slots' priorities to their gaps `(R − V)₊` (plus [`PRIORITY_EPS`]); a slot
    /// drawn twice keeps its last.
    pub fn set_priorities(&mut self, slots: &[usize], gaps: &[f32]) {
        for (&i, &g) in slots.iter().zip(gaps) {
            let p = g.max(0.0) + PRIORITY_EPS;
            self.priority[i] = p;
            self.max_priority = self.max_priority.max(p);
        }
    }

    /// The priorities, for a checkpoint: the largest so far, then one per slot.
    pub fn priorities_flat(&self) -> Vec<f32> {
        std::iter::once(self.max_priority)
            .chain(self.priority.iter().copied())
            .collect()
    }

    /// Restore what [`SilBuffer::priorities_flat`] gave; `what` names the source in errors.
    pub fn restore_priorities(&mut self, flat: &[f32], what: &str) -> Result<()> {
        let bad = |m: String| Error::Usage(format!("{what}: self-imitation priorities: {m}"));
        if flat.len() != self.len() + 1 {
            return Err(bad(format!(
                "{} values for {} slots (expected {})",
                flat.len(),
                self.len(),
                self.len() + 1
            )));
        }
        // A slot's priority is never 0 (draws add PRIORITY_EPS): one at 0 would make every
        // importance weight 0.
        if let Some(x) = flat[1..].iter().find(|x| !(x.is_finite() && **x > 0.0)) {
            return Err(bad(format!("a priority of {x} (must be > 0)")));
        }
        if !(flat[0].is_finite() && flat[0] >= 0.0) {
            return Err(bad(format!("a largest priority of {}", flat[0])));
        }
        self.max_priority = flat[0];
        self.priority = flat[1..].to_vec();
        Ok(())
    }

    /// The slots `idx` as `[B, OBS_WORDS]` packed observations, `[B]` actions and `[B]`
    /// returns on `dev`.
    fn gather(
        &self,
        idx: &[usize],
        dev: &burn::tensor::Device,
    ) -> (Tensor<2, Int>, Tensor<1, Int>, Tensor<1>) {
        let b = idx.len();
        let mut obs = Vec::with_capacity(b * OBS_WORDS);
        for &i in idx {
            obs.extend_from_slice(&self.obs[i * OBS_WORDS..(i + 1) * OBS_WORDS]);
        }
        let ints = |v: Vec<i32>, shape: Vec<usize>| TensorData::new(v, shape);
        (
            Tensor::from_data(ints(obs, vec![b, OBS_WORDS]), (dev, DType::I32)),
            Tensor::from_data(
                ints(idx.iter().map(|&i| self.actions[i]).collect(), vec![b]),
                (dev, DType::I32),
            ),
            Tensor::from_data(
                TensorData::new(idx.iter().map(|&i| self.returns[i]).collect(), [b]),
                (dev, DType::F32),
            ),
        )
    }

    /// The state as flat `f32` arrays for a checkpoint: `(head, ring, open)` where `head` is
    /// `[slots, head, episodes, envs]` followed by each env's open length, `ring` the slots'
    /// observation words (bit patterns), actions and returns, and `open` the envs' open steps
    /// the same way. Words travel as their bit patterns, so they come back exactly.
    pub fn to_flat(&self) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let bits = |v: &[i32]| {
            v.iter()
                .map(|&w| f32::from_bits(w as u32))
                .collect::<Vec<_>>()
        };
        let mut head = vec![
            self.len() as f32,
            self.head as f32,
            self.episodes as f32,
            self.open.len() as f32,
        ];
        head.extend(self.open.iter().map(|e| e.actions.len() as f32));
        let mut ring = bits(&self.obs);
        ring.extend(bits(&self.actions));
        ring.extend(&self.returns);
        let mut open = Vec::new();
        for e in &self.open {
            open.extend(bits(&e.obs));
            open.extend(bits(&e.actions));
            open.extend(&e.rewards);
        }
        (head, ring, open)
    }

    /// The state [`SilBuffer::to_flat`] gave; `what` names the source in errors.
    pub fn from_flat(head: &[f32], ring: &[f32], open: &[f32], what: &str) -> Result<SilBuffer> {
        let bad = |m: String| Error::Usage(format!("{what}: self-imitation buffer: {m}"));
        let count = |x: f32, name: &str| {
            if x >= 0.0 && x.fract() == 0.0 && x < 1e9 {
                Ok(x as usize)
            } else {
                Err(bad(format!("{name} of {x}")))
            }
        };
        let [slots, at, episodes, envs, lens @ ..] = head else {
            return Err(bad(format!(
                "expected at least 4 header values, got {}",
                head.len()
            )));
        };
        let (slots, at, envs) = (
            count(*slots, "a length")?,
            count(*at, "a head")?,
            count(*envs, "an env count")?,
        );
        if lens.len() != envs {
            return Err(bad(format!("{envs} envs but {} open lengths", lens.len())));
        }
        let words = |v: &[f32]| v.iter().map(|x| x.to_bits() as i32).collect::<Vec<i32>>();
        let per = OBS_WORDS + 2;
        if ring.len() != slots * per || at > slots {
            return Err(bad(format!(
                "{} values for {slots} slots (expected {}), head {at}",
                ring.len(),
                slots * per
            )));
        }
        let (o, rest) = ring.split_at(slots * OBS_WORDS);
        let (a, r) = rest.split_at(slots);
        let mut buf = SilBuffer {
            obs: words(o),
            actions: words(a),
            returns: r.to_vec(),
            // A checkpoint from before prioritised draws: every slot as if new.
            priority: vec![1.0; slots],
            max_priority: 0.0,
            head: at,
            open: Vec::with_capacity(envs),
            episodes: *episodes as u64,
        };
        let mut pos = 0usize;
        for &l in lens {
            let l = count(l, "an open length")?;
            let Some(chunk) = open.get(pos..pos + l * per) else {
                return Err(bad(format!(
                    "open lengths add up to more than the {} values stored",
                    open.len()
                )));
            };
            let (o, rest) = chunk.split_at(l * OBS_WORDS);
            let (a, r) = rest.split_at(l);
            buf.open.push(OpenEpisode {
                obs: words(o),
                actions: words(a),
                rewards: r.to_vec(),
            });
            pos += l * per;
        }
        if pos != open.len() {
            return Err(bad(format!(
                "{} open values stored, lengths account for {pos}",
                open.len()
            )));
        }
        Ok(buf)
    }
}

/// A host copy of an Int tensor's values.
fn host_ints<const D: usize>(t: &Tensor<D, Int>, what: &str) -> Result<Vec<i32>> {
    t.clone()
        .into_data()
        .convert::<i32>()
        .try_into_vec()
        .map_err(|e| Error::Usage(format!("self-imitation: reading {what}: {e:?}")))
}

/// Take rollout `r` into `l`'s buffer, then the self-imitation steps (module docs). Called by
/// [`Learner::update`] after the rule's update, with `sil_coef > 0`; a non-finite loss leaves
/// the policy and its optimiser as they were and is [`Error::Diverged`].
pub fn update(l: &mut Learner, r: &Rollout) -> Result<SilStats> {
    let cfg = l.cfg.clone();
    let dev = l.device.clone();
    let [t1, n, _] = r.obs.dims();
    let t_len = t1 - 1;
    let obs = host_ints(&r.obs, "observations")?;
    let actions = host_ints(&r.actions, "actions")?;
    let term = host_ints(&r.terminated, "terminated")?;
    let trunc = host_ints(&r.truncated, "truncated")?;
    let rewards: Vec<f32> = r
        .rewards
        .clone()
        .into_data()
        .convert::<f32>()
        .try_into_vec()
        .map_err(|e| Error::Usage(format!("self-imitation: reading rewards: {e:?}")))?;
    let clip = |x: f32| cfg.reward_clip.map_or(x, |c| x.clamp(-c, c));
    let rewards: Vec<f32> = rewards.into_iter().map(clip).collect();
    let ends: Vec<bool> = term
        .iter()
        .zip(&trunc)
        .map(|(a, b)| *a != 0 || *b != 0)
        .collect();
    debug_assert_eq!(ends.len(), t_len * n);
    l.sil.observe(
        &obs,
        &actions,
        &rewards,
        &ends,
        n,
        cfg.sil_gamma.unwrap_or(cfg.gamma),
        cfg.sil_capacity,
    );
    let mut stats = SilStats {
        buffered: l.sil.len() as u64,
        ..Default::default()
    };
    if l.sil.is_empty() || cfg.sil_batches == 0 {
        return Ok(stats);
    }
    let before = (l.policy.clone(), l.adam_policy.clone());
    let lr = l.current_lr();
    let b = cfg.sil_batch;
    let mut rows = Vec::with_capacity(cfg.sil_batches);
    for k in 0..cfg.sil_batches {
        let (idx, weights) = if cfg.sil_alpha > 0.0 {
            let (idx, w) =
                l.sil
                    .draw_prioritized(l.seed, l.updates, k, b, cfg.sil_alpha, cfg.sil_beta);
            (idx, Some(Tensor::from_data(TensorData::new(w, [b]), &dev)))
        } else {
            (l.sil.draw(l.seed, l.updates, k, b), None)
        };
        let (obs, acts, ret) = l.sil.gather(&idx, &dev);
        let (pout, _) = l.policy.sequence(
            unpack(obs),
            PolicyState { lstm: None },
            Tensor::zeros([1, b], &dev),
            cfg.encoder_chunk,
        );
        let s = sil_sums(pout.logits, pout.value, acts, ret, weights);
        let loss = (s.policy.clone() + s.value.clone().mul_scalar(cfg.sil_value_coef))
            .mul_scalar(cfg.sil_coef / b as f32);
        let mut g = Grads::collect(&l.policy, &loss.backward());
        let norm = g.clip_global_norm(cfg.grad_clip);
        l.adam_step(&g, &Grads::default(), lr);
        if cfg.sil_alpha > 0.0 {
            let gaps = s
                .gap
                .into_data()
                .convert::<f32>()
                .try_into_vec()
                .map_err(|e| Error::Usage(format!("self-imitation: reading its gaps: {e:?}")))?;
            l.sil.set_priorities(&idx, &gaps);
        }
        let det = |x: Tensor<1>| x.detach().without_autodiff();
        let mut row = vec![det(s.policy), det(s.value), det(s.positive)];
        row.push(norm.map_or_else(|| Tensor::zeros([1], &dev), det));
        rows.push(Tensor::cat(row, 0));
    }
    let k = rows.len() as f32;
    let sums: Vec<f32> = total_rows(rows)
        .into_data()
        .convert::<f32>()
        .try_into_vec()
        .map_err(|e| Error::Usage(format!("self-imitation: reading its statistics: {e:?}")))?;
    stats.policy = sums[0] / (k * b as f32);
    stats.value = sums[1] / (k * b as f32);
    stats.positive = sums[2] / (k * b as f32);
    if !(stats.policy.is_finite() && stats.value.is_finite() && sums[3].is_finite()) {
        (l.policy, l.adam_policy) = before;
        return Err(Error::Diverged(format!(
            "update {}: non-finite self-imitation loss ({stats:?}); its steps were undone",
            l.updates
        )));
    }
    Ok(stats)
}

/// The element-wise sum of equal-length `[4]` rows.
fn total_rows(rows: Vec<Tensor<1>>) -> Tensor<1> {
    rows.into_iter()
        .reduce(|a, b| a + b)
        .expect("at least one self-imitation batch")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs_rows(tag: &[i32]) -> Vec<i32> {
        tag.iter().flat_map(|&v| vec![v; OBS_WORDS]).collect()
    }

    /// Two envs over two rollouts of 2 steps: env 0's episode spans both and reaches the goal,
    /// env 1's ends in a time limit with nothing. Only env 0's three steps are kept, with their
    /// discounted returns.
    #[test]
    fn keeps_successful_episodes_across_rollouts_with_their_returns() {
        let mut b = SilBuffer::default();
        // Rollout 1, step-major [t][e]: t0 (e0, e1), t1 (e0, e1).
        b.observe(
            &obs_rows(&[10, 20, 11, 21]),
            &[0, 1, 2, 3],
            &[0.0, 0.0, 0.0, 0.0],
            &[false, false, false, true],
            2,
            0.5,
            100,
        );
        assert!(b.is_empty());
        b.observe(
            &obs_rows(&[12, 22, 13, 23]),
            &[1, 1, 3, 3],
            &[1.0, 0.0, 0.0, 0.0],
            &[true, false, false, false],
            2,
            0.5,
            100,
        );
        assert_eq!(b.len(), 3);
        assert_eq!(b.episodes(), 1);
        assert_eq!(b.returns_oldest_first(), vec![0.25, 0.5, 1.0]);
        assert_eq!(b.actions, vec![0, 2, 1]);
        assert_eq!(b.obs[0], 10);
        assert_eq!(b.obs[OBS_WORDS], 11);
        assert_eq!(b.obs[2 * OBS_WORDS], 12);
        // Env 0's next episode (13) and env 1's (22, 23) are open.
        assert_eq!(b.open[0].actions, vec![3]);
        assert_eq!(b.open[1].actions, vec![1, 3]);
    }

    #[test]
    fn the_ring_drops_the_oldest_and_round_trips_through_flat_arrays() {
        let mut b = SilBuffer::default();
        for ep in 0..3 {
            // One env, episodes of two steps, the second reaching the goal.
            b.observe(
                &obs_rows(&[ep * 2, ep * 2 + 1]),
                &[ep, ep],
                &[0.0, 1.0],
                &[false, true],
                1,
                0.9,
                5,
            );
        }
        assert_eq!(b.len(), 5);
        assert_eq!(b.episodes(), 3);
        assert_eq!(b.returns_oldest_first(), vec![1.0, 0.9, 1.0, 0.9, 1.0]);
        // The first episode's first step was overwritten by the third episode's second.
        assert_eq!(b.obs[0], 5);
        b.observe(&obs_rows(&[-7]), &[2], &[0.0], &[false], 1, 0.9, 5);
        let (h, r, o) = b.to_flat();
        let back = SilBuffer::from_flat(&h, &r, &o, "test").unwrap();
        assert_eq!(back, b);
        let err = SilBuffer::from_flat(&h, &r[1..], &o, "ckpt.bin").unwrap_err();
        assert!(
            err.to_string().contains("ckpt.bin: self-imitation buffer"),
            "{err}"
        );
    }

    #[test]
    fn draws_are_uniform_in_range_and_seeded() {
        let mut b = SilBuffer::default();
        b.observe(
            &obs_rows(&[1, 2, 3]),
            &[0, 0, 0],
            &[0.0, 0.0, 1.0],
            &[false, false, true],
            1,
            0.99,
            10,
        );
        let d = b.draw(3, 7, 0, 300);
        assert!(d.iter().all(|&i| i < 3));
        for slot in 0..3 {
            assert!(d.iter().filter(|&&i| i == slot).count() > 60);
        }
        assert_eq!(d, b.draw(3, 7, 0, 300));
        assert_ne!(d, b.draw(3, 7, 1, 300));
    }

    /// Three one-step successes in a ring of 3, priorities `p`.
    fn with_priorities(p: &[f32]) -> SilBuffer {
        let mut b = SilBuffer::default();
        b.observe(
            &obs_rows(&[1, 2, 3]),
            &[0, 1, 2],
            &[1.0, 1.0, 1.0],
            &[true, true, true],
            1,
            0.99,
            3,
        );
        b.priority = p.to_vec();
        b
    }

    #[test]
    fn prioritised_draws_follow_priority_to_the_alpha_with_their_weights() {
        // α ½: p^α = 1, 2, 0 (a priority of 0 is never drawn), so P = ⅓, ⅔, 0.
        let b = with_priorities(&[1.0, 4.0, 0.0]);
        let n = 30_000;
        let (d, w) = b.draw_prioritized(5, 9, 0, n, 0.5, 1.0);
        let share = |slot| d.iter().filter(|&&i| i == slot).count() as f64 / n as f64;
        assert!((share(0) - 1.0 / 3.0).abs() < 0.015, "{}", share(0));
        assert!((share(1) - 2.0 / 3.0).abs() < 0.015, "{}", share(1));
        assert_eq!(share(2), 0.0);
        // β 1: (3·P)^−1 = 1 and ½ over the largest, the least likely slot's (here slot 2, P 0,
        // weight ∞), so every drawn weight is 0 ...
        assert!(w.iter().all(|&x| x == 0.0), "{:?}", &w[..4]);
        // ... and without slot 2's zero: (2·⅓)^−1 = 1.5, (2·⅔)^−1 = 0.75, over 1.5.
        let mut b2 = with_priorities(&[1.0, 4.0, 0.0]);
        b2.priority.truncate(2);
        b2.returns.truncate(2);
        let (d, w) = b2.draw_prioritized(5, 9, 0, 200, 0.5, 1.0);
        for (i, x) in d.iter().zip(&w) {
            let want = if *i == 0 { 1.0 } else { 0.5 };
            assert!((x - want).abs() < 1e-6, "slot {i}: weight {x}");
        }
        assert_eq!(d, b2.draw_prioritized(5, 9, 0, 200, 0.5, 1.0).0);
    }

    #[test]
    fn drawn_gaps_become_priorities_and_new_slots_get_the_largest() {
        let mut b = with_priorities(&[1.0, 1.0, 1.0]);
        b.set_priorities(&[0, 2, 2], &[3.0, 0.5, -1.0]);
        assert_eq!(b.priority, vec![3.0 + PRIORITY_EPS, 1.0, PRIORITY_EPS]);
        // One more success overwrites the oldest slot (0) with the largest priority so far.
        b.observe(&obs_rows(&[4]), &[3], &[1.0], &[true], 1, 0.99, 3);
        assert_eq!(b.priority[0], 3.0 + PRIORITY_EPS);
        let flat = b.priorities_flat();
        let mut c = with_priorities(&[1.0, 1.0, 1.0]);
        c.restore_priorities(&flat, "t").unwrap();
        assert_eq!(
            (c.priority.clone(), c.max_priority),
            (b.priority.clone(), b.max_priority)
        );
        let err = c.restore_priorities(&flat[1..], "ck.bin").unwrap_err();
        assert!(
            err.to_string()
                .contains("ck.bin: self-imitation priorities: 3 values for 3 slots"),
            "{err}"
        );
        let err = c
            .restore_priorities(&[1.0, 1.0, -2.0, 1.0], "ck.bin")
            .unwrap_err();
        assert!(err.to_string().contains("a priority of -2"), "{err}");
        let err = c
            .restore_priorities(&[1.0, 1.0, 0.0, 1.0], "ck.bin")
            .unwrap_err();
        assert!(
            err.to_string().contains("a priority of 0 (must be > 0)"),
            "{err}"
        );
    }
}
