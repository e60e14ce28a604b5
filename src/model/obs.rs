//! Observations as the envs produce them: `u8 [env][frame][y][x]`, packed little-endian four
//! pixels to a 32-bit word ([`OBS_WORDS`] words per env), which is the same memory as the env's
//! device buffer. The networks take `[B, 4, 42, 42]` floats in `[0, 1]` (pixel / 255).

use burn::tensor::{DType, Device, Int, Tensor, TensorData};
use rayon::prelude::*;

use crate::env::{FRAME, OBS_BYTES, STACK};
use crate::error::{Error, Result};

/// 32-bit words of one env's packed observation (1764).
pub const OBS_WORDS: usize = OBS_BYTES / 4;

/// Packed observations `[n, OBS_WORDS]` (Int, 32-bit) from the host bytes of `n` envs
/// (`u8 [env][frame][y][x]`, as [`crate::env::VecEnv::observations`] returns them).
pub fn packed_from_bytes(bytes: &[u8], n: usize, device: &Device) -> Result<Tensor<2, Int>> {
    if bytes.len() != n * OBS_BYTES {
        return Err(Error::Usage(format!(
            "observations: got {} bytes for {n} envs, expected {} ({OBS_BYTES} per env)",
            bytes.len(),
            n * OBS_BYTES
        )));
    }
    let words: Vec<i32> = bytes
        .chunks_exact(4)
        .map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Ok(Tensor::from_data(
        TensorData::new(words, [n, OBS_WORDS]),
        (device, DType::I32),
    ))
}

/// Packed observations `[n, OBS_WORDS]` from words already in memory (e.g. a copy of the env's
/// device buffer read back for a test).
pub fn packed_from_words(words: &[u32], n: usize, device: &Device) -> Result<Tensor<2, Int>> {
    if words.len() != n * OBS_WORDS {
        return Err(Error::Usage(format!(
            "observations: got {} words for {n} envs, expected {}",
            words.len(),
            n * OBS_WORDS
        )));
    }
    let words: Vec<i32> = words.iter().map(|w| *w as i32).collect();
    Ok(Tensor::from_data(
        TensorData::new(words, [n, OBS_WORDS]),
        (device, DType::I32),
    ))
}

/// `byte as f32 / 255.0` for every byte (a table read instead of a division per pixel).
const BYTE_TO_UNIT: [f32; 256] = {
    let mut t = [0.0f32; 256];
    let mut i = 0;
    while i < 256 {
        t[i] = i as f32 / 255.0;
        i += 1;
    }
    t
};

/// Unpack `[B, OBS_WORDS]` words into `[B, 4, 42, 42]` floats in `[0, 1]`, on the tensor's own
/// device: four shifts and masks and one division by 255 as tensor ops on a GPU; one pass over
/// the words on the Flex (CPU) backend, where the tensor ops' stacking along the last axis
/// cost a fifth of an inference step. Both give `byte as f32 / 255.0` exactly.
pub fn unpack(packed: Tensor<2, Int>) -> Tensor<4> {
    let [b, w] = packed.dims();
    assert_eq!(
        w, OBS_WORDS,
        "packed observations must have {OBS_WORDS} words per env"
    );
    let device = packed.device();
    if crate::model::fastconv::is_flex(&device) {
        let data = packed.into_data();
        let words: Vec<u32> = match data.dtype() {
            DType::I32 => data.try_into_vec::<i32>().expect("I32 data"),
            _ => data
                .try_into_vec_as::<i64>()
                .expect("Int tensor data converts to i64")
                .into_iter()
                .map(|w| w as i32)
                .collect(),
        }
        .into_iter()
        .map(|w| w as u32)
        .collect();
        // Written channels-last ([B, 42, 42, 4]) and returned as its [B, 4, 42, 42] view: the
        // fused CPU encoder wants NHWC, and a permuted view of NHWC memory needs no copy there.
        // A word's four pixels are consecutive in one frame (42 · 42 is a multiple of 4).
        let plane_words = FRAME * FRAME / 4;
        let mut px = super::fastconv::uninit_vec(b * OBS_BYTES);
        // One env per task; each output group of 16 floats (4 pixels × 4 frames) is written
        // whole, from the same word of each of the 4 frames.
        px.par_chunks_mut(OBS_BYTES)
            .zip(words.par_chunks_exact(OBS_WORDS))
            .for_each(|(out, env_words)| {
                for (i, o) in out.chunks_exact_mut(4 * STACK).enumerate() {
                    let w: [u32; STACK] = std::array::from_fn(|c| env_words[c * plane_words + i]);
                    for k in 0..4 {
                        for c in 0..STACK {
                            o[k * STACK + c]
                                .write(BYTE_TO_UNIT[((w[c] >> (8 * k)) & 255) as usize]);
                        }
                    }
                }
            });
        // SAFETY: the loop above wrote all 16 values of every group, and the groups tile `px`
        // (OBS_BYTES = 42 · 42 · 4 is a multiple of 16).
        let px = unsafe { super::fastconv::assume_init(px) };
        return Tensor::<4>::from_data(TensorData::new(px, [b, FRAME, FRAME, STACK]), &device)
            .permute([0, 3, 1, 2]);
    }
    let bytes: Vec<Tensor<2, Int>> = (0..4)
        .map(|k| {
            packed
                .clone()
                .bitwise_right_shift_scalar(8 * k)
                .bitwise_and_scalar(255)
        })
        .collect();
    // [B, words, 4]: byte k of word w is pixel 4w + k.
    let px: Tensor<3, Int> = Tensor::stack(bytes, 2);
    px.reshape([b, STACK, FRAME, FRAME])
        .float()
        .div_scalar(255.0)
}

/// The newest frame of each of `[M, OBS_WORDS]` packed observations as `[M, 42 · 42]` floats in
/// `[0, 1]` (RND's input statistics; a quarter of the full unpack).
pub fn unpack_newest(packed: Tensor<2, Int>) -> Tensor<2> {
    let [m, w] = packed.dims();
    assert_eq!(
        w, OBS_WORDS,
        "packed observations must have {OBS_WORDS} words per env"
    );
    let plane = FRAME * FRAME / 4;
    let words = packed.narrow(1, (STACK - 1) * plane, plane);
    let bytes: Vec<Tensor<2, Int>> = (0..4)
        .map(|k| {
            words
                .clone()
                .bitwise_right_shift_scalar(8 * k)
                .bitwise_and_scalar(255)
        })
        .collect();
    // [M, words, 4]: byte k of word w is pixel 4w + k.
    Tensor::stack::<3>(bytes, 2)
        .reshape([m, FRAME * FRAME])
        .float()
        .div_scalar(255.0)
}

/// Unpack `[T, N, OBS_WORDS]` into `[T * N, 4, 42, 42]` (time-major rows).
pub fn unpack_seq(packed: Tensor<3, Int>) -> Tensor<4> {
    let [t, n, w] = packed.dims();
    unpack(packed.reshape([t * n, w]))
}
