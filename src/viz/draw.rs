//! Drawing helpers for the pictures of [`crate::viz`]: colour scales, a tiny built-in digit
//! font (no system fonts), arrows, discs, colour bars and blits onto a [`Canvas`].

use crate::env::canvas::Canvas;

/// Viridis (matplotlib's), sampled at 9 points.
const VIRIDIS: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 44, 122],
    [59, 81, 139],
    [44, 113, 142],
    [33, 144, 141],
    [39, 173, 129],
    [92, 200, 99],
    [170, 220, 50],
    [253, 231, 37],
];

/// Inferno (matplotlib's), sampled at 9 points.
const INFERNO: [[u8; 3]; 9] = [
    [0, 0, 4],
    [31, 12, 72],
    [85, 15, 109],
    [136, 34, 106],
    [186, 54, 85],
    [227, 89, 51],
    [249, 140, 10],
    [249, 201, 50],
    [252, 255, 164],
];

/// A colour scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Dark purple (0) to yellow (1): shares.
    Viridis,
    /// Black (0) through red to pale yellow (1): densities.
    Inferno,
}

impl Scale {
    /// The colour of `t` in [0, 1] (clamped), linearly between the scale's samples.
    pub fn at(self, t: f64) -> [u8; 3] {
        let pts = match self {
            Scale::Viridis => &VIRIDIS,
            Scale::Inferno => &INFERNO,
        };
        let t = if t.is_finite() {
            t.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let f = t * (pts.len() - 1) as f64;
        let i = (f.floor() as usize).min(pts.len() - 2);
        let u = f - i as f64;
        let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * u).round() as u8;
        [
            mix(pts[i][0], pts[i + 1][0]),
            mix(pts[i][1], pts[i + 1][1]),
            mix(pts[i][2], pts[i + 1][2]),
        ]
    }
}

/// 3×5 glyphs, one row a `u8` of 3 bits (most significant bit left).
fn glyph(c: char) -> Option<[u8; 5]> {
    Some(match c {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '%' => [5, 1, 2, 4, 5],
        '.' => [0, 0, 0, 0, 2],
        '-' => [0, 0, 7, 0, 0],
        'k' => [4, 5, 6, 5, 5],
        _ => return None,
    })
}

/// Width in pixels of `text` drawn by [`text`] at scale `s`.
pub fn text_width(text: &str, s: i64) -> i64 {
    (text.chars().count() as i64 * 4 - 1).max(0) * s
}

/// Draw `text` (digits, `%`, `.`, `-`, `k`; other characters leave a gap) with its top-left at
/// (x, y), each font pixel an `s`×`s` square.
pub fn text(cv: &mut Canvas, x: i64, y: i64, text: &str, s: i64, c: [u8; 3]) {
    for (k, ch) in text.chars().enumerate() {
        let Some(g) = glyph(ch) else { continue };
        for (r, bits) in g.iter().enumerate() {
            for b in 0..3 {
                if bits >> (2 - b) & 1 != 0 {
                    cv.rect(x + (k as i64 * 4 + b) * s, y + r as i64 * s, s, s, c);
                }
            }
        }
    }
}

/// A filled disc of radius `r` at (x, y).
pub fn disc(cv: &mut Canvas, x: i64, y: i64, r: i64, c: [u8; 3]) {
    for dy in -r..=r {
        for dx in -r..=r {
            if dx * dx + dy * dy <= r * r {
                cv.set(x + dx, y + dy, c);
            }
        }
    }
}

/// A line `w` pixels thick (a square brush).
pub fn thick_line(cv: &mut Canvas, a: (i64, i64), b: (i64, i64), w: i64, c: [u8; 3]) {
    let lo = -(w - 1) / 2;
    for dy in lo..lo + w {
        for dx in lo..lo + w {
            cv.line((a.0 + dx, a.1 + dy), (b.0 + dx, b.1 + dy), c);
        }
    }
}

/// An arrow from (x, y) of length `len` pixels pointing at `deg` degrees (0 = right,
/// anticlockwise, screen y down), with a two-stroke head.
pub fn arrow(cv: &mut Canvas, x: i64, y: i64, deg: f64, len: f64, c: [u8; 3]) {
    let r = deg.to_radians();
    let tip = (x as f64 + len * r.cos(), y as f64 - len * r.sin());
    let p = |v: (f64, f64)| (v.0.round() as i64, v.1.round() as i64);
    thick_line(cv, (x, y), p(tip), 2, c);
    for side in [150f64, -150f64] {
        let h = r + side.to_radians();
        let end = (tip.0 + 0.45 * len * h.cos(), tip.1 - 0.45 * len * h.sin());
        thick_line(cv, p(tip), p(end), 2, c);
    }
}

/// A vertical colour bar `w`×`h` at (x, y) of `scale` (1 at the top) with a 1-pixel frame.
pub fn colour_bar(cv: &mut Canvas, x: i64, y: i64, w: i64, h: i64, scale: Scale) {
    cv.rect(x - 1, y - 1, w + 2, h + 2, [200, 200, 200]);
    for r in 0..h {
        let t = 1.0 - r as f64 / (h - 1).max(1) as f64;
        cv.rect(x, y + r, w, 1, scale.at(t));
    }
}

/// Copy `src` onto `dst` with its top-left at (x, y).
pub fn blit(dst: &mut Canvas, src: &Canvas, x: i64, y: i64) {
    for r in 0..src.h {
        for c in 0..src.w {
            let i = (r * src.w + c) * 3;
            dst.set(
                x + c as i64,
                y + r as i64,
                [src.px[i], src.px[i + 1], src.px[i + 2]],
            );
        }
    }
}

/// A number as a short label: `950`, `12k`, `1.5k`.
pub fn short_number(v: u64) -> String {
    if v < 1000 {
        v.to_string()
    } else if v < 10_000 {
        format!("{:.1}k", v as f64 / 1000.0)
    } else {
        format!("{}k", v / 1000)
    }
}
