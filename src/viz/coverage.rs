//! `gpucur coverage`: where a policy goes.
//!
//! Maze: for every area of the map, in how many counted episodes it was visited (the
//! `visited` bitmask of each [`EpisodeSummary`]), and a heat map of the agent's positions —
//! the spawn of every counted episode and its position after each of its steps but the last
//! (the env resets in that step) — in bins of [`HEAT_BIN`] map units. The picture has two
//! panels of the top-down map: areas coloured by the share of episodes that visited them
//! (viridis, bar: 0% to 100%), and the heat map (inferno on a log scale, bar: 1 to the
//! busiest bin's count); both show the walls, the goal (yellow square) and each distinct spawn
//! (white disc, arrow along the heading).
//!
//! Platformer: a histogram of episode distances (largest x reached) in bins of
//! [`DIST_BIN`] pixels, drawn over a half-scale strip of the level, with grey marks at
//! Table 1's 200, 400 and 600 and tick labels every 512 pixels.

use std::ops::ControlFlow;

use super::RunSpec;
use super::draw::{self, Scale};
use crate::env::canvas::Canvas;
use crate::env::maze::map::{MazeMap, PICKUP, WALL, from_fixed};
use crate::env::{EnvKind, EpisodeSummary, maze, platformer};
use crate::eval::{self, EvalReport, Tick};
use crate::{Error, Result};

/// Heat-map bin side in map units (half a cell: about the way one agent step goes).
pub const HEAT_BIN: i32 = 8;
/// Pixels per map cell in the coverage picture.
pub const CELL_PX: usize = 8;
/// Histogram bin width in level pixels (two tiles).
pub const DIST_BIN: u32 = 32;

/// A spawn: world position and heading in degrees (0 = east, anticlockwise).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Spawn {
    /// World x.
    pub x: f64,
    /// World y.
    pub y: f64,
    /// Heading in degrees.
    pub heading_deg: f64,
}

/// What a maze coverage run found.
#[derive(Debug, Clone)]
pub struct MazeCoverage {
    /// The map.
    pub map: MazeMap,
    /// `gpucur eval`'s report of the same episodes (per-room counts included).
    pub report: EvalReport,
    /// For each area of the map, in how many counted episodes it was visited.
    pub area_visits: Vec<u64>,
    /// Heat-map columns (bins of [`HEAT_BIN`] units from the grid's left edge).
    pub heat_cols: usize,
    /// Heat-map rows (from the grid's top edge).
    pub heat_rows: usize,
    /// Positions per bin, row-major.
    pub heat: Vec<u64>,
    /// Distinct spawns of the counted episodes, in the order first seen.
    pub spawns: Vec<Spawn>,
}

/// What a platformer coverage run found.
#[derive(Debug, Clone)]
pub struct PlatCoverage {
    /// `gpucur eval`'s report of the same episodes.
    pub report: EvalReport,
    /// The largest x (pixels) of each counted episode.
    pub distances: Vec<i32>,
    /// Episodes per [`DIST_BIN`]-pixel bin over the level's width.
    pub hist: Vec<u64>,
}

/// A coverage run of either env.
#[derive(Debug, Clone)]
pub enum Coverage {
    /// The maze.
    Maze(Box<MazeCoverage>),
    /// The platformer.
    Platformer(Box<PlatCoverage>),
}

/// The numbers of a coverage run (`gpucur coverage --json`): eval's report plus the per-area
/// counts and heat-map totals (maze) or the distance histogram (platformer).
#[derive(Debug, Clone, serde::Serialize)]
pub struct CoverageSummary {
    /// Eval's report (`rooms`, `room_names`, `room_visits` for the maze).
    #[serde(flatten)]
    pub report: EvalReport,
    /// Maze: every area's name (rooms and corridors), in map order.
    pub area_names: Option<Vec<String>>,
    /// Maze: for each area, in how many counted episodes it was visited.
    pub area_visits: Option<Vec<u64>>,
    /// Maze: positions in the heat map.
    pub positions: Option<u64>,
    /// Maze: the busiest heat-map bin's count.
    pub heat_max: Option<u64>,
    /// Maze: distinct spawns.
    pub spawns: Option<Vec<Spawn>>,
    /// Platformer: histogram bin width in pixels.
    pub distance_bin: Option<u32>,
    /// Platformer: episodes per distance bin.
    pub distance_hist: Option<Vec<u64>>,
}

/// Run `spec` and collect its coverage.
pub fn coverage(spec: &RunSpec) -> Result<Coverage> {
    match spec.cfg.kind {
        EnvKind::Maze => Ok(Coverage::Maze(Box::new(maze_coverage(spec)?))),
        EnvKind::Platformer => Ok(Coverage::Platformer(Box::new(plat_coverage(spec)?))),
    }
}

fn eval_report(spec: &RunSpec, r: &eval::Driven, map: Option<&MazeMap>) -> EvalReport {
    eval::report(
        &r.episodes,
        spec.cfg.kind,
        spec.label.clone(),
        spec.cfg,
        r.agent_steps,
        &r.action_counts,
        &r.action_names,
        map,
    )
}

/// The maze half of [`coverage`].
pub fn maze_coverage(spec: &RunSpec) -> Result<MazeCoverage> {
    let map = MazeMap::load(&spec.cfg.map)?;
    let cell = crate::env::maze::map::CELL as usize;
    let bins = cell / HEAT_BIN as usize;
    let (hc, hr) = (map.cols * bins, map.rows * bins);
    let mut heat = vec![0u64; hc * hr];
    let mut spawns: Vec<Spawn> = Vec::new();
    let mut watch = |t: Tick<'_>| -> Result<ControlFlow<()>> {
        let states = maze::states_from_bytes(&t.env.state_bytes()?)?;
        for (e, s) in states.iter().enumerate() {
            if s.episode as usize >= t.quota[e] {
                continue;
            }
            let (lx, ly) = map.local(s.x, s.y);
            let (bx, by) = (
                (lx >> 16).div_euclid(HEAT_BIN),
                (ly >> 16).div_euclid(HEAT_BIN),
            );
            if bx >= 0 && by >= 0 && (bx as usize) < hc && (by as usize) < hr {
                heat[by as usize * hc + bx as usize] += 1;
            }
            if s.length == 0 {
                let sp = Spawn {
                    x: from_fixed(s.x),
                    y: from_fixed(s.y),
                    heading_deg: crate::env::maze::map::bam_to_degrees(s.heading),
                };
                if !spawns.contains(&sp) {
                    spawns.push(sp);
                }
            }
        }
        Ok(ControlFlow::Continue(()))
    };
    let r = eval::drive(
        spec.policy,
        spec.cfg,
        spec.backend,
        spec.episodes,
        spec.envs,
        spec.seed,
        &mut watch,
    )?;
    let all: Vec<usize> = (0..map.areas.len()).collect();
    Ok(MazeCoverage {
        report: eval_report(spec, &r, Some(&map)),
        area_visits: eval::area_visits(&r.episodes, &all),
        map,
        heat_cols: hc,
        heat_rows: hr,
        heat,
        spawns,
    })
}

/// The platformer half of [`coverage`].
pub fn plat_coverage(spec: &RunSpec) -> Result<PlatCoverage> {
    let prepared = platformer::prepare(spec.cfg, 1)?;
    let width = prepared.level.width as u32 * 16;
    let r = eval::drive(
        spec.policy,
        spec.cfg,
        spec.backend,
        spec.episodes,
        spec.envs,
        spec.seed,
        &mut |_| Ok(ControlFlow::Continue(())),
    )?;
    let distances: Vec<i32> = r
        .episodes
        .iter()
        .map(|e: &EpisodeSummary| e.metric)
        .collect();
    let mut hist = vec![0u64; width.div_ceil(DIST_BIN) as usize];
    let last = hist.len() - 1;
    for &d in &distances {
        let b = (d.max(0) as u32 / DIST_BIN) as usize;
        hist[b.min(last)] += 1;
    }
    Ok(PlatCoverage {
        report: eval_report(spec, &r, None),
        distances,
        hist,
    })
}

impl Coverage {
    /// The numbers (see [`CoverageSummary`]).
    pub fn summary(&self) -> CoverageSummary {
        match self {
            Coverage::Maze(m) => CoverageSummary {
                report: m.report.clone(),
                area_names: Some(m.map.areas.iter().map(|a| a.name.clone()).collect()),
                area_visits: Some(m.area_visits.clone()),
                positions: Some(m.heat.iter().sum()),
                heat_max: Some(m.heat.iter().copied().max().unwrap_or(0)),
                spawns: Some(m.spawns.clone()),
                distance_bin: None,
                distance_hist: None,
            },
            Coverage::Platformer(p) => CoverageSummary {
                report: p.report.clone(),
                area_names: None,
                area_visits: None,
                positions: None,
                heat_max: None,
                spawns: None,
                distance_bin: Some(DIST_BIN),
                distance_hist: Some(p.hist.clone()),
            },
        }
    }

    /// The picture (see the module doc); the platformer's needs its level (`cfg`).
    pub fn draw(&self, cfg: &crate::env::EnvConfig) -> Result<Canvas> {
        match self {
            Coverage::Maze(m) => Ok(draw_maze(m)),
            Coverage::Platformer(p) => draw_platformer(p, cfg),
        }
    }
}

/// Margin around the pictures, in pixels.
const MARGIN: i64 = 10;
/// Wall colour.
const WALL_RGB: [u8; 3] = [24, 24, 28];
/// Label colour.
const INK: [u8; 3] = [235, 235, 235];

/// Pixel of world point (x, y) (map units) on a map drawn at [`CELL_PX`] per cell.
fn map_px(map: &MazeMap, x: f64, y: f64) -> (i64, i64) {
    let s = CELL_PX as f64 / crate::env::maze::map::CELL as f64;
    (
        ((x - map.origin_x as f64) * s).round() as i64,
        ((map.origin_y as f64 - y) * s).round() as i64,
    )
}

/// The grid at [`CELL_PX`] per cell: walls, floor cells in `colour(area)`, and a wall-coloured
/// line where two areas meet.
fn floor_panel(map: &MazeMap, colour: &dyn Fn(usize) -> [u8; 3]) -> Canvas {
    let cp = CELL_PX as i64;
    let mut cv = Canvas::new(map.cols * CELL_PX, map.rows * CELL_PX, WALL_RGB);
    for r in 0..map.rows as i32 {
        for c in 0..map.cols as i32 {
            let v = map.cell(c, r);
            if v == WALL {
                continue;
            }
            let (x, y) = (c as i64 * cp, r as i64 * cp);
            cv.rect(x, y, cp, cp, colour(v as usize & 0xff));
            // Borders with another area to the right and below.
            let right = map.cell(c + 1, r);
            if right != WALL && right != v {
                cv.rect(x + cp - 1, y, 1, cp, WALL_RGB);
            }
            let below = map.cell(c, r + 1);
            if below != WALL && below != v {
                cv.rect(x, y + cp - 1, cp, 1, WALL_RGB);
            }
        }
    }
    cv
}

/// The goal (yellow square of the pickup range) and every spawn (white disc, black arrow
/// along its heading, over a white one for contrast).
fn draw_marks(cv: &mut Canvas, map: &MazeMap, spawns: &[Spawn]) {
    let (gx, gy) = map_px(map, from_fixed(map.goal.0), from_fixed(map.goal.1));
    let pick = (PICKUP as usize * CELL_PX / 16) as i64;
    for d in -pick..=pick {
        for (x, y) in [
            (gx + d, gy - pick),
            (gx + d, gy + pick),
            (gx - pick, gy + d),
            (gx + pick, gy + d),
        ] {
            cv.rect(x, y, 2, 2, [255, 220, 0]);
        }
    }
    cv.rect(gx - 3, gy - 3, 7, 7, [255, 220, 0]);
    for s in spawns {
        let (x, y) = map_px(map, s.x, s.y);
        draw::arrow(cv, x, y, s.heading_deg, 13.0, [255, 255, 255]);
        draw::disc(cv, x, y, 4, [255, 255, 255]);
        draw::disc(cv, x, y, 2, [20, 160, 60]);
    }
}

/// The heat-map panel: a pale floor plan with every non-empty bin coloured by
/// log(1 + count) / log(1 + max) on the inferno scale (its dark end left out).
fn heat_panel(m: &MazeCoverage) -> Canvas {
    let mut cv = floor_panel(&m.map, &|_| [214, 214, 214]);
    let max = m.heat.iter().copied().max().unwrap_or(0);
    let bp = (CELL_PX * HEAT_BIN as usize / crate::env::maze::map::CELL as usize) as i64;
    for r in 0..m.heat_rows {
        for c in 0..m.heat_cols {
            let n = m.heat[r * m.heat_cols + c];
            if n > 0 {
                let t = heat_t(n, max);
                cv.rect(c as i64 * bp, r as i64 * bp, bp, bp, Scale::Inferno.at(t));
            }
        }
    }
    cv
}

/// Where count `n` of a log-scale heat map with busiest bin `max` sits on the colour bar.
pub fn heat_t(n: u64, max: u64) -> f64 {
    if max <= 1 {
        return 1.0;
    }
    0.2 + 0.8 * ((n as f64).ln() / (max as f64).ln())
}

/// A panel at (x, y) with its colour bar to the right and `labels` (top, middle, bottom).
fn panel_with_bar(cv: &mut Canvas, panel: &Canvas, x: i64, scale: Scale, labels: [&str; 3]) {
    draw::blit(cv, panel, x, MARGIN);
    let (bx, h) = (x + panel.w as i64 + 8, panel.h as i64);
    draw::colour_bar(cv, bx, MARGIN, 12, h, scale);
    let lx = bx + 12 + 5;
    draw::text(cv, lx, MARGIN, labels[0], 2, INK);
    draw::text(cv, lx, MARGIN + h / 2 - 5, labels[1], 2, INK);
    draw::text(cv, lx, MARGIN + h - 10, labels[2], 2, INK);
}

/// The maze picture (see the module doc).
pub fn draw_maze(m: &MazeCoverage) -> Canvas {
    let eps = m.report.episodes.max(1) as f64;
    let mut share = floor_panel(&m.map, &|a| {
        Scale::Viridis.at(m.area_visits.get(a).copied().unwrap_or(0) as f64 / eps)
    });
    draw_marks(&mut share, &m.map, &m.spawns);
    let mut heat = heat_panel(m);
    draw_marks(&mut heat, &m.map, &m.spawns);
    let block = share.w as i64 + 8 + 12 + 5 + draw::text_width("100%", 2) + 16;
    let w = (MARGIN * 2 + block * 2) as usize;
    let h = (MARGIN * 2) as usize + share.h;
    let mut cv = Canvas::new(w, h, [40, 40, 44]);
    panel_with_bar(
        &mut cv,
        &share,
        MARGIN,
        Scale::Viridis,
        ["100%", "50%", "0%"],
    );
    let max = m.heat.iter().copied().max().unwrap_or(0);
    let mid = (max as f64).sqrt().round() as u64;
    let (top, middle) = (draw::short_number(max), draw::short_number(mid.max(1)));
    panel_with_bar(
        &mut cv,
        &heat,
        MARGIN + block,
        Scale::Inferno,
        [&top, &middle, "1"],
    );
    cv
}

/// Height of the platformer histogram, in pixels.
const HIST_H: i64 = 110;

/// The platformer picture (see the module doc).
pub fn draw_platformer(p: &PlatCoverage, cfg: &crate::env::EnvConfig) -> Result<Canvas> {
    let prepared = platformer::prepare(cfg, 1)?;
    let (lw, lh, lrgb) = platformer::render::level_rgb(&prepared);
    if p.hist.len() != lw.div_ceil(DIST_BIN) as usize {
        return Err(Error::config("the coverage run was of another level"));
    }
    let (sw, sh) = ((lw / 2) as i64, (lh / 2) as i64);
    let strip_y = MARGIN + HIST_H + 4;
    let w = (sw + 2 * MARGIN) as usize;
    let h = (strip_y + sh + 6 + 10 + MARGIN) as usize;
    let mut cv = Canvas::new(w, h, [40, 40, 44]);
    for y in 0..sh {
        for x in 0..sw {
            let mut acc = [0u32; 3];
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let o = (((2 * y + dy) as u32 * lw + (2 * x + dx) as u32) * 3) as usize;
                for (ch, a) in acc.iter_mut().enumerate() {
                    *a += lrgb[o + ch] as u32;
                }
            }
            cv.set(MARGIN + x, strip_y + y, acc.map(|v| (v / 4) as u8));
        }
    }
    let base = MARGIN + HIST_H;
    for d in [200, 400, 600] {
        cv.rect(MARGIN + d / 2, MARGIN, 1, HIST_H, [110, 110, 110]);
    }
    let max = p.hist.iter().copied().max().unwrap_or(0).max(1);
    let bw = (DIST_BIN / 2) as i64;
    for (b, &n) in p.hist.iter().enumerate() {
        let bh = (n as f64 / max as f64 * HIST_H as f64).round() as i64;
        cv.rect(
            MARGIN + b as i64 * bw,
            base - bh,
            bw - 1,
            bh,
            [255, 150, 30],
        );
    }
    cv.rect(MARGIN, base, sw, 1, INK);
    draw::text(&mut cv, MARGIN + 2, MARGIN, &max.to_string(), 2, INK);
    for x in (0..lw as i64).step_by(512) {
        cv.rect(MARGIN + x / 2, strip_y + sh, 1, 4, INK);
        draw::text(
            &mut cv,
            MARGIN + x / 2 + 2,
            strip_y + sh + 6,
            &x.to_string(),
            2,
            INK,
        );
    }
    Ok(cv)
}
