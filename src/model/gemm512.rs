//! Single-threaded f32 matrix product with an AVX-512 micro-kernel, for the encoder's shapes
//! (x86-64 only; [`super::fastconv`] uses the `gemm` crate where [`available`] is false).
//!
//! Why: the `gemm` crate 0.19 uses 256-bit FMA kernels on stable Rust (its AVX-512 kernels sit
//! behind a nightly feature), and the encoder's products were half of an update's time. On this
//! project's 2-core Xeon the kernel below is 1.3-1.8× faster than the crate for the encoder's
//! forward, weight-gradient and input-gradient shapes (`benches/gemm.rs`).
//!
//! `dst[m × n] = lhs[m × k] · rhs[k × n]`, `dst` row-major. The right-hand side is packed into
//! panels of `W` columns (zero-padded); the left-hand side is read in place when one of its
//! strides is 1, in tiles of `MR` rows. Depth is blocked by `KC` so a block of the left-hand side
//! stays in L2 while the panels sweep it. Every output element is the sum over `p` in increasing
//! order within a depth block, blocks added in order: the result is deterministic.

use std::arch::x86_64::*;
use std::cell::RefCell;

/// Rows of one micro-tile.
const MR: usize = 12;
/// Depth block.
const KC: usize = 256;

thread_local! {
    static PACK: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

/// Whether this CPU can run [`gemm`].
pub fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
}

/// `dst = lhs · rhs`; strides in elements as (row, col). One of `lhs_rs`, `lhs_cs` must be 1.
///
/// # Safety
/// [`available`] must be true; `dst` must be valid for `m × n` writes and not alias the inputs;
/// the strides must keep every index inside `lhs` and `rhs`.
#[allow(clippy::too_many_arguments)]
pub unsafe fn gemm(
    m: usize,
    n: usize,
    k: usize,
    dst: *mut f32,
    lhs: &[f32],
    lhs_rs: usize,
    lhs_cs: usize,
    rhs: &[f32],
    rhs_rs: usize,
    rhs_cs: usize,
) {
    assert!(lhs_rs == 1 || lhs_cs == 1, "one lhs stride must be 1");
    assert!(m == 0 || k == 0 || lhs.len() > (m - 1) * lhs_rs + (k - 1) * lhs_cs);
    assert!(n == 0 || k == 0 || rhs.len() > (k - 1) * rhs_rs + (n - 1) * rhs_cs);
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        unsafe { std::ptr::write_bytes(dst, 0, m * n) };
        return;
    }
    let w = if n <= 16 { 16 } else { 32 };
    let panels = n.div_ceil(w);
    // A row-major right-hand side whose width is a whole number of panels is read in place.
    let in_place = rhs_cs == 1 && rhs_rs == n && n % w == 0;
    PACK.with(|p| {
        let (bp, ap) = &mut *p.borrow_mut();
        bp.clear();
        if !in_place {
            bp.resize(panels * k * w, 0.0);
        }
        for j in (0..panels).filter(|_| !in_place) {
            let j0 = j * w;
            let cols = w.min(n - j0);
            let panel = &mut bp[j * k * w..(j + 1) * k * w];
            for p in 0..k {
                let row = &mut panel[p * w..p * w + cols];
                for (c, v) in row.iter_mut().enumerate() {
                    *v = rhs[p * rhs_rs + (j0 + c) * rhs_cs];
                }
            }
        }
        ap.resize(MR * KC, 0.0);
        let rowmajor = lhs_cs == 1;
        for p0 in (0..k).step_by(KC) {
            let kc = KC.min(k - p0);
            for i0 in (0..m).step_by(MR) {
                let rows = MR.min(m - i0);
                // A full tile is read in place; a partial one is copied into a padded tile.
                let (a, ars, acs) = if rows == MR {
                    (
                        unsafe { lhs.as_ptr().add(i0 * lhs_rs + p0 * lhs_cs) },
                        lhs_rs,
                        lhs_cs,
                    )
                } else if rowmajor {
                    for r in 0..MR {
                        let src = (i0 + r.min(rows - 1)) * lhs_rs + p0;
                        ap[r * kc..(r + 1) * kc].copy_from_slice(&lhs[src..src + kc]);
                    }
                    (ap.as_ptr(), kc, 1)
                } else {
                    for q in 0..kc {
                        for r in 0..MR {
                            ap[q * MR + r] = lhs[(i0 + r.min(rows - 1)) + (p0 + q) * lhs_cs];
                        }
                    }
                    (ap.as_ptr(), 1, MR)
                };
                for j in 0..panels {
                    let j0 = j * w;
                    let cols = w.min(n - j0);
                    let (b, ldb) = if in_place {
                        (unsafe { rhs.as_ptr().add(j0 + p0 * n) }, n)
                    } else {
                        (unsafe { bp.as_ptr().add(j * k * w + p0 * w) }, w)
                    };
                    let c = unsafe { dst.add(i0 * n + j0) };
                    let acc = p0 > 0;
                    unsafe {
                        match (w, rowmajor) {
                            (16, true) => {
                                tile::<1, true>(kc, a, ars, acs, b, ldb, c, n, rows, cols, acc)
                            }
                            (16, false) => {
                                tile::<1, false>(kc, a, ars, acs, b, ldb, c, n, rows, cols, acc)
                            }
                            (_, true) => {
                                tile::<2, true>(kc, a, ars, acs, b, ldb, c, n, rows, cols, acc)
                            }
                            (_, false) => {
                                tile::<2, false>(kc, a, ars, acs, b, ldb, c, n, rows, cols, acc)
                            }
                        }
                    }
                }
            }
        }
    });
}

/// One `MR × 16·NV` tile: `c[rows × cols] (+)= a[MR × kc] · b[kc × 16·NV]`.
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx512f")]
unsafe fn tile<const NV: usize, const ROWMAJOR: bool>(
    kc: usize,
    a: *const f32,
    ars: usize,
    acs: usize,
    b: *const f32,
    ldb: usize,
    c: *mut f32,
    ldc: usize,
    rows: usize,
    cols: usize,
    accumulate: bool,
) {
    let mut acc = [[_mm512_setzero_ps(); NV]; MR];
    for p in 0..kc {
        let mut bv = [_mm512_setzero_ps(); NV];
        for (v, bv) in bv.iter_mut().enumerate() {
            *bv = unsafe { _mm512_loadu_ps(b.add(p * ldb + 16 * v)) };
        }
        for (r, acc) in acc.iter_mut().enumerate() {
            let off = if ROWMAJOR { r * ars + p } else { r + p * acs };
            let av = _mm512_set1_ps(unsafe { *a.add(off) });
            for v in 0..NV {
                acc[v] = _mm512_fmadd_ps(av, bv[v], acc[v]);
            }
        }
    }
    for (r, acc) in acc.iter().enumerate().take(rows) {
        for (v, acc) in acc.iter().enumerate() {
            let c0 = 16 * v;
            if c0 >= cols {
                break;
            }
            let left = cols - c0;
            let mask: __mmask16 = if left >= 16 {
                0xffff
            } else {
                (1u16 << left) - 1
            };
            let dst = unsafe { c.add(r * ldc + c0) };
            let mut out = *acc;
            if accumulate {
                out = _mm512_add_ps(out, unsafe { _mm512_maskz_loadu_ps(mask, dst) });
            }
            unsafe { _mm512_mask_storeu_ps(dst, mask, out) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{available, gemm};

    /// Every layout the encoder uses, tile and panel remainders, and depth past one block.
    #[test]
    fn matches_a_direct_sum_for_every_stride_layout_and_remainder() {
        if !available() {
            eprintln!("no AVX-512 on this CPU: the kernel is not used here");
            return;
        }
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5
        };
        for &(m, n, k) in &[
            (24, 32, 288),
            (37, 45, 301),
            (13, 16, 7),
            (1, 1, 1),
            (12, 17, 600),
        ] {
            for lhs_row_major in [true, false] {
                for rhs_row_major in [true, false] {
                    let lhs: Vec<f32> = (0..m * k).map(|_| rnd()).collect();
                    let rhs: Vec<f32> = (0..k * n).map(|_| rnd()).collect();
                    let (lrs, lcs) = if lhs_row_major { (k, 1) } else { (1, m) };
                    let (rrs, rcs) = if rhs_row_major { (n, 1) } else { (1, k) };
                    let mut got = vec![f32::NAN; m * n];
                    unsafe { gemm(m, n, k, got.as_mut_ptr(), &lhs, lrs, lcs, &rhs, rrs, rcs) };
                    for i in 0..m {
                        for j in 0..n {
                            let want: f64 = (0..k)
                                .map(|p| {
                                    lhs[i * lrs + p * lcs] as f64 * rhs[p * rrs + j * rcs] as f64
                                })
                                .sum();
                            let err = (got[i * n + j] as f64 - want).abs();
                            assert!(
                                err < 1e-5,
                                "m{m} n{n} k{k} ({i},{j}): {} vs {want}",
                                got[i * n + j]
                            );
                        }
                    }
                }
            }
        }
    }
}
