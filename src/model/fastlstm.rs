//! The LSTM policy's recurrence over a rollout as one custom burn operation for the Flex (CPU)
//! backend, with its own backward pass (backpropagation through time).
//!
//! Why: through burn's tensor ops each step is about fifteen small operations (a matrix
//! product, a chunk into four gates, three sigmoids, two tanhs, products, sums, the reset
//! mask), each with its own allocation and autodiff node, and the sigmoid and tanh go through
//! the scalar library functions. At 16 envs the update of the LSTM policy took half again the
//! time of the feed-forward one, for 12% more arithmetic. Here the envs are split into one chunk
//! per thread; a chunk runs all `S` steps (its rows do not depend on the other envs), each step
//! one product `h̃ W_h` and one fused pass over the gates.
//!
//! Shapes (gates in the order input, forget, cell, output, as in [`super::policy::Lstm`]):
//! - `xw [S, N, 4H]`: the input projection `x W_i + b_i` of every step;
//! - `wh [H, 4H]`, `bh [4H]`: the hidden-to-gates map;
//! - `keep [S, N]`: 0 where the state is zeroed before step `t` (an episode starts), else 1;
//! - `h0, c0 [N, H]`: the state before step 0;
//! - output `[S + 1, N, H]`: rows `0 .. S` are `h_t`, row `S` the last cell state `c_{S-1}`.
//!
//! Per step: `h̃ = h_{t-1} · keep_t`, `c̃ = c_{t-1} · keep_t`, `z = xw_t + h̃ W_h + b_h`,
//! `i, f, o = σ(z_i, z_f, z_o)`, `g = tanh(z_g)`, `c_t = f c̃ + i g`, `h_t = o tanh(c_t)`.
//! `tests/suite/learner.rs` checks outputs and all five gradients against the same recurrence
//! written with burn's tensor ops ([`super::policy::Lstm::step`]).

use std::sync::Arc;

use burn::backend::autodiff::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, Dispatch, Flex, backend_extension};
use burn::tensor::Tensor;
use burn_flex::FlexTensor;
use rayon::prelude::*;

use super::fastconv::{Out, contiguous, exp_parts, flex_tensor, matmul, slice};

/// The fused recurrence as a burn backend extension (Flex, and autodiff over Flex).
#[backend_extension(Flex, Autodiff)]
pub trait LstmOps: Backend {
    /// See the module documentation for shapes; returns `[S + 1, N, H]`.
    fn lstm_sequence(
        xw: FloatTensor<Self>,
        wh: FloatTensor<Self>,
        bh: FloatTensor<Self>,
        keep: FloatTensor<Self>,
        h0: FloatTensor<Self>,
        c0: FloatTensor<Self>,
    ) -> FloatTensor<Self>;
}

/// The fused recurrence on tensors (Flex devices only; see the module documentation).
pub fn lstm_sequence(
    xw: Tensor<3>,
    wh: Tensor<2>,
    bh: Tensor<1>,
    keep: Tensor<2>,
    h0: Tensor<2>,
    c0: Tensor<2>,
) -> Tensor<3> {
    Tensor::from_dispatch(<Dispatch as LstmOps>::lstm_sequence(
        xw.into_dispatch(),
        wh.into_dispatch(),
        bh.into_dispatch(),
        keep.into_dispatch(),
        h0.into_dispatch(),
        c0.into_dispatch(),
    ))
}

/// `σ(x)` from one polynomial `exp` (no library call, so the gate loop vectorises); NaN stays
/// NaN.
#[inline(always)]
fn sigmoid(x: f32) -> f32 {
    let (two_n, rq) = exp_parts(-x.abs());
    let e = two_n * (1.0 + rq);
    let s = 1.0 / (1.0 + e);
    let v = if x >= 0.0 { s } else { e * s };
    if x.is_nan() { x } else { v }
}

/// `tanh(x) = −m / (2 + m)` with `m = exp(−2|x|) − 1` (accurate near 0), sign restored; NaN
/// stays NaN.
#[inline(always)]
fn tanh(x: f32) -> f32 {
    let (two_n, rq) = exp_parts(-2.0 * x.abs());
    let m = two_n * rq + (two_n - 1.0);
    let t = (-m / (2.0 + m)).copysign(x);
    if x.is_nan() { x } else { t }
}

#[derive(Debug, Clone, Copy)]
struct Dims {
    s: usize,
    n: usize,
    h: usize,
}

impl Dims {
    fn new(xw: &FlexTensor, wh: &FlexTensor, keep: &FlexTensor, h0: &FlexTensor) -> Dims {
        let x = xw.layout().shape().as_slice().to_vec();
        let w = wh.layout().shape().as_slice().to_vec();
        let k = keep.layout().shape().as_slice().to_vec();
        let h = h0.layout().shape().as_slice().to_vec();
        assert!(x.len() == 3 && w.len() == 2 && k.len() == 2 && h.len() == 2);
        let d = Dims {
            s: x[0],
            n: x[1],
            h: w[0],
        };
        assert_eq!(w[1], 4 * d.h, "lstm_sequence: wh must be [H, 4H]");
        assert_eq!(x[2], 4 * d.h, "lstm_sequence: xw must be [S, N, 4H]");
        assert_eq!(k, [d.s, d.n], "lstm_sequence: keep must be [S, N]");
        assert_eq!(h, [d.n, d.h], "lstm_sequence: h0 must be [N, H]");
        assert!(d.s > 0, "lstm_sequence: at least one step");
        d
    }
    /// Env rows per chunk of work: one chunk per thread.
    fn rows_per_chunk(&self) -> usize {
        self.n.div_ceil(rayon::current_num_threads().max(1)).max(1)
    }
}

/// What the backward pass needs from the forward one.
#[derive(Debug)]
struct Saved {
    d: Dims,
    /// The inputs the backward reads (contiguous, sharing the callers' storage).
    wh: FlexTensor,
    keep: FlexTensor,
    h0: FlexTensor,
    c0: FlexTensor,
    /// `[S + 1, N, H]`: `h_t`, then the last `c` (the operation's output, shared).
    out: FlexTensor,
    /// `[S, N, 4H]`: the activated gates `i, f, g, o`.
    act: Vec<f32>,
    /// `[S, N, H]`: `c_t`.
    cs: Vec<f32>,
    /// `[S, N, H]`: `tanh(c_t)`.
    tc: Vec<f32>,
}

/// The forward recurrence on the six inputs (any layout; read in place where contiguous);
/// returns everything [`Saved`] keeps.
fn forward(inputs: [&FlexTensor; 6]) -> Saved {
    let [xw_t, wh_t, bh_t, keep_t, h0_t, c0_t] = inputs.map(contiguous);
    let d = Dims::new(&xw_t, &wh_t, &keep_t, &h0_t);
    let (xw, wh, bh) = (slice(&xw_t), slice(&wh_t), slice(&bh_t));
    let (keep, h0, c0) = (slice(&keep_t), slice(&h0_t), slice(&c0_t));
    let (s, n, h) = (d.s, d.n, d.h);
    let mut out = vec![0.0f32; (s + 1) * n * h];
    let mut act = vec![0.0f32; s * n * 4 * h];
    let mut cs = vec![0.0f32; s * n * h];
    let mut tc = vec![0.0f32; s * n * h];
    let (po, pa, pc, pt) = (
        Out(out.as_mut_ptr()),
        Out(act.as_mut_ptr()),
        Out(cs.as_mut_ptr()),
        Out(tc.as_mut_ptr()),
    );
    let rpc = d.rows_per_chunk();
    (0..n.div_ceil(rpc)).into_par_iter().for_each(|c| {
        let (r0, r1) = (c * rpc, ((c + 1) * rpc).min(n));
        // SAFETY: chunk `c` reads and writes only rows r0 .. r1 of every step.
        unsafe { forward_rows(d, r0, r1, xw, wh, bh, keep, h0, c0, po, pa, pc, pt) };
    });
    // The last cell state.
    out[s * n * h..].copy_from_slice(&cs[(s - 1) * n * h..]);
    Saved {
        d,
        wh: wh_t,
        keep: keep_t,
        h0: h0_t,
        c0: c0_t,
        out: flex_tensor(out, vec![s + 1, n, h]),
        act,
        cs,
        tc,
    }
}

/// Rows `r0 .. r1` of every step of the forward recurrence.
///
/// # Safety
/// The pointers hold the shapes of [`Saved`]'s fields; no other thread touches these rows.
#[allow(clippy::too_many_arguments)]
unsafe fn forward_rows(
    d: Dims,
    r0: usize,
    r1: usize,
    xw: &[f32],
    wh: &[f32],
    bh: &[f32],
    keep: &[f32],
    h0: &[f32],
    c0: &[f32],
    out: Out,
    act: Out,
    cs: Out,
    tc: Out,
) {
    let (n, h, nr) = (d.n, d.h, r1 - r0);
    let mut hp = vec![0.0f32; nr * h];
    let mut cp = vec![0.0f32; nr * h];
    let mut z = vec![0.0f32; nr * 4 * h];
    for t in 0..d.s {
        for r in 0..nr {
            let k = keep[t * n + r0 + r];
            let (hsrc, csrc) = if t == 0 {
                (&h0[(r0 + r) * h..][..h], &c0[(r0 + r) * h..][..h])
            } else {
                let o = ((t - 1) * n + r0 + r) * h;
                // SAFETY: row r0 + r of step t - 1, written by this chunk.
                unsafe {
                    (
                        std::slice::from_raw_parts(out.0.add(o), h),
                        std::slice::from_raw_parts(cs.0.add(o), h),
                    )
                }
            };
            for j in 0..h {
                hp[r * h + j] = hsrc[j] * k;
                cp[r * h + j] = csrc[j] * k;
            }
        }
        matmul(nr, 4 * h, h, &mut z, &hp, h, 1, wh, 4 * h, 1);
        let x = &xw[(t * n + r0) * 4 * h..(t * n + r1) * 4 * h];
        // SAFETY: rows r0 .. r1 of step t of each output.
        let (a, c, th, ho) = unsafe {
            (
                std::slice::from_raw_parts_mut(act.0.add((t * n + r0) * 4 * h), nr * 4 * h),
                std::slice::from_raw_parts_mut(cs.0.add((t * n + r0) * h), nr * h),
                std::slice::from_raw_parts_mut(tc.0.add((t * n + r0) * h), nr * h),
                std::slice::from_raw_parts_mut(out.0.add((t * n + r0) * h), nr * h),
            )
        };
        cells_forward(h, &mut z, x, bh, &cp, a, c, th, ho);
    }
}

/// The gate pass of one step over `rows` rows (AVX-512 where the CPU has it).
#[allow(clippy::too_many_arguments)]
fn cells_forward(
    h: usize,
    z: &mut [f32],
    x: &[f32],
    bh: &[f32],
    cp: &[f32],
    a: &mut [f32],
    c: &mut [f32],
    th: &mut [f32],
    ho: &mut [f32],
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU supports the features the function is compiled for.
        unsafe { cells_forward_avx512(h, z, x, bh, cp, a, c, th, ho) };
        return;
    }
    cells_forward_body(h, z, x, bh, cp, a, c, th, ho);
}

#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn cells_forward_avx512(
    h: usize,
    z: &mut [f32],
    x: &[f32],
    bh: &[f32],
    cp: &[f32],
    a: &mut [f32],
    c: &mut [f32],
    th: &mut [f32],
    ho: &mut [f32],
) {
    cells_forward_body(h, z, x, bh, cp, a, c, th, ho);
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn cells_forward_body(
    h: usize,
    z: &mut [f32],
    x: &[f32],
    bh: &[f32],
    cp: &[f32],
    a: &mut [f32],
    c: &mut [f32],
    th: &mut [f32],
    ho: &mut [f32],
) {
    for ((((z, x), a), cp), (c, (th, ho))) in z
        .chunks_exact_mut(4 * h)
        .zip(x.chunks_exact(4 * h))
        .zip(a.chunks_exact_mut(4 * h))
        .zip(cp.chunks_exact(h))
        .zip(
            c.chunks_exact_mut(h)
                .zip(th.chunks_exact_mut(h).zip(ho.chunks_exact_mut(h))),
        )
    {
        for (v, (x, b)) in z.iter_mut().zip(x.iter().zip(bh)) {
            *v += x + b;
        }
        let (zi, rest) = z.split_at(h);
        let (zf, rest) = rest.split_at(h);
        let (zg, zo) = rest.split_at(h);
        let (ai, rest) = a.split_at_mut(h);
        let (af, rest) = rest.split_at_mut(h);
        let (ag, ao) = rest.split_at_mut(h);
        for j in 0..h {
            let (i, f, g, o) = (sigmoid(zi[j]), sigmoid(zf[j]), tanh(zg[j]), sigmoid(zo[j]));
            let cj = f * cp[j] + i * g;
            let t = tanh(cj);
            (ai[j], af[j], ag[j], ao[j]) = (i, f, g, o);
            c[j] = cj;
            th[j] = t;
            ho[j] = o * t;
        }
    }
}

/// Gradients of the five inputs `(xw, wh, bh, h0, c0)` from the output's gradient `dout`.
fn backward(sv: &Saved, dout: &[f32]) -> [Vec<f32>; 5] {
    let Dims { s, n, h } = sv.d;
    let (wh, keep, h0, out) = (
        slice(&sv.wh),
        slice(&sv.keep),
        slice(&sv.h0),
        slice(&sv.out),
    );
    let mut dxw = vec![0.0f32; s * n * 4 * h];
    let mut dh0 = vec![0.0f32; n * h];
    let mut dc0 = vec![0.0f32; n * h];
    // Wᵀ [4H, H], contiguous so the per-step product reads it in place.
    let mut wht = vec![0.0f32; 4 * h * h];
    for i in 0..h {
        for j in 0..4 * h {
            wht[j * h + i] = wh[i * 4 * h + j];
        }
    }
    let (pg, ph, pc) = (
        Out(dxw.as_mut_ptr()),
        Out(dh0.as_mut_ptr()),
        Out(dc0.as_mut_ptr()),
    );
    let rpc = sv.d.rows_per_chunk();
    (0..n.div_ceil(rpc)).into_par_iter().for_each(|c| {
        let (r0, r1) = (c * rpc, ((c + 1) * rpc).min(n));
        // SAFETY: chunk `c` writes only rows r0 .. r1.
        unsafe { backward_rows(sv, &wht, dout, r0, r1, pg, ph, pc) };
    });
    // h̃ of every step, [S·N, H], for dW_h = h̃ᵀ · dz.
    let mut hprev = vec![0.0f32; s * n * h];
    hprev.par_chunks_mut(n * h).enumerate().for_each(|(t, hp)| {
        let src = if t == 0 {
            h0
        } else {
            &out[(t - 1) * n * h..t * n * h]
        };
        for r in 0..n {
            let k = keep[t * n + r];
            for j in 0..h {
                hp[r * h + j] = src[r * h + j] * k;
            }
        }
    });
    let mut dwh = vec![0.0f32; h * 4 * h];
    let half = h.div_ceil(2);
    dwh.par_chunks_mut(half * 4 * h)
        .enumerate()
        .for_each(|(c, dw)| {
            let i0 = c * half;
            let m = dw.len() / (4 * h);
            // h̃ᵀ rows i0 .. i0 + m: element (i, p) is hprev[p * H + i0 + i].
            matmul(m, 4 * h, s * n, dw, &hprev[i0..], 1, h, &dxw, 4 * h, 1);
        });
    let mut dbh = vec![0.0f32; 4 * h];
    for row in dxw.chunks_exact(4 * h) {
        for (d, v) in dbh.iter_mut().zip(row) {
            *d += v;
        }
    }
    [dxw, dwh, dbh, dh0, dc0]
}

/// Rows `r0 .. r1` of backpropagation through all steps: their rows of `dz` (written into
/// `dxw`, the gradient of the input projection), `dh0` and `dc0`.
///
/// # Safety
/// `dxw` is `[S, N, 4H]`, `dh0` and `dc0` `[N, H]`; no other thread touches these rows.
#[allow(clippy::too_many_arguments)]
unsafe fn backward_rows(
    sv: &Saved,
    wht: &[f32],
    dout: &[f32],
    r0: usize,
    r1: usize,
    dxw: Out,
    dh0: Out,
    dc0: Out,
) {
    let Dims { s, n, h } = sv.d;
    let (keep, c0) = (slice(&sv.keep), slice(&sv.c0));
    let nr = r1 - r0;
    // Gradient reaching h_t and c_t from later steps (after the reset mask of step t + 1).
    let mut dh = vec![0.0f32; nr * h];
    let mut dc = dout[(s * n + r0) * h..(s * n + r1) * h].to_vec();
    let mut dhp = vec![0.0f32; nr * h];
    let mut cp = vec![0.0f32; nr * h];
    for t in (0..s).rev() {
        let rows = (t * n + r0) * h..(t * n + r1) * h;
        for (d, g) in dh.iter_mut().zip(&dout[rows.clone()]) {
            *d += g;
        }
        for r in 0..nr {
            let k = keep[t * n + r0 + r];
            let src = if t == 0 {
                &c0[(r0 + r) * h..][..h]
            } else {
                &sv.cs[((t - 1) * n + r0 + r) * h..][..h]
            };
            for j in 0..h {
                cp[r * h + j] = src[j] * k;
            }
        }
        // SAFETY: rows r0 .. r1 of step t of dxw.
        let dz =
            unsafe { std::slice::from_raw_parts_mut(dxw.0.add((t * n + r0) * 4 * h), nr * 4 * h) };
        let a = &sv.act[(t * n + r0) * 4 * h..(t * n + r1) * 4 * h];
        cells_backward(h, a, &sv.tc[rows], &cp, &dh, &mut dc, dz);
        matmul(nr, h, 4 * h, &mut dhp, dz, 4 * h, 1, wht, h, 1);
        for r in 0..nr {
            let k = keep[t * n + r0 + r];
            for j in 0..h {
                dh[r * h + j] = dhp[r * h + j] * k;
                dc[r * h + j] *= k;
            }
        }
    }
    // SAFETY: rows r0 .. r1 of dh0 and dc0.
    unsafe {
        std::ptr::copy_nonoverlapping(dh.as_ptr(), dh0.0.add(r0 * h), nr * h);
        std::ptr::copy_nonoverlapping(dc.as_ptr(), dc0.0.add(r0 * h), nr * h);
    }
}

/// One step's gate pass backwards: from `dh` (into `h_t`) and `dc` (into `c_t`) to `dz`, and
/// `dc ← dc · f` (the gradient into `c̃`, before the reset mask).
fn cells_backward(
    h: usize,
    a: &[f32],
    tc: &[f32],
    cp: &[f32],
    dh: &[f32],
    dc: &mut [f32],
    dz: &mut [f32],
) {
    for ((((a, tc), cp), (dh, dc)), dz) in a
        .chunks_exact(4 * h)
        .zip(tc.chunks_exact(h))
        .zip(cp.chunks_exact(h))
        .zip(dh.chunks_exact(h).zip(dc.chunks_exact_mut(h)))
        .zip(dz.chunks_exact_mut(4 * h))
    {
        let (ai, rest) = a.split_at(h);
        let (af, rest) = rest.split_at(h);
        let (ag, ao) = rest.split_at(h);
        let (di, rest) = dz.split_at_mut(h);
        let (df, rest) = rest.split_at_mut(h);
        let (dg, d_o) = rest.split_at_mut(h);
        for j in 0..h {
            let (i, f, g, o, t) = (ai[j], af[j], ag[j], ao[j], tc[j]);
            let dct = dc[j] + dh[j] * o * (1.0 - t * t);
            di[j] = dct * g * i * (1.0 - i);
            df[j] = dct * cp[j] * f * (1.0 - f);
            dg[j] = dct * i * (1.0 - g * g);
            d_o[j] = dh[j] * t * o * (1.0 - o);
            dc[j] = dct * f;
        }
    }
}

impl LstmOps for Flex {
    fn lstm_sequence(
        xw: FlexTensor,
        wh: FlexTensor,
        bh: FlexTensor,
        keep: FlexTensor,
        h0: FlexTensor,
        c0: FlexTensor,
    ) -> FlexTensor {
        forward([&xw, &wh, &bh, &keep, &h0, &c0]).out
    }
}

#[derive(Debug)]
struct LstmBackward;

impl Backward<Flex, 5> for LstmBackward {
    type State = Arc<Saved>;

    fn backward(self, ops: Ops<Self::State, 5>, grads: &mut Gradients, _: &mut Checkpointer) {
        let dout = contiguous(&grads.consume::<Flex>(&ops.node));
        let dout = slice(&dout);
        let sv = ops.state;
        let Dims { s, n, h } = sv.d;
        let shapes = [
            vec![s, n, 4 * h],
            vec![h, 4 * h],
            vec![4 * h],
            vec![n, h],
            vec![n, h],
        ];
        let gs = backward(&sv, dout);
        for ((node, g), shape) in ops.parents.into_iter().zip(gs).zip(shapes) {
            if let Some(node) = node {
                grads.register::<Flex>(node.id, flex_tensor(g, shape));
            }
        }
    }
}

impl<C: CheckpointStrategy> LstmOps for Autodiff<Flex, C> {
    fn lstm_sequence(
        xw: FloatTensor<Self>,
        wh: FloatTensor<Self>,
        bh: FloatTensor<Self>,
        keep: FloatTensor<Self>,
        h0: FloatTensor<Self>,
        c0: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        match LstmBackward
            .prepare::<C>([xw.node(), wh.node(), bh.node(), h0.node(), c0.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let sv = forward([
                    xw.primitive(),
                    wh.primitive(),
                    bh.primitive(),
                    keep.primitive(),
                    h0.primitive(),
                    c0.primitive(),
                ]);
                let out = sv.out.clone();
                prep.finish(Arc::new(sv), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(<Flex as LstmOps>::lstm_sequence(
                xw.into_primitive(),
                wh.into_primitive(),
                bh.into_primitive(),
                keep.into_primitive(),
                h0.into_primitive(),
                c0.into_primitive(),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{sigmoid, tanh};

    #[test]
    fn polynomial_sigmoid_and_tanh_match_the_library() {
        let (mut ws, mut wt) = (0.0f64, 0.0f64);
        for i in -200_000..=200_000 {
            let x = i as f32 * 30.0 / 200_000.0;
            let s = 1.0 / (1.0 + (-(x as f64)).exp());
            ws = ws.max((sigmoid(x) as f64 - s).abs() / s);
            let t = (x as f64).tanh();
            if t != 0.0 {
                wt = wt.max((tanh(x) as f64 - t).abs() / t.abs());
            }
        }
        assert!(ws < 1e-6, "sigmoid: worst relative error {ws}");
        assert!(wt < 1e-6, "tanh: worst relative error {wt}");
        assert_eq!(tanh(0.0), 0.0);
        assert!(sigmoid(f32::NAN).is_nan() && tanh(f32::NAN).is_nan());
        assert_eq!(sigmoid(f32::INFINITY), 1.0);
        assert_eq!(tanh(f32::NEG_INFINITY), -1.0);
    }
}
