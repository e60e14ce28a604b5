//! Pictures of the platformer for people: the full-resolution view the observation is
//! downscaled from, a strip of the whole level, and `gpucur render` (agent-view frames plus the
//! level strip with Mario's path).

use std::path::Path;

use super::cpu::{Kernels, Sprites};
use super::gfx::{self, CROP_H, CROP_W};
use super::level::tile;
use super::*;
use crate::env::canvas::Canvas;
use crate::env::{EnvConfig, OBS_BYTES, rng};
use crate::gpu::Backend;

/// Grey of every pixel of the cropped 240×204 view of state `s` (what the 42×42 frame is
/// downscaled from), row-major, drawn with the renderer's own `pixel` function.
pub fn view_grey(k: &Kernels<'_>, s: &PlatState) -> Vec<u8> {
    let mut sp = Sprites::default();
    k.collect_sprites(s, &mut sp);
    let mut out = Vec::with_capacity((CROP_W * CROP_H) as usize);
    for y in 0..CROP_H as i32 {
        let wy = CROP_Y + y;
        for x in 0..CROP_W as i32 {
            out.push(k.pixel(&sp, s.cam_x + CROP_X + x, wy) as u8);
        }
    }
    out
}

/// Palette index of world pixel (x, y) of level `p` with `sprites` (x, y, id, mirrored) over
/// the map, for colour pictures.
fn index_at(p: &Prepared, tiles: &[[u8; 256]], sprites: &[[i32; 4]], x: i32, y: i32) -> u8 {
    let t = p.level.tile(x >> 4, y >> 4) as usize;
    let mut c = tiles[t][((y & 15) * 16 + (x & 15)) as usize];
    for s in sprites {
        let (dx, dy) = (x - s[0], y - s[1]);
        if (0..16).contains(&dx) && (0..16).contains(&dy) {
            let fx = if s[3] != 0 { 15 - dx } else { dx };
            let sc = gfx::sprite_pixels(s[2] as u32)[(dy * 16 + fx) as usize];
            if sc != 0 {
                c = sc;
            }
        }
    }
    c
}

/// RGB of the cropped 240×204 view of state `s` (for people; the agent sees [`view_grey`]).
pub fn view_rgb(p: &Prepared, s: &PlatState) -> Vec<u8> {
    let k = p.kernels();
    let mut sp = Sprites::default();
    k.collect_sprites(s, &mut sp);
    let tiles: Vec<[u8; 256]> = (0..tile::COUNT)
        .map(|i| gfx::tile_pixels(i as u8))
        .collect();
    let pal = gfx::palette_rgb(p.level.palette);
    let mut out = Vec::with_capacity((CROP_W * CROP_H * 3) as usize);
    for y in 0..CROP_H as i32 {
        for x in 0..CROP_W as i32 {
            let c = index_at(p, &tiles, sp.list(), s.cam_x + CROP_X + x, CROP_Y + y);
            out.extend_from_slice(&pal[c as usize]);
        }
    }
    out
}

/// OpenCV-style bilinear resize of a grey `w × h` image to 42×42 with the taps of
/// [`gfx::taps`], computing every source pixel (the reference the renderer's tap-only path is
/// tested against).
pub fn resize_42(img: &[u8], w: u32, h: u32) -> Vec<u8> {
    let tx = gfx::taps(w, FRAME);
    let ty = gfx::taps(h, FRAME);
    let mut out = vec![0u8; (FRAME * FRAME) as usize];
    for (oy, t) in ty.iter().enumerate() {
        let (sy, wy1) = ((t & 0xffff) as usize, t >> 16);
        for (ox, u) in tx.iter().enumerate() {
            let (sx, wx1) = ((u & 0xffff) as usize, u >> 16);
            let px = |x: usize, y: usize| img[y * w as usize + x] as u32;
            let top = px(sx, sy) * (COEF_ONE - wx1) + px(sx + 1, sy) * wx1;
            let bottom = px(sx, sy + 1) * (COEF_ONE - wx1) + px(sx + 1, sy + 1) * wx1;
            out[oy * FRAME as usize + ox] =
                ((top * (COEF_ONE - wy1) + bottom * wy1 + (1 << 21)) >> 22) as u8;
        }
    }
    out
}

/// RGB of the whole level (`width × 16` by 240 pixels) with the enemies at their start tiles.
pub fn level_rgb(p: &Prepared) -> (u32, u32, Vec<u8>) {
    let pal = gfx::palette_rgb(p.level.palette);
    let w = p.level.width as u32 * 16;
    let h = SCREEN_H as u32;
    // Sprites: every enemy at its start tile, and Mario at his.
    let mut all: Vec<[i32; 4]> = p
        .level
        .spawns
        .iter()
        .map(|s| {
            let id = if s.kind == KIND_KOOPA {
                SPR_KOOPA1
            } else {
                SPR_GOOMBA
            };
            [s.tx as i32 * 16, s.ty as i32 * 16, id as i32, 0]
        })
        .collect();
    all.push([
        p.params.start_x >> SUB_BITS,
        p.params.start_y >> SUB_BITS,
        SPR_MARIO_STAND as i32,
        0,
    ]);
    let tiles: Vec<[u8; 256]> = (0..tile::COUNT)
        .map(|i| gfx::tile_pixels(i as u8))
        .collect();
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    for y in 0..h as i32 {
        for x in 0..w as i32 {
            let c = index_at(p, &tiles, &all, x, y);
            let o = ((y as u32 * w + x as u32) * 3) as usize;
            rgb[o..o + 3].copy_from_slice(&pal[c as usize]);
        }
    }
    (w, h, rgb)
}

/// The action of the picture's policy at `step`: random, biased toward the right and kept for
/// a few steps at a time, so that the picture shows more of the level than uniform noise does.
pub fn picture_action(seed: u32, step: u32, prev: u32) -> u32 {
    let key = rng::rng_key(seed ^ 0x5eed_f00d, 0, 0, step);
    if step > 0 && rng::rng_below(key, 0, 100) < 60 {
        return prev;
    }
    if rng::rng_below(key, 1, 100) < 65 {
        7 + rng::rng_below(key, 2, 4) // Right, Right+A, Right+B, Right+A+B
    } else {
        rng::rng_below(key, 3, NUM_ACTIONS)
    }
}

const EPISODE_COLOURS: [[u8; 3]; 6] = [
    [255, 40, 40],
    [255, 220, 0],
    [40, 220, 255],
    [255, 80, 255],
    [60, 255, 60],
    [255, 140, 0],
];

/// `gpucur render --env platformer`: run env 0 of a one-env batch for `steps` agent steps of
/// [`picture_action`] from `seed` and write a PNG: a grid of agent-view frames (every frame
/// up to 48, else evenly spaced ones, each 2×) above a half-scale strip of the whole level
/// with Mario's path per episode (a cross where an episode ended).
pub fn render_episode(
    cfg: &EnvConfig,
    backend: &Backend,
    seed: u32,
    steps: usize,
    out: &Path,
) -> Result<()> {
    if steps == 0 {
        return Err(Error::config("render needs at least 1 step"));
    }
    let prepared = prepare(cfg, 1)?;
    let mut env = make(cfg, backend, 1)?;
    env.reset(seed)?;
    let state_of = |bytes: &[u8]| -> PlatState {
        bytemuck::pod_read_unaligned(&bytes[..std::mem::size_of::<PlatState>()])
    };
    let mut frames: Vec<Vec<u8>> = Vec::new();
    let mut paths: Vec<Vec<(i32, i32)>> = vec![Vec::new()];
    let mut ends: Vec<(i32, i32)> = Vec::new();
    let s0 = state_of(&env.state_bytes()?);
    paths[0].push((s0.x_px() + 8, s0.y_px() + 8));
    let mut action = 0;
    for step in 0..steps {
        action = picture_action(seed, step as u32, action);
        env.step(&[action])?;
        let view = env.step_view()?;
        let done = view.terminated[0] | view.truncated[0] != 0;
        let obs = env.observations()?;
        frames.push(obs[OBS_BYTES - (FRAME * FRAME) as usize..].to_vec());
        let s = state_of(&env.state_bytes()?);
        if done {
            let last = *paths.last().and_then(|p| p.last()).unwrap_or(&(0, 0));
            ends.push(last);
            paths.push(Vec::new());
        }
        paths
            .last_mut()
            .expect("one path")
            .push((s.x_px() + 8, s.y_px() + 8));
    }

    // Agent-view grid.
    let picks: Vec<usize> = if frames.len() <= 48 {
        (0..frames.len()).collect()
    } else {
        (0..48).map(|i| i * (frames.len() - 1) / 47).collect()
    };
    let cols = 12u32;
    let cell = 2 * FRAME + 4;
    let rows = (picks.len() as u32).div_ceil(cols);
    let (lw, lh, lrgb) = level_rgb(&prepared);
    let (sw, sh) = (lw / 2, lh / 2);
    let width = (cols * cell).max(sw) + 8;
    let height = rows * cell + sh + 16;
    let mut c = Canvas::new(width as usize, height as usize, [40, 40, 40]);
    for (i, &f) in picks.iter().enumerate() {
        let (cx, cy) = (4 + (i as u32 % cols) * cell, 4 + (i as u32 / cols) * cell);
        for y in 0..2 * FRAME {
            for x in 0..2 * FRAME {
                let g = frames[f][((y / 2) * FRAME + x / 2) as usize];
                c.set((cx + x) as i64, (cy + y) as i64, [g, g, g]);
            }
        }
    }
    // Level strip at half scale (2×2 averages), then the paths.
    let oy = rows * cell + 8;
    for y in 0..sh {
        for x in 0..sw {
            let mut acc = [0u32; 3];
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let o = (((2 * y + dy) * lw + 2 * x + dx) * 3) as usize;
                for ch in 0..3 {
                    acc[ch] += lrgb[o + ch] as u32;
                }
            }
            c.set((4 + x) as i64, (oy + y) as i64, acc.map(|v| (v / 4) as u8));
        }
    }
    let to_strip = |(x, y): (i32, i32)| {
        (
            (4 + x / 2) as i64,
            (oy as i32 + y.clamp(0, SCREEN_H - 1) / 2) as i64,
        )
    };
    for (i, path) in paths.iter().enumerate() {
        let col = EPISODE_COLOURS[i % EPISODE_COLOURS.len()];
        for w in path.windows(2) {
            c.line(to_strip(w[0]), to_strip(w[1]), col);
        }
    }
    for (i, &e) in ends.iter().enumerate() {
        let (x, y) = to_strip(e);
        let col = EPISODE_COLOURS[i % EPISODE_COLOURS.len()];
        for d in -3..=3 {
            c.set(x + d, y + d, col);
            c.set(x + d, y - d, col);
        }
    }
    c.save(out)?;
    Ok(())
}
