//! `gpucur render --env maze`: one episode of env 0 under random actions (held for 6 steps
//! each, half of them forward), drawn as a PNG a
//! person can look at: the 160×120 source frame at the start (×2), a grid of 42×42 agent
//! frames (×3, the newest frame of every few steps), and a top-down map (8 px per cell) with
//! the areas coloured (rooms saturated, corridors pale), the spawn (green), the goal (yellow),
//! the trajectory (red) and the final position (blue).

use std::path::Path;

use super::map::{AreaKind, MazeMap, WALL};
use super::{MazeEnv, MazeInfo, cpu};
use crate::Result;
use crate::env::canvas::Canvas;
use crate::env::rng::{rng_below, rng_key};
use crate::env::{EnvConfig, FRAME, OBS_BYTES, VecEnv};
use crate::gpu::Backend;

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
        cpu::full_frame(cpu::World::new(w, &p), s0.x, s0.y, s0.heading)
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
