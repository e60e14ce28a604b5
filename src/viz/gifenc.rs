//! Animated GIFs from [`Canvas`] frames with the `gif` crate: one fixed global palette (the
//! caller's exact colours, 64 greys, a 5×5×5 colour cube) so that no frame needs a palette of
//! its own, and each frame after the first stores only the rectangle that changed (disposal
//! "keep"), which keeps a mostly still map beside a moving view small.

use std::collections::HashMap;
use std::io::Write;

use crate::env::canvas::Canvas;
use crate::{Error, Result};

/// Grey levels of the palette.
const GREYS: usize = 64;
/// Levels per channel of the palette's colour cube.
const CUBE: usize = 5;

/// Maps RGB colours to indices of the fixed palette.
pub struct Quantiser {
    /// The palette, RGB.
    pub palette: Vec<[u8; 3]>,
    exact: HashMap<[u8; 3], u8>,
    grey0: usize,
    cube0: usize,
}

impl Quantiser {
    /// A palette of `exact` (deduplicated, at most 256 − 64 − 125 = 67 colours), then the greys,
    /// then the cube.
    pub fn new(exact: &[[u8; 3]]) -> Result<Quantiser> {
        let mut palette: Vec<[u8; 3]> = Vec::new();
        for c in exact {
            if !palette.contains(c) {
                palette.push(*c);
            }
        }
        if palette.len() + GREYS + CUBE * CUBE * CUBE > 256 {
            return Err(Error::config(format!(
                "a GIF palette holds at most {} exact colours, not {}",
                256 - GREYS - CUBE * CUBE * CUBE,
                palette.len()
            )));
        }
        let exact = palette
            .iter()
            .enumerate()
            .map(|(i, c)| (*c, i as u8))
            .collect();
        let grey0 = palette.len();
        for i in 0..GREYS {
            let v = (i * 255 / (GREYS - 1)) as u8;
            palette.push([v, v, v]);
        }
        let cube0 = palette.len();
        for r in 0..CUBE {
            for g in 0..CUBE {
                for b in 0..CUBE {
                    let l = |v: usize| (v * 255 / (CUBE - 1)) as u8;
                    palette.push([l(r), l(g), l(b)]);
                }
            }
        }
        Ok(Quantiser {
            palette,
            exact,
            grey0,
            cube0,
        })
    }

    /// The palette index for `c`: its exact entry, else the nearest grey (for greys), else the
    /// nearest cube colour.
    pub fn index(&self, c: [u8; 3]) -> u8 {
        if let Some(i) = self.exact.get(&c) {
            return *i;
        }
        let near = |v: u8, n: usize| (v as usize * (n - 1) + 127) / 255;
        if c[0] == c[1] && c[1] == c[2] {
            return (self.grey0 + near(c[0], GREYS)) as u8;
        }
        let (r, g, b) = (near(c[0], CUBE), near(c[1], CUBE), near(c[2], CUBE));
        (self.cube0 + (r * CUBE + g) * CUBE + b) as u8
    }
}

/// Writes frames of one size into a looping GIF.
pub struct GifWriter<W: Write> {
    enc: gif::Encoder<W>,
    q: Quantiser,
    prev: Option<Vec<u8>>,
    w: usize,
    h: usize,
    delay: u16,
    /// Frames written so far.
    pub frames: usize,
}

fn gif_err(e: impl std::fmt::Display) -> Error {
    Error::Usage(format!("GIF encoder: {e}"))
}

impl<W: Write> GifWriter<W> {
    /// A GIF of `w`×`h` frames, each shown `delay_cs` hundredths of a second, with `exact`
    /// colours in its palette (see [`Quantiser::new`]).
    pub fn new(out: W, w: usize, h: usize, exact: &[[u8; 3]], delay_cs: u16) -> Result<Self> {
        let (gw, gh) = (u16::try_from(w), u16::try_from(h));
        let (Ok(gw), Ok(gh)) = (gw, gh) else {
            return Err(Error::config(format!(
                "a {w}×{h} frame is too large for a GIF"
            )));
        };
        let q = Quantiser::new(exact)?;
        let flat: Vec<u8> = q.palette.iter().flatten().copied().collect();
        let mut enc = gif::Encoder::new(out, gw, gh, &flat).map_err(gif_err)?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
        Ok(GifWriter {
            enc,
            q,
            prev: None,
            w,
            h,
            delay: delay_cs,
            frames: 0,
        })
    }

    /// Append `cv` (of the GIF's size): the whole frame first, then only the bounding box of
    /// the pixels that changed (one pixel when none did).
    pub fn push(&mut self, cv: &Canvas) -> Result<()> {
        if cv.w != self.w || cv.h != self.h {
            return Err(Error::Usage(format!(
                "GIF frame {}×{} in a {}×{} GIF",
                cv.w, cv.h, self.w, self.h
            )));
        }
        let idx: Vec<u8> = cv
            .px
            .chunks_exact(3)
            .map(|p| self.q.index([p[0], p[1], p[2]]))
            .collect();
        let (x0, y0, x1, y1) = match &self.prev {
            None => (0, 0, self.w, self.h),
            Some(prev) => changed_box(prev, &idx, self.w).unwrap_or((0, 0, 1, 1)),
        };
        let mut buf = Vec::with_capacity((x1 - x0) * (y1 - y0));
        for y in y0..y1 {
            buf.extend_from_slice(&idx[y * self.w + x0..y * self.w + x1]);
        }
        let frame = gif::Frame {
            delay: self.delay,
            dispose: gif::DisposalMethod::Keep,
            left: x0 as u16,
            top: y0 as u16,
            width: (x1 - x0) as u16,
            height: (y1 - y0) as u16,
            buffer: std::borrow::Cow::Owned(buf),
            ..Default::default()
        };
        self.enc.write_frame(&frame).map_err(gif_err)?;
        self.prev = Some(idx);
        self.frames += 1;
        Ok(())
    }

    /// Write the trailer and hand back the writer.
    pub fn finish(self) -> Result<W> {
        self.enc.into_inner().map_err(gif_err)
    }
}

/// The half-open box `(x0, y0, x1, y1)` of the pixels where `a` and `b` (rows of `w`) differ.
fn changed_box(a: &[u8], b: &[u8], w: usize) -> Option<(usize, usize, usize, usize)> {
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for (i, (p, q)) in a.iter().zip(b).enumerate() {
        if p != q {
            let (x, y) = (i % w, i / w);
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x + 1);
            y1 = y1.max(y + 1);
        }
    }
    (x1 > 0).then_some((x0, y0, x1, y1))
}
