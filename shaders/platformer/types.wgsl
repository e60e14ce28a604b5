// Platformer: constants and structs shared by step.wgsl and render.wgsl.
// Twins: src/env/platformer/mod.rs (structs, constants), level.rs (tile ids), gfx.rs (gfx
// offsets). A test compares every constant here with its Rust twin.

// --- Units: positions and speeds in 1/4096 unit (pixel) per tic; 60 tics per second. ---
const SUB_BITS: u32 = 12u;
const SUB_ONE: i32 = 4096;

// Horizontal motion (Super Mario Bros. values, units of 1/4096 px per tic).
const MAX_WALK: i32 = 0x1900;      // 1.5625 px/tic
const MAX_RUN: i32 = 0x2900;       // 2.5625 px/tic (B held)
const ACC_WALK: i32 = 0x98;
const ACC_RUN: i32 = 0xE4;
const DEC_RELEASE: i32 = 0xD0;     // no direction held, or above the allowed speed
const DEC_SKID: i32 = 0x1A0;       // direction against the motion, on the ground
const AIR_BRAKE: i32 = 0xE4;       // direction against the motion, in the air
// Vertical motion.
const RUN_JUMP_SPEED: i32 = 0x2400; // |vx| at or above this at take-off: running jump
const JUMP_V_WALK: i32 = 0x4000;
const JUMP_V_RUN: i32 = 0x4800;
const G_HELD: i32 = 0x220;          // gravity while rising with A held since take-off
const G_FALL: i32 = 0x700;          // gravity otherwise
const MAX_FALL: i32 = 0x4800;
const STOMP_V: i32 = 0x3800;        // bounce off a stomped enemy
const ENEMY_SPEED: i32 = 0x800;     // 0.5 px/tic

// Hit boxes, in pixels, relative to the 16×16 sprite's top-left corner.
const MARIO_BOX_X: i32 = 2;
const MARIO_BOX_W: i32 = 12;
const MARIO_SIDE_Y: i32 = 8;        // the one sprite row whose tiles block Mario sideways (SMB)
const MARIO_FALL_SIDE_Y: i32 = 11;  // a second one while not rising (feet > 4 px in: a wall)
const ENEMY_BOX_X: i32 = 2;
const ENEMY_BOX_W: i32 = 12;
const ENEMY_BOX_Y: i32 = 4;
const STOMP_DEPTH: i32 = 8;         // Mario's feet at most this far into the enemy's box

// Screen and camera.
const SCREEN_W: i32 = 256;
const SCREEN_H: i32 = 240;
const CAM_PUSH: i32 = 112;          // Mario's x - camera x beyond which the camera follows
const SPAWN_AHEAD: i32 = 16;        // enemies appear this far right of the screen
const MAP_ROWS: i32 = 15;

// Enemies.
const MAX_ENEMIES: u32 = 8u;
const KIND_GOOMBA: u32 = 1u;
const KIND_KOOPA: u32 = 2u;
const MODE_EMPTY: u32 = 0u;
const MODE_WALK: u32 = 1u;
const MODE_SQUASHED: u32 = 2u;
const WAKE_MAX: u32 = 32u;          // a new enemy waits rng_below(.., WAKE_MAX) tics
const SQUASH_TICS: u32 = 30u;

// Buttons.
const BTN_RIGHT: u32 = 1u;
const BTN_LEFT: u32 = 2u;
const BTN_DOWN: u32 = 4u;
const BTN_UP: u32 = 8u;
const BTN_A: u32 = 16u;
const BTN_B: u32 = 32u;
const NUM_ACTIONS: u32 = 14u;

// Death causes (EpisodeSummary.cause) and tic events.
const CAUSE_NONE: u32 = 0u;
const CAUSE_PIT: u32 = 1u;
const CAUSE_GOOMBA: u32 = 2u;
const CAUSE_KOOPA: u32 = 3u;
const EVENT_FLAG: u32 = 16u;

// Rewards.
const REWARD_NONE: u32 = 0u;
const REWARD_DISTANCE: u32 = 1u;

// Graphic tile ids (level.rs `tile`).
const TILE_SOLID_FROM: u32 = 40u;

// Sprites (gfx.rs `sprite`).
const SPR_MARIO_STAND: u32 = 0u;
const SPR_MARIO_WALK1: u32 = 1u;
const SPR_MARIO_JUMP: u32 = 3u;
const SPR_MARIO_SKID: u32 = 4u;
const SPR_GOOMBA: u32 = 5u;
const SPR_GOOMBA_FLAT: u32 = 6u;
const SPR_KOOPA1: u32 = 7u;
const SPR_KOOPA_SHELL: u32 = 9u;

// Observation.
const FRAME: u32 = 42u;
const STACK: u32 = 4u;
const FRAME_WORDS: u32 = 441u;      // 42 * 42 / 4
const OBS_WORDS: u32 = 1764u;       // STACK * FRAME_WORDS
const PAIRS: u32 = 21u;             // render threads per env: one per pair of rows (84 bytes)
const PAIR_WORDS: u32 = 21u;
const CROP_X: i32 = 8;
const CROP_Y: i32 = 24;
const COEF_ONE: u32 = 2048u;

// gfx buffer word offsets (gfx.rs).
const GFX_PALETTE: u32 = 0u;
const GFX_TAPS_X: u32 = 16u;
const GFX_TAPS_Y: u32 = 58u;
const GFX_INV_X: u32 = 100u;
const GFX_SPRITES: u32 = 384u;
const GFX_QUADS: u32 = 1024u;       // GFX_SPRITES + 10 * 64

struct PlatParams {
    num_envs: u32,
    seed: u32,
    action_repeat: u32,
    timeout_tics: u32,
    level_w: u32,          // tiles
    flag_px: i32,          // x of the flag pole
    num_spawns: u32,
    spawn_offset: u32,     // word offset of the spawn list in `level`
    start_x: i32,          // sub-units
    start_y: i32,
    reward_mode: u32,
    no_reward: u32,
    living_penalty: f32,
    summary_cap: u32,
    pad0: u32,
    pad1: u32,
}

struct Enemy {
    x: i32,                // sub-units, sprite top-left
    y: i32,
    vx: i32,
    vy: i32,
    kind: u32,
    mode: u32,
    timer: u32,            // MODE_WALK: tics left before it starts walking; MODE_SQUASHED: tics left
    on_ground: u32,
}

struct PlatState {
    x: i32,                // Mario's sprite top-left, sub-units
    y: i32,
    vx: i32,
    vy: i32,
    on_ground: u32,
    jumping: u32,          // 1 from take-off while A stays held
    a_prev: u32,           // A was held in the previous tic
    facing: u32,           // 0 right, 1 left
    cam_x: i32,            // camera's left edge, pixels
    max_x: i32,            // largest x (pixels) this episode
    next_spawn: u32,       // first spawn of the level not yet placed
    tic: u32,              // tics this episode
    episode: u32,
    length: u32,           // agent steps this episode
    ep_return: f32,
    skid: u32,             // 1 while the held direction is against the motion, on the ground
    enemies: array<Enemy, 8>,
}
