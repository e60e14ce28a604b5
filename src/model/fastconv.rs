//! The pieces of the encoder's layer `y = ELU(conv3x3/stride 2/pad 1(x) + b)` on the Flex (CPU)
//! backend, which [`super::fastenc`] runs for all four layers as one operation: im2col and
//! col2im on NHWC activations, the matrix product ([`super::gemm512`]'s AVX-512 kernel where the
//! CPU has it, else the `gemm` crate, the one burn-flex itself uses), bias + ELU from one
//! polynomial `exp`, its backward `dz = dy · ELU'(z)` (from the output: `ELU'(z) = 1` where
//! `y > 0`, else `y + 1`) with the bias sums, the weight-layout map, and the helpers that read
//! and make Flex tensors in place (shared with [`super::fastlstm`]).
//!
//! Why not burn's ops: burn-flex 0.22 runs a convolution as one small matrix product per image
//! and tile (32 × 288 × 9 for the last layer), its backward as a transposed convolution built
//! the same way, and ELU as five element-wise passes; on this network that made the whole
//! update about three times slower than PyTorch on the same two cores.
//!
//! Layout: activations are NHWC (`[B, H, W, C]`). The weights come in burn's `[Cout, Cin, 3, 3]`
//! layout, so the CPU and wgpu paths share parameters and checkpoints; [`Geom::gemm_weights`]
//! copies them into the GEMM's `[9 · Cin, Cout]` (rows in `(ky, kx, cin)` order) and
//! [`Geom::burn_weights`] hands a weight gradient back in burn's layout (through burn's permute
//! and reshape that copy was a strided element-by-element gather, 9% of an inference step at 16
//! envs). Other backends (wgpu) use burn's `conv2d`.

use burn::tensor::{Bytes, DType, Device, Shape};
use burn_flex::{FlexTensor, Layout};

/// True when `device` runs on the Flex backend (with or without autodiff).
pub fn is_flex(device: &Device) -> bool {
    device.clone().without_autodiff() == Device::flex()
}

/// Per image, `[P, C]` → `[C, P]` (`P` = pixels): NHWC ↔ the flattened `(c, y, x)` order.
pub(super) fn transpose_images(v: &[f32], p: usize, c: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; v.len()];
    for (src, dst) in v.chunks_exact(p * c).zip(out.chunks_exact_mut(p * c)) {
        for i in 0..p {
            for j in 0..c {
                dst[j * p + i] = src[i * c + j];
            }
        }
    }
    out
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Geom {
    pub(super) b: usize,
    pub(super) h: usize,
    pub(super) w: usize,
    pub(super) cin: usize,
    pub(super) ho: usize,
    pub(super) wo: usize,
    pub(super) cout: usize,
}

impl Geom {
    pub(super) fn new(x: &Shape, w: &Shape) -> Geom {
        let d = x.as_slice();
        let wd = w.as_slice();
        assert_eq!(d.len(), 4, "conv3x3s2_elu: x must be [B, H, W, C]");
        assert!(
            wd.len() == 4 && wd[2] == 3 && wd[3] == 3,
            "conv3x3s2_elu: w must be [Cout, Cin, 3, 3]"
        );
        assert_eq!(wd[1], d[3], "conv3x3s2_elu: w's Cin must be x's channels");
        Geom {
            b: d[0],
            h: d[1],
            w: d[2],
            cin: d[3],
            ho: (d[1] - 1) / 2 + 1,
            wo: (d[2] - 1) / 2 + 1,
            cout: wd[0],
        }
    }
    /// Burn's `[Cout, Cin, 3, 3]` weights → the GEMM's `[9 Cin, Cout]`.
    pub(super) fn gemm_weights(&self, w: &[f32]) -> Vec<f32> {
        self.permute_weights(w, true)
    }
    /// A `[9 Cin, Cout]` weight gradient → burn's `[Cout, Cin, 3, 3]`.
    pub(super) fn burn_weights(&self, dw: &[f32]) -> Vec<f32> {
        self.permute_weights(dw, false)
    }
    /// The one index map between the two weight layouts, read one way or the other.
    fn permute_weights(&self, src: &[f32], to_gemm: bool) -> Vec<f32> {
        let (cin, cout) = (self.cin, self.cout);
        let mut out = vec![0.0f32; 9 * cin * cout];
        for co in 0..cout {
            for ci in 0..cin {
                for t in 0..9 {
                    let (gemm, burn) = ((t * cin + ci) * cout + co, (co * cin + ci) * 9 + t);
                    if to_gemm {
                        out[gemm] = src[burn];
                    } else {
                        out[burn] = src[gemm];
                    }
                }
            }
        }
        out
    }
    pub(super) fn k(&self) -> usize {
        9 * self.cin
    }
    pub(super) fn pix(&self) -> usize {
        self.ho * self.wo
    }
}

/// `t` itself when its elements are one contiguous window of its buffer (a batch slice of the
/// rollout's frames is: copying it cost 3% of an update), else a contiguous copy. Shared with
/// [`super::fastlstm`].
pub(super) fn contiguous(t: &FlexTensor) -> FlexTensor {
    assert_eq!(
        t.dtype(),
        DType::F32,
        "the fused CPU ops work on f32 tensors"
    );
    if t.as_slice::<f32>().is_some() {
        return t.clone();
    }
    t.to_contiguous()
}

pub(super) fn slice(t: &FlexTensor) -> &[f32] {
    t.as_slice::<f32>().expect("contiguous f32")
}

pub(super) fn flex_tensor(data: Vec<f32>, shape: Vec<usize>) -> FlexTensor {
    FlexTensor::new(
        Bytes::from_elems(data),
        Layout::contiguous(Shape::from(shape)),
        DType::F32,
    )
}

/// Rows `[nb · Ho · Wo, 9 Cin]` of the im2col matrix for images `b0 .. b0 + nb`.
pub(super) fn im2col(x: &[f32], g: &Geom, b0: usize, nb: usize, cols: &mut [f32]) {
    assert_eq!(cols.len(), nb * g.pix() * g.k());
    assert!(x.len() >= (b0 + nb) * g.h * g.w * g.cin);
    // Fixed channel counts let the per-tap copies compile to a few vector moves; with AVX-512
    // a 16-channel tap is one register.
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512; the asserts above bound every index `im2col_body` uses.
        unsafe { im2col_avx512(x, g, b0, nb, cols) };
        return;
    }
    // With AVX2 a 16-channel kernel row (192 bytes) is six register moves; the baseline build
    // (SSE2) called `memcpy` for it (on a Zen 2 host `memmove` was 6.4% of a dense update's
    // profile beside im2col's own 11.9%).
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2; the asserts above bound every index `im2col_body` uses.
        unsafe { im2col_avx2(x, g, b0, nb, cols) };
        return;
    }
    // SAFETY: as above.
    unsafe { im2col_any(x, g, b0, nb, cols) };
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn im2col_avx2(x: &[f32], g: &Geom, b0: usize, nb: usize, cols: &mut [f32]) {
    unsafe { im2col_any(x, g, b0, nb, cols) };
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn im2col_avx512(x: &[f32], g: &Geom, b0: usize, nb: usize, cols: &mut [f32]) {
    unsafe { im2col_any(x, g, b0, nb, cols) };
}

/// # Safety
/// `x` holds images `.. b0 + nb` and `cols` exactly their rows (checked by [`im2col`]).
#[inline(always)]
unsafe fn im2col_any(x: &[f32], g: &Geom, b0: usize, nb: usize, cols: &mut [f32]) {
    unsafe {
        match g.cin {
            4 => im2col_body::<4>(x, g, b0, nb, cols, 4),
            16 => im2col_body::<16>(x, g, b0, nb, cols, 16),
            32 => im2col_body::<32>(x, g, b0, nb, cols, 32),
            c => im2col_body::<0>(x, g, b0, nb, cols, c),
        }
    }
}

/// One copy per kernel row: in NHWC the three taps `kx = 0, 1, 2` of a kernel row are
/// `3 · cin` consecutive input values, and consecutive values of the im2col row too. `C > 0`
/// fixes the channel count at compile time.
///
/// # Safety
/// As [`im2col_any`].
#[inline(always)]
unsafe fn im2col_body<const C: usize>(
    x: &[f32],
    g: &Geom,
    b0: usize,
    nb: usize,
    cols: &mut [f32],
    cin: usize,
) {
    let cin = if C > 0 { C } else { cin };
    let k = 9 * cin;
    let (xp, mut dst) = (x.as_ptr(), cols.as_mut_ptr());
    for b in b0..b0 + nb {
        for oy in 0..g.ho {
            for ox in 0..g.wo {
                // Padded coordinates: image row iy - 1, image column ix - 1; the taps of a row
                // are columns 2 ox + kx, and those outside 1 ..= w are zero.
                let lo = usize::from(ox == 0);
                let hi = 3.min(g.w + 1 - 2 * ox);
                for ky in 0..3 {
                    let iy = 2 * oy + ky;
                    // SAFETY: `dst` walks `cols` row by row (`cols.len()` is rows × k); the
                    // source span is columns 2 ox + lo - 1 .. 2 ox + hi - 1 of image row iy - 1
                    // of image `b`, all inside `x` (checked by `im2col`).
                    unsafe {
                        let d = dst.add(ky * 3 * cin);
                        if iy < 1 || iy > g.h {
                            std::ptr::write_bytes(d, 0, 3 * cin);
                            continue;
                        }
                        let s = xp.add(((b * g.h + iy - 1) * g.w + 2 * ox + lo - 1) * cin);
                        if lo == 0 && hi == 3 {
                            std::ptr::copy_nonoverlapping(s, d, 3 * cin);
                        } else if C > 0 && hi - lo == 2 {
                            // The first column (taps 1, 2) and the last of an odd width
                            // (taps 0, 1): a fixed length, so no library call per edge pixel.
                            std::ptr::write_bytes(d, 0, 3 * C);
                            std::ptr::copy_nonoverlapping(s, d.add(lo * C), 2 * C);
                        } else {
                            std::ptr::write_bytes(d, 0, 3 * cin);
                            std::ptr::copy_nonoverlapping(s, d.add(lo * cin), (hi - lo) * cin);
                        }
                    }
                }
                dst = unsafe { dst.add(k) };
            }
        }
    }
}

/// Add the rows of `cols` (`[nb · Ho · Wo, 9 Cin]`) back into `dx`, the images of one chunk
/// (`[nb, H, W, Cin]`, local image indices).
pub(super) fn col2im(cols: &[f32], g: &Geom, nb: usize, dx: &mut [f32]) {
    match g.cin {
        4 => col2im_body(cols, g, nb, dx, 4, add_c::<12>),
        16 => col2im_body(cols, g, nb, dx, 16, add_c::<48>),
        32 => col2im_body(cols, g, nb, dx, 32, add_c::<96>),
        c => col2im_body(cols, g, nb, dx, c, add_into),
    }
}

/// `d += s`, element by element.
#[inline(always)]
pub(super) fn add_into(d: &mut [f32], s: &[f32]) {
    for (d, v) in d.iter_mut().zip(s) {
        *d += v;
    }
}

/// Raw pointer into one output buffer, shared by parallel chunks of work that each write only
/// their own disjoint part of it (shared with [`super::fastlstm`] and [`super::fastenc`]).
#[derive(Clone, Copy)]
pub(super) struct Out(pub(super) *mut f32);
// SAFETY: every user writes disjoint parts of the buffer from its chunks.
unsafe impl Send for Out {}
unsafe impl Sync for Out {}

/// `d += s` over one kernel row's taps; `N` is three taps (`3 · cin`), the length of all but
/// the edge rows.
#[inline(always)]
fn add_c<const N: usize>(d: &mut [f32], s: &[f32]) {
    if d.len() == N {
        let d: &mut [f32; N] = d.try_into().expect("3 taps");
        let s: &[f32; N] = s.try_into().expect("3 taps");
        for i in 0..N {
            d[i] += s[i];
        }
    } else {
        add_into(d, s);
    }
}

#[inline(always)]
fn col2im_body(
    cols: &[f32],
    g: &Geom,
    nb: usize,
    dx: &mut [f32],
    cin: usize,
    add: impl Fn(&mut [f32], &[f32]),
) {
    let k = 9 * cin;
    let mut row = 0;
    for b in 0..nb {
        for oy in 0..g.ho {
            for ox in 0..g.wo {
                let src = &cols[row * k..(row + 1) * k];
                // As in `im2col_body`: the taps of one kernel row are consecutive in `dx`.
                let lo = usize::from(ox == 0);
                let hi = 3.min(g.w + 1 - 2 * ox);
                for ky in 0..3 {
                    let iy = 2 * oy + ky;
                    if iy < 1 || iy > g.h {
                        continue;
                    }
                    let o = ((b * g.h + iy - 1) * g.w + 2 * ox + lo - 1) * cin;
                    let s = (ky * 3 + lo) * cin;
                    let n = (hi - lo) * cin;
                    add(&mut dx[o..o + n], &src[s..s + n]);
                }
                row += 1;
            }
        }
    }
}

/// `dst[m × n] = lhs[m × k] · rhs[k × n]` with element strides given as (row, col).
#[allow(clippy::too_many_arguments)]
pub(super) fn matmul(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    lhs: &[f32],
    lhs_rs: usize,
    lhs_cs: usize,
    rhs: &[f32],
    rhs_rs: usize,
    rhs_cs: usize,
) {
    assert!(dst.len() >= m * n);
    // SAFETY: `dst` holds m × n writable elements (checked above).
    unsafe {
        matmul_into(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            lhs,
            lhs_rs,
            lhs_cs,
            rhs,
            rhs_rs,
            rhs_cs,
        )
    }
}

/// [`matmul`] into raw (possibly uninitialised) memory; every one of the `m × n` row-major
/// elements is written.
///
/// # Safety
/// `dst` must be valid for writes of `m × n` elements and not alias `lhs` or `rhs`.
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn matmul_into(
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
    assert!(m == 0 || k == 0 || lhs.len() > (m - 1) * lhs_rs + (k - 1) * lhs_cs);
    assert!(n == 0 || k == 0 || rhs.len() > (k - 1) * rhs_rs + (n - 1) * rhs_cs);
    #[cfg(target_arch = "x86_64")]
    if super::gemm512::available() && (lhs_rs == 1 || lhs_cs == 1) {
        // SAFETY: AVX-512 is present, the asserts above bound every read, and the caller's
        // contract on `dst` is the one `gemm512::gemm` needs.
        unsafe { super::gemm512::gemm(m, n, k, dst, lhs, lhs_rs, lhs_cs, rhs, rhs_rs, rhs_cs) };
        return;
    }
    // SAFETY: the asserts keep every index gemm reads inside `lhs` and `rhs`; the caller
    // guarantees `dst` (m × n, row-major) is writable and unaliased. With `read_dst = false`
    // gemm only writes `dst`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
            1,
            n as isize,
            false,
            lhs.as_ptr(),
            lhs_cs as isize,
            lhs_rs as isize,
            rhs.as_ptr(),
            rhs_cs as isize,
            rhs_rs as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

thread_local! {
    /// Per-thread scratch (im2col rows, and a chunk of `dz`), kept between calls (it only grows).
    static SCRATCH: std::cell::RefCell<(Vec<f32>, Vec<f32>)> =
        const { std::cell::RefCell::new((Vec::new(), Vec::new())) };
}

/// Run `f` on this thread's two scratch buffers of `a` and `b` elements (contents unspecified).
pub(super) fn with_scratch<R>(
    a: usize,
    b: usize,
    f: impl FnOnce(&mut [f32], &mut [f32]) -> R,
) -> R {
    SCRATCH.with(|s| {
        let (va, vb) = &mut *s.borrow_mut();
        if va.len() < a {
            va.resize(a, 0.0);
        }
        if vb.len() < b {
            vb.resize(b, 0.0);
        }
        f(&mut va[..a], &mut vb[..b])
    })
}

/// `n` uninitialised elements (for buffers that are written in full before they are read).
pub(super) fn uninit_vec(n: usize) -> Vec<std::mem::MaybeUninit<f32>> {
    let mut v = Vec::with_capacity(n);
    // SAFETY: MaybeUninit needs no initialisation.
    unsafe { v.set_len(n) };
    v
}

/// # Safety
/// Every element of `v` must have been written.
pub(super) unsafe fn assume_init(v: Vec<std::mem::MaybeUninit<f32>>) -> Vec<f32> {
    let mut v = std::mem::ManuallyDrop::new(v);
    // SAFETY: the caller wrote every element; MaybeUninit<f32> and f32 have the same layout.
    unsafe { Vec::from_raw_parts(v.as_mut_ptr().cast::<f32>(), v.len(), v.capacity()) }
}

/// `exp(z) = 2^n · (1 + r · q(r))` for `z <= 0`, returned as `(2^n, r · q(r))`, without a
/// library call so that the ELU loop vectorises: `n = round(z / ln 2)` (by the 1.5 · 2²³
/// rounding trick), `r = z − n ln 2` (ln 2 in two parts, so `r` is exact), `|r| <= ln 2 / 2`,
/// and `1 + r · q(r)` is the Taylor polynomial of `exp(r)` to degree 7 (truncation error below
/// 6e-9 relative). Inputs below −87 give `2^-126` (ELU gives −1 there either way).
#[inline(always)]
pub(super) fn exp_parts(z: f32) -> (f32, f32) {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split so that n · LN2_HI is exact for |n| <= 126 (Cody and Waite).
    const LN2_HI: f32 = 0.693_359_4; // 355 / 512
    const LN2_LO: f32 = -2.121_944_4e-4;
    const ROUND: f32 = 12_582_912.0; // 1.5 · 2^23
    let t = (z * LOG2E).max(-126.0);
    let shifted = t + ROUND; // n = round(t) sits in the low mantissa bits
    let n = shifted - ROUND;
    let r = ((z - n * LN2_HI) - n * LN2_LO).max(-0.35);
    let q = 1.0
        + r * (0.5
            + r * (1.0 / 6.0
                + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0))))));
    // 2^n from the integer bits (no float → int conversion, so the loop vectorises).
    let two_n = shifted
        .to_bits()
        .wrapping_sub(ROUND.to_bits())
        .wrapping_add(127)
        << 23;
    (f32::from_bits(two_n), r * q)
}

/// `exp(z)` for `z <= 0` (see [`exp_parts`]).
#[cfg(test)]
fn exp_nonpositive(z: f32) -> f32 {
    let (two_n, rq) = exp_parts(z);
    two_n * (1.0 + rq)
}

/// `exp(z) − 1` for `z <= 0` (the negative branch of ELU), one polynomial:
/// `2^n · r q(r) + (2^n − 1)`. Near 0 (`n = 0`) that is `r · q(r)` with no cancellation, and
/// `2^n − 1` is exact for every `n` that does not round it to −1.
#[inline(always)]
fn expm1_nonpositive(z: f32) -> f32 {
    let (two_n, rq) = exp_parts(z);
    two_n * rq + (two_n - 1.0)
}

/// `y ← ELU(y + b)` over rows of `b.len()` values, 8 lanes wide where the CPU has AVX2
/// (detected at run time; the generic build targets SSE2).
pub(super) fn bias_elu(y: &mut [f32], bias: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU supports the features the function is compiled for.
        unsafe { bias_elu_avx512(y, bias) };
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features the function is compiled for.
        unsafe { bias_elu_avx2(y, bias) };
        return;
    }
    bias_elu_generic(y, bias);
}

#[inline(always)]
fn bias_elu_generic(y: &mut [f32], bias: &[f32]) {
    // The encoder's widths get a row length fixed at compile time (whole vector registers).
    match bias.len() {
        16 => bias_elu_rows::<16>(y, bias),
        32 => bias_elu_rows::<32>(y, bias),
        _ => bias_elu_rows::<0>(y, bias),
    }
}

/// [`bias_elu`] over rows of `C` values (`C = 0`: `bias.len()`, known at run time only).
#[inline(always)]
fn bias_elu_rows<const C: usize>(y: &mut [f32], bias: &[f32]) {
    let c = if C > 0 { C } else { bias.len() };
    let bias = &bias[..c];
    for r in y.chunks_exact_mut(c) {
        for (v, b) in r[..c].iter_mut().zip(bias) {
            let z = *v + b;
            let e = expm1_nonpositive(z.min(0.0));
            // NaN stays NaN (`min` and the polynomial would turn it into a number).
            *v = if z > 0.0 || z.is_nan() { z } else { e };
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn bias_elu_avx2(y: &mut [f32], bias: &[f32]) {
    bias_elu_generic(y, bias);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn bias_elu_avx512(y: &mut [f32], bias: &[f32]) {
    bias_elu_generic(y, bias);
}

/// `dz = dy · ELU'(z)`, with `ELU'(z) = 1` where `y > 0`, else `y + 1` (= `exp(z)`); and
/// `db += Σ_rows dz` over rows of `db.len()` values. AVX-512 or AVX2 where the CPU has it (the
/// generic build targets SSE2).
pub(super) fn elu_grad_and_bias(y: &[f32], dy: &[f32], dz: &mut [f32], db: Option<&mut [f32]>) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU supports the features the function is compiled for.
        unsafe { elu_grad_and_bias_avx512(y, dy, dz, db) };
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports the features the function is compiled for.
        unsafe { elu_grad_and_bias_avx2(y, dy, dz, db) };
        return;
    }
    elu_grad_and_bias_body(y, dy, dz, db);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn elu_grad_and_bias_avx2(y: &[f32], dy: &[f32], dz: &mut [f32], db: Option<&mut [f32]>) {
    elu_grad_and_bias_body(y, dy, dz, db);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn elu_grad_and_bias_avx512(y: &[f32], dy: &[f32], dz: &mut [f32], db: Option<&mut [f32]>) {
    elu_grad_and_bias_body(y, dy, dz, db);
}

#[inline(always)]
fn elu_grad_and_bias_body(y: &[f32], dy: &[f32], dz: &mut [f32], db: Option<&mut [f32]>) {
    for ((d, &y), &g) in dz.iter_mut().zip(y).zip(dy) {
        *d = if y > 0.0 { g } else { g * (y + 1.0) };
    }
    if let Some(db) = db {
        for r in dz.chunks_exact(db.len()) {
            for (s, v) in db.iter_mut().zip(r) {
                *s += v;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{exp_nonpositive, expm1_nonpositive};

    #[test]
    fn polynomial_exp_matches_the_library_exp() {
        let mut worst = 0.0f64;
        for i in 0..=200_000 {
            let z = -(i as f32) * 87.0 / 200_000.0;
            let want = (z as f64).exp();
            let got = exp_nonpositive(z) as f64;
            worst = worst.max((got - want).abs() / want);
        }
        assert!(worst < 3e-7, "worst relative error {worst}");
        assert_eq!(exp_nonpositive(0.0), 1.0);
        let mut worst_m1 = 0.0f64;
        for i in 1..=200_000 {
            let z = -(i as f32) * 3.0 / 200_000.0;
            let want = (z as f64).exp_m1();
            let got = expm1_nonpositive(z) as f64;
            worst_m1 = worst_m1.max((got - want).abs() / want.abs());
        }
        assert!(worst_m1 < 3e-7, "expm1: worst relative error {worst_m1}");
        assert_eq!(expm1_nonpositive(0.0), 0.0);
        assert!(exp_nonpositive(-200.0) < 1e-37);
    }
}
