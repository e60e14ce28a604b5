//! `cargo bench --bench gemm`: the encoder's matrix products (one thread), the AVX-512 kernel of
//! `gpucur::model::gemm512` beside the `gemm` crate on the same inputs in the same run, one JSON
//! object per shape. Shapes: a 2,016-row work chunk of the forward (`fwd`), weight-gradient
//! (`wgrad`, left side transposed) and input-gradient (`igrad`, right side transposed) products
//! at 32 and 16 channels, the first layer (4 input channels), and the LSTM policy's input
//! projection with its two gradients.

use std::time::Instant;

#[cfg(target_arch = "x86_64")]
fn main() {
    if !gpucur::model::gemm512::available() {
        println!("{{\"skipped\": \"no AVX-512 on this CPU; the encoder uses the gemm crate\"}}");
        return;
    }
    let mut seed = 1u64;
    let mut rnd = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5
    };
    // (name, m, n, k, lhs row-major, rhs row-major)
    let shapes = [
        ("fwd32", 2016, 32, 288, true, true),
        ("wgrad32", 288, 32, 2016, false, true),
        ("igrad32", 2016, 288, 32, true, false),
        ("fwd16", 2016, 16, 144, true, true),
        ("wgrad16", 144, 16, 2016, false, true),
        ("igrad16", 2016, 144, 16, true, false),
        ("l1fwd", 1764, 32, 36, true, true),
        ("l1wgrad", 36, 32, 1764, false, true),
        // The LSTM's input projection at 16 envs × 21 frames (x [336, 288] · W [288, 1024]) and
        // its two gradients.
        ("lstm_in_fwd", 336, 1024, 288, true, true),
        ("lstm_in_dx", 336, 288, 1024, true, false),
        ("lstm_in_dw", 288, 1024, 336, false, true),
    ];
    for (name, m, n, k, lhs_rm, rhs_rm) in shapes {
        let lhs: Vec<f32> = (0..m * k).map(|_| rnd()).collect();
        let rhs: Vec<f32> = (0..k * n).map(|_| rnd()).collect();
        let (lrs, lcs) = if lhs_rm { (k, 1) } else { (1, m) };
        let (rrs, rcs) = if rhs_rm { (n, 1) } else { (1, k) };
        let mut out = vec![0f32; m * n];
        let crate_gemm = |out: &mut [f32]| unsafe {
            gemm::gemm(
                m,
                n,
                k,
                out.as_mut_ptr(),
                1,
                n as isize,
                false,
                lhs.as_ptr(),
                lcs as isize,
                lrs as isize,
                rhs.as_ptr(),
                rcs as isize,
                rrs as isize,
                0.0,
                1.0,
                false,
                false,
                false,
                gemm::Parallelism::None,
            )
        };
        let avx512 = |out: &mut [f32]| unsafe {
            gpucur::model::gemm512::gemm(m, n, k, out.as_mut_ptr(), &lhs, lrs, lcs, &rhs, rrs, rcs)
        };
        let reps = ((2e8 / (m * n * k) as f64) as usize).max(3);
        let (mut best_crate, mut best_avx512) = (f64::MAX, f64::MAX);
        // Interleaved, best of 7: the two see the same machine state.
        for _ in 0..7 {
            let t = Instant::now();
            for _ in 0..reps {
                crate_gemm(&mut out);
            }
            best_crate = best_crate.min(t.elapsed().as_secs_f64());
            let t = Instant::now();
            for _ in 0..reps {
                avx512(&mut out);
            }
            best_avx512 = best_avx512.min(t.elapsed().as_secs_f64());
        }
        let gflops = |t: f64| 2.0 * (m * n * k * reps) as f64 / t / 1e9;
        println!(
            "{{\"shape\": \"{name}\", \"m\": {m}, \"n\": {n}, \"k\": {k}, \"gemm_crate_gflops\": {:.1}, \"avx512_gflops\": {:.1}, \"speedup\": {:.2}}}",
            gflops(best_crate),
            gflops(best_avx512),
            best_crate / best_avx512
        );
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn main() {
    println!("{{\"skipped\": \"the AVX-512 kernel is x86-64 only\"}}");
}
