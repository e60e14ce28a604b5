//! The twin's row loops with hand-written AVX-512 VBMI: a fast path of
//! [`super::frame_rows_body`] for x86-64 CPUs that have VBMI, tested byte-equal against the
//! baseline (`tests/suite/maze.rs`, every render variant on several hundred views).
//!
//! The baseline's wall texels are 32-bit gathers from the texture column (16 per tap and
//! column), and the gathers bound the render. Here a column's 128 texels are its 128 bytes in
//! two vector registers, and `vpermi2b` looks up one tap of 16 rows in one instruction (each
//! 32-bit lane's low byte is the texel row, its other bytes index 0 and are masked off). The
//! rest is [`super::row_pair`]'s integer arithmetic, lane by lane, in the same order.

use std::arch::x86_64::*;

use super::{Column, FRAME, Rays, Sprite, Tables, block_starts, row_pair, row_pair_spr, row_runs};

/// Rows per vector.
const LANES: usize = 16;

/// One source column, set up for 16-row blocks.
#[derive(Clone, Copy)]
struct Col {
    /// Texels 0..64 and 64..128 of the hit texture column, one byte each.
    lo: __m512i,
    hi: __m512i,
    /// The rest as scalars (broadcast where used: eight columns' worth of vectors would not
    /// fit in the registers).
    top: i32,
    bot: i32,
    iscale: i32,
    v0: i32,
    light: i32,
}

#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,avx512vbmi,avx2,fma")]
fn col(tb: &Tables, c: &Column) -> Col {
    // The column's texels are texel `off ..` of the widened textures, so bytes `off ..` of
    // the world's texture bytes.
    let off = (c.tc.as_ptr() as usize - tb.tex.as_ptr() as usize) / 4;
    let bytes: &[u8; 128] = tb.texb[off..off + 128]
        .try_into()
        .expect("a texture column");
    // SAFETY: two unaligned 64-byte loads inside `bytes`.
    let (lo, hi) = unsafe {
        (
            _mm512_loadu_si512(bytes.as_ptr().cast()),
            _mm512_loadu_si512(bytes.as_ptr().add(64).cast()),
        )
    };
    Col {
        lo,
        hi,
        top: c.top,
        bot: c.bot,
        iscale: c.iscale,
        v0: c.v0,
        light: c.light as i32,
    }
}

/// The rows' table entries of one block: tap row `r`, its weights, floor / ceiling greys.
#[derive(Clone, Copy)]
struct Rows {
    rc0: __m512i,
    rc1: __m512i,
    r: __m512i,
    /// The two row weights as the 16-bit halves of each lane (`w1 | w2 << 16`).
    w12: __m512i,
    f0: __m512i,
    f1: __m512i,
}

#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,avx512vbmi,avx2,fma")]
fn rows(tb: &Tables, b0: usize) -> Rows {
    assert!(b0 + LANES <= FRAME);
    // Entry j of rows b0 .. b0 + 16: a gather of every fourth word from row b0's.
    let base = tb.rows[b0..].as_ptr().cast::<i32>();
    let step = _mm512_mullo_epi32(
        _mm512_set_epi32(15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0),
        _mm512_set1_epi32(4),
    );
    let at = |j: i32| -> __m512i {
        // SAFETY: words 4l + j (l < 16, j < 4) of rows b0 .. b0 + 16, inside the table.
        unsafe { _mm512_i32gather_epi32::<4>(_mm512_add_epi32(step, _mm512_set1_epi32(j)), base) }
    };
    let r = at(0);
    let fc = at(3);
    let rc0 = _mm512_add_epi32(_mm512_slli_epi32::<8>(r), _mm512_set1_epi32(128));
    Rows {
        rc0,
        rc1: _mm512_add_epi32(rc0, _mm512_set1_epi32(256)),
        r,
        w12: _mm512_or_si512(at(1), _mm512_slli_epi32::<16>(at(2))),
        f0: _mm512_and_si512(fc, _mm512_set1_epi32(0xFFFF)),
        f1: _mm512_srli_epi32::<16>(fc),
    }
}

/// [`super::shade`] of rows `r` and `r + 1` of column `c` in 16 lanes.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,avx512vbmi,avx2,fma")]
fn shade2(c: &Col, w: &Rows) -> (__m512i, __m512i) {
    let iscale = _mm512_set1_epi32(c.iscale);
    let light = _mm512_set1_epi32(c.light);
    let (ctop, cbot) = (_mm512_set1_epi32(c.top), _mm512_set1_epi32(c.bot));
    let v16 = _mm512_add_epi32(_mm512_set1_epi32(c.v0), _mm512_mullo_epi32(w.r, iscale));
    let v16b = _mm512_add_epi32(v16, iscale);
    let top = _mm512_set1_epi32(127);
    let zero = _mm512_setzero_si512();
    let tex = |v16: __m512i| {
        let v = _mm512_min_epi32(_mm512_max_epi32(_mm512_srai_epi32::<16>(v16), zero), top);
        let t = _mm512_and_si512(
            _mm512_permutex2var_epi8(c.lo, v, c.hi),
            _mm512_set1_epi32(0xFF),
        );
        // texel · light < 2^16, so the 16-bit multiply is exact (the high halves are 0).
        _mm512_srli_epi32::<8>(_mm512_mullo_epi16(t, light))
    };
    let inside =
        |rc: __m512i| _mm512_cmpge_epi32_mask(rc, ctop) & _mm512_cmplt_epi32_mask(rc, cbot);
    let s0 = _mm512_mask_blend_epi32(inside(w.rc0), w.f0, tex(v16));
    let s1 = _mm512_mask_blend_epi32(inside(w.rc1), w.f1, tex(v16b));
    (s0, s1)
}

/// [`super::pixel`] of columns `c0`, `c1` (column weight `wx3`) in 16 lanes.
///
/// `acc = row[1] · s_0 + row[2] · s_1` is one `vpmaddwd` (greys ≤ 255 and weights ≤ 2048 are
/// 16-bit); `wx[2] · acc0 + wx[3] · acc1` is `2048 · acc0 + wx[3] · (acc1 − acc0)`, since the
/// column weights of every tap pair sum to 2048 ([`super::super::tables::taps`]; the wrapping
/// difference and product give the exact sum).
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,avx512vbmi,avx2,fma")]
fn pixel(c0: &Col, c1: &Col, wx3: __m512i, w: &Rows) -> __m512i {
    let (s00, s01) = shade2(c0, w);
    let (s10, s11) = shade2(c1, w);
    let acc0 = _mm512_madd_epi16(_mm512_or_si512(s00, _mm512_slli_epi32::<16>(s01)), w.w12);
    let acc1 = _mm512_madd_epi16(_mm512_or_si512(s10, _mm512_slli_epi32::<16>(s11)), w.w12);
    let sum = _mm512_add_epi32(
        _mm512_slli_epi32::<11>(acc0),
        _mm512_mullo_epi32(wx3, _mm512_sub_epi32(acc1, acc0)),
    );
    _mm512_srli_epi32::<22>(_mm512_add_epi32(sum, _mm512_set1_epi32(1 << 21)))
}

/// [`super::frame_rows_body`] with the non-sprite rows in 16-row VBMI blocks (the same
/// blocks, overlap included, and the same scalar rows where a range is shorter than a block);
/// the sprite's rows are plain rows where no column of the thread shows it.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,avx512vbmi,avx2,fma")]
#[allow(clippy::too_many_arguments)]
pub(super) fn frame_rows(
    tb: &Tables,
    rb: &Rays,
    ra: &Rays,
    two: bool,
    sb: &Sprite,
    sa: &Sprite,
    s0: u32,
    s1: u32,
    ox: usize,
    out: &mut [u32; FRAME],
) {
    let (wxa, wxb) = (&tb.cols[ox], &tb.cols[ox + 1]);
    // Where none of the thread's columns shows the sprite, its rows are plain rows
    // ([`super::shade_spr`] is [`super::shade`] in a column without it).
    let spr = |r: &Rays| r.a0.spr || r.a1.spr || r.b0.spr || r.b1.spr;
    let (s0, s1) = if spr(rb) || (two && spr(ra)) {
        (s0, s1)
    } else {
        (FRAME as u32, FRAME as u32)
    };
    let (plain, sprite) = row_runs(s0, s1);
    let cols = |r: &Rays| {
        [
            col(tb, &r.a0),
            col(tb, &r.a1),
            col(tb, &r.b0),
            col(tb, &r.b1),
        ]
    };
    let cb = cols(rb);
    let ca = if two { cols(ra) } else { cb };
    assert!(wxa[2] + wxa[3] == 2048 && wxb[2] + wxb[3] == 2048);
    let (wa3, wb3) = (
        _mm512_set1_epi32(wxa[3] as i32),
        _mm512_set1_epi32(wxb[3] as i32),
    );
    for (lo, hi) in plain {
        if hi - lo < LANES {
            for oy in lo..hi {
                out[oy] = row_pair(tb, rb, ra, two, wxa, wxb, oy);
            }
            continue;
        }
        for b0 in block_starts(lo, hi, LANES) {
            let w = rows(tb, b0);
            let mut p0 = pixel(&cb[0], &cb[1], wa3, &w);
            let mut p1 = pixel(&cb[2], &cb[3], wb3, &w);
            if two {
                p0 = _mm512_max_epu32(p0, pixel(&ca[0], &ca[1], wa3, &w));
                p1 = _mm512_max_epu32(p1, pixel(&ca[2], &ca[3], wb3, &w));
            }
            let pair = _mm512_or_si512(p0, _mm512_slli_epi32::<8>(p1));
            let dst: &mut [u32; LANES] = (&mut out[b0..b0 + LANES])
                .try_into()
                .expect("a block of rows");
            // SAFETY: an unaligned 64-byte store into `dst`.
            unsafe { _mm512_storeu_si512(dst.as_mut_ptr().cast(), pair) };
        }
    }
    for oy in sprite {
        out[oy] = row_pair_spr(tb, rb, ra, two, sb, sa, wxa, wxb, oy);
    }
}
