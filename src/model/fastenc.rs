//! The encoder's four layers as one custom burn operation for the Flex (CPU) backend, run
//! depth-first: each chunk of [`IMAGES_PER_CHUNK`] images goes through all four layers (and,
//! backwards, from layer 4 to layer 1) before the next chunk starts, so a layer's input and its
//! gradient are still in L2 when the next layer reads them.
//!
//! Why: layer by layer over the whole batch, every layer's input was read from memory again
//! (layer 2's input at 16 envs × 21 frames is 19 MB, the two L2 caches 4 MB): once for the
//! forward, and in the backward once more for the weight gradient, beside `dy` and `dx`. The
//! im2col matrix and a zero-bordered copy of the input cost the same (docs/learner.md, "Tried
//! and taken out"), so the reads were the cost, not the writes. Depth-first, the forward reads
//! the observation and writes each layer's output once (kept for the backward), and the backward
//! reads each saved output once; `dy` and `dx` of the inner layers never leave the cache.
//!
//! Each layer is [`super::fastconv`]'s: im2col + GEMM + bias + ELU forward; `dz = dy · ELU'`,
//! `dW = im2colᵀ · dz`, `db = Σ dz`, `dx = col2im(dz · Wᵀ)` backward, with the same helpers.
//! The weight-gradient partial sums are added within [`GROUPS`] fixed groups of consecutive
//! chunks, in chunk order, then group by group: the result does not depend on the thread count
//! or on scheduling. `tests/suite/learner.rs` checks outputs and all gradients (weights, biases,
//! the input) against burn's `conv2d` + ELU.
//!
//! Shapes: `x [B, H, W, Cin]` (NHWC), `w_l [Cout, Cin_l, 3, 3]` (burn's layout), `b_l [Cout]`;
//! output `[B, Cout · Ho · Wo]` of the last layer, flattened per image in `(c, y, x)` order (the
//! burn path's features).

use std::sync::Arc;

use burn::backend::autodiff::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, Dispatch, Flex, backend_extension};
use burn::tensor::{Shape, Tensor};
use burn_flex::FlexTensor;
use rayon::prelude::*;

use super::fastconv::{
    Geom, Out, add_into, assume_init, bias_elu, col2im, contiguous, elu_grad_and_bias, flex_tensor,
    im2col, matmul, matmul_into, slice, transpose_images, uninit_vec, with_scratch,
};

/// Images per chunk of work: at 32 channels a chunk's activations, gradients and im2col
/// matrix (layer 2's: 484 rows of 288) stay near 1 MB.
const IMAGES_PER_CHUNK: usize = 4;
/// Fixed groups of chunks whose weight-gradient partials are summed in order.
const GROUPS: usize = 8;

/// The fused encoder as a burn backend extension (Flex, and autodiff over Flex).
#[backend_extension(Flex, Autodiff)]
pub trait EncoderOps: Backend {
    /// See the module documentation for shapes; returns `[B, Cout · Ho · Wo]`.
    #[allow(clippy::too_many_arguments)]
    fn encoder4(
        x: FloatTensor<Self>,
        w1: FloatTensor<Self>,
        b1: FloatTensor<Self>,
        w2: FloatTensor<Self>,
        b2: FloatTensor<Self>,
        w3: FloatTensor<Self>,
        b3: FloatTensor<Self>,
        w4: FloatTensor<Self>,
        b4: FloatTensor<Self>,
    ) -> FloatTensor<Self>;
}

/// The four layers on tensors (Flex devices only): NHWC `x`, each layer's weight and bias.
pub fn encoder4(x: Tensor<4>, w: [Tensor<4>; 4], b: [Tensor<1>; 4]) -> Tensor<2> {
    let [w1, w2, w3, w4] = w;
    let [b1, b2, b3, b4] = b;
    Tensor::from_dispatch(<Dispatch as EncoderOps>::encoder4(
        x.into_dispatch(),
        w1.into_dispatch(),
        b1.into_dispatch(),
        w2.into_dispatch(),
        b2.into_dispatch(),
        w3.into_dispatch(),
        b3.into_dispatch(),
        w4.into_dispatch(),
        b4.into_dispatch(),
    ))
}

/// The layers' shapes and parameters in the GEMM's layout.
#[derive(Debug)]
struct Layers {
    g: [Geom; 4],
    /// `[9 Cin, Cout]` per layer.
    w: [Vec<f32>; 4],
    b: [Vec<f32>; 4],
}

impl Layers {
    fn new(x: &FlexTensor, w: [&FlexTensor; 4], b: [&FlexTensor; 4]) -> Layers {
        let mut shape: Shape = x.layout().shape().clone();
        let g: [Geom; 4] = std::array::from_fn(|l| {
            let g = Geom::new(&shape, w[l].layout().shape());
            assert_eq!(
                b[l].layout().shape().as_slice(),
                [g.cout],
                "encoder4: b{} must be [Cout]",
                l + 1
            );
            shape = Shape::from(vec![g.b, g.ho, g.wo, g.cout]);
            g
        });
        Layers {
            w: std::array::from_fn(|l| g[l].gemm_weights(slice(w[l]))),
            b: std::array::from_fn(|l| slice(b[l]).to_vec()),
            g,
        }
    }
    /// Layer `l`'s weights transposed, `[Cout, 9 Cin]` row-major: the input-gradient product
    /// reads them in place instead of packing them per chunk (that packing was 4% of an
    /// update). Made once per backward pass; inference never needs it.
    fn transposed(&self, l: usize) -> Vec<f32> {
        let (k, c) = (self.g[l].k(), self.g[l].cout);
        let mut t = vec![0.0f32; k * c];
        for i in 0..k {
            for j in 0..c {
                t[j * k + i] = self.w[l][i * c + j];
            }
        }
        t
    }
    /// Floats per image of layer `l`'s input and output.
    fn in_img(&self, l: usize) -> usize {
        let g = &self.g[l];
        g.h * g.w * g.cin
    }
    fn out_img(&self, l: usize) -> usize {
        self.g[l].pix() * self.g[l].cout
    }
    fn images(&self) -> usize {
        self.g[0].b
    }
}

/// The images `b0 .. b0 + nb` of a batch buffer with `per` floats per image.
fn images(v: &[f32], per: usize, b0: usize, nb: usize) -> &[f32] {
    &v[b0 * per..(b0 + nb) * per]
}

/// Every layer's NHWC output (`[B, Ho, Wo, Cout]`), depth-first over chunks of images.
fn forward(x: &[f32], ly: &Layers) -> [Vec<f32>; 4] {
    let n = ly.images();
    let mut ys: [Vec<std::mem::MaybeUninit<f32>>; 4] =
        std::array::from_fn(|l| uninit_vec(n * ly.out_img(l)));
    let out: [Out; 4] = std::array::from_fn(|l| Out(ys[l].as_mut_ptr().cast::<f32>()));
    (0..n.div_ceil(IMAGES_PER_CHUNK))
        .into_par_iter()
        .for_each(|c| {
            let b0 = c * IMAGES_PER_CHUNK;
            let nb = IMAGES_PER_CHUNK.min(n - b0);
            for l in 0..4 {
                let g = &ly.g[l];
                let rows = nb * g.pix();
                // SAFETY: this chunk's images of layer l - 1's output, written by this task in
                // the iteration before; no other task touches them.
                let input = if l == 0 {
                    images(x, ly.in_img(0), b0, nb)
                } else {
                    let per = ly.out_img(l - 1);
                    unsafe { std::slice::from_raw_parts(out[l - 1].0.add(b0 * per), nb * per) }
                };
                // SAFETY: this chunk's images of layer l's output (disjoint across tasks).
                let y = unsafe { out[l].0.add(b0 * ly.out_img(l)) };
                with_scratch(rows * g.k(), 0, |cols, _| {
                    im2col(input, g, 0, nb, cols);
                    // SAFETY: `y` holds `rows × cout` elements, written in full here.
                    unsafe {
                        matmul_into(rows, g.cout, g.k(), y, cols, g.k(), 1, &ly.w[l], g.cout, 1)
                    };
                });
                // SAFETY: initialised by the product above.
                let y = unsafe { std::slice::from_raw_parts_mut(y, rows * g.cout) };
                bias_elu(y, &ly.b[l]);
            }
        });
    // SAFETY: every chunk wrote all its images of every layer.
    ys.map(|y| unsafe { assume_init(y) })
}

/// Weight and bias gradients of the four layers (burn's weight layout comes later).
type LayerGrads = [(Vec<f32>, Vec<f32>); 4];

/// Gradients from `dfeat` (`[B, Cout · Ho · Wo]`, flattened like the output): the layers'
/// weight and bias gradients when `want_w`, and the input's (NHWC) when `want_x`.
fn backward(
    x: &[f32],
    ly: &Layers,
    ys: &[Vec<f32>; 4],
    dfeat: &[f32],
    want_w: bool,
    want_x: bool,
) -> (Option<LayerGrads>, Option<Vec<f32>>) {
    let n = ly.images();
    let chunks = n.div_ceil(IMAGES_PER_CHUNK);
    let groups = GROUPS.min(chunks).max(1);
    let mut dx = want_x.then(|| uninit_vec(n * ly.in_img(0)));
    let dx_out = dx.as_mut().map(|v| Out(v.as_mut_ptr().cast::<f32>()));
    let wt: [Vec<f32>; 4] = std::array::from_fn(|l| ly.transposed(l));
    let zeros = || -> LayerGrads {
        std::array::from_fn(|l| {
            let g = &ly.g[l];
            (vec![0.0; g.k() * g.cout], vec![0.0; g.cout])
        })
    };
    let partials: Vec<LayerGrads> = (0..groups)
        .into_par_iter()
        .map(|gi| {
            let mut acc = zeros();
            for c in gi * chunks / groups..(gi + 1) * chunks / groups {
                let b0 = c * IMAGES_PER_CHUNK;
                let nb = IMAGES_PER_CHUNK.min(n - b0);
                let g4 = &ly.g[3];
                // The output gradient back in NHWC (`[C, P]` → `[P, C]` per image).
                let mut d =
                    transpose_images(images(dfeat, ly.out_img(3), b0, nb), g4.cout, g4.pix());
                for l in (0..4).rev() {
                    let g = &ly.g[l];
                    let rows = nb * g.pix();
                    let mut db = vec![0.0f32; if want_w { g.cout } else { 0 }];
                    let y = images(&ys[l], ly.out_img(l), b0, nb);
                    let input = if l == 0 {
                        images(x, ly.in_img(0), b0, nb)
                    } else {
                        images(&ys[l - 1], ly.out_img(l - 1), b0, nb)
                    };
                    let k = g.k();
                    // `dz` lives in scratch: `elu_grad_and_bias` writes all of it, so zeroing a
                    // new vector per layer and chunk was wasted.
                    with_scratch(rows * k, rows * g.cout, |cols, dz| {
                        elu_grad_and_bias(y, &d, dz, want_w.then_some(&mut db[..]));
                        if want_w {
                            im2col(input, g, 0, nb, cols);
                            let mut dw = vec![0.0f32; k * g.cout];
                            // colsᵀ [k × rows]: element (i, r) is cols[r * k + i].
                            matmul(k, g.cout, rows, &mut dw, cols, 1, k, dz, g.cout, 1);
                            add_into(&mut acc[l].0, &dw);
                            add_into(&mut acc[l].1, &db);
                        }
                        if l > 0 || want_x {
                            matmul(rows, k, g.cout, cols, dz, g.cout, 1, &wt[l], k, 1);
                            let mut dxc = vec![0.0f32; nb * ly.in_img(l)];
                            col2im(cols, g, nb, &mut dxc);
                            if l > 0 {
                                d = dxc;
                            } else if let Some(out) = dx_out {
                                // SAFETY: this chunk's images of the input gradient (disjoint
                                // across chunks and groups).
                                unsafe {
                                    std::ptr::copy_nonoverlapping(
                                        dxc.as_ptr(),
                                        out.0.add(b0 * ly.in_img(0)),
                                        dxc.len(),
                                    )
                                };
                            }
                        }
                    });
                }
            }
            acc
        })
        .collect();
    let wg = want_w.then(|| {
        let mut total = zeros();
        for p in partials {
            for (t, q) in total.iter_mut().zip(p) {
                add_into(&mut t.0, &q.0);
                add_into(&mut t.1, &q.1);
            }
        }
        total
    });
    // SAFETY: every chunk wrote all its images of the input gradient.
    (wg, dx.map(|v| unsafe { assume_init(v) }))
}

/// The flattened output `[B, Cout · Ho · Wo]` of the last layer's NHWC output.
fn features(ly: &Layers, y4: &[f32]) -> FlexTensor {
    let g = &ly.g[3];
    flex_tensor(
        transpose_images(y4, g.pix(), g.cout),
        vec![g.b, g.cout * g.pix()],
    )
}

impl EncoderOps for Flex {
    fn encoder4(
        x: FlexTensor,
        w1: FlexTensor,
        b1: FlexTensor,
        w2: FlexTensor,
        b2: FlexTensor,
        w3: FlexTensor,
        b3: FlexTensor,
        w4: FlexTensor,
        b4: FlexTensor,
    ) -> FlexTensor {
        let x = contiguous(&x);
        let w = [&w1, &w2, &w3, &w4].map(contiguous);
        let b = [&b1, &b2, &b3, &b4].map(contiguous);
        let ly = Layers::new(&x, w.each_ref(), b.each_ref());
        let ys = forward(slice(&x), &ly);
        features(&ly, &ys[3])
    }
}

/// What the backward pass keeps from the forward one.
#[derive(Debug)]
struct Saved {
    x: FlexTensor,
    ly: Layers,
    ys: [Vec<f32>; 4],
}

#[derive(Debug)]
struct EncoderBackward;

impl Backward<Flex, 9> for EncoderBackward {
    type State = Arc<Saved>;

    fn backward(self, ops: Ops<Self::State, 9>, grads: &mut Gradients, _: &mut Checkpointer) {
        let dfeat = contiguous(&grads.consume::<Flex>(&ops.node));
        let sv = ops.state;
        let [node_x, w1, b1, w2, b2, w3, b3, w4, b4] = ops.parents;
        let nodes_w = [w1, w2, w3, w4];
        let nodes_b = [b1, b2, b3, b4];
        let want_w = nodes_w.iter().chain(&nodes_b).any(Option::is_some);
        let (wg, dx) = backward(
            slice(&sv.x),
            &sv.ly,
            &sv.ys,
            slice(&dfeat),
            want_w,
            node_x.is_some(),
        );
        if let Some(wg) = wg {
            for (l, ((dw, db), (nw, nb))) in wg
                .into_iter()
                .zip(nodes_w.into_iter().zip(nodes_b))
                .enumerate()
            {
                let g = &sv.ly.g[l];
                if let Some(node) = nw {
                    let dw = g.burn_weights(&dw);
                    grads.register::<Flex>(node.id, flex_tensor(dw, vec![g.cout, g.cin, 3, 3]));
                }
                if let Some(node) = nb {
                    grads.register::<Flex>(node.id, flex_tensor(db, vec![g.cout]));
                }
            }
        }
        if let (Some(node), Some(dx)) = (node_x, dx) {
            let g = &sv.ly.g[0];
            grads.register::<Flex>(node.id, flex_tensor(dx, vec![g.b, g.h, g.w, g.cin]));
        }
    }
}

impl<C: CheckpointStrategy> EncoderOps for Autodiff<Flex, C> {
    fn encoder4(
        x: FloatTensor<Self>,
        w1: FloatTensor<Self>,
        b1: FloatTensor<Self>,
        w2: FloatTensor<Self>,
        b2: FloatTensor<Self>,
        w3: FloatTensor<Self>,
        b3: FloatTensor<Self>,
        w4: FloatTensor<Self>,
        b4: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        match EncoderBackward
            .prepare::<C>([
                x.node(),
                w1.node(),
                b1.node(),
                w2.node(),
                b2.node(),
                w3.node(),
                b3.node(),
                w4.node(),
                b4.node(),
            ])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let xc = contiguous(x.primitive());
                let w = [&w1, &w2, &w3, &w4].map(|t| contiguous(t.primitive()));
                let b = [&b1, &b2, &b3, &b4].map(|t| contiguous(t.primitive()));
                let ly = Layers::new(&xc, w.each_ref(), b.each_ref());
                let ys = forward(slice(&xc), &ly);
                let out = features(&ly, &ys[3]);
                prep.finish(Arc::new(Saved { x: xc, ly, ys }), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(<Flex as EncoderOps>::encoder4(
                x.into_primitive(),
                w1.into_primitive(),
                b1.into_primitive(),
                w2.into_primitive(),
                b2.into_primitive(),
                w3.into_primitive(),
                b3.into_primitive(),
                w4.into_primitive(),
                b4.into_primitive(),
            )),
        }
    }
}
