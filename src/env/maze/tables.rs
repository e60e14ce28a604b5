//! The maze's "world" buffer: every integer table the step and render code reads, generated
//! once in Rust (f64 → fixed point) and uploaded as one storage buffer, so the WGSL shaders
//! and their CPU twin read the same integers. Fixed-offset tables come first (their offsets
//! are emitted as WGSL constants by [`wgsl_consts`]); the map's cells, the task's spots and the
//! wall textures follow at offsets passed in the params uniform.
//!
//! Screen model: a 160×120 first-person frame, 90° horizontal field of view (x focal 80 px),
//! Doom's 1.2 pixel aspect (y focal 96 px), eye 41 units above the floor, ceiling at 128. Only
//! the 84 columns and 84 rows that the 42×42 bilinear taps touch are ever computed.

use super::map::{MazeMap, TEXTURES, WALL};
use crate::env::FRAME;

/// Fine angles per turn (Doom's FINEANGLES): sine/cosine and thrust are indexed by
/// `heading >> 19`.
pub const FINE: usize = 8192;
/// Source frame width.
pub const SRC_W: u32 = 160;
/// Source frame height.
pub const SRC_H: u32 = 120;
/// Horizon row (centre of the frame).
pub const CENTER_Y: i32 = 60;
/// Horizontal focal length in pixels (90° field of view at 160 columns).
pub const FOCAL_X: i32 = 80;
/// Vertical focal length in pixels (Doom's 1.2 aspect).
pub const FOCAL_Y: i32 = 96;
/// Eye height above the floor.
pub const VIEW_Z: i32 = 41;
/// Ceiling height.
pub const CEILING: i32 = 128;
/// Texture width (texels = map units along a wall).
pub const TEX_W: usize = 64;
/// Texture height (= the ceiling height: one texel per unit).
pub const TEX_H: usize = 128;
/// Goal sprite width in texels and map units.
pub const SPR_W: usize = 32;
/// Goal sprite height in texels and map units.
pub const SPR_H: usize = 16;
/// Light table entries (16-unit distance buckets).
pub const LIGHT_N: usize = 256;
/// Noise distractor rectangle on the 42×42 frame: x in [20, 42), y in [5, 37): 22×32 = 704
/// pixels = 39.9% of 1764.
pub const NOISE_X0: u32 = 20;
/// See [`NOISE_X0`].
pub const NOISE_X1: u32 = 42;
/// See [`NOISE_X0`].
pub const NOISE_Y0: u32 = 5;
/// See [`NOISE_X0`].
pub const NOISE_Y1: u32 = 37;

/// `i32` 2.14 sine, `FINE + FINE / 4` entries (cosine = `SIN[fa + FINE / 4]`).
pub const OFF_SIN: usize = 0;
/// `i32` 16.16 thrust per tic, `(x, y)` pairs per fine angle: `FixedMul(51200, cos/sin)`.
pub const OFF_THRUST: usize = OFF_SIN + FINE + FINE / 4;
/// 8 words per output column: `camx0, camx1, wx0, wx1, cc0, cc1, 0, 0` (camera-plane
/// offsets in 2.14 of its two source columns, 11-bit bilinear weights, and the source columns'
/// centres in 1/256 pixel).
pub const OFF_COLS: usize = OFF_THRUST + 2 * FINE;
/// 4 words per output row: `r0, wy0, wy1, fc` (first source row of its two taps, their
/// weights, and the floor/ceiling greys of rows `r0` and `r0 + 1` as `fc0 | fc1 << 16`).
pub const OFF_ROWS: usize = OFF_COLS + 8 * FRAME;
/// Floor/ceiling grey per source row (distance shaded).
pub const OFF_FC: usize = OFF_ROWS + 4 * FRAME;
/// Light multiplier (0..=255) per 16-unit distance bucket.
pub const OFF_LIGHT: usize = OFF_FC + SRC_H as usize;
/// `GE[row]` for row 0..=121: the first output row whose first tap `r0 >= row` (42 if
/// none). Splits a column into ceiling / mixed / pure wall / mixed / floor runs.
pub const OFF_GE: usize = OFF_LIGHT + LIGHT_N;
/// Entries of the `GE` table.
pub const GE_N: usize = SRC_H as usize + 2;
/// Goal sprite texels, column-major (`su * SPR_H + sv`), 4 per word; 0 = transparent.
pub const OFF_SPRITE: usize = OFF_GE + GE_N;
/// End of the fixed tables; the map's cells start here.
pub const FIXED_WORDS: usize = OFF_SPRITE + SPR_W * SPR_H / 4;
/// The render's small tables, `OFF_COLS..FIXED_WORDS` (columns, rows, floor/ceiling, light,
/// `GE`, sprite), padded to whole `vec4`s: the WGSL path reads them from a uniform buffer.
pub const VIEW_VEC4S: usize = (FIXED_WORDS - OFF_COLS).div_ceil(4);
/// Texture slots per texture bank (one 64 KiB buffer of [`TEX_WORDS`]-word textures).
pub const BANK_SLOTS: usize = 8;
/// Words per texture bank.
pub const BANK_WORDS: usize = BANK_SLOTS * TEX_WORDS;
/// Words per texture (64×128 texels, column-major, 4 per word).
pub const TEX_WORDS: usize = TEX_W * TEX_H / 4;
/// Words per task spot: `x, y, heading, 0`.
pub const SPOT_WORDS: usize = 4;

/// Where the variable parts of the world buffer start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WorldLayout {
    /// The map's cells with a wall border (`(cols + 2) * (rows + 2)` words, row-major).
    pub off_cells: u32,
    /// The task's spots ([`SPOT_WORDS`] each).
    pub off_spots: u32,
    /// The wall textures ([`TEX_WORDS`] each, in slot order).
    pub off_tex: u32,
    /// Number of task spots.
    pub num_spots: u32,
    /// Total words.
    pub words: u32,
}

/// WGSL `const` declarations of the fixed offsets and screen constants (prepended to the
/// maze shaders, so both sides use the same numbers).
pub fn wgsl_consts() -> String {
    let c = |n: &str, v: usize| format!("const {n}: u32 = {v}u;\n");
    let i = |n: &str, v: i32| format!("const {n}: i32 = {v};\n");
    let mut s = String::from("// Generated by src/env/maze/tables.rs (wgsl_consts).\n");
    s += &c("FINE", FINE);
    s += &c("OFF_SIN", OFF_SIN);
    s += &c("OFF_THRUST", OFF_THRUST);
    s += &c("OFF_COLS", OFF_COLS);
    s += &c("OFF_ROWS", OFF_ROWS);
    s += &c("OFF_FC", OFF_FC);
    s += &c("OFF_LIGHT", OFF_LIGHT);
    s += &c("OFF_GE", OFF_GE);
    s += &c("OFF_SPRITE", OFF_SPRITE);
    s += &c("VIEW_VEC4S", VIEW_VEC4S);
    s += &c("BANK_SLOTS", BANK_SLOTS);
    s += &c("BANK_VEC4S", BANK_WORDS / 4);
    s += &c("TEX_WORDS", TEX_WORDS);
    s += &c("SPOT_WORDS", SPOT_WORDS);
    s += &c("LIGHT_N", LIGHT_N);
    s += &c("FRAME_W", FRAME);
    s += &c("FRAME_PX", FRAME * FRAME);
    s += &c("FRAME_WORDS", FRAME * FRAME / 4);
    s += &c("NOISE_X0", NOISE_X0 as usize);
    s += &c("NOISE_X1", NOISE_X1 as usize);
    s += &c("NOISE_Y0", NOISE_Y0 as usize);
    s += &c("NOISE_Y1", NOISE_Y1 as usize);
    s += &c("SPR_W", SPR_W);
    s += &c("SPR_H", SPR_H);
    s += &i("CENTER_Y", CENTER_Y);
    s += &i("FOCAL_X", FOCAL_X);
    s += &i("FOCAL_Y", FOCAL_Y);
    s += &i("VIEW_Z", VIEW_Z);
    s += &i("CEILING", CEILING);
    s
}

/// 2.14 sine of fine angle `i` (sampled at the middle of the fine angle, as Doom's table).
fn sin14(i: usize) -> i32 {
    (((i as f64 + 0.5) * std::f64::consts::TAU / FINE as f64).sin() * 16384.0).round() as i32
}

/// 16.16 sine of fine angle `i` (Doom's `finesine`).
fn sin16(i: usize) -> i64 {
    (((i as f64 + 0.5) * std::f64::consts::TAU / FINE as f64).sin() * 65536.0).round() as i64
}

/// Bilinear taps of OpenCV's `resize(INTER_LINEAR)` from `src` to `dst` pixels: for each
/// output index the first source index and the 11-bit weights (exact rational arithmetic:
/// `fx = (d + 0.5) * src / dst - 0.5`).
pub fn taps(src: u32, dst: u32) -> Vec<(u32, u32, u32)> {
    (0..dst)
        .map(|d| {
            let num = (2 * d + 1) * src - dst; // fx * 2 * dst
            let den = 2 * dst;
            let (sx, frac) = (num / den, num % den);
            let w1 = (frac * 2048 + den / 2) / den;
            assert!(sx + 1 < src, "tap beyond the source edge");
            (sx, 2048 - w1, w1)
        })
        .collect()
}

/// Distance light: 255 · (0.3 + 0.7 · e^(−d/450)), d in map units.
fn light(d: f64) -> u32 {
    (255.0 * (0.3 + 0.7 * (-d / 450.0).exp())).round() as u32
}

/// Floor (below the horizon) or ceiling grey of source row `r`, shaded by its distance.
fn floor_ceiling(r: u32) -> u32 {
    let yc = r as f64 + 0.5 - CENTER_Y as f64;
    if yc < 0.0 {
        let d = (CEILING - VIEW_Z) as f64 * FOCAL_Y as f64 / -yc;
        (112 * light(d)) / 255
    } else {
        let d = VIEW_Z as f64 * FOCAL_Y as f64 / yc;
        (84 * light(d)) / 255
    }
}

fn hash2(u: i64, v: i64, seed: u32) -> u32 {
    use crate::env::rng::pcg_hash;
    pcg_hash(
        pcg_hash((u as u32).wrapping_mul(0x9E37_79B1) ^ seed)
            ^ (v as u32).wrapping_mul(0x85EB_CA77),
    )
}

/// Smooth value noise in [0, 1) with cells of `scale` texels (wraps every 64 in u).
fn value_noise(u: f64, v: f64, scale: f64, seed: u32) -> f64 {
    let (x, y) = (u / scale, v / scale);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let period = (64.0 / scale).round().max(1.0) as i64;
    let at = |i: i64, j: i64| (hash2(i.rem_euclid(period), j, seed) & 0xFFFF) as f64 / 65536.0;
    let (i, j) = (x0 as i64, y0 as i64);
    let s = |t: f64| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(fx), s(fy));
    let a = at(i, j) + (at(i + 1, j) - at(i, j)) * sx;
    let b = at(i, j + 1) + (at(i + 1, j + 1) - at(i, j + 1)) * sx;
    a + (b - a) * sy
}

/// Grey texel (1..=255) of built-in texture `tex` (index into [`TEXTURES`]) at column `u`
/// (0..64) and row `v` (0..128, top first).
pub fn texture_texel(tex: usize, u: usize, v: usize) -> u8 {
    let (uf, vf) = (u as f64, v as f64);
    let n = |scale: f64| value_noise(uf, vf, scale, tex as u32 * 7919 + 13);
    let fine = (hash2(u as i64, v as i64, tex as u32 + 101) & 0xFF) as f64 / 255.0 - 0.5;
    let g: f64 = match TEXTURES[tex] {
        "brick" => {
            let row = v / 16;
            let off = if row % 2 == 0 { 0 } else { 16 };
            let (bu, bv) = ((u + off) % 32, v % 16);
            if bu < 2 || bv < 2 {
                55.0
            } else {
                125.0
                    + 40.0 * (hash2(((u + off) / 32) as i64, row as i64, 5) & 0xFF) as f64 / 255.0
                    + 18.0 * fine
            }
        }
        "stone" => {
            let (bu, bv) = (u % 32, (v + if (u / 32) % 2 == 0 { 0 } else { 16 }) % 32);
            if bu < 2 || bv < 2 {
                60.0
            } else {
                95.0 + 70.0 * n(8.0) + 14.0 * fine
            }
        }
        "panel" => {
            let (pu, pv) = (u % 64, v % 64);
            let edge = pu.min(63 - pu).min(pv).min(63 - pv);
            let rivet = (pu % 28 == 6 || pu % 28 == 22) && (pv % 28 == 6 || pv % 28 == 22);
            if rivet {
                230.0
            } else if edge < 2 {
                200.0
            } else if edge < 4 {
                70.0
            } else {
                150.0 + 10.0 * fine
            }
        }
        "tile" => {
            if u % 16 == 0 || v % 16 == 0 {
                80.0
            } else {
                200.0 - 25.0 * n(16.0) + 8.0 * fine
            }
        }
        "wood" => {
            let plank = u / 8;
            let grain =
                ((vf * 0.21 + (plank as f64) * 1.7 + 3.0 * n(8.0)).sin() * 0.5 + 0.5) * 40.0;
            if u % 8 == 0 {
                50.0
            } else {
                95.0 + grain + 10.0 * fine
            }
        }
        "marble" => {
            let vein = ((uf * 0.15 + vf * 0.09 + 6.0 * n(16.0)).sin()).abs();
            175.0 + 60.0 * vein.powf(0.3) - 40.0 + 6.0 * fine
        }
        "metal" => {
            let rib = v % 8;
            (if rib == 0 {
                60.0
            } else if rib == 1 {
                190.0
            } else {
                130.0 - 4.0 * rib as f64
            }) + 10.0 * fine
        }
        "rock" => 40.0 + 150.0 * n(6.0) * n(16.0).sqrt() + 30.0 * fine,
        "grate" => {
            if (u % 8 >= 2) && (v % 8 >= 2) {
                25.0
            } else {
                165.0 + 20.0 * fine
            }
        }
        "concrete" => 120.0 + 30.0 * n(12.0) + 12.0 * fine,
        "circuit" => {
            let trace = (u % 16 == 4 && n(32.0) > 0.4) || (v % 12 == 3 && n(24.0) < 0.6);
            if trace { 220.0 } else { 45.0 + 20.0 * n(8.0) }
        }
        "hex" => {
            let (a, b) = (uf / 8.0, vf / 8.0 * 1.1547);
            let r = (a - a.round())
                .abs()
                .max(((a + b) * 0.5 - ((a + b) * 0.5).round()).abs());
            if r > 0.42 { 40.0 } else { 170.0 + 30.0 * fine }
        }
        "stripe" => {
            if (u + v) % 16 < 8 {
                215.0 + 10.0 * fine
            } else {
                70.0 + 10.0 * fine
            }
        }
        "plank" => {
            if v % 12 == 0 {
                45.0
            } else {
                150.0 + 35.0 * n(6.0) - 10.0 * ((v / 12) % 3) as f64
            }
        }
        "cobble" => {
            let c = value_noise(uf, vf, 6.0, 77);
            if c < 0.25 {
                50.0
            } else {
                110.0 + 80.0 * c + 10.0 * fine
            }
        }
        "ribbed" => {
            let t = (uf * std::f64::consts::TAU / 8.0).sin();
            140.0 + 70.0 * t + 8.0 * fine
        }
        "dots" => {
            let (du, dv) = ((u % 16) as f64 - 7.5, (v % 16) as f64 - 7.5);
            if du * du + dv * dv < 16.0 {
                235.0
            } else {
                90.0 + 10.0 * fine
            }
        }
        "wave" => {
            let y = (vf + 6.0 * (uf * std::f64::consts::TAU / 32.0).sin()) % 16.0;
            if y < 5.0 {
                200.0
            } else {
                100.0 + 20.0 * n(8.0)
            }
        }
        "checker" => {
            if ((u / 16) + (v / 16)) % 2 == 0 {
                210.0 + 8.0 * fine
            } else {
                60.0 + 8.0 * fine
            }
        }
        "slate" => 60.0 + 40.0 * n(4.0) * ((v % 20) as f64 / 20.0) + 20.0 * n(20.0) + 8.0 * fine,
        "slab" => {
            if v % 32 == 0 || u % 64 == 0 {
                40.0
            } else {
                140.0 + 25.0 * n(10.0)
            }
        }
        other => unreachable!("texture {other} has no generator"),
    };
    g.round().clamp(1.0, 255.0) as u8
}

/// Goal sprite texel (0 = transparent) at column `su` (0..32) and row `sv` (0..16, top first):
/// a bright armour vest with a darker rim.
pub fn sprite_texel(su: usize, sv: usize) -> u8 {
    let x = (su as f64 + 0.5 - 16.0) / 16.0;
    let y = (sv as f64 + 0.5 - 8.0) / 8.0;
    let r = x * x + y * y * 0.9;
    let neck = x.abs() < 0.25 && y < -0.55;
    if r >= 1.0 || neck {
        0
    } else if r > 0.7 {
        150
    } else if x.abs() < 0.06 {
        190
    } else {
        (255.0 - 40.0 * r).round() as u8
    }
}

/// Pack bytes 4 per little-endian word (the layout WGSL reads with `>> (8 * (i & 3))`).
fn pack(bytes: &[u8]) -> Vec<u32> {
    bytes
        .chunks(4)
        .map(|c| {
            c.iter()
                .enumerate()
                .fold(0u32, |w, (k, b)| w | (*b as u32) << (8 * k))
        })
        .collect()
}

/// Build the world buffer for `map` and the task's spots `spot_idx`. Floor cells become
/// `area | slot << 8` with `slot` the texture slot of the area's texture.
pub fn build_world(map: &MazeMap, spot_idx: &[usize]) -> (Vec<u32>, WorldLayout) {
    let mut w: Vec<u32> = Vec::with_capacity(FIXED_WORDS);
    for i in 0..FINE + FINE / 4 {
        w.push(sin14(i % FINE) as u32);
    }
    debug_assert_eq!(w.len(), OFF_THRUST);
    for i in 0..FINE {
        // P_Thrust: momx += FixedMul(move, finecosine[angle]) with move = 25 * 2048.
        let cos = sin16((i + FINE / 4) % FINE);
        let sin = sin16(i);
        w.push(((51200 * cos) >> 16) as i32 as u32);
        w.push(((51200 * sin) >> 16) as i32 as u32);
    }
    debug_assert_eq!(w.len(), OFF_COLS);
    let cam = |c: u32| -> i32 {
        (((2 * c + 1) as f64 - SRC_W as f64) / (2.0 * FOCAL_X as f64) * 16384.0).round() as i32
    };
    for (sx, w0, w1) in taps(SRC_W, FRAME as u32) {
        w.extend_from_slice(&[
            cam(sx) as u32,
            cam(sx + 1) as u32,
            w0,
            w1,
            (2 * sx + 1) * 128,
            (2 * sx + 3) * 128,
            0,
            0,
        ]);
    }
    debug_assert_eq!(w.len(), OFF_ROWS);
    for (sy, w0, w1) in taps(SRC_H, FRAME as u32) {
        let fc = floor_ceiling(sy) | floor_ceiling(sy + 1) << 16;
        w.extend_from_slice(&[sy, w0, w1, fc]);
    }
    debug_assert_eq!(w.len(), OFF_FC);
    for r in 0..SRC_H {
        w.push(floor_ceiling(r));
    }
    for i in 0..LIGHT_N {
        w.push(light(i as f64 * 16.0));
    }
    let row_taps = taps(SRC_H, FRAME as u32);
    for row in 0..GE_N as u32 {
        w.push(row_taps.iter().position(|t| t.0 >= row).unwrap_or(FRAME) as u32);
    }
    debug_assert_eq!(w.len(), OFF_SPRITE);
    let mut spr = Vec::with_capacity(SPR_W * SPR_H);
    for su in 0..SPR_W {
        for sv in 0..SPR_H {
            spr.push(sprite_texel(su, sv));
        }
    }
    w.extend(pack(&spr));
    debug_assert_eq!(w.len(), FIXED_WORDS);

    // Texture slots: the distinct textures the map's areas use, in first-use order.
    let mut slots: Vec<usize> = Vec::new();
    let mut area_slot = Vec::new();
    for a in &map.areas {
        let s = slots
            .iter()
            .position(|t| *t == a.texture)
            .unwrap_or_else(|| {
                slots.push(a.texture);
                slots.len() - 1
            });
        area_slot.push(s as u32);
    }
    // Cells with a one-cell wall border: (cols + 2) x (rows + 2), so a ray stops inside.
    let off_cells = w.len() as u32;
    for row in -1..=map.rows as i32 {
        for col in -1..=map.cols as i32 {
            let c = map.cell(col, row);
            w.push(if c == WALL {
                WALL
            } else {
                c | area_slot[c as usize] << 8
            });
        }
    }
    let off_spots = w.len() as u32;
    for &k in spot_idx {
        let s = &map.spots[k];
        w.extend_from_slice(&[s.x as u32, s.y as u32, s.heading, 0]);
    }
    let off_tex = w.len() as u32;
    for &t in &slots {
        let mut texels = Vec::with_capacity(TEX_W * TEX_H);
        for u in 0..TEX_W {
            for v in 0..TEX_H {
                texels.push(texture_texel(t, u, v));
            }
        }
        w.extend(pack(&texels));
    }
    let layout = WorldLayout {
        off_cells,
        off_spots,
        off_tex,
        num_spots: spot_idx.len() as u32,
        words: w.len() as u32,
    };
    (w, layout)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn taps_match_opencv_coordinates() {
        // cv2: fx = (dx + 0.5) * scale - 0.5; weights in 1/2048.
        for (src, dst) in [(160u32, 42u32), (120, 42)] {
            let scale = src as f64 / dst as f64;
            for (d, (sx, w0, w1)) in taps(src, dst).into_iter().enumerate() {
                let fx = (d as f64 + 0.5) * scale - 0.5;
                assert_eq!(sx, fx.floor() as u32);
                assert_eq!(w1, ((fx - fx.floor()) * 2048.0).round() as u32);
                assert_eq!(w0 + w1, 2048);
            }
        }
    }

    #[test]
    fn every_texture_has_texels_and_differs() {
        let means: Vec<f64> = (0..TEXTURES.len())
            .map(|t| {
                let mut s = 0u64;
                for u in 0..TEX_W {
                    for v in 0..TEX_H {
                        let x = texture_texel(t, u, v);
                        assert!(x >= 1);
                        s += x as u64;
                    }
                }
                s as f64 / (TEX_W * TEX_H) as f64
            })
            .collect();
        for (i, a) in means.iter().enumerate() {
            assert!((30.0..230.0).contains(a), "{} mean {a}", TEXTURES[i]);
        }
    }
}
