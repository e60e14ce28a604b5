//! `gpucur video`: an animated GIF of env 0's episodes under a policy, one frame per agent
//! step (the spawn, then the state after each step; the last state of an episode is not shown,
//! since the env resets within that step). Each frame puts the agent's view — the maze's
//! 160×120 source frame ([`maze::cpu::full_frame`], without the noise distractor) or the
//! platformer's 240×204 screen ([`platformer::render::view_rgb`]) — beside the map: the maze's
//! top-down map (4 px a cell) with this episode's trajectory (red), the agent (blue disc,
//! white heading arrow) and the goal, or a quarter-scale strip of the level with Mario's path.
//! The step within the episode is printed under the view.

use std::ops::ControlFlow;
use std::path::Path;

use super::RunSpec;
use super::draw;
use super::gifenc::GifWriter;
use crate::env::EnvKind;
use crate::env::canvas::Canvas;
use crate::env::maze::map::{AreaKind, MazeMap, WALL, from_fixed};
use crate::env::maze::{self, MazeParams, MazeState};
use crate::env::platformer::{self, PlatState, Prepared};
use crate::eval::{self, Tick};
use crate::{Error, Result};

/// Pixels per maze cell on the video's map.
pub const MAP_CELL_PX: usize = 4;
/// Gap between the parts of a frame, in pixels.
const GAP: usize = 4;
/// Background.
const BG: [u8; 3] = [32, 32, 32];
/// Trajectory colour.
const TRAIL: [u8; 3] = [255, 0, 0];
/// The agent's disc.
const AGENT: [u8; 3] = [0, 64, 255];
/// Labels and the heading arrow.
const INK: [u8; 3] = [255, 255, 255];
/// Maze walls, rooms, corridors, goal.
const MAZE_RGB: [[u8; 3]; 4] = [
    [24, 24, 28],
    [170, 170, 170],
    [120, 120, 120],
    [255, 220, 0],
];

/// What [`record`] wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct VideoStats {
    /// Frames in the GIF.
    pub frames: usize,
    /// Frame width.
    pub width: usize,
    /// Frame height.
    pub height: usize,
    /// Episodes that finished while recording.
    pub episodes: usize,
    /// Bytes of the file.
    pub bytes: u64,
}

/// One frame per state of env 0.
trait Scene {
    /// Frame size.
    fn size(&self) -> (usize, usize);
    /// Colours to keep exact in the palette.
    fn colours(&self) -> Vec<[u8; 3]>;
    /// The episode number in env 0's state bytes.
    fn episode(&self, bytes: &[u8]) -> u32;
    /// The frame of env 0's state.
    fn frame(&mut self, bytes: &[u8]) -> Result<Canvas>;
}

/// The maze's scene: source frame and top-down map.
struct MazeScene {
    map: MazeMap,
    world: std::sync::Arc<Vec<u32>>,
    params: MazeParams,
    base: Canvas,
    trail: Vec<(i64, i64)>,
    episode: u32,
}

impl MazeScene {
    fn new(cfg: &crate::env::EnvConfig) -> Result<MazeScene> {
        let setup = maze::Setup::new(cfg)?;
        let map = (*setup.map).clone();
        let cp = MAP_CELL_PX as i64;
        let mut base = Canvas::new(map.cols * MAP_CELL_PX, map.rows * MAP_CELL_PX, MAZE_RGB[0]);
        for r in 0..map.rows as i32 {
            for c in 0..map.cols as i32 {
                let v = map.cell(c, r);
                if v != WALL {
                    let room = map.areas[v as usize & 0xff].kind == AreaKind::Room;
                    let col = if room { MAZE_RGB[1] } else { MAZE_RGB[2] };
                    base.rect(c as i64 * cp, r as i64 * cp, cp, cp, col);
                }
            }
        }
        let mut scene = MazeScene {
            map,
            world: setup.world,
            params: setup.params,
            base,
            trail: Vec::new(),
            episode: u32::MAX,
        };
        let goal = (from_fixed(scene.map.goal.0), from_fixed(scene.map.goal.1));
        let (gx, gy) = scene.px(goal);
        scene.base.rect(gx - 2, gy - 2, 5, 5, MAZE_RGB[3]);
        Ok(scene)
    }

    /// Pixel of world point (x, y) (map units) on the map.
    fn px(&self, (x, y): (f64, f64)) -> (i64, i64) {
        let s = MAP_CELL_PX as f64 / crate::env::maze::map::CELL as f64;
        (
            ((x - self.map.origin_x as f64) * s).round() as i64,
            ((self.map.origin_y as f64 - y) * s).round() as i64,
        )
    }
}

impl Scene for MazeScene {
    fn size(&self) -> (usize, usize) {
        let src = (maze::tables::SRC_W as usize, maze::tables::SRC_H as usize);
        (
            GAP * 3 + src.0 + self.base.w,
            GAP * 2 + self.base.h.max(src.1 + GAP + 10),
        )
    }

    fn colours(&self) -> Vec<[u8; 3]> {
        [BG, TRAIL, AGENT, INK]
            .into_iter()
            .chain(MAZE_RGB)
            .collect()
    }

    fn episode(&self, bytes: &[u8]) -> u32 {
        maze_state(bytes).episode
    }

    fn frame(&mut self, bytes: &[u8]) -> Result<Canvas> {
        let s = maze_state(bytes);
        if s.episode != self.episode {
            self.episode = s.episode;
            self.trail.clear();
        }
        let p = self.px((from_fixed(s.x), from_fixed(s.y)));
        self.trail.push(p);
        let (w, h) = self.size();
        let mut cv = Canvas::new(w, h, BG);
        let wd = maze::cpu::World::new(&self.world, &self.params);
        let view = maze::cpu::full_frame(wd, s.x, s.y, s.heading);
        let (sw, sh) = (maze::tables::SRC_W as usize, maze::tables::SRC_H as usize);
        cv.grey(GAP as i64, GAP as i64, &view, sw, sh, 1);
        draw::text(
            &mut cv,
            GAP as i64,
            (GAP * 2 + sh) as i64,
            &s.length.to_string(),
            2,
            INK,
        );
        let mx = (GAP * 2 + sw) as i64;
        draw::blit(&mut cv, &self.base, mx, GAP as i64);
        let at = |q: (i64, i64)| (q.0 + mx, q.1 + GAP as i64);
        for seg in self.trail.windows(2) {
            cv.line(at(seg[0]), at(seg[1]), TRAIL);
        }
        let (ax, ay) = at(p);
        draw::disc(&mut cv, ax, ay, 3, AGENT);
        draw::arrow(
            &mut cv,
            ax,
            ay,
            maze::map::bam_to_degrees(s.heading),
            9.0,
            INK,
        );
        Ok(cv)
    }
}

fn maze_state(bytes: &[u8]) -> MazeState {
    bytemuck::pod_read_unaligned(&bytes[..std::mem::size_of::<MazeState>()])
}

fn plat_state(bytes: &[u8]) -> PlatState {
    bytemuck::pod_read_unaligned(&bytes[..std::mem::size_of::<PlatState>()])
}

/// Level-strip scale of the platformer's video (one pixel per this many).
const STRIP_DIV: usize = 4;

/// The platformer's scene: the screen above a strip of the level.
struct PlatScene {
    prepared: Prepared,
    strip: Canvas,
    trail: Vec<(i64, i64)>,
    episode: u32,
}

impl PlatScene {
    fn new(cfg: &crate::env::EnvConfig) -> Result<PlatScene> {
        let prepared = platformer::prepare(cfg, 1)?;
        let (lw, lh, rgb) = platformer::render::level_rgb(&prepared);
        let (lw, lh) = (lw as usize, lh as usize);
        let mut strip = Canvas::new(lw / STRIP_DIV, lh / STRIP_DIV, BG);
        for y in 0..strip.h {
            for x in 0..strip.w {
                // Nearest sampling keeps the level's own colours (exact in the palette).
                let o = ((y * STRIP_DIV + 2) * lw + x * STRIP_DIV + 2) * 3;
                strip.set(x as i64, y as i64, [rgb[o], rgb[o + 1], rgb[o + 2]]);
            }
        }
        Ok(PlatScene {
            prepared,
            strip,
            trail: Vec::new(),
            episode: u32::MAX,
        })
    }
}

impl Scene for PlatScene {
    fn size(&self) -> (usize, usize) {
        let (vw, vh) = (
            platformer::gfx::CROP_W as usize,
            platformer::gfx::CROP_H as usize,
        );
        (
            GAP * 2 + vw.max(self.strip.w),
            GAP * 4 + vh + 10 + self.strip.h,
        )
    }

    fn colours(&self) -> Vec<[u8; 3]> {
        let pal = platformer::gfx::palette_rgb(self.prepared.level.palette);
        [BG, TRAIL, AGENT, INK].into_iter().chain(pal).collect()
    }

    fn episode(&self, bytes: &[u8]) -> u32 {
        plat_state(bytes).episode
    }

    fn frame(&mut self, bytes: &[u8]) -> Result<Canvas> {
        let s = plat_state(bytes);
        if s.episode != self.episode {
            self.episode = s.episode;
            self.trail.clear();
        }
        let d = STRIP_DIV as i64;
        let p = (
            (s.x_px() as i64 + 8) / d,
            (s.y_px().clamp(0, platformer::SCREEN_H - 1) as i64 + 8) / d,
        );
        self.trail.push(p);
        let (w, h) = self.size();
        let mut cv = Canvas::new(w, h, BG);
        let (vw, vh) = (
            platformer::gfx::CROP_W as usize,
            platformer::gfx::CROP_H as usize,
        );
        let rgb = platformer::render::view_rgb(&self.prepared, &s);
        let view = Canvas {
            w: vw,
            h: vh,
            px: rgb,
        };
        draw::blit(&mut cv, &view, GAP as i64, GAP as i64);
        draw::text(
            &mut cv,
            GAP as i64,
            (GAP * 2 + vh) as i64,
            &s.length.to_string(),
            2,
            INK,
        );
        let sy = (GAP * 3 + vh + 10) as i64;
        draw::blit(&mut cv, &self.strip, GAP as i64, sy);
        let at = |q: (i64, i64)| (q.0 + GAP as i64, q.1 + sy);
        for seg in self.trail.windows(2) {
            cv.line(at(seg[0]), at(seg[1]), TRAIL);
        }
        let (ax, ay) = at(p);
        draw::disc(&mut cv, ax, ay, 2, AGENT);
        Ok(cv)
    }
}

/// Run `spec` on one env and write its episodes as a GIF at `out`: at most `max_steps` agent
/// steps (all of `spec.episodes` episodes when `None`), each frame shown `frame_ms`
/// milliseconds (20 to 655 350, in steps of 10).
pub fn record(
    spec: &RunSpec,
    max_steps: Option<usize>,
    frame_ms: u32,
    out: &Path,
) -> Result<VideoStats> {
    if !(20..=655_350).contains(&frame_ms) {
        return Err(Error::config(format!(
            "--frame-ms {frame_ms}: a GIF frame is shown 20 to 655350 ms"
        )));
    }
    if spec.episodes == 0 {
        return Err(Error::config("--episodes must be at least 1"));
    }
    let mut scene: Box<dyn Scene> = match spec.cfg.kind {
        EnvKind::Maze => Box::new(MazeScene::new(spec.cfg)?),
        EnvKind::Platformer => Box::new(PlatScene::new(spec.cfg)?),
    };
    let (w, h) = scene.size();
    let file = std::fs::File::create(out).map_err(|e| Error::io(out, e))?;
    let mut gif = GifWriter::new(
        std::io::BufWriter::new(file),
        w,
        h,
        &scene.colours(),
        (frame_ms / 10) as u16,
    )?;
    let limit = max_steps.map(|m| m as u64);
    let mut watch = |t: Tick<'_>| -> Result<ControlFlow<()>> {
        let bytes = t.env.state_bytes()?;
        if scene.episode(&bytes) as usize >= t.quota[0] {
            return Ok(ControlFlow::Break(()));
        }
        gif.push(&scene.frame(&bytes)?)?;
        Ok(match limit {
            Some(m) if t.step >= m => ControlFlow::Break(()),
            _ => ControlFlow::Continue(()),
        })
    };
    let r = eval::drive(
        spec.policy,
        spec.cfg,
        spec.backend,
        spec.episodes,
        1,
        spec.seed,
        &mut watch,
    )?;
    let frames = gif.frames;
    let mut w_out = gif.finish()?;
    std::io::Write::flush(&mut w_out).map_err(|e| Error::io(out, e))?;
    drop(w_out);
    let bytes = std::fs::metadata(out).map_err(|e| Error::io(out, e))?.len();
    Ok(VideoStats {
        frames,
        width: w,
        height: h,
        episodes: r.episodes.len(),
        bytes,
    })
}
