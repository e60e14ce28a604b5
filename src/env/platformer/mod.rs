//! The platformer env: a Super-Mario-like side-scroller in integer physics, stepped by
//! `shaders/platformer/step.wgsl` and drawn by `render.wgsl`, with the line-for-line CPU twin
//! in [`cpu`]. Level files: [`level`]. Graphics tables: [`gfx`]. README material:
//! `docs/platformer.md`.
//!
//! Units: positions in 1/4096 pixel ("sub-units"), 60 tics per second, 16-pixel tiles; the
//! distance metric is Mario's x in pixels (the start tile of the built-in levels puts him at
//! x 40, as in Super Mario Bros.).

use crate::env::{EnvConfig, EnvKind, EnvSpec, VecEnv};
use crate::gpu::Backend;
use crate::{Error, Result};

pub mod cpu;
pub mod gfx;
pub mod gpu;
pub mod level;
pub mod render;

pub use render::render_episode;

/// The step shader (prepend `common/rng.wgsl`, `common/io.wgsl`, [`TYPES_WGSL`]).
pub const STEP_WGSL: &str = include_str!("../../../shaders/platformer/step.wgsl");
/// The render shader (prepend [`TYPES_WGSL`]).
pub const RENDER_WGSL: &str = include_str!("../../../shaders/platformer/render.wgsl");
/// Constants and structs shared by both shaders.
pub const TYPES_WGSL: &str = include_str!("../../../shaders/platformer/types.wgsl");

// Twins of the constants of `types.wgsl` (a test compares them one by one).
/// Bits of sub-unit below a pixel.
pub const SUB_BITS: u32 = 12;
/// One pixel in sub-units.
pub const SUB_ONE: i32 = 4096;
/// Walking top speed.
pub const MAX_WALK: i32 = 0x1900;
/// Running top speed (B held).
pub const MAX_RUN: i32 = 0x2900;
/// Walking acceleration.
pub const ACC_WALK: i32 = 0x98;
/// Running acceleration.
pub const ACC_RUN: i32 = 0xE4;
/// Deceleration with no direction held (or above the allowed speed).
pub const DEC_RELEASE: i32 = 0xD0;
/// Deceleration with the direction against the motion, on the ground.
pub const DEC_SKID: i32 = 0x1A0;
/// Deceleration with the direction against the motion, in the air.
pub const AIR_BRAKE: i32 = 0xE4;
/// |vx| from which a take-off is a running jump.
pub const RUN_JUMP_SPEED: i32 = 0x2400;
/// Take-off speed of a standing or walking jump.
pub const JUMP_V_WALK: i32 = 0x4000;
/// Take-off speed of a running jump.
pub const JUMP_V_RUN: i32 = 0x4800;
/// Gravity while rising with A held since take-off.
pub const G_HELD: i32 = 0x220;
/// Gravity otherwise.
pub const G_FALL: i32 = 0x700;
/// Fastest fall.
pub const MAX_FALL: i32 = 0x4800;
/// Bounce off a stomped enemy.
pub const STOMP_V: i32 = 0x3800;
/// Enemies' walking speed.
pub const ENEMY_SPEED: i32 = 0x800;
/// Mario's hit box: x offset in the sprite.
pub const MARIO_BOX_X: i32 = 2;
/// Mario's hit box width.
pub const MARIO_BOX_W: i32 = 12;
/// The sprite row of Mario's side probes: only a tile there blocks him sideways (SMB's small
/// Mario probes his sides at one height, 8 px above his feet), so feet up to 7 px below a
/// ledge's top still get onto it.
pub const MARIO_SIDE_Y: i32 = 8;
/// The second side probe row while not rising: SMB lands a falling Mario on a tile only when
/// his feet are at most 4 px into it and treats a deeper tile as a wall.
pub const MARIO_FALL_SIDE_Y: i32 = 11;
/// Enemy hit box x offset.
pub const ENEMY_BOX_X: i32 = 2;
/// Enemy hit box width.
pub const ENEMY_BOX_W: i32 = 12;
/// Enemy hit box y offset (its height is 16 minus this).
pub const ENEMY_BOX_Y: i32 = 4;
/// A stomp needs Mario's feet at most this deep in the enemy's box.
pub const STOMP_DEPTH: i32 = 8;
/// Screen width in pixels.
pub const SCREEN_W: i32 = 256;
/// Screen height in pixels.
pub const SCREEN_H: i32 = 240;
/// Mario's x minus the camera's x beyond which the camera follows.
pub const CAM_PUSH: i32 = 112;
/// Enemies appear this far right of the screen.
pub const SPAWN_AHEAD: i32 = 16;
/// Map rows.
pub const MAP_ROWS: i32 = 15;
/// Enemy slots in the state.
pub const MAX_ENEMIES: u32 = 8;
/// Enemy kind: goomba.
pub const KIND_GOOMBA: u32 = level::KIND_GOOMBA;
/// Enemy kind: koopa.
pub const KIND_KOOPA: u32 = level::KIND_KOOPA;
/// Enemy slot unused.
pub const MODE_EMPTY: u32 = 0;
/// Enemy walking (or waiting to start).
pub const MODE_WALK: u32 = 1;
/// Enemy squashed (harmless, removed after [`SQUASH_TICS`]).
pub const MODE_SQUASHED: u32 = 2;
/// A new enemy waits `rng_below(.., WAKE_MAX)` tics before walking.
pub const WAKE_MAX: u32 = 32;
/// Tics a squashed enemy stays visible.
pub const SQUASH_TICS: u32 = 30;
/// Button bit: right.
pub const BTN_RIGHT: u32 = 1;
/// Button bit: left.
pub const BTN_LEFT: u32 = 2;
/// Button bit: down.
pub const BTN_DOWN: u32 = 4;
/// Button bit: up.
pub const BTN_UP: u32 = 8;
/// Button bit: A (jump).
pub const BTN_A: u32 = 16;
/// Button bit: B (run).
pub const BTN_B: u32 = 32;
/// Number of actions.
pub const NUM_ACTIONS: u32 = 14;
/// `EpisodeSummary::cause`: not a death (flag or timer).
pub const CAUSE_NONE: u32 = 0;
/// `EpisodeSummary::cause`: fell into a pit.
pub const CAUSE_PIT: u32 = 1;
/// `EpisodeSummary::cause`: touched a goomba.
pub const CAUSE_GOOMBA: u32 = 2;
/// `EpisodeSummary::cause`: touched a koopa.
pub const CAUSE_KOOPA: u32 = 3;
/// Tic event: the flag pole was reached.
pub const EVENT_FLAG: u32 = 16;
/// `PlatParams::reward_mode`: no distance reward.
pub const REWARD_NONE: u32 = 0;
/// `PlatParams::reward_mode`: Δx per step.
pub const REWARD_DISTANCE: u32 = 1;
/// First solid graphic tile id.
pub const TILE_SOLID_FROM: u32 = level::SOLID_FROM as u32;
/// Sprite ids (see [`gfx::sprite`]).
pub const SPR_MARIO_STAND: u32 = gfx::sprite::MARIO_STAND;
/// Mario walking, first frame.
pub const SPR_MARIO_WALK1: u32 = gfx::sprite::MARIO_WALK1;
/// Mario in the air.
pub const SPR_MARIO_JUMP: u32 = gfx::sprite::MARIO_JUMP;
/// Mario skidding.
pub const SPR_MARIO_SKID: u32 = gfx::sprite::MARIO_SKID;
/// Goomba.
pub const SPR_GOOMBA: u32 = gfx::sprite::GOOMBA;
/// Squashed goomba.
pub const SPR_GOOMBA_FLAT: u32 = gfx::sprite::GOOMBA_FLAT;
/// Koopa, first frame.
pub const SPR_KOOPA1: u32 = gfx::sprite::KOOPA1;
/// Koopa shell.
pub const SPR_KOOPA_SHELL: u32 = gfx::sprite::KOOPA_SHELL;
/// Frame side.
pub const FRAME: u32 = crate::env::FRAME as u32;
/// Frames per observation.
pub const STACK: u32 = crate::env::STACK as u32;
/// Words of one frame.
pub const FRAME_WORDS: u32 = FRAME * FRAME / 4;
/// Words of one env's observation.
pub const OBS_WORDS: u32 = STACK * FRAME_WORDS;
/// Render threads per env (one per pair of rows).
pub const PAIRS: u32 = FRAME / 2;
/// Words of a pair of rows.
pub const PAIR_WORDS: u32 = 2 * FRAME / 4;
/// First cropped screen column.
pub const CROP_X: i32 = gfx::CROP_X;
/// First cropped screen row.
pub const CROP_Y: i32 = gfx::CROP_Y;
/// Bilinear weight scale.
pub const COEF_ONE: u32 = gfx::COEF_ONE;
/// gfx word offset of the palette.
pub const GFX_PALETTE: u32 = gfx::GFX_PALETTE as u32;
/// gfx word offset of the horizontal taps.
pub const GFX_TAPS_X: u32 = gfx::GFX_TAPS_X as u32;
/// gfx word offset of the vertical taps.
pub const GFX_TAPS_Y: u32 = gfx::GFX_TAPS_Y as u32;
/// gfx word offset of the inverse horizontal taps.
pub const GFX_INV_X: u32 = gfx::GFX_INV_X as u32;
/// gfx word offset of the sprite pixels.
pub const GFX_SPRITES: u32 = gfx::GFX_SPRITES as u32;
/// gfx word offset of the map quads.
pub const GFX_QUADS: u32 = gfx::GFX_QUADS as u32;

/// Agent steps of summaries the device ring holds between two `take_finished` calls.
pub const SUMMARY_STEPS: u32 = 64;

/// The 14 actions (gym-super-mario-bros' `COMPLEX_MOVEMENT` order).
pub const ACTION_NAMES: [&str; 14] = [
    "NOOP",
    "Up",
    "Down",
    "Left",
    "Left+A",
    "Left+B",
    "Left+A+B",
    "Right",
    "Right+A",
    "Right+B",
    "Right+A+B",
    "A",
    "B",
    "A+B",
];

/// Static parameters of a batch (a read-only storage buffer on the device). Mirrors
/// `PlatParams` in `types.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct PlatParams {
    /// Envs in the batch.
    pub num_envs: u32,
    /// Seed of the current `reset`.
    pub seed: u32,
    /// Tics per agent step.
    pub action_repeat: u32,
    /// Episode time limit in tics.
    pub timeout_tics: u32,
    /// Level width in tiles.
    pub level_w: u32,
    /// x of the flag pole.
    pub flag_px: i32,
    /// Enemies in the level.
    pub num_spawns: u32,
    /// Word offset of the spawn list in the level buffer.
    pub spawn_offset: u32,
    /// Mario's start x, sub-units.
    pub start_x: i32,
    /// Mario's start y, sub-units.
    pub start_y: i32,
    /// [`REWARD_NONE`] or [`REWARD_DISTANCE`].
    pub reward_mode: u32,
    /// 1: reward always 0.
    pub no_reward: u32,
    /// Added to the reward every tic.
    pub living_penalty: f32,
    /// Capacity of the summary ring.
    pub summary_cap: u32,
    /// Padding.
    pub pad0: u32,
    /// Padding.
    pub pad1: u32,
}

/// One enemy slot. Mirrors `Enemy` in `types.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Enemy {
    /// Sprite top-left x, sub-units.
    pub x: i32,
    /// Sprite top-left y, sub-units.
    pub y: i32,
    /// Horizontal speed.
    pub vx: i32,
    /// Vertical speed.
    pub vy: i32,
    /// [`KIND_GOOMBA`] or [`KIND_KOOPA`].
    pub kind: u32,
    /// [`MODE_EMPTY`], [`MODE_WALK`] or [`MODE_SQUASHED`].
    pub mode: u32,
    /// Walking: tics before it starts; squashed: tics before it goes.
    pub timer: u32,
    /// Standing on a tile.
    pub on_ground: u32,
}

/// One env's state. Mirrors `PlatState` in `types.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct PlatState {
    /// Mario's sprite top-left x, sub-units.
    pub x: i32,
    /// Mario's sprite top-left y, sub-units.
    pub y: i32,
    /// Horizontal speed, sub-units per tic.
    pub vx: i32,
    /// Vertical speed (down positive).
    pub vy: i32,
    /// Standing on a tile.
    pub on_ground: u32,
    /// 1 from take-off while A stays held (low gravity while rising).
    pub jumping: u32,
    /// A was held in the previous tic (a jump needs a fresh press).
    pub a_prev: u32,
    /// 0 right, 1 left.
    pub facing: u32,
    /// Camera's left edge, pixels (never decreases).
    pub cam_x: i32,
    /// Largest x (pixels) this episode.
    pub max_x: i32,
    /// First spawn of the level not yet placed.
    pub next_spawn: u32,
    /// Tics this episode.
    pub tic: u32,
    /// Episode number of this env.
    pub episode: u32,
    /// Agent steps this episode.
    pub length: u32,
    /// Sum of rewards this episode.
    pub ep_return: f32,
    /// Skidding (direction held against the motion, on the ground).
    pub skid: u32,
    /// Enemy slots.
    pub enemies: [Enemy; MAX_ENEMIES as usize],
}

impl PlatState {
    /// Mario's x in pixels (the distance metric).
    pub fn x_px(&self) -> i32 {
        self.x >> SUB_BITS
    }
    /// Mario's y in pixels (sprite top; 0 is the top of the screen).
    pub fn y_px(&self) -> i32 {
        self.y >> SUB_BITS
    }
}

/// A level made ready for both paths: the level buffer's words and the params.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The parsed level.
    pub level: level::Level,
    /// Tiles (column-major, 16 bytes a column) then the spawn list (`tx | ty << 16 | kind << 24`).
    pub level_words: Vec<u32>,
    /// The gfx buffer (palette, taps, tile and sprite pixels).
    pub gfx_words: Vec<u32>,
    /// Params of the batch (seed 0 until `reset`).
    pub params: PlatParams,
}

impl Prepared {
    /// The CPU twin's view of the shaders' read-only bindings.
    pub fn kernels(&self) -> cpu::Kernels<'_> {
        cpu::Kernels {
            params: &self.params,
            level: &self.level_words,
            level_bytes: bytemuck::cast_slice(&self.level_words),
            gfx: &self.gfx_words,
            gfx_bytes: bytemuck::cast_slice(&self.gfx_words),
        }
    }
}

/// Check `cfg` for the platformer and prepare its level for `num_envs` envs.
pub fn prepare(cfg: &EnvConfig, num_envs: usize) -> Result<Prepared> {
    if cfg.kind != EnvKind::Platformer {
        return Err(Error::config(format!(
            "platformer::prepare got a {} config",
            cfg.kind
        )));
    }
    let defaults = EnvConfig::default();
    if cfg.noise != defaults.noise {
        return Err(Error::config(
            "--noise is a maze setting; the platformer has no noise distractor",
        ));
    }
    if cfg.task != defaults.task {
        return Err(Error::config(format!(
            "--task {:?} is a maze setting; the platformer's levels are chosen with --level",
            cfg.task
        )));
    }
    if cfg.map != defaults.map {
        return Err(Error::config(format!(
            "--map {:?} is a maze setting; the platformer loads level files with --level",
            cfg.map
        )));
    }
    let reward_mode = match cfg.reward.as_str() {
        "none" => REWARD_NONE,
        "distance" => REWARD_DISTANCE,
        other => {
            return Err(Error::config(format!(
                "unknown platformer reward {other:?} (known: none, distance)"
            )));
        }
    };
    if !cfg.living_penalty.is_finite() {
        return Err(Error::config(format!(
            "living penalty {} is not a finite number",
            cfg.living_penalty
        )));
    }
    let repeat = cfg.action_repeat.unwrap_or(6);
    if repeat == 0 {
        return Err(Error::config("action repeat must be at least 1"));
    }
    if num_envs == 0 || num_envs > u32::MAX as usize / PAIRS as usize {
        return Err(Error::config(format!(
            "{num_envs} platformer envs: the number of envs must be 1..={}",
            u32::MAX / PAIRS
        )));
    }
    let lvl = level::load(&cfg.level)?;
    let timeout = cfg.timeout_tics.unwrap_or(lvl.timer_tics());
    if timeout == 0 {
        return Err(Error::config("the time limit must be at least 1 tic"));
    }
    let mut level_words: Vec<u32> = bytemuck::pod_collect_to_vec(&lvl.tiles);
    let spawn_offset = level_words.len() as u32;
    level_words.extend(lvl.spawns.iter().map(|s| s.tx | s.ty << 16 | s.kind << 24));
    let (sx, sy) = lvl.start;
    let params = PlatParams {
        num_envs: num_envs as u32,
        seed: 0,
        action_repeat: repeat,
        timeout_tics: timeout,
        level_w: lvl.width as u32,
        flag_px: lvl.flag_px(),
        num_spawns: lvl.spawns.len() as u32,
        spawn_offset,
        start_x: (sx as i32 * 16 + 8) * SUB_ONE,
        start_y: sy as i32 * 16 * SUB_ONE,
        reward_mode,
        no_reward: cfg.no_reward as u32,
        living_penalty: cfg.living_penalty,
        summary_cap: (num_envs as u32).saturating_mul(SUMMARY_STEPS),
        pad0: 0,
        pad1: 0,
    };
    let gfx_words = gfx::gfx_words(&lvl);
    Ok(Prepared {
        level: lvl,
        level_words,
        gfx_words,
        params,
    })
}

/// The spec of a prepared batch.
pub fn spec(p: &Prepared) -> EnvSpec {
    EnvSpec {
        kind: EnvKind::Platformer,
        num_envs: p.params.num_envs as usize,
        num_actions: NUM_ACTIONS as usize,
        action_names: ACTION_NAMES.to_vec(),
        action_repeat: p.params.action_repeat,
        max_episode_tics: p.params.timeout_tics,
    }
}

/// Build `num_envs` platformer envs of `cfg` on `backend` (reset under seed 0).
pub fn make(cfg: &EnvConfig, backend: &Backend, num_envs: usize) -> Result<Box<dyn VecEnv>> {
    let prepared = prepare(cfg, num_envs)?;
    let mut env: Box<dyn VecEnv> = match backend {
        Backend::Cpu => Box::new(cpu::CpuPlatformer::new(prepared)),
        Backend::Wgpu(ctx) => Box::new(gpu::GpuPlatformer::new(ctx.clone(), prepared)?),
    };
    env.reset(0)?;
    Ok(env)
}
