//! An RGB canvas and PNG files, for the tools that draw what the envs do (`gpucur render`) and
//! for the golden-frame tests.

use std::path::Path;

use crate::{Error, Result};

/// An RGB canvas.
pub struct Canvas {
    /// Width.
    pub w: usize,
    /// Height.
    pub h: usize,
    /// RGB bytes.
    pub px: Vec<u8>,
}

impl Canvas {
    /// A canvas filled with `bg`.
    pub fn new(w: usize, h: usize, bg: [u8; 3]) -> Canvas {
        let mut px = Vec::with_capacity(w * h * 3);
        for _ in 0..w * h {
            px.extend_from_slice(&bg);
        }
        Canvas { w, h, px }
    }

    /// Set one pixel (ignored outside).
    pub fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let i = (y as usize * self.w + x as usize) * 3;
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Fill a rectangle.
    pub fn rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: [u8; 3]) {
        for yy in y..y + h {
            for xx in x..x + w {
                self.set(xx, yy, c);
            }
        }
    }

    /// Draw a grey image scaled by `s` at (x, y).
    pub fn grey(&mut self, x: i64, y: i64, img: &[u8], iw: usize, ih: usize, s: usize) {
        for r in 0..ih * s {
            for c in 0..iw * s {
                let v = img[(r / s) * iw + c / s];
                self.set(x + c as i64, y + r as i64, [v, v, v]);
            }
        }
    }

    /// A line (Bresenham).
    pub fn line(&mut self, a: (i64, i64), b: (i64, i64), c: [u8; 3]) {
        let (mut x0, mut y0) = a;
        let (dx, dy) = ((b.0 - a.0).abs(), -(b.1 - a.1).abs());
        let (sx, sy) = (
            if a.0 < b.0 { 1 } else { -1 },
            if a.1 < b.1 { 1 } else { -1 },
        );
        let mut err = dx + dy;
        loop {
            self.set(x0, y0, c);
            if x0 == b.0 && y0 == b.1 {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x0 += sx;
            }
            if e2 <= dx {
                err += dx;
                y0 += sy;
            }
        }
    }

    /// Write as an RGB PNG.
    pub fn save(&self, out: &Path) -> Result<()> {
        write_png(out, self.w, self.h, png::ColorType::Rgb, &self.px)
    }
}

/// Write 8-bit pixels as a PNG.
pub fn write_png(out: &Path, w: usize, h: usize, color: png::ColorType, px: &[u8]) -> Result<()> {
    let f = std::fs::File::create(out).map_err(|e| Error::io(out, e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(f), w as u32, h as u32);
    enc.set_color(color);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc
        .write_header()
        .map_err(|e| Error::io(out, std::io::Error::other(e)))?;
    wr.write_image_data(px)
        .map_err(|e| Error::io(out, std::io::Error::other(e)))?;
    wr.finish()
        .map_err(|e| Error::io(out, std::io::Error::other(e)))?;
    Ok(())
}

/// Read an 8-bit grey or RGB PNG: (width, height, channels, pixels).
pub fn read_png(path: &Path) -> Result<(usize, usize, usize, Vec<u8>)> {
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let dec = png::Decoder::new(std::io::BufReader::new(f));
    let mut rd = dec
        .read_info()
        .map_err(|e| Error::io(path, std::io::Error::other(e)))?;
    let mut buf = vec![0; rd.output_buffer_size()];
    let info = rd
        .next_frame(&mut buf)
        .map_err(|e| Error::io(path, std::io::Error::other(e)))?;
    let ch = match info.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::Rgb => 3,
        other => {
            return Err(Error::config(format!(
                "{}: PNG colour type {other:?} (expected grey or RGB)",
                path.display()
            )));
        }
    };
    buf.truncate(info.width as usize * info.height as usize * ch);
    Ok((info.width as usize, info.height as usize, ch, buf))
}
