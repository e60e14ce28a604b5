//! Random-noise "curiosity" (the paper's sanity-check baseline): one draw per transition from a
//! uniform, Gaussian or Laplace distribution, from the counter-based hash RNG of
//! [`crate::env::rng`] keyed by (seed, update, step, env), so a run (and a resumed run) draws
//! the same values on every backend. Drawn on the host (`T × N` floats per update) and uploaded.

use crate::algo::Curiosity;
use crate::env::rng::{rng_key, rng_u32};

/// A uniform number in `(0, 1)` from 24 random bits.
fn unit(bits: u32) -> f64 {
    ((bits >> 8) as f64 + 0.5) / (1u32 << 24) as f64
}

/// `T × N` (time-major) noise rewards of `kind` with location `loc` and scale `scale` for
/// update number `update` of a learner seeded with `seed`. Zeros for non-noise kinds.
pub fn noise_rewards(
    kind: Curiosity,
    loc: f32,
    scale: f32,
    seed: u64,
    update: u64,
    t_len: usize,
    n: usize,
) -> Vec<f32> {
    let (s_lo, s_hi) = (seed as u32, (seed >> 32) as u32);
    let mut out = Vec::with_capacity(t_len * n);
    for t in 0..t_len {
        for e in 0..n {
            let key = rng_key(
                s_lo ^ 0x6e6f_6973,
                e as u32,
                (update as u32) ^ s_hi.rotate_left(16),
                t as u32 ^ (((update >> 32) as u32) << 16),
            );
            let u1 = unit(rng_u32(key, 0));
            let (loc, scale) = (loc as f64, scale as f64);
            let v = match kind {
                Curiosity::NoiseUniform => loc + scale * (2.0 * u1 - 1.0),
                Curiosity::NoiseGaussian => {
                    let u2 = unit(rng_u32(key, 1));
                    loc + scale * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
                }
                Curiosity::NoiseLaplace => {
                    // Inverse CDF with u in (-½, ½).
                    let u = u1 - 0.5;
                    loc - scale * u.signum() * (1.0 - 2.0 * u.abs()).ln()
                }
                _ => 0.0,
            };
            out.push(v as f32);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moments(v: &[f32]) -> (f64, f64) {
        let n = v.len() as f64;
        let m = v.iter().map(|x| *x as f64).sum::<f64>() / n;
        let var = v.iter().map(|x| (*x as f64 - m).powi(2)).sum::<f64>() / n;
        (m, var)
    }

    #[test]
    fn noise_has_the_requested_moments() {
        let n = 200_000;
        let (m, var) = moments(&noise_rewards(
            Curiosity::NoiseUniform,
            0.5,
            0.1,
            7,
            3,
            1,
            n,
        ));
        assert!(
            (m - 0.5).abs() < 1e-3 && (var - 0.01 / 3.0).abs() < 1e-4,
            "{m} {var}"
        );
        let (m, var) = moments(&noise_rewards(
            Curiosity::NoiseGaussian,
            -0.2,
            0.3,
            7,
            3,
            1,
            n,
        ));
        assert!(
            (m + 0.2).abs() < 3e-3 && (var - 0.09).abs() < 2e-3,
            "{m} {var}"
        );
        let (m, var) = moments(&noise_rewards(
            Curiosity::NoiseLaplace,
            0.0,
            0.2,
            7,
            3,
            1,
            n,
        ));
        assert!(m.abs() < 3e-3 && (var - 0.08).abs() < 3e-3, "{m} {var}");
        let a = noise_rewards(Curiosity::NoiseUniform, 0.0, 1.0, 7, 3, 4, 8);
        let b = noise_rewards(Curiosity::NoiseUniform, 0.0, 1.0, 7, 4, 4, 8);
        assert_ne!(a, b, "different updates draw different noise");
        assert_eq!(
            a,
            noise_rewards(Curiosity::NoiseUniform, 0.0, 1.0, 7, 3, 4, 8)
        );
    }
}
