//! CPU twin of `shaders/maze/common.wgsl`, `step.wgsl` and `render.wgsl`, line for line: the
//! same function names, the same integer operations in the same order, so every state field
//! and every observation byte agrees with the WGSL path. Envs run on `std::thread::scope`
//! threads (each env is independent; summaries are sorted by the host).

#[cfg(target_arch = "x86_64")]
#[path = "vbmi.rs"]
mod vbmi;

use super::map::WALL;
use super::tables::*;
use super::{MazeParams, MazeState, MazeView};
use crate::env::rng::{rng_below, rng_key, rng_u32};
use crate::env::{EpisodeSummary, FLAG_SUCCESS, FLAG_TERMINATED, FLAG_TRUNCATED, FRAME, OBS_BYTES};

/// Actions.
pub const NOOP: u32 = 0;
/// Thrust along the heading.
pub const FORWARD: u32 = 1;
/// Turn clockwise (heading decreases).
pub const TURN_RIGHT: u32 = 2;
/// Turn anticlockwise (heading increases).
pub const TURN_LEFT: u32 = 3;

/// Doom's SLOWTURNTICS: a turn held for fewer tics than this turns at the slow rate.
pub const SLOW_TURN_TICS: u32 = 6;
/// Slow turn per tic (Doom angleturn[2] = 320, << 16): 1.758°.
pub const TURN_SLOW: u32 = 320 << 16;
/// Normal turn per tic (angleturn[0] = 640, << 16): 3.516°.
pub const TURN_FAST: u32 = 640 << 16;
/// Doom's STOPSPEED (1/16 unit per tic): below it, with no thrust, momentum stops.
pub const STOP_SPEED: i32 = 0x1000;
/// Momentum clamp per axis, 15 units per tic: below the 16-unit cell, so no wall is skipped.
pub const MAX_MOVE: i32 = 15 << 16;
/// Player radius, 16.16.
pub const RADIUS16: i32 = 16 << 16;
/// Goal pickup half-side, 16.16 (Chebyshev distance < 36).
pub const PICKUP16: i32 = 36 << 16;
/// Upper bound on a ray's cell steps (a 128×128 grid needs at most 258).
pub const MAX_RAY_STEPS: u32 = 260;

/// The world buffer as the twin reads it (words, and the same memory as bytes).
#[derive(Clone, Copy)]
pub struct World<'a> {
    /// Words.
    pub w: &'a [u32],
    /// The same words as little-endian bytes (textures and the sprite are read bytewise).
    pub b: &'a [u8],
    /// Params.
    pub p: &'a MazeParams,
}

impl<'a> World<'a> {
    /// The world words `w` (both views of them) with params `p`.
    pub fn new(w: &'a [u32], p: &'a MazeParams) -> World<'a> {
        World {
            w,
            b: bytemuck::cast_slice(w),
            p,
        }
    }
}

// ---- common.wgsl ------------------------------------------------------------------------

#[inline(always)]
fn sin14(wd: World, fa: u32) -> i32 {
    wd.w[OFF_SIN + fa as usize] as i32
}

#[inline(always)]
fn cos14(wd: World, fa: u32) -> i32 {
    wd.w[OFF_SIN + fa as usize + FINE / 4] as i32
}

/// The cell at (col, row), WALL outside the grid.
#[inline(always)]
pub fn cell_at(wd: World, col: i32, row: i32) -> u32 {
    if col < -1 || row < -1 || col > wd.p.cols as i32 || row > wd.p.rows as i32 {
        return WALL;
    }
    wd.w[(wd.p.off_cells + (row + 1) as u32 * (wd.p.cols + 2) + (col + 1) as u32) as usize]
}

/// Spawn episode `k` of env `e`: spot and heading from `rng_key(seed, e, k, 0)`.
pub fn spawn(wd: World, e: u32, k: u32) -> MazeState {
    let p = wd.p;
    let key = rng_key(p.seed, e, k, 0);
    let spot = rng_below(key, 0, p.num_spots);
    let base = (p.off_spots + spot * SPOT_WORDS as u32) as usize;
    let mut heading = wd.w[base + 2];
    if p.has_heading != 0 {
        heading = p.heading_lo.wrapping_add(rng_below(key, 1, p.heading_n)) << 16;
    }
    let x = wd.w[base] as i32;
    let y = wd.w[base + 1] as i32;
    let lx = x - p.origin_x;
    let ly = p.origin_y - y;
    let area = cell_at(wd, lx >> 20, ly >> 20) & 0xFF;
    MazeState {
        x,
        y,
        mom_x: 0,
        mom_y: 0,
        heading,
        turn_held: 0,
        tic: 0,
        episode: k,
        length: 0,
        ret: 0.0,
        area,
        visited: 1u32 << area,
        success: 0,
        spot,
        _pad0: 0,
        _pad1: 0,
    }
}

// ---- step.wgsl --------------------------------------------------------------------------

/// Whether column `col` holds a wall in any row the box at local `ly` covers.
#[inline(always)]
fn column_blocked(wd: World, col: i32, ly: i32) -> bool {
    let r0 = (ly - RADIUS16) >> 20;
    let r1 = (ly + RADIUS16 - 1) >> 20;
    let mut r = r0;
    while r <= r1 {
        if cell_at(wd, col, r) == WALL {
            return true;
        }
        r += 1;
    }
    false
}

/// Whether row `row` holds a wall in any column the box at local `lx` covers.
#[inline(always)]
fn row_blocked(wd: World, row: i32, lx: i32) -> bool {
    let c0 = (lx - RADIUS16) >> 20;
    let c1 = (lx + RADIUS16 - 1) >> 20;
    let mut c = c0;
    while c <= c1 {
        if cell_at(wd, c, row) == WALL {
            return true;
        }
        c += 1;
    }
    false
}

/// One tic of Doom's player movement in local coordinates (x right, y down): turn
/// (G_BuildTiccmd's turnheld), thrust (P_Thrust), move x then y with walls clamping the box to
/// the blocking cell's edge and stopping that axis (the slide), friction (P_XYMovement).
pub fn tic_physics(wd: World, s: &mut MazeState, a: u32) {
    if a == TURN_RIGHT || a == TURN_LEFT {
        s.turn_held += 1;
    } else {
        s.turn_held = 0;
    }
    let mut turn = TURN_FAST;
    if s.turn_held < SLOW_TURN_TICS {
        turn = TURN_SLOW;
    }
    if a == TURN_RIGHT {
        s.heading = s.heading.wrapping_sub(turn);
    }
    if a == TURN_LEFT {
        s.heading = s.heading.wrapping_add(turn);
    }
    if a == FORWARD {
        let fa = (s.heading >> 19) as usize;
        s.mom_x += wd.w[OFF_THRUST + 2 * fa] as i32;
        s.mom_y += wd.w[OFF_THRUST + 2 * fa + 1] as i32;
    }
    s.mom_x = s.mom_x.clamp(-MAX_MOVE, MAX_MOVE);
    s.mom_y = s.mom_y.clamp(-MAX_MOVE, MAX_MOVE);

    let mut lx = s.x - wd.p.origin_x;
    let mut ly = wd.p.origin_y - s.y;
    // x
    let nx = lx + s.mom_x;
    if s.mom_x > 0 {
        let c = (nx + RADIUS16 - 1) >> 20;
        if c != (lx + RADIUS16 - 1) >> 20 && column_blocked(wd, c, ly) {
            lx = (c << 20) - RADIUS16;
            s.mom_x = 0;
        } else {
            lx = nx;
        }
    } else if s.mom_x < 0 {
        let c = (nx - RADIUS16) >> 20;
        if c != (lx - RADIUS16) >> 20 && column_blocked(wd, c, ly) {
            lx = ((c + 1) << 20) + RADIUS16;
            s.mom_x = 0;
        } else {
            lx = nx;
        }
    }
    // y (world y up = local y down)
    let ny = ly - s.mom_y;
    if s.mom_y < 0 {
        let r = (ny + RADIUS16 - 1) >> 20;
        if r != (ly + RADIUS16 - 1) >> 20 && row_blocked(wd, r, lx) {
            ly = (r << 20) - RADIUS16;
            s.mom_y = 0;
        } else {
            ly = ny;
        }
    } else if s.mom_y > 0 {
        let r = (ny - RADIUS16) >> 20;
        if r != (ly - RADIUS16) >> 20 && row_blocked(wd, r, lx) {
            ly = ((r + 1) << 20) + RADIUS16;
            s.mom_y = 0;
        } else {
            ly = ny;
        }
    }
    s.x = lx + wd.p.origin_x;
    s.y = wd.p.origin_y - ly;
    // Friction: FixedMul(m, 0xE800) = (m * 59392) >> 16 = (m * 29) >> 5 exactly.
    if s.mom_x > -STOP_SPEED
        && s.mom_x < STOP_SPEED
        && s.mom_y > -STOP_SPEED
        && s.mom_y < STOP_SPEED
        && a != FORWARD
    {
        s.mom_x = 0;
        s.mom_y = 0;
    } else {
        s.mom_x = (s.mom_x * 29) >> 5;
        s.mom_y = (s.mom_y * 29) >> 5;
    }
    s.area = cell_at(wd, lx >> 20, ly >> 20) & 0xFF;
    s.visited |= 1u32 << s.area;
}

/// Step outputs of one env.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepOut {
    /// Reward summed over the tics.
    pub reward: f32,
    /// Terminated flag.
    pub terminated: u32,
    /// Truncated flag.
    pub truncated: u32,
}

/// The step kernel for env `e` (`step.wgsl::step_main`): `repeat` tics of `action`, reward,
/// episode end, the summary of a finished episode, auto-reset, and the views to render.
pub fn step_env(
    wd: World,
    e: u32,
    action: u32,
    s: &mut MazeState,
    v: &mut MazeView,
    ring: &mut Vec<EpisodeSummary>,
) -> StepOut {
    let p = wd.p;
    let mut a = action;
    if a > TURN_LEFT {
        a = NOOP;
    }
    let mut reward = 0.0f32;
    let mut term = 0u32;
    let mut trunc = 0u32;
    let mut played = 0u32;
    let mut ax = s.x;
    let mut ay = s.y;
    let mut ah = s.heading;
    let mut t = 0u32;
    while t < p.repeat {
        if term != 0 || trunc != 0 {
            break;
        }
        ax = s.x;
        ay = s.y;
        ah = s.heading;
        tic_physics(wd, s, a);
        s.tic += 1;
        played += 1;
        if p.no_reward == 0 {
            reward += p.living_penalty;
            if (s.x - p.goal_x).abs() < PICKUP16 && (s.y - p.goal_y).abs() < PICKUP16 {
                reward += 1.0;
                term = 1;
                s.success = 1;
            }
        }
        if term == 0 && s.tic >= p.timeout {
            trunc = 1;
        }
        t += 1;
    }
    s.length += 1;
    s.ret += reward;
    v.ax = ax;
    v.ay = ay;
    v.ah = ah;
    v.bx = s.x;
    v.by = s.y;
    v.bh = s.heading;
    v.nviews = played.min(2);
    v.key_frame = rng_key(p.seed, e, s.episode, s.tic);
    v.spawn = 0;
    if term != 0 || trunc != 0 {
        let mut flags = 0u32;
        if s.success != 0 {
            flags |= FLAG_SUCCESS;
        }
        if term != 0 {
            flags |= FLAG_TERMINATED;
        }
        if trunc != 0 {
            flags |= FLAG_TRUNCATED;
        }
        let summary = EpisodeSummary {
            env: e,
            episode: s.episode,
            episode_return: s.ret,
            length: s.length,
            flags,
            visited: s.visited,
            metric: (s.visited & p.room_mask).count_ones() as i32,
            cause: s.area,
        };
        ring.push(summary);
        *s = spawn(wd, e, s.episode + 1);
        v.spawn = 1;
        v.sx = s.x;
        v.sy = s.y;
        v.sh = s.heading;
        v.key_spawn = rng_key(p.seed, e, s.episode, 0);
    }
    StepOut {
        reward,
        terminated: term,
        truncated: trunc,
    }
}

/// The reset kernel for env `e` (`step.wgsl::reset_main`): episode 0 and a spawn-only view.
pub fn reset_env(wd: World, e: u32, s: &mut MazeState, v: &mut MazeView) {
    *s = spawn(wd, e, 0);
    *v = MazeView::default();
    v.spawn = 1;
    v.sx = s.x;
    v.sy = s.y;
    v.sh = s.heading;
    v.key_spawn = rng_key(wd.p.seed, e, 0, 0);
}

// ---- render.wgsl ------------------------------------------------------------------------

/// Threads of one env in the render workgroup (`PAIRS`): thread `t` draws output columns
/// `2t` and `2t + 1`.
pub const PAIRS: usize = FRAME / 2;
/// Packed pixel pairs of one frame (`PAIRS_PER_FRAME`): pair `(oy, t)` at `PAIRS * oy + t`,
/// so frame word `w` is pairs `2w` and `2w + 1`.
pub const PAIRS_PER_FRAME: usize = FRAME * PAIRS;

/// The render's tables as fixed-size arrays (the WGSL `tables` uniform and texture banks:
/// the same words of the world buffer), so that the row loops index them without bounds
/// checks and vectorise.
#[derive(Clone, Copy)]
struct Tables<'a> {
    cols: &'a [[u32; 8]; FRAME],
    rows: &'a [[u32; 4]; FRAME],
    fc: &'a [u32; SRC_H as usize],
    light: &'a [u32; LIGHT_N],
    ge: &'a [u32; GE_N],
    sprite: &'a [u8; SPR_W * SPR_H],
    /// The textures, one `u32` a texel ([`texels`]).
    tex: &'a [u32],
    /// The same textures, one byte a texel (the world's bytes).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    texb: &'a [u8],
}

/// The world's textures with one `u32` a texel (texel `v` of column `u` of slot `s` at
/// `(s * TEX_W + u) * TEX_H + v`): the bytes the WGSL path reads from its texture banks,
/// widened so that the twin's texel reads vectorise as 32-bit gathers.
pub fn texels(wd: World) -> Vec<u32> {
    wd.b[wd.p.off_tex as usize * 4..]
        .iter()
        .map(|&b| b as u32)
        .collect()
}

fn tables<'a>(wd: World<'a>, tex: &'a [u32]) -> Tables<'a> {
    fn at<const N: usize, T: bytemuck::Pod>(wd: World<'_>, off: usize) -> &[T; N] {
        let words = N * std::mem::size_of::<T>() / 4;
        let s: &[T] = bytemuck::cast_slice(&wd.w[off..off + words]);
        s.try_into().expect("table size")
    }
    Tables {
        cols: bytemuck::cast_ref(at::<{ 8 * FRAME }, u32>(wd, OFF_COLS)),
        rows: bytemuck::cast_ref(at::<{ 4 * FRAME }, u32>(wd, OFF_ROWS)),
        fc: at(wd, OFF_FC),
        light: at(wd, OFF_LIGHT),
        ge: at(wd, OFF_GE),
        sprite: at(wd, OFF_SPRITE),
        tex,
        texb: &wd.b[wd.p.off_tex as usize * 4..],
    }
}

/// What one source column shows: its wall slice and the goal sprite's part in it.
#[derive(Clone, Copy)]
struct Column<'a> {
    top: i32,
    bot: i32,
    iscale: i32,
    /// `v16` of source row 0: `(87 << 16) + ((-119 * iscale) >> 1)`, so that row r's
    /// `v16 = v0 + r * iscale` (equal to `(87 << 16) + (((2r + 1 - 120) * iscale) >> 1)`).
    v0: i32,
    /// The hit texture column: texels `u * TEX_H ..` of texture slot `slot` (WGSL keeps
    /// `slot` and `texcol = u * TEX_H` and reads the same bytes from its texture banks).
    tc: &'a [u32; TEX_H],
    light: u32,
    spr: bool,
    su: u32,
}

/// The goal sprite's projection for one pose (per frame, not per column).
#[derive(Clone, Copy)]
struct Sprite {
    on: bool,
    tz: i32,
    x1: i32,
    x2: i32,
    top: i32,
    bot: i32,
}

/// Texture column `texcol` (`u * TEX_H`) of texture slot `slot`.
#[inline(always)]
fn texture_column<'a>(tb: &Tables<'a>, slot: u32, texcol: u32) -> &'a [u32; TEX_H] {
    let b = slot as usize * TEX_W * TEX_H + texcol as usize;
    tb.tex[b..b + TEX_H].try_into().expect("texture column")
}

#[inline(always)]
fn sprite_texel(tb: &Tables, idx: u32) -> u32 {
    tb.sprite[idx as usize] as u32
}

/// Cast one ray from (px, py) (local, 1/32 unit) along (rdx, rdy) (2.14) through the grid
/// (integer DDA: crossing times scaled by |rdx|·|rdy|), and build its column.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn cast_column<'a>(
    wd: World,
    tb: &Tables<'a>,
    px: i32,
    py: i32,
    rdx: i32,
    rdy: i32,
    sp: Sprite,
    cc: i32,
) -> Column<'a> {
    let mut cx = px >> 9;
    let mut cy = py >> 9;
    let ax = rdx.unsigned_abs();
    let ay = rdy.unsigned_abs();
    let mut stepx = -1i32;
    let mut distx = px - (cx << 9);
    if rdx > 0 {
        stepx = 1;
        distx = ((cx + 1) << 9) - px;
    }
    let mut stepy = -1i32;
    let mut disty = py - (cy << 9);
    if rdy > 0 {
        stepy = 1;
        disty = ((cy + 1) << 9) - py;
    }
    let mut tx = 0xFFFF_FFFFu32;
    let mut dtx = 0u32;
    if ax != 0 {
        tx = distx as u32 * ay;
        dtx = 512 * ay;
    }
    let mut ty = 0xFFFF_FFFFu32;
    let mut dty = 0u32;
    if ay != 0 {
        ty = disty as u32 * ax;
        dty = 512 * ax;
    }
    let mut slot = cell_at(wd, cx, cy) >> 8;
    let mut side = 0u32;
    // Walk the bordered grid by index: the border is wall, so a ray from inside stops there.
    let pw = (wd.p.cols + 2) as i32;
    let mut idx = wd.p.off_cells as i32 + (cy + 1) * pw + cx + 1;
    let dix = stepx;
    let diy = stepy * pw;
    let mut i = 0u32;
    while i < MAX_RAY_STEPS {
        if tx <= ty {
            cx += stepx;
            idx += dix;
            tx += dtx;
            side = 0;
        } else {
            cy += stepy;
            idx += diy;
            ty += dty;
            side = 1;
        }
        let c = wd.w[idx as usize];
        if c == WALL {
            break;
        }
        slot = c >> 8;
        i += 1;
    }
    let mut perp: u32;
    let mut along: i32;
    if side == 0 {
        let mut line = (cx + 1) << 9;
        if stepx > 0 {
            line = cx << 9;
        }
        perp = ((line - px).unsigned_abs() * 16384) / ax.max(1);
        let off = ((perp * ay) >> 14) as i32;
        along = py + off;
        if rdy < 0 {
            along = py - off;
        }
    } else {
        let mut line = (cy + 1) << 9;
        if stepy > 0 {
            line = cy << 9;
        }
        perp = ((line - py).unsigned_abs() * 16384) / ay.max(1);
        let off = ((perp * ax) >> 14) as i32;
        along = px + off;
        if rdx < 0 {
            along = px - off;
        }
    }
    perp = perp.max(1);
    let mut u = ((along >> 5) & 63) as u32;
    if (side == 0 && stepx < 0) || (side == 1 && stepy > 0) {
        u = 63 - u;
    }
    let scale = (786432 / perp) as i32;
    let mut light = tb.light[(perp >> 9).min(LIGHT_N as u32 - 1) as usize];
    if side == 1 {
        light = (light * 13) >> 4;
    }
    let spr = sp.on && cc >= sp.x1 && cc < sp.x2 && ((sp.tz * 2) as u32) < perp;
    let mut su = 0u32;
    if spr {
        su = (((cc - sp.x1) * SPR_W as i32) / (sp.x2 - sp.x1)) as u32;
    }
    Column {
        top: CENTER_Y * 256 - (CEILING - VIEW_Z) * scale,
        bot: CENTER_Y * 256 + VIEW_Z * scale,
        iscale: ((perp * 64) / 3) as i32,
        v0: ((CEILING - VIEW_Z) << 16) + ((-119 * ((perp * 64) / 3) as i32) >> 1),
        tc: texture_column(tb, slot, u * TEX_H as u32),
        light,
        spr,
        su,
    }
}

/// Shaded wall texel of source row `r` (a row inside the column's wall slice).
#[inline(always)]
fn wall_texel(col: &Column, r: u32) -> u32 {
    let v16 = col.v0.wrapping_add((r as i32).wrapping_mul(col.iscale));
    let v = (v16 >> 16).clamp(0, TEX_H as i32 - 1) as u32;
    (col.tc[v as usize] * col.light) >> 8
}

/// Grey of source row `r` in column `col` without the sprite: the wall texel inside the wall
/// slice, else `fc`, the floor / ceiling grey of that row.
#[inline(always)]
fn shade(col: &Column, r: u32, fc: u32) -> u32 {
    let rc = (r * 256 + 128) as i32;
    let mut s = fc;
    if rc >= col.top && rc < col.bot {
        s = wall_texel(col, r);
    }
    s
}

/// Grey of source row `r` in column `col`: the goal sprite's texel where it covers the row
/// and is not transparent, else [`shade`].
#[inline(always)]
fn shade_spr(tb: &Tables, col: &Column, sp: &Sprite, r: u32, fc: u32) -> u32 {
    let mut s = shade(col, r, fc);
    let rc = (r * 256 + 128) as i32;
    if col.spr && rc >= sp.top && rc < sp.bot {
        let sv = (((rc - sp.top) * SPR_H as i32) / (sp.bot - sp.top)) as u32;
        let t = sprite_texel(tb, col.su * SPR_H as u32 + sv);
        if t != 0 {
            s = t;
        }
    }
    s
}

/// Grey of source row `r` in column `col` (the 160×120 frame's pixel): [`shade_spr`] with
/// the row's floor / ceiling grey.
#[inline(always)]
fn sample(tb: &Tables, col: &Column, sp: &Sprite, r: u32) -> u32 {
    shade_spr(tb, col, sp, r, tb.fc[r as usize])
}

/// The first source row whose centre is at or below `y` (1/256 pixel), in 0..=120.
#[inline(always)]
fn ceil_row(y: i32) -> u32 {
    ((y - 128 + 255) >> 8).clamp(0, SRC_H as i32) as u32
}

/// The goal sprite's screen box for a camera at world (x, y) looking along fine angle
/// (sn, cs): depth tz (1/16 unit), columns [x1, x2) and rows [top, bot) in 1/256 pixel.
#[inline(always)]
fn project_sprite(wd: World, x: i32, y: i32, sn: i32, cs: i32) -> Sprite {
    let gx = (wd.p.goal_x - x) >> 12;
    let gy = (wd.p.goal_y - y) >> 12;
    let tz = (gx * cs + gy * sn) >> 14;
    let tx = (gx * sn - gy * cs) >> 14;
    let mut sp = Sprite {
        on: false,
        tz,
        x1: 0,
        x2: 0,
        top: 0,
        bot: 0,
    };
    if tz >= 64 {
        let xc = FOCAL_X * 256 + (tx * (FOCAL_X * 256)) / tz;
        let hw = (16 * FOCAL_X * 256 * 16) / tz;
        sp.on = true;
        sp.x1 = xc - hw;
        sp.x2 = xc + hw;
        sp.top = CENTER_Y * 256 + ((VIEW_Z - SPR_H as i32) * FOCAL_Y * 256 * 16) / tz;
        sp.bot = CENTER_Y * 256 + (VIEW_Z * FOCAL_Y * 256 * 16) / tz;
    }
    sp
}

/// The output rows `[.0, .1)` whose taps can reach the sprite's source rows; `(42, 0)` when
/// the sprite is not drawn.
#[inline(always)]
fn sprite_rows(tb: &Tables, sp: &Sprite) -> (u32, u32) {
    let mut rows = (FRAME as u32, 0);
    if sp.on {
        let rs = ceil_row(sp.top);
        let re = ceil_row(sp.bot);
        rows = (tb.ge[rs.max(1) as usize - 1], tb.ge[re as usize]);
    }
    rows
}

/// A view set up once per frame: camera in local 1/32 units, its fine-angle sine and
/// cosine, and the goal sprite's projection.
#[derive(Clone, Copy)]
pub struct Camera {
    px: i32,
    py: i32,
    sn: i32,
    cs: i32,
    sp: Sprite,
}

/// Set up the view from world (x, y) with heading `h`.
#[inline(always)]
pub fn camera(wd: World, x: i32, y: i32, h: u32) -> Camera {
    let fa = h >> 19;
    let sn = sin14(wd, fa);
    let cs = cos14(wd, fa);
    Camera {
        px: (x - wd.p.origin_x) >> 11,
        py: (wd.p.origin_y - y) >> 11,
        sn,
        cs,
        sp: project_sprite(wd, x, y, sn, cs),
    }
}

/// The rays of one thread's two output columns `ox` and `ox + 1`: two source columns each.
#[derive(Clone, Copy)]
struct Rays<'a> {
    a0: Column<'a>,
    a1: Column<'a>,
    b0: Column<'a>,
    b1: Column<'a>,
}

/// The ray of source column `k` (0, 1) of output column `ox`.
#[inline(always)]
fn ray<'a>(wd: World, tb: &Tables<'a>, cam: &Camera, ox: u32, k: u32) -> Column<'a> {
    let cb = &tb.cols[ox as usize];
    let camx = cb[k as usize] as i32;
    let cc = cb[4 + k as usize] as i32;
    let rdx = cam.cs + ((cam.sn * camx) >> 14);
    let rdy = -cam.sn + ((cam.cs * camx) >> 14);
    cast_column(wd, tb, cam.px, cam.py, rdx, rdy, cam.sp, cc)
}

#[inline(always)]
fn cast_rays<'a>(wd: World, tb: &Tables<'a>, cam: &Camera, ox: u32) -> Rays<'a> {
    Rays {
        a0: ray(wd, tb, cam, ox, 0),
        a1: ray(wd, tb, cam, ox, 1),
        b0: ray(wd, tb, cam, ox + 1, 0),
        b1: ray(wd, tb, cam, ox + 1, 1),
    }
}

/// OpenCV-style integer bilinear (11-bit weights, one rounding): the output pixel of two
/// source columns (weights `wx[2]`, `wx[3]` of the column table) from their taps `s00`, `s01`
/// (column 0, rows r0, r0 + 1) and `s10`, `s11` (column 1), row weights `row[1]`, `row[2]`.
#[inline(always)]
fn blend(wx: &[u32; 8], row: &[u32; 4], s00: u32, s01: u32, s10: u32, s11: u32) -> u32 {
    let acc0 = row[1] * s00 + row[2] * s01;
    let acc1 = row[1] * s10 + row[2] * s11;
    (wx[2] * acc0 + wx[3] * acc1 + (1 << 21)) >> 22
}

/// Output pixel of columns `c0`, `c1` in row `row` without the sprite.
#[inline(always)]
fn pixel(c0: &Column, c1: &Column, wx: &[u32; 8], row: &[u32; 4]) -> u32 {
    let r = row[0];
    let f0 = row[3] & 0xFFFF;
    let f1 = row[3] >> 16;
    blend(
        wx,
        row,
        shade(c0, r, f0),
        shade(c0, r + 1, f1),
        shade(c1, r, f0),
        shade(c1, r + 1, f1),
    )
}

/// Output pixel of columns `c0`, `c1` in row `row` with the sprite of their view.
#[inline(always)]
fn pixel_spr(
    tb: &Tables,
    c0: &Column,
    c1: &Column,
    sp: &Sprite,
    wx: &[u32; 8],
    row: &[u32; 4],
) -> u32 {
    let r = row[0];
    let f0 = row[3] & 0xFFFF;
    let f1 = row[3] >> 16;
    blend(
        wx,
        row,
        shade_spr(tb, c0, sp, r, f0),
        shade_spr(tb, c0, sp, r + 1, f1),
        shade_spr(tb, c1, sp, r, f0),
        shade_spr(tb, c1, sp, r + 1, f1),
    )
}

/// The thread's packed pixel pair of output row `oy`: view `rb`, or the max of views `rb`
/// and `ra` when `two` (the last two tics saw different poses).
#[inline(always)]
fn row_pair(
    tb: &Tables,
    rb: &Rays,
    ra: &Rays,
    two: bool,
    wxa: &[u32; 8],
    wxb: &[u32; 8],
    oy: usize,
) -> u32 {
    let row = &tb.rows[oy];
    let mut p0 = pixel(&rb.a0, &rb.a1, wxa, row);
    let mut p1 = pixel(&rb.b0, &rb.b1, wxb, row);
    if two {
        p0 = p0.max(pixel(&ra.a0, &ra.a1, wxa, row));
        p1 = p1.max(pixel(&ra.b0, &ra.b1, wxb, row));
    }
    p0 | (p1 << 8)
}

/// [`row_pair`] with the goal sprite (for the rows it can cover).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn row_pair_spr(
    tb: &Tables,
    rb: &Rays,
    ra: &Rays,
    two: bool,
    sb: &Sprite,
    sa: &Sprite,
    wxa: &[u32; 8],
    wxb: &[u32; 8],
    oy: usize,
) -> u32 {
    let row = &tb.rows[oy];
    let mut p0 = pixel_spr(tb, &rb.a0, &rb.a1, sb, wxa, row);
    let mut p1 = pixel_spr(tb, &rb.b0, &rb.b1, sb, wxb, row);
    if two {
        p0 = p0.max(pixel_spr(tb, &ra.a0, &ra.a1, sa, wxa, row));
        p1 = p1.max(pixel_spr(tb, &ra.b0, &ra.b1, sa, wxb, row));
    }
    p0 | (p1 << 8)
}

/// Vector instructions the row loops are compiled for (picked at run time; every variant is
/// the same code and gives the same bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// The baseline target (scalar row loops: without gather instructions the compiler's
    /// vector code is slower).
    Base,
    /// x86-64 AVX-512: 16 rows a vector, texels read with gather instructions.
    Avx512,
    /// x86-64 AVX-512 with VBMI: the hand-written row loops of [`vbmi`], texels looked up in
    /// registers.
    Avx512Vbmi,
}

impl Isa {
    /// The widest variant this CPU runs; `GPUCUR_MAZE_ISA=base` forces the baseline and
    /// `GPUCUR_MAZE_ISA=avx512` the gather variant (for benchmarks).
    pub fn detect() -> Isa {
        let want = std::env::var("GPUCUR_MAZE_ISA").unwrap_or_default();
        [Isa::Avx512Vbmi, Isa::Avx512]
            .into_iter()
            .filter(|i| match want.as_str() {
                "base" => false,
                "avx512" => *i == Isa::Avx512,
                _ => true,
            })
            .find(|i| i.available())
            .unwrap_or(Isa::Base)
    }

    /// Whether this CPU has the instructions of the variant.
    pub fn available(self) -> bool {
        match self {
            Isa::Base => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                std::is_x86_feature_detected!("avx512f")
                    && std::is_x86_feature_detected!("avx512bw")
                    && std::is_x86_feature_detected!("avx512vl")
                    && std::is_x86_feature_detected!("avx512dq")
                    && std::is_x86_feature_detected!("avx2")
                    && std::is_x86_feature_detected!("fma")
            }
            // The gather variant's features and VBMI (what `vbmi`'s functions are compiled for).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512Vbmi => {
                Isa::Avx512.available() && std::is_x86_feature_detected!("avx512vbmi")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }
}

/// The column phase of one thread for one frame: its pixel pairs of rows `0..42` into
/// `out`, the rows `[s0, s1)` with the sprite. (The WGSL loops store each pair straight into
/// workgroup memory; the twin keeps the thread's 42 pairs together so that the row loops
/// vectorise.)
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn frame_rows(
    isa: Isa,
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
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU has the features the variant is compiled for (checked just now).
        Isa::Avx512 if isa.available() => unsafe {
            frame_rows_avx512(tb, rb, ra, two, sb, sa, s0, s1, ox, out)
        },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above.
        Isa::Avx512Vbmi if isa.available() => unsafe {
            vbmi::frame_rows(tb, rb, ra, two, sb, sa, s0, s1, ox, out)
        },
        _ => frame_rows_base(tb, rb, ra, two, sb, sa, s0, s1, ox, out),
    }
}

// The variants are separate functions (not inlined into the caller): the row loops only
// vectorise where `out` is a function argument the compiler knows nothing else points to.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn frame_rows_base(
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
    frame_rows_body::<1>(tb, rb, ra, two, sb, sa, s0, s1, ox, out);
}

#[cfg(target_arch = "x86_64")]
#[inline(never)]
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn frame_rows_avx512(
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
    frame_rows_body::<16>(tb, rb, ra, two, sb, sa, s0, s1, ox, out);
}

/// The row loops of [`frame_rows`] with blocks of `BLOCK` rows (the vector width of the
/// variant: 1 on the baseline target).
#[allow(clippy::needless_range_loop)] // the row loops index as the WGSL does
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn frame_rows_body<const BLOCK: usize>(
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
    let (plain, sprite) = row_runs(s0, s1);
    // Rows without the sprite in blocks of BLOCK (one vector of rows).
    for (lo, hi) in plain {
        if hi - lo < BLOCK {
            for oy in lo..hi {
                out[oy] = row_pair(tb, rb, ra, two, wxa, wxb, oy);
            }
            continue;
        }
        for b0 in block_starts(lo, hi, BLOCK) {
            assert!(b0 + BLOCK <= FRAME);
            for oy in b0..b0 + BLOCK {
                out[oy] = row_pair(tb, rb, ra, two, wxa, wxb, oy);
            }
        }
    }
    for oy in sprite {
        out[oy] = row_pair_spr(tb, rb, ra, two, sb, sa, wxa, wxb, oy);
    }
}

/// A thread's row runs from the sprite's rows `[s0, s1)` ([`sprite_rows`], clamped to the
/// frame): `[0, s0)` and `[s1, 42)` without the sprite, and `s0 .. s1` with it.
#[inline(always)]
fn row_runs(s0: u32, s1: u32) -> ([(usize, usize); 2], std::ops::Range<usize>) {
    let s0 = (s0 as usize).min(FRAME);
    let s1 = (s1 as usize).clamp(s0, FRAME);
    ([(0, s0), (s1, FRAME)], s0..s1)
}

/// The first rows of the `width`-row blocks that cover rows `[lo, hi)` (at least `width`
/// rows): a range that is not a whole number of blocks ends with a block that overlaps the one
/// before (those rows are computed twice, to the same values).
#[inline(always)]
fn block_starts(lo: usize, hi: usize, width: usize) -> impl Iterator<Item = usize> {
    (lo..hi).step_by(width).map(move |b| b.min(hi - width))
}

/// The cameras of a step frame: view B's, view A's (B's again when the last tic moved
/// nothing), whether they differ, and the rows their sprites can reach. The same for every
/// thread of the env, so the twin sets them up once per frame where each WGSL thread sets up
/// its own.
#[derive(Clone, Copy)]
struct StepCams {
    b: Camera,
    a: Camera,
    two: bool,
    /// The output rows `[s0, s1)` the sprite of either view can reach.
    s0: u32,
    s1: u32,
}

impl StepCams {
    #[inline(always)]
    fn of(wd: World, tb: &Tables, v: &MazeView) -> StepCams {
        let b = camera(wd, v.bx, v.by, v.bh);
        // View A equals view B when the last tic moved nothing: its frame is the same.
        let two = v.nviews > 1 && (v.ax != v.bx || v.ay != v.by || v.ah != v.bh);
        let mut a = b;
        if two {
            a = camera(wd, v.ax, v.ay, v.ah);
        }
        let sb = sprite_rows(tb, &b.sp);
        let sa = sprite_rows(tb, &a.sp);
        let s0 = sb.0.min(sa.0);
        let s1 = sb.1.max(sa.1).max(s0);
        StepCams { b, a, two, s0, s1 }
    }
}

/// Output columns `2t` and `2t + 1` (thread `t`'s pairs, 42 rows) of the step frame (max of
/// views A and B, cameras `cams`) into `out`.
#[inline(always)]
fn step_pairs(isa: Isa, wd: World, tb: &Tables, cams: &StepCams, t: usize, out: &mut [u32; FRAME]) {
    let ox = 2 * t;
    let (cam_b, cam_a, two) = (&cams.b, &cams.a, cams.two);
    let rb = cast_rays(wd, tb, cam_b, ox as u32);
    let mut ra = rb;
    if two {
        ra = cast_rays(wd, tb, cam_a, ox as u32);
    }
    let (s0, s1) = (cams.s0, cams.s1);
    frame_rows(
        isa, tb, &rb, &ra, two, &cam_b.sp, &cam_a.sp, s0, s1, ox, out,
    );
}

/// Output columns `2t` and `2t + 1` of the spawn frame of camera `cam` into `out`.
#[inline(always)]
fn spawn_pairs(isa: Isa, wd: World, tb: &Tables, cam: &Camera, t: usize, out: &mut [u32; FRAME]) {
    let ox = 2 * t;
    let rs = cast_rays(wd, tb, cam, ox as u32);
    let ss = sprite_rows(tb, &cam.sp);
    let s1 = ss.1.max(ss.0);
    frame_rows(
        isa, tb, &rs, &rs, false, &cam.sp, &cam.sp, ss.0, s1, ox, out,
    );
}

/// Output column `ox` (42 pixels) of the 42×42 frame seen by `cam` (the one-view frame
/// [`render_env`] draws; for tests and tools).
pub fn render_ox(wd: World, cam: &Camera, ox: u32, out: &mut [u32; FRAME]) {
    let tex = texels(wd);
    let tb = tables(wd, &tex);
    let mut pairs = [0u32; FRAME];
    spawn_pairs(Isa::detect(), wd, &tb, cam, ox as usize / 2, &mut pairs);
    for oy in 0..FRAME {
        out[oy] = (pairs[oy] >> (8 * (ox % 2))) & 255;
    }
}

/// The noise bytes of frame word `w`: `255 << 8j` where pixel `4w + j` is in the noise
/// rectangle.
#[inline(always)]
#[allow(clippy::manual_range_contains)] // as the WGSL reads
fn noise_mask(w: u32, j: u32) -> u32 {
    let q = 4 * w + j;
    let x = q % FRAME as u32;
    let y = q / FRAME as u32;
    if x >= NOISE_X0 && x < NOISE_X1 && y >= NOISE_Y0 && y < NOISE_Y1 {
        255 << (8 * j)
    } else {
        0
    }
}

/// Frame word `w` from its packed pairs, the noise rectangle replaced by bytes of
/// `rng_u32(key, 16 + w)` when noise is on.
#[inline(always)]
fn frame_word(wd: World, lo: u32, hi: u32, w: u32, key: u32) -> u32 {
    let mut out = lo | (hi << 16);
    if wd.p.noise != 0 {
        let m = noise_mask(w, 0) | noise_mask(w, 1) | noise_mask(w, 2) | noise_mask(w, 3);
        out = (out & !m) | (rng_u32(key, 16 + w) & m);
    }
    out
}

/// The render kernel for one env (`render.wgsl::render_main`, its 21 threads one after the
/// other): the column phase fills the step frame (max over the two views) and the spawn
/// frame as packed pixel pairs, the word phase shifts the stack, writes the final
/// observation of a finished episode, and the new frame. `tex` is [`texels`] of `wd`; `isa`
/// picks the compiled row loops (one the CPU lacks falls back to the baseline).
#[allow(clippy::needless_range_loop)]
pub fn render_env(
    isa: Isa,
    wd: World,
    tex: &[u32],
    v: &MazeView,
    obs: &mut [u8],
    final_obs: &mut [u8],
) {
    let tb = tables(wd, tex);
    // The step frame's pairs in the low halves, the spawn frame's in the high halves.
    let mut pairs = [0u32; PAIRS_PER_FRAME];
    let mut col = [0u32; FRAME];
    let cam_s = camera(wd, v.sx, v.sy, v.sh);
    let cams = (v.nviews > 0).then(|| StepCams::of(wd, &tb, v));
    for t in 0..PAIRS {
        if let Some(cams) = &cams {
            step_pairs(isa, wd, &tb, cams, t, &mut col);
            for oy in 0..FRAME {
                pairs[oy * PAIRS + t] = col[oy];
            }
        }
        if v.spawn != 0 {
            spawn_pairs(isa, wd, &tb, &cam_s, t, &mut col);
            for oy in 0..FRAME {
                let i = oy * PAIRS + t;
                pairs[i] = (pairs[i] & 0xFFFF) | (col[oy] << 16);
            }
        }
    }
    const FB: usize = FRAME * FRAME;
    // The new frame of an env that stepped on (the WGSL path shifts the stack in the kernel
    // or with two buffer copies, the same move).
    if v.nviews > 0 && v.spawn == 0 {
        obs.copy_within(FB.., 0);
        for w in 0..FB / 4 {
            let nf = frame_word(
                wd,
                pairs[2 * w] & 0xFFFF,
                pairs[2 * w + 1] & 0xFFFF,
                w as u32,
                v.key_frame,
            );
            obs[3 * FB + 4 * w..3 * FB + 4 * w + 4].copy_from_slice(&nf.to_le_bytes());
        }
    }
    // An env that restarted: the finished episode's last stack goes to final_obs, the new
    // episode's stack is zeros and its spawn frame.
    if v.spawn != 0 {
        if v.nviews > 0 {
            final_obs[..3 * FB].copy_from_slice(&obs[FB..]);
            for w in 0..FB / 4 {
                let nf = frame_word(
                    wd,
                    pairs[2 * w] & 0xFFFF,
                    pairs[2 * w + 1] & 0xFFFF,
                    w as u32,
                    v.key_frame,
                );
                final_obs[3 * FB + 4 * w..3 * FB + 4 * w + 4].copy_from_slice(&nf.to_le_bytes());
            }
        }
        obs[..3 * FB].fill(0);
        for w in 0..FB / 4 {
            let sf = frame_word(
                wd,
                pairs[2 * w] >> 16,
                pairs[2 * w + 1] >> 16,
                w as u32,
                v.key_spawn,
            );
            obs[3 * FB + 4 * w..3 * FB + 4 * w + 4].copy_from_slice(&sf.to_le_bytes());
        }
    }
}

/// The host side of the CPU path: every array the device path keeps in buffers.
pub struct CpuMaze {
    /// Per-env state.
    pub state: Vec<MazeState>,
    /// Per-env views of the last step.
    pub views: Vec<MazeView>,
    /// Observations `[env][frame][y][x]`.
    pub obs: Vec<u8>,
    /// Final observations of the most recently finished episode of each env.
    pub final_obs: Vec<u8>,
    /// Rewards of the last step.
    pub rewards: Vec<f32>,
    /// Terminated flags of the last step.
    pub terminated: Vec<u32>,
    /// Truncated flags of the last step.
    pub truncated: Vec<u32>,
    /// Finished-episode summaries since the last take (the device's ring).
    pub ring: Vec<EpisodeSummary>,
    /// The world's textures, one `u32` a texel ([`texels`]), taken at `reset`.
    tex: Vec<u32>,
    isa: Isa,
    threads: usize,
}

/// Envs per thread below which the CPU path does not spawn threads.
const MIN_ENVS_PER_THREAD: usize = 16;

impl CpuMaze {
    /// Zeroed arrays for `n` envs.
    pub fn new(n: usize) -> CpuMaze {
        let hw = std::thread::available_parallelism().map_or(1, |x| x.get());
        CpuMaze {
            state: vec![MazeState::default(); n],
            views: vec![MazeView::default(); n],
            obs: vec![0; n * OBS_BYTES],
            final_obs: vec![0; n * OBS_BYTES],
            rewards: vec![0.0; n],
            terminated: vec![0; n],
            truncated: vec![0; n],
            ring: Vec::new(),
            tex: Vec::new(),
            isa: Isa::detect(),
            threads: hw.clamp(1, (n / MIN_ENVS_PER_THREAD).max(1)),
        }
    }

    /// Take the world's textures (what `reset` does first; a batch restored from a snapshot
    /// calls it instead of `reset`).
    pub fn load_world(&mut self, wd: World) {
        self.tex = texels(wd);
    }

    /// Reset every env (the reset kernel, then the render kernel).
    pub fn reset(&mut self, wd: World) {
        self.load_world(wd);
        self.ring.clear();
        self.rewards.fill(0.0);
        self.terminated.fill(0);
        self.truncated.fill(0);
        self.final_obs.fill(0);
        let n = self.state.len();
        let chunk = n.div_ceil(self.threads);
        let nchunks = n.div_ceil(chunk);
        let tex = &self.tex[..];
        let isa = self.isa;
        std::thread::scope(|scope| {
            let parts = self
                .state
                .chunks_mut(chunk)
                .zip(self.views.chunks_mut(chunk))
                .zip(self.obs.chunks_mut(chunk * OBS_BYTES))
                .zip(self.final_obs.chunks_mut(chunk * OBS_BYTES))
                .enumerate();
            for (ci, (((st, vw), ob), fo)) in parts {
                let mut job = move || {
                    for i in 0..st.len() {
                        let e = (ci * chunk + i) as u32;
                        reset_env(wd, e, &mut st[i], &mut vw[i]);
                        render_env(
                            isa,
                            wd,
                            tex,
                            &vw[i],
                            &mut ob[i * OBS_BYTES..(i + 1) * OBS_BYTES],
                            &mut fo[i * OBS_BYTES..(i + 1) * OBS_BYTES],
                        );
                    }
                };
                if ci + 1 == nchunks {
                    job();
                } else {
                    scope.spawn(job);
                }
            }
        });
    }

    /// One agent step of every env (the step kernel, then the render kernel, per env), of
    /// the world `reset` saw.
    pub fn step(&mut self, wd: World, actions: &[u32]) {
        let n = self.state.len();
        let tex = &self.tex[..];
        let isa = self.isa;
        let chunk = n.div_ceil(self.threads);
        let nchunks = n.div_ceil(chunk);
        let mut rings: Vec<Vec<EpisodeSummary>> = vec![Vec::new(); nchunks];
        std::thread::scope(|scope| {
            let parts = self
                .state
                .chunks_mut(chunk)
                .zip(self.views.chunks_mut(chunk))
                .zip(self.obs.chunks_mut(chunk * OBS_BYTES))
                .zip(self.final_obs.chunks_mut(chunk * OBS_BYTES))
                .zip(self.rewards.chunks_mut(chunk))
                .zip(self.terminated.chunks_mut(chunk))
                .zip(self.truncated.chunks_mut(chunk))
                .zip(rings.iter_mut())
                .enumerate();
            for (ci, (((((((st, vw), ob), fo), rw), te), tr), ring)) in parts {
                let acts = &actions[ci * chunk..ci * chunk + st.len()];
                let mut job = move || {
                    for i in 0..st.len() {
                        let e = (ci * chunk + i) as u32;
                        let out = step_env(wd, e, acts[i], &mut st[i], &mut vw[i], ring);
                        rw[i] = out.reward;
                        te[i] = out.terminated;
                        tr[i] = out.truncated;
                        render_env(
                            isa,
                            wd,
                            tex,
                            &vw[i],
                            &mut ob[i * OBS_BYTES..(i + 1) * OBS_BYTES],
                            &mut fo[i * OBS_BYTES..(i + 1) * OBS_BYTES],
                        );
                    }
                };
                if ci + 1 == nchunks {
                    job();
                } else {
                    scope.spawn(job);
                }
            }
        });
        for r in rings {
            self.ring.extend(r);
        }
    }
}

/// Debug render of the whole 160×120 source frame seen from world (x, y) with heading `h`,
/// pixel for pixel with the same [`cast_column`] / [`sample`] the observation uses (the
/// observation's 42×42 is the bilinear downscale of this frame's tapped rows and columns).
pub fn full_frame(wd: World, x: i32, y: i32, h: u32) -> Vec<u8> {
    let fa = h >> 19;
    let sn = sin14(wd, fa);
    let cs = cos14(wd, fa);
    let px = (x - wd.p.origin_x) >> 11;
    let py = (wd.p.origin_y - y) >> 11;
    let sp = project_sprite(wd, x, y, sn, cs);
    let tex = texels(wd);
    let tb = tables(wd, &tex);
    let mut out = vec![0u8; (SRC_W * SRC_H) as usize];
    for c in 0..SRC_W {
        let camx = ((((2 * c + 1) as f64 - SRC_W as f64) / (2.0 * FOCAL_X as f64)) * 16384.0)
            .round() as i32;
        let cc = ((2 * c + 1) * 128) as i32;
        let rdx = cs + ((sn * camx) >> 14);
        let rdy = -sn + ((cs * camx) >> 14);
        let col = cast_column(wd, &tb, px, py, rdx, rdy, sp, cc);
        for r in 0..SRC_H {
            out[(r * SRC_W + c) as usize] = sample(&tb, &col, &sp, r) as u8;
        }
    }
    out
}
