// Counter-based hash RNG keyed by (seed, env, episode, tic), one value per `stream`.
// Twin: src/env/rng.rs. Pure u32 arithmetic (wrapping), so CPU and GPU agree bit for bit.

// PCG-RXS-M-XS 32-bit output permutation of one LCG step (O'Neill), used as a hash.
fn pcg_hash(v: u32) -> u32 {
    let s = v * 747796405u + 2891336453u;
    let w = ((s >> ((s >> 28u) + 4u)) ^ s) * 277803737u;
    return (w >> 22u) ^ w;
}

// The key of one (seed, env, episode, tic): a chain of hashes, so neighbouring counters
// give unrelated keys.
fn rng_key(seed: u32, env: u32, episode: u32, tic: u32) -> u32 {
    var h = pcg_hash(seed ^ 0x9e3779b9u);
    h = pcg_hash(h ^ env);
    h = pcg_hash(h + episode * 0x85ebca6bu);
    h = pcg_hash(h ^ (tic * 0xc2b2ae35u));
    return h;
}

// The `stream`-th 32-bit value under `key`.
fn rng_u32(key: u32, stream: u32) -> u32 {
    return pcg_hash(key ^ pcg_hash(stream + 0x27d4eb2fu));
}

// A value in [0, n) (n >= 1); the modulo bias is below n / 2^32.
fn rng_below(key: u32, stream: u32, n: u32) -> u32 {
    return rng_u32(key, stream) % n;
}
