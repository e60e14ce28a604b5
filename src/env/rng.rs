//! CPU twin of `shaders/common/rng.wgsl`: a counter-based hash RNG keyed by
//! (seed, env, episode, tic). No state: the same counters give the same value on either path.

/// PCG-RXS-M-XS output permutation of one LCG step, used as a 32-bit hash.
#[inline(always)]
pub fn pcg_hash(v: u32) -> u32 {
    let s = v.wrapping_mul(747796405).wrapping_add(2891336453);
    let w = ((s >> ((s >> 28) + 4)) ^ s).wrapping_mul(277803737);
    (w >> 22) ^ w
}

/// The key of one (seed, env, episode, tic).
#[inline(always)]
pub fn rng_key(seed: u32, env: u32, episode: u32, tic: u32) -> u32 {
    let mut h = pcg_hash(seed ^ 0x9e3779b9);
    h = pcg_hash(h ^ env);
    h = pcg_hash(h.wrapping_add(episode.wrapping_mul(0x85ebca6b)));
    h = pcg_hash(h ^ tic.wrapping_mul(0xc2b2ae35));
    h
}

/// The `stream`-th 32-bit value under `key`.
#[inline(always)]
pub fn rng_u32(key: u32, stream: u32) -> u32 {
    pcg_hash(key ^ pcg_hash(stream.wrapping_add(0x27d4eb2f)))
}

/// A value in `[0, n)` (`n >= 1`).
#[inline(always)]
pub fn rng_below(key: u32, stream: u32, n: u32) -> u32 {
    rng_u32(key, stream) % n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_differ_across_every_counter() {
        let base = rng_key(0, 0, 0, 0);
        assert_ne!(base, rng_key(1, 0, 0, 0));
        assert_ne!(base, rng_key(0, 1, 0, 0));
        assert_ne!(base, rng_key(0, 0, 1, 0));
        assert_ne!(base, rng_key(0, 0, 0, 1));
    }

    #[test]
    fn below_is_roughly_uniform() {
        let mut counts = [0u32; 17];
        for i in 0..170_000u32 {
            counts[rng_below(rng_key(3, i, 0, 0), 0, 17) as usize] += 1;
        }
        for c in counts {
            assert!((9_000..11_000).contains(&c), "{counts:?}");
        }
    }
}
