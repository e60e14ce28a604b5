//! Episodic novelty (Never Give Up, Badia et al. 2020): a bonus that stops paying for a view
//! once the agent has seen it in the same episode.
//!
//! Each env keeps the embeddings of every observation of its current episode. The bonus for
//! reaching `s_t+1` compares its embedding `x` with that memory `M`:
//!
//! ```text
//! d_i²  = the k smallest ‖x − m‖² over m ∈ M
//! d̃_i   = max(d_i² / d̄² − ξ, 0)          d̄²: running mean of the k-NN distances
//! s     = sqrt(Σ_i ε / (d̃_i + ε)) + c
//! r_epi = 1 / s   (0 when s > s_max)
//! ```
//!
//! with NGU's constants (`k` 10, `ξ` 0.008, `ε` 1e-4, `c` 1e-3, `s_max` 8). A view seen `n`
//! times this episode pays about `1 / sqrt(min(n, k))`; one unlike anything in the memory pays
//! about `1 / (sqrt(k ε) + c) ≈ 30`. Then `x` joins the memory. An episode end clears it, and
//! the first observation of the next episode is its first entry.
//!
//! `recent` (`--episodic-recent`) leaves the newest entries out of the neighbours. In a
//! first-person view a turn changes the picture far more than a step forward, so against the
//! whole memory (whose nearest entry is the last frame) turning in place is always the most
//! novel action (`examples/ri_by_action.rs` measures it). Against the views of at least
//! `recent` steps ago, an agent turning on the spot meets its own earlier turns (a full turn
//! takes about 26 steps), and one walking into new rooms does not. A query with no older
//! entry gets 0.
//!
//! The embedding is the ICM's feature vector `φ(s)`, which the inverse model trains to hold
//! what the agent's actions change (NGU's choice too), or RND's fixed random target features
//! of the newest frame. Memories hold embeddings as they were computed, so they drift as an
//! encoder trains; NGU accepts the same.
//!
//! The pass runs on the host, once per rollout, before the update (with the curiosity
//! network as it was during the rollout). It is two steps so that it does not depend on the
//! order of the envs: first every env walks its rollout, collecting each query's k-NN
//! distances and growing its memory; then the batch's mean k-NN distance merges into `d̄²`
//! (an average over at most [`MEAN_WINDOW`] values, like the reward normaliser's window) and
//! the bonuses are computed with it. The state (memories, `d̄²` and its count) is in `f32` and
//! is saved in checkpoints, so a resumed run computes the same bonuses.

use rayon::prelude::*;

use crate::error::{Error, Result};

/// How the episodic bonus enters the intrinsic reward.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Episodic {
    /// No episodic bonus: `r_i` is the curiosity network's.
    Off,
    /// `r_i = r_epi`: the curiosity network only trains the embedding.
    Only,
    /// `r_i = r_curiosity · r_epi`: the curiosity reward, damped for views already seen in the
    /// episode.
    Product,
}

impl std::fmt::Display for Episodic {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Episodic::Off => "off",
            Episodic::Only => "only",
            Episodic::Product => "product",
        })
    }
}

/// NGU's cluster distance ξ.
pub const XI: f32 = 0.008;
/// NGU's kernel ε (the default of `--episodic-eps`).
pub const KERNEL_EPS: f32 = 1e-4;

/// The settings of the bonus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodicParams {
    /// Neighbours counted.
    pub k: usize,
    /// Newest memory entries left out of the neighbours.
    pub recent: usize,
    /// Kernel ε: a neighbour at normalised distance `d̃` counts `ε / (d̃ + ε)`; larger values
    /// count farther neighbours, so the bonus varies more between near and far views.
    pub eps: f32,
}
/// NGU's pseudo-count constant c.
pub const C: f32 = 1e-3;
/// NGU's maximum similarity.
pub const S_MAX: f32 = 8.0;
/// The running mean `d̄²` weighs at most this many k-NN distances.
pub const MEAN_WINDOW: f32 = 100_000.0;
/// Most embeddings one env remembers (an episode longer than this forgets its oldest views).
pub const CAPACITY: usize = 4096;

/// The episodic memories of `N` envs and the running mean k-NN distance.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EpisodicMemory {
    /// Embedding size (0 before the first rollout).
    pub dim: usize,
    /// Per env, the embeddings of its current episode, `[len · dim]` each.
    pub mem: Vec<Vec<f32>>,
    /// Running mean of the squared k-NN distances.
    pub mean_d2: f32,
    /// Distances that mean weighs (capped at [`MEAN_WINDOW`]).
    pub count_d2: f32,
}

/// One query's k smallest squared distances, ascending, `NaN`-free.
fn knn(x: &[f32], mem: &[f32], dim: usize, k: usize, out: &mut Vec<f32>) {
    out.clear();
    for m in mem.chunks_exact(dim) {
        let d: f32 = x.iter().zip(m).map(|(a, b)| (a - b) * (a - b)).sum();
        if out.len() < k {
            out.push(d);
        } else if d < out[k - 1] {
            out[k - 1] = d;
        } else {
            continue;
        }
        let mut i = out.len() - 1;
        while i > 0 && out[i - 1] > out[i] {
            out.swap(i - 1, i);
            i -= 1;
        }
    }
}

/// The bonus of one query from its k-NN distances, the running mean `mean_d2` and the kernel
/// ε `eps`.
pub fn bonus(d2: &[f32], mean_d2: f32, eps: f32) -> f32 {
    let m = if mean_d2 > 0.0 { mean_d2 } else { 1.0 };
    let sim: f32 = d2
        .iter()
        .map(|&d| eps / ((d / m - XI).max(0.0) + eps))
        .sum();
    let s = sim.sqrt() + C;
    if s > S_MAX { 0.0 } else { 1.0 / s }
}

impl EpisodicMemory {
    /// The bonuses `[T · N]` (time-major) of one rollout of `n` envs and `t_len` steps:
    /// `phi` `[(T + 1) · N · dim]` the embeddings of every observation (time-major rows, one
    /// per env), `ended` `[T · N]` non-zero where step `t` ended its env's episode (that
    /// transition gets 0). `p.k` neighbours among the memory but its `p.recent` newest entries
    /// (a query with none left gets 0). Updates the memories and the running mean.
    pub fn rollout(
        &mut self,
        phi: &[f32],
        ended: &[f32],
        t_len: usize,
        n: usize,
        p: &EpisodicParams,
    ) -> Result<Vec<f32>> {
        let (k, recent) = (p.k, p.recent);
        let rows = (t_len + 1) * n;
        if rows == 0 || phi.len() % rows != 0 || ended.len() != t_len * n || k == 0 {
            return Err(Error::Usage(format!(
                "episodic novelty: {} embedding values for {t_len} steps of {n} envs, {} \
                 episode flags, k = {k}",
                phi.len(),
                ended.len()
            )));
        }
        let dim = phi.len() / rows;
        if self.mem.is_empty() {
            self.dim = dim;
            self.mem = vec![Vec::new(); n];
        } else if self.mem.len() != n || self.dim != dim {
            return Err(Error::Usage(format!(
                "episodic novelty: the memory holds {} envs of {}-value embeddings, the rollout \
                 has {n} envs of {dim}",
                self.mem.len(),
                self.dim
            )));
        }
        let row = |t: usize, e: usize| &phi[(t * n + e) * dim..(t * n + e + 1) * dim];
        // 1. Each env's queries: k-NN distances, in time order, memory growing as it goes.
        let per_env: Vec<Vec<Vec<f32>>> = self
            .mem
            .par_iter_mut()
            .enumerate()
            .map(|(e, mem)| {
                let mut out = Vec::with_capacity(t_len);
                let mut buf = Vec::with_capacity(k);
                for t in 0..t_len {
                    if mem.is_empty() {
                        mem.extend_from_slice(row(t, e));
                    }
                    if ended[t * n + e] != 0.0 {
                        mem.clear();
                        out.push(Vec::new());
                        continue;
                    }
                    let x = row(t + 1, e);
                    let older = mem.len().saturating_sub(recent * dim);
                    knn(x, &mem[..older], dim, k, &mut buf);
                    out.push(buf.clone());
                    if mem.len() >= CAPACITY * dim {
                        mem.drain(..dim);
                    }
                    mem.extend_from_slice(x);
                }
                out
            })
            .collect();
        // 2. The batch's mean k-NN distance joins the running mean, then the bonuses.
        let (mut sum, mut cnt) = (0.0f64, 0usize);
        for q in per_env.iter().flatten() {
            sum += q.iter().map(|&d| d as f64).sum::<f64>();
            cnt += q.len();
        }
        if cnt > 0 {
            let batch = (sum / cnt as f64) as f32;
            let c = self.count_d2.min(MEAN_WINDOW);
            let cb = cnt as f32;
            self.mean_d2 = (self.mean_d2 * c + batch * cb) / (c + cb);
            self.count_d2 = (c + cb).min(MEAN_WINDOW);
        }
        // A query with no neighbour (ended, or only recent entries) gets 0.
        let mut out = vec![0.0f32; t_len * n];
        for (e, qs) in per_env.iter().enumerate() {
            for (t, q) in qs.iter().enumerate() {
                if !q.is_empty() {
                    out[t * n + e] = bonus(q, self.mean_d2, p.eps);
                }
            }
        }
        Ok(out)
    }

    /// The state as flat `f32` vectors: each env's memory length (in embeddings), every memory
    /// back to back, and `[dim, mean_d2, count_d2]`.
    pub fn to_flat(&self) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let d = self.dim.max(1);
        let lens = self.mem.iter().map(|m| (m.len() / d) as f32).collect();
        let all = self.mem.concat();
        (
            lens,
            all,
            vec![self.dim as f32, self.mean_d2, self.count_d2],
        )
    }

    /// The state [`EpisodicMemory::to_flat`] gave; `what` names the source in errors.
    pub fn from_flat(lens: &[f32], all: &[f32], head: &[f32], what: &str) -> Result<Self> {
        let bad = |m: String| Error::Usage(format!("{what}: episodic memory: {m}"));
        let [dim, mean_d2, count_d2] = head else {
            return Err(bad(format!("expected 3 header values, got {}", head.len())));
        };
        let dim = *dim as usize;
        let mut mem = Vec::with_capacity(lens.len());
        let mut at = 0usize;
        for &l in lens {
            if !(l >= 0.0 && l.fract() == 0.0 && l as usize <= CAPACITY) {
                return Err(bad(format!("a memory length of {l}")));
            }
            let len = l as usize * dim;
            let Some(slice) = all.get(at..at + len) else {
                return Err(bad(format!(
                    "lengths add up to more than the {} values stored",
                    all.len()
                )));
            };
            mem.push(slice.to_vec());
            at += len;
        }
        if at != all.len() {
            return Err(bad(format!(
                "{} values stored, lengths account for {at}",
                all.len()
            )));
        }
        Ok(EpisodicMemory {
            dim,
            mem,
            mean_d2: *mean_d2,
            count_d2: *count_d2,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ps(k: usize, recent: usize) -> EpisodicParams {
        EpisodicParams {
            k,
            recent,
            eps: KERNEL_EPS,
        }
    }

    /// A direct computation of one bonus: every distance, sorted, the k smallest.
    fn direct(x: &[f32], mem: &[Vec<f32>], k: usize, mean: f32) -> f32 {
        let mut d: Vec<f32> = mem
            .iter()
            .map(|m| x.iter().zip(m).map(|(a, b)| (a - b) * (a - b)).sum())
            .collect();
        d.sort_by(f32::total_cmp);
        d.truncate(k);
        let sim: f32 = d
            .iter()
            .map(|&d| KERNEL_EPS / ((d / mean - XI).max(0.0) + KERNEL_EPS))
            .sum();
        let s = sim.sqrt() + C;
        if s > S_MAX { 0.0 } else { 1.0 / s }
    }

    #[test]
    fn repeated_views_pay_less_and_episode_ends_clear_the_memory() {
        // One env, dim 2, 6 steps: views a b a a c, with the episode ending at step 3
        // (so s_4 = first view of the next episode).
        let (a, b, c) = ([0.0, 0.0], [1.0, 0.0], [0.0, 3.0]);
        let obs = [a, b, a, a, c, a, b];
        let phi: Vec<f32> = obs.iter().flatten().copied().collect();
        let ended = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0];
        let mut m = EpisodicMemory::default();
        let r = m.rollout(&phi, &ended, 6, 1, &ps(2, 0)).unwrap();
        assert_eq!(
            r[3], 0.0,
            "the transition that ends an episode gets no bonus"
        );
        // Step 0 (a → b): b is new; step 1 (b → a): a seen once; step 2 (a → a): a seen twice.
        assert!(r[0] > 10.0 && r[1] < 1.5 && r[2] < r[1], "{r:?}");
        // After the end the memory holds only c: step 4 (c → a) is new again.
        assert!(r[4] > 10.0, "{r:?}");
        assert_eq!(m.mem[0].len(), 3 * 2, "c, a, b");
        // Each bonus equals the direct computation with the final running mean.
        let mean = m.mean_d2;
        let mems: [&[[f32; 2]]; 6] = [&[a], &[a, b], &[a, b, a], &[], &[c], &[c, a]];
        for t in [0, 1, 2, 4, 5] {
            let mem: Vec<Vec<f32>> = mems[t].iter().map(|v| v.to_vec()).collect();
            let want = direct(&obs[t + 1], &mem, 2, mean);
            assert!(
                (r[t] - want).abs() <= 1e-5 * want.max(1.0),
                "step {t}: {} vs {want}",
                r[t]
            );
        }
    }

    #[test]
    fn recent_entries_are_left_out_of_the_neighbours() {
        // dim 1, one env: views 0, 1, 0, 5. With recent = 1 the query at step 1 (view 0) sees
        // only entries older than the newest (view 0 itself at step 0 is the newest then: none
        // left → 0); at step 2 (view 5) the memory [0, 1, 0] less the newest is [0, 1].
        let phi = [0.0, 1.0, 0.0, 5.0];
        let ended = [0.0; 3];
        let mut m = EpisodicMemory::default();
        let r = m.rollout(&phi, &ended, 3, 1, &ps(5, 1)).unwrap();
        assert_eq!(r[0], 0.0, "no entry older than the newest");
        // Step 1: memory [0, 1], less the newest: [0]; query 0 → distance 0 → about 1.
        assert!((r[1] - 1.0 / (1.0 + C)).abs() < 1e-3, "{r:?}");
        // Step 2: memory [0, 1, 0] less the newest: [0, 1]; query 5 → far from both.
        assert!(r[2] > 10.0, "{r:?}");
    }

    #[test]
    fn the_state_round_trips_and_envs_are_independent() {
        let (t_len, n, dim) = (5, 3, 4);
        let phi: Vec<f32> = (0..(t_len + 1) * n * dim)
            .map(|i| ((i * 7919) % 23) as f32 / 7.0)
            .collect();
        let ended: Vec<f32> = (0..t_len * n).map(|i| (i % 7 == 3) as u8 as f32).collect();
        let mut m = EpisodicMemory::default();
        m.rollout(&phi, &ended, t_len, n, &ps(3, 1)).unwrap();
        let (l, all, h) = m.to_flat();
        let back = EpisodicMemory::from_flat(&l, &all, &h, "test").unwrap();
        assert_eq!(back, m);
        // The same second rollout from both gives the same bonuses.
        let mut m2 = back;
        assert_eq!(
            m.rollout(&phi, &ended, t_len, n, &ps(3, 1)).unwrap(),
            m2.rollout(&phi, &ended, t_len, n, &ps(3, 1)).unwrap()
        );
        assert!(EpisodicMemory::from_flat(&[1.5], &all, &h, "ckpt").is_err());
        assert!(m.rollout(&phi, &ended, t_len, n + 1, &ps(3, 1)).is_err());
    }
}
