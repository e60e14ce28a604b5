//! `gpucur render --env maze`: one episode of env 0 under random actions (held for 6 steps
//! each, half of them forward), drawn as a PNG a
//! person can look at: the 160×120 source frame at the start (×2), a grid of 42×42 agent
//! frames (×3, the newest frame of every few steps), and a top-down map (8 px per cell) with
//! the areas coloured (rooms saturated, corridors pale), the spawn (green), the goal (yellow),
//! the trajectory (red) and the final position (blue).

use std::path::Path;

use super::map::{AreaKind, MazeMap, WALL};
use super::{MazeEnv, MazeInfo, cpu};
use crate::env::rng::{rng_below, rng_key};
use crate::env::{EnvConfig, FRAME, OBS_BYTES, VecEnv};
use crate::gpu::Backend;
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

/// Colour of area `i` on the top-down map.
pub fn area_colour(map: &MazeMap, i: usize) -> [u8; 3] {
    let hue = (i as f64 * 0.61803398875).fract() * 6.0;
    let (sat, val) = match map.areas[i].kind {
        AreaKind::Room => (0.55, 0.95),
        AreaKind::Corridor => (0.15, 0.85),
    };
    let c = val * sat;
    let x = c * (1.0 - ((hue % 2.0) - 1.0).abs());
    let (r, g, b) = match hue as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = val - c;
    [
        ((r + m) * 255.0) as u8,
        ((g + m) * 255.0) as u8,
        ((b + m) * 255.0) as u8,
    ]
}

/// Pixels per map unit on the top-down map.
const MAP_SCALE: f64 = 0.75;

/// The top-down map of `map` with `trail` (world units) drawn on it.
pub fn top_down(map: &MazeMap, trail: &[(f64, f64)]) -> Canvas {
    let cell = (16.0 * MAP_SCALE).round() as usize;
    let mut cv = Canvas::new(map.cols * cell, map.rows * cell, [30, 30, 34]);
    for r in 0..map.rows {
        for c in 0..map.cols {
            let v = map.cells[r * map.cols + c];
            if v != WALL {
                let col = area_colour(map, v as usize);
                cv.rect(
                    (c * cell) as i64,
                    (r * cell) as i64,
                    cell as i64,
                    cell as i64,
                    col,
                );
            }
        }
    }
    let to_px = |x: f64, y: f64| {
        (
            ((x - map.origin_x as f64) * MAP_SCALE).round() as i64,
            ((map.origin_y as f64 - y) * MAP_SCALE).round() as i64,
        )
    };
    let (gx, gy) = to_px(
        super::map::from_fixed(map.goal.0),
        super::map::from_fixed(map.goal.1),
    );
    let pick = (super::map::PICKUP as f64 * MAP_SCALE) as i64;
    for d in -pick..=pick {
        for (x, y) in [
            (gx + d, gy - pick),
            (gx + d, gy + pick),
            (gx - pick, gy + d),
            (gx + pick, gy + d),
        ] {
            cv.set(x, y, [200, 170, 0]);
        }
    }
    cv.rect(gx - 3, gy - 3, 7, 7, [255, 220, 0]);
    for w in trail.windows(2) {
        cv.line(to_px(w[0].0, w[0].1), to_px(w[1].0, w[1].1), [220, 30, 30]);
    }
    if let (Some(a), Some(b)) = (trail.first(), trail.last()) {
        let (ax, ay) = to_px(a.0, a.1);
        cv.rect(ax - 3, ay - 3, 7, 7, [0, 200, 0]);
        let (bx, by) = to_px(b.0, b.1);
        cv.rect(bx - 2, by - 2, 5, 5, [40, 80, 255]);
    }
    cv
}

/// See the module doc.
pub fn render_episode(
    cfg: &EnvConfig,
    backend: &Backend,
    seed: u32,
    steps: usize,
    out: &Path,
) -> Result<()> {
    let mut env = MazeEnv::new(cfg, backend, 1)?;
    env.reset(seed)?;
    let first: MazeInfo = env.infos()?[0].clone();
    let s0 = env.states()?[0];
    let debug = {
        let p = *env.params();
        let w = env.world();
        cpu::full_frame(
            cpu::World {
                w,
                b: bytemuck::cast_slice(w),
                p: &p,
            },
            s0.x,
            s0.y,
            s0.heading,
        )
    };
    const FB: usize = FRAME * FRAME;
    let mut frames: Vec<Vec<u8>> = vec![env.observations()?[3 * FB..OBS_BYTES].to_vec()];
    let mut trail = vec![(first.x, first.y)];
    let max_frames = 48usize;
    let every = steps.div_ceil(max_frames - 1).max(1);
    for t in 0..steps {
        // Random actions held for 6 steps each, half of them forward, so the walk goes places.
        let r = rng_below(rng_key(seed ^ 0x5eed_a11, 0, (t / 6) as u32, 0), 0, 6);
        let a = if r < 3 { cpu::FORWARD } else { r - 2 };
        env.step(&[a])?;
        let info = env.infos()?[0].clone();
        let done = {
            let sv = env.step_view()?;
            sv.terminated[0] != 0 || sv.truncated[0] != 0
        };
        if done {
            // Draw the trajectory of the first episode only.
            break;
        }
        trail.push((info.x, info.y));
        if (t + 1) % every == 0 {
            frames.push(env.observations()?[3 * FB..OBS_BYTES].to_vec());
        }
    }
    let map = env.map().clone();
    let td = top_down(&map, &trail);
    let (fs, gap, per_row) = (3usize, 4usize, 8usize);
    let cellw = FRAME * fs + gap;
    let rows = frames.len().div_ceil(per_row);
    let right_w = per_row * cellw;
    let right_h = 120 * 2 + gap * 2 + rows * cellw;
    let w = td.w + gap * 3 + right_w;
    let h = td.h.max(right_h) + gap * 2;
    let mut cv = Canvas::new(w, h, [16, 16, 16]);
    for y in 0..td.h {
        for x in 0..td.w {
            let i = (y * td.w + x) * 3;
            cv.set(
                (gap + x) as i64,
                (gap + y) as i64,
                [td.px[i], td.px[i + 1], td.px[i + 2]],
            );
        }
    }
    let rx = (td.w + gap * 2) as i64;
    cv.grey(rx, gap as i64, &debug, 160, 120, 2);
    for (k, f) in frames.iter().enumerate() {
        let (c, r) = (k % per_row, k / per_row);
        cv.grey(
            rx + (c * cellw) as i64,
            (gap * 2 + 240 + r * cellw) as i64,
            f,
            FRAME,
            FRAME,
            fs,
        );
    }
    cv.save(out)?;
    Ok(())
}
