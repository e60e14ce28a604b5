//! The CPU twin of `shaders/platformer/step.wgsl` and `render.wgsl`: the same functions with
//! the same names, in the same order, doing the same integer (and f32 add-only) arithmetic,
//! so that every state field and every observation byte equals the shader's. The batch loop
//! runs envs on `std::thread::scope` threads; each env's step and render are independent of
//! the others', as on the device.

use std::borrow::Cow;

use bytemuck::Zeroable;

use super::*;
use crate::env::rng::{rng_below, rng_key};
use crate::env::{
    EpisodeSummary, FLAG_SUCCESS, FLAG_TERMINATED, FLAG_TRUNCATED, OBS_BYTES, StepView, VecEnv,
};

/// What the kernels read besides the state: the twin of the shaders' read-only bindings.
#[derive(Clone, Copy)]
pub struct Kernels<'a> {
    /// `params`.
    pub params: &'a PlatParams,
    /// `level` (tiles, then spawns).
    pub level: &'a [u32],
    /// `level` as bytes.
    pub level_bytes: &'a [u8],
    /// `gfx`.
    pub gfx: &'a [u32],
    /// `gfx` as bytes.
    pub gfx_bytes: &'a [u8],
}

/// The outputs of one env's step (the twin of the step shader's writes).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepOut {
    /// `rewards[e]`.
    pub reward: f32,
    /// `terminated_out[e]`.
    pub terminated: u32,
    /// `truncated_out[e]`.
    pub truncated: u32,
}

const ACTION_TABLE: [u32; 14] = [
    0,
    BTN_UP,
    BTN_DOWN,
    BTN_LEFT,
    BTN_LEFT | BTN_A,
    BTN_LEFT | BTN_B,
    BTN_LEFT | BTN_A | BTN_B,
    BTN_RIGHT,
    BTN_RIGHT | BTN_A,
    BTN_RIGHT | BTN_B,
    BTN_RIGHT | BTN_A | BTN_B,
    BTN_A,
    BTN_B,
    BTN_A | BTN_B,
];

/// Buttons of each of the 14 actions.
#[inline]
pub fn action_buttons(a: u32) -> u32 {
    ACTION_TABLE[a as usize]
}

#[inline]
fn select<T>(f: T, t: T, cond: bool) -> T {
    if cond { t } else { f }
}

impl<'a> Kernels<'a> {
    // ---------------------------------------------------------------- step.wgsl twins

    /// Is the map tile at (column, row) solid?
    #[inline]
    pub fn solid(&self, tx: i32, ty: i32) -> bool {
        if tx < 0 || tx >= self.params.level_w as i32 {
            return true;
        }
        if !(0..MAP_ROWS).contains(&ty) {
            return false;
        }
        let i = tx as u32 * 16 + ty as u32;
        let id = self.level_bytes[i as usize] as u32; // = (level[i >> 2] >> ((i & 3) * 8)) & 0xff
        id >= TILE_SOLID_FROM
    }

    #[inline]
    fn rows_solid(&self, col: i32, top: i32, bottom: i32) -> bool {
        self.solid(col, top >> 4) || self.solid(col, bottom >> 4)
    }

    #[inline]
    fn cols_solid(&self, row: i32, left: i32, right: i32) -> bool {
        self.solid(left >> 4, row) || self.solid(right >> 4, row)
    }

    #[inline]
    fn move_x(&self, x: i32, y: i32, vx: i32, bx: i32, bw: i32, sy0: i32, sy1: i32) -> [i32; 2] {
        let nx = x + vx;
        let top = (y >> SUB_BITS) + sy0;
        let bottom = (y >> SUB_BITS) + sy1;
        if vx > 0 {
            let col = ((nx + (bx + bw) * SUB_ONE - 1) >> SUB_BITS) >> 4;
            if self.rows_solid(col, top, bottom) {
                return [(col * 16 - bx - bw) * SUB_ONE, 1];
            }
        } else if vx < 0 {
            let col = ((nx + bx * SUB_ONE) >> SUB_BITS) >> 4;
            if self.rows_solid(col, top, bottom) {
                return [(col * 16 + 16 - bx) * SUB_ONE, 1];
            }
        }
        [nx, 0]
    }

    #[inline]
    fn move_y(&self, x: i32, y: i32, vy: i32, bx: i32, bw: i32) -> [i32; 3] {
        let ny = y + vy;
        let left = (x + bx * SUB_ONE) >> SUB_BITS;
        let right = (x + (bx + bw) * SUB_ONE - 1) >> SUB_BITS;
        if vy > 0 {
            let row = ((ny + 16 * SUB_ONE - 1) >> SUB_BITS) >> 4;
            if self.cols_solid(row, left, right) {
                return [(row * 16 - 16) * SUB_ONE, 1, 0];
            }
        } else if vy < 0 {
            let row = (ny >> SUB_BITS) >> 4;
            if self.cols_solid(row, left, right) {
                return [(row * 16 + 16) * SUB_ONE, 0, 1];
            }
        }
        [ny, 0, 0]
    }

    /// One tic of Mario: walk / run / skid, jump, gravity, tile collisions, camera.
    pub fn mario_tic(&self, s: &mut PlatState, buttons: u32) {
        let a = (buttons & BTN_A) != 0;
        let b = (buttons & BTN_B) != 0;
        let mut dir = 0;
        if (buttons & BTN_RIGHT) != 0 {
            dir = 1;
        } else if (buttons & BTN_LEFT) != 0 {
            dir = -1;
        }
        let max_speed = select(MAX_WALK, MAX_RUN, b);
        let acc = select(ACC_WALK, ACC_RUN, b);
        let mut vx = s.vx;
        s.skid = 0;
        if s.on_ground != 0 {
            if dir == 0 {
                vx = toward_zero(vx, DEC_RELEASE);
            } else if vx * dir < 0 {
                vx = toward_zero(vx, DEC_SKID);
                s.skid = 1;
            } else {
                let mut speed = vx.abs();
                if speed < max_speed {
                    speed = (speed + acc).min(max_speed);
                } else if speed > max_speed {
                    speed = (speed - DEC_RELEASE).max(max_speed);
                }
                vx = dir * speed;
            }
        } else if dir != 0 {
            if vx * dir < 0 {
                vx += dir * AIR_BRAKE;
            } else {
                let mut speed = vx.abs();
                if speed < MAX_WALK {
                    speed = (speed + ACC_WALK).min(MAX_WALK);
                }
                vx = dir * speed;
            }
        }
        if dir != 0 {
            s.facing = select(0, 1, dir < 0);
        }
        if s.on_ground != 0 && a && s.a_prev == 0 {
            s.vy = -select(JUMP_V_WALK, JUMP_V_RUN, vx.abs() >= RUN_JUMP_SPEED);
            s.jumping = 1;
            s.on_ground = 0;
        }
        if !a {
            s.jumping = 0;
        }
        let g = select(G_FALL, G_HELD, s.jumping != 0 && s.vy < 0);
        s.vy = (s.vy + g).min(MAX_FALL);
        let mx = self.move_x(
            s.x,
            s.y,
            vx,
            MARIO_BOX_X,
            MARIO_BOX_W,
            MARIO_SIDE_Y,
            select(MARIO_SIDE_Y, MARIO_FALL_SIDE_Y, s.vy >= 0),
        );
        let mut x = mx[0];
        if mx[1] != 0 {
            vx = 0;
        }
        let cam_sub = s.cam_x * SUB_ONE;
        if x < cam_sub {
            x = cam_sub;
            if vx < 0 {
                vx = 0;
            }
        }
        let right_end = (self.params.level_w as i32 * 16 - 16) * SUB_ONE;
        if x > right_end {
            x = right_end;
            if vx > 0 {
                vx = 0;
            }
        }
        s.x = x;
        s.vx = vx;
        let my = self.move_y(x, s.y, s.vy, MARIO_BOX_X, MARIO_BOX_W);
        s.y = my[0];
        if my[1] != 0 {
            s.vy = 0;
            s.on_ground = 1;
            s.jumping = 0;
        } else {
            s.on_ground = 0;
            if my[2] != 0 {
                s.vy = 0;
            }
        }
        s.a_prev = select(0, 1, a);
        let px = x >> SUB_BITS;
        if px - s.cam_x > CAM_PUSH {
            s.cam_x = (px - CAM_PUSH).min(self.params.level_w as i32 * 16 - SCREEN_W);
        }
    }

    /// Place the level's next enemies once the camera is near them.
    pub fn spawn_enemies(&self, s: &mut PlatState, env: u32) {
        loop {
            if s.next_spawn >= self.params.num_spawns {
                break;
            }
            let sp = self.level[(self.params.spawn_offset + s.next_spawn) as usize];
            let tx = (sp & 0xffff) as i32;
            if tx * 16 >= s.cam_x + SCREEN_W + SPAWN_AHEAD {
                break;
            }
            let mut slot = MAX_ENEMIES;
            for i in 0..MAX_ENEMIES {
                if s.enemies[i as usize].mode == MODE_EMPTY {
                    slot = i;
                    break;
                }
            }
            if slot == MAX_ENEMIES {
                break;
            }
            let key = rng_key(self.params.seed, env, s.episode, s.tic);
            let mut en = Enemy::default();
            en.x = tx * 16 * SUB_ONE;
            en.y = ((sp >> 16) & 0xff) as i32 * 16 * SUB_ONE;
            en.vx = -ENEMY_SPEED;
            en.vy = 0;
            en.kind = sp >> 24;
            en.mode = MODE_WALK;
            en.timer = rng_below(key, s.next_spawn, WAKE_MAX);
            en.on_ground = 0;
            s.enemies[slot as usize] = en;
            s.next_spawn += 1;
        }
    }

    /// One tic of enemy slot `i`.
    pub fn enemy_tic(&self, s: &mut PlatState, i: u32) {
        let mut en = s.enemies[i as usize];
        if en.mode == MODE_SQUASHED {
            en.timer -= 1;
            if en.timer == 0 {
                en.mode = MODE_EMPTY;
            }
            s.enemies[i as usize] = en;
            return;
        }
        if en.mode != MODE_WALK {
            return;
        }
        en.vy = (en.vy + G_FALL).min(MAX_FALL);
        let my = self.move_y(en.x, en.y, en.vy, 0, 16);
        en.y = my[0];
        en.on_ground = 0;
        if my[1] != 0 {
            en.vy = 0;
            en.on_ground = 1;
        } else if my[2] != 0 {
            en.vy = 0;
        }
        if en.timer > 0 {
            en.timer -= 1;
        } else {
            if en.kind == KIND_KOOPA && en.on_ground != 0 {
                let ex = en.x >> SUB_BITS;
                let ahead = select(ex - 1, ex + 16, en.vx > 0);
                let below = ((en.y >> SUB_BITS) + 16) >> 4;
                if !self.solid(ahead >> 4, below) {
                    en.vx = -en.vx;
                }
            }
            let mx = self.move_x(en.x, en.y, en.vx, 0, 16, 0, 15);
            en.x = mx[0];
            if mx[1] != 0 {
                en.vx = -en.vx;
            }
        }
        if (en.y >> SUB_BITS) >= SCREEN_H || (en.x >> SUB_BITS) + 16 <= s.cam_x {
            en.mode = MODE_EMPTY;
        }
        s.enemies[i as usize] = en;
    }

    /// Mario against the enemies; the cause of death or [`CAUSE_NONE`].
    pub fn interact(&self, s: &mut PlatState) -> u32 {
        let mx = (s.x >> SUB_BITS) + MARIO_BOX_X;
        let my = s.y >> SUB_BITS;
        let mut stomped = false;
        let mut walking = 0u32;
        for i in 0..MAX_ENEMIES {
            walking |= select(0, 1, s.enemies[i as usize].mode == MODE_WALK) << i;
        }
        while walking != 0 {
            let i = walking.trailing_zeros() as usize;
            walking &= walking - 1;
            let en = s.enemies[i];
            let ex = (en.x >> SUB_BITS) + ENEMY_BOX_X;
            let ey = (en.y >> SUB_BITS) + ENEMY_BOX_Y;
            if mx < ex + ENEMY_BOX_W
                && ex < mx + MARIO_BOX_W
                && my < ey + (16 - ENEMY_BOX_Y)
                && ey < my + 16
            {
                if stomped || (s.vy > 0 && my + 16 <= ey + STOMP_DEPTH) {
                    s.enemies[i].mode = MODE_SQUASHED;
                    s.enemies[i].timer = SQUASH_TICS;
                    stomped = true;
                } else {
                    return select(CAUSE_GOOMBA, CAUSE_KOOPA, en.kind == KIND_KOOPA);
                }
            }
        }
        if stomped {
            s.vy = -STOMP_V;
            s.jumping = s.a_prev;
            s.on_ground = 0;
        }
        CAUSE_NONE
    }

    /// One engine tic: a cause of death, [`EVENT_FLAG`], or 0.
    pub fn tic(&self, s: &mut PlatState, buttons: u32, env: u32) -> u32 {
        self.mario_tic(s, buttons);
        self.spawn_enemies(s, env);
        let mut used = 0u32;
        for i in 0..MAX_ENEMIES {
            used |= select(0, 1, s.enemies[i as usize].mode != MODE_EMPTY) << i;
        }
        while used != 0 {
            self.enemy_tic(s, used.trailing_zeros());
            used &= used - 1;
        }
        s.tic += 1;
        let px = s.x >> SUB_BITS;
        s.max_x = s.max_x.max(px);
        let cause = self.interact(s);
        if cause != CAUSE_NONE {
            return cause;
        }
        if (s.y >> SUB_BITS) >= SCREEN_H {
            return CAUSE_PIT;
        }
        if px + MARIO_BOX_X + MARIO_BOX_W - 1 >= self.params.flag_px {
            return EVENT_FLAG;
        }
        0
    }

    /// The first state of `episode` of `env`.
    pub fn reset_state(&self, env: u32, episode: u32) -> PlatState {
        let mut s = PlatState::zeroed();
        s.x = self.params.start_x;
        s.y = self.params.start_y;
        s.episode = episode;
        let px = s.x >> SUB_BITS;
        s.cam_x = (px - CAM_PUSH).clamp(0, self.params.level_w as i32 * 16 - SCREEN_W);
        s.max_x = px;
        let below = ((s.y >> SUB_BITS) + 16) >> 4;
        s.on_ground = select(
            0,
            1,
            self.cols_solid(below, px + MARIO_BOX_X, px + MARIO_BOX_X + MARIO_BOX_W - 1),
        );
        self.spawn_enemies(&mut s, env);
        s
    }

    /// `reset_main` for env `e`.
    pub fn reset_main(&self, e: u32, state: &mut PlatState, out: &mut StepOut) {
        *state = self.reset_state(e, 0);
        *out = StepOut::default();
    }

    /// `step_main` for env `e`: `cur` is `states[e]`, `fin` is `states[num_envs + e]`.
    pub fn step_main(
        &self,
        e: u32,
        action: u32,
        cur: &mut PlatState,
        fin: &mut PlatState,
        out: &mut StepOut,
    ) -> Option<EpisodeSummary> {
        let mut s = *cur;
        let mut a = action;
        if a >= NUM_ACTIONS {
            a = 0;
        }
        let buttons = action_buttons(a);
        let x0 = s.x >> SUB_BITS;
        let mut lp = 0.0f32;
        let mut event = 0u32;
        let mut truncated = 0u32;
        for _t in 0..self.params.action_repeat {
            event = self.tic(&mut s, buttons, e);
            lp += self.params.living_penalty;
            if event != 0 {
                break;
            }
            if s.tic >= self.params.timeout_tics {
                truncated = 1;
                break;
            }
        }
        let mut reward = lp;
        if self.params.reward_mode == REWARD_DISTANCE {
            reward = ((s.x >> SUB_BITS) - x0) as f32 + lp;
        }
        if self.params.no_reward != 0 {
            reward = 0.0;
        }
        s.ep_return += reward;
        s.length += 1;
        let terminated = select(0, 1, event != 0);
        out.reward = reward;
        out.terminated = terminated;
        out.truncated = truncated;
        let mut summary = None;
        if terminated != 0 || truncated != 0 {
            let mut flags = FLAG_TRUNCATED;
            let mut cause = CAUSE_NONE;
            if event == EVENT_FLAG {
                flags = FLAG_SUCCESS | FLAG_TERMINATED;
            } else if terminated != 0 {
                flags = FLAG_TERMINATED;
                cause = event;
            }
            summary = Some(EpisodeSummary {
                env: e,
                episode: s.episode,
                episode_return: s.ep_return,
                length: s.length,
                flags,
                visited: 0,
                metric: s.max_x,
                cause,
            });
            *fin = s;
            s = self.reset_state(e, s.episode + 1);
        }
        *cur = s;
        summary
    }

    // -------------------------------------------------------------- render.wgsl twins

    #[inline]
    fn gfx_byte(&self, i: u32) -> u32 {
        self.gfx_bytes[i as usize] as u32 // = (gfx[i >> 2] >> ((i & 3) * 8)) & 0xff
    }

    /// The sprites of state `m`: enemies first, Mario last.
    pub fn collect_sprites(&self, m: &PlatState, sp: &mut Sprites) {
        sp.num_sprites = 0;
        let t = (m.tic >> 3) as i32 & 1;
        for i in 0..MAX_ENEMIES as usize {
            let en = m.enemies[i];
            if en.mode == MODE_EMPTY {
                continue;
            }
            let mut id = SPR_GOOMBA as i32;
            let mut flip = t;
            if en.kind == KIND_KOOPA {
                id = SPR_KOOPA1 as i32 + t;
                flip = select(0, 1, en.vx > 0);
                if en.mode == MODE_SQUASHED {
                    id = SPR_KOOPA_SHELL as i32;
                }
            } else if en.mode == MODE_SQUASHED {
                id = SPR_GOOMBA_FLAT as i32;
                flip = 0;
            }
            sp.sprites[sp.num_sprites] = [en.x >> SUB_BITS, en.y >> SUB_BITS, id, flip];
            sp.num_sprites += 1;
        }
        let mut id = SPR_MARIO_STAND as i32;
        if m.on_ground == 0 {
            id = SPR_MARIO_JUMP as i32;
        } else if m.skid != 0 {
            id = SPR_MARIO_SKID as i32;
        } else if m.vx != 0 {
            id = SPR_MARIO_WALK1 as i32 + ((m.x >> (SUB_BITS + 3)) & 1);
        }
        sp.sprites[sp.num_sprites] = [m.x >> SUB_BITS, m.y >> SUB_BITS, id, m.facing as i32];
        sp.num_sprites += 1;
    }

    /// The map's pixel at (wx, wy) with its right, lower and lower-right neighbours.
    #[inline(always)]
    fn map_quad(&self, wx: i32, wy: i32) -> u32 {
        self.gfx[(GFX_QUADS + wy as u32 * self.params.level_w * 16 + wx as u32) as usize]
    }

    /// Grey of the world pixel (wx, wy): the map, then the sprites over it.
    pub fn pixel(&self, sp: &Sprites, wx: i32, wy: i32) -> u32 {
        let mut g = self.map_quad(wx, wy) & 0xff;
        for k in 0..sp.num_sprites {
            let s = sp.sprites[k];
            let dx = wx - s[0];
            let dy = wy - s[1];
            if (dx as u32) < 16 && (dy as u32) < 16 {
                let fx = select(dx, 15 - dx, s[3] != 0);
                let sc =
                    self.gfx_byte(GFX_SPRITES * 4 + s[2] as u32 * 256 + dy as u32 * 16 + fx as u32);
                if sc != 0 {
                    g = self.gfx[(GFX_PALETTE + sc) as usize];
                }
            }
        }
        g
    }

    /// Observation rows 2p and 2p + 1 of state `m`, packed 4 pixels a word: every column
    /// from the map alone, then again with the sprites the columns whose taps reach one.
    pub fn render_pair(&self, m: &PlatState, p: u32, sp: &mut Sprites) -> [u32; 21] {
        let mut out = [0u32; 21];
        self.collect_sprites(m, sp);
        let cam = m.cam_x;
        for r in 0..2u32 {
            let oy = 2 * p + r;
            let ty = self.gfx[(GFX_TAPS_Y + oy) as usize];
            let wy1 = ty >> 16;
            let ya = CROP_Y + (ty & 0xffff) as i32;
            for ox in 0..FRAME {
                let tx = self.gfx[(GFX_TAPS_X + ox) as usize];
                let xa = cam + CROP_X + (tx & 0xffff) as i32;
                let q = self.map_quad(xa, ya);
                let v = bilinear(
                    q & 0xff,
                    (q >> 8) & 0xff,
                    (q >> 16) & 0xff,
                    q >> 24,
                    tx >> 16,
                    wy1,
                );
                let i = r * FRAME + ox;
                out[(i >> 2) as usize] |= v << ((i & 3) * 8);
            }
            for k in 0..sp.num_sprites {
                let spr = sp.sprites[k];
                let c0 = spr[0] - cam - CROP_X;
                let lo = self.gfx[(GFX_INV_X + (c0 - 1).clamp(0, 256) as u32) as usize];
                let mut hi = self.gfx[(GFX_INV_X + (c0 + 16).clamp(0, 256) as u32) as usize];
                hi = select(lo, hi, spr[1] <= ya + 1 && ya < spr[1] + 16);
                for ox in lo..hi {
                    let tx = self.gfx[(GFX_TAPS_X + ox) as usize];
                    let xa = cam + CROP_X + (tx & 0xffff) as i32;
                    let v = bilinear(
                        self.pixel(sp, xa, ya),
                        self.pixel(sp, xa + 1, ya),
                        self.pixel(sp, xa, ya + 1),
                        self.pixel(sp, xa + 1, ya + 1),
                        tx >> 16,
                        wy1,
                    );
                    let i = r * FRAME + ox;
                    let sh = (i & 3) * 8;
                    out[(i >> 2) as usize] = (out[(i >> 2) as usize] & !(0xff << sh)) | (v << sh);
                }
            }
        }
        out
    }

    /// `render_main` for one env: all its row pairs. `obs` and `final_obs` are that env's
    /// `OBS_BYTES`; `done` is `terminated_in[e] | truncated_in[e]`.
    pub fn render_env(
        &self,
        cur: &PlatState,
        fin: &PlatState,
        done: u32,
        obs: &mut [u8],
        final_obs: &mut [u8],
        sp: &mut Sprites,
    ) {
        const FB: usize = (FRAME_WORDS * 4) as usize;
        const PB: usize = (PAIR_WORDS * 4) as usize;
        for p in 0..PAIRS {
            let base = (p * PAIR_WORDS * 4) as usize;
            if done != 0 {
                for f in 0..(STACK - 1) as usize {
                    let (src, dst) = (base + (f + 1) * FB, base + f * FB);
                    final_obs[dst..dst + PB].copy_from_slice(&obs[src..src + PB]);
                    obs[dst..dst + PB].fill(0);
                }
                let last = self.render_pair(fin, p, sp);
                let dst = base + (STACK - 1) as usize * FB;
                final_obs[dst..dst + PB].copy_from_slice(bytemuck::cast_slice(&last));
            } else {
                for f in 0..(STACK - 1) as usize {
                    let (src, dst) = (base + (f + 1) * FB, base + f * FB);
                    obs.copy_within(src..src + PB, dst);
                }
            }
            let frame = self.render_pair(cur, p, sp);
            let dst = base + (STACK - 1) as usize * FB;
            obs[dst..dst + PB].copy_from_slice(bytemuck::cast_slice(&frame));
        }
    }
}

/// OpenCV-style fixed-point bilinear: 11-bit weights, horizontal then vertical, rounded.
#[inline(always)]
fn bilinear(a: u32, b: u32, c: u32, d: u32, wx1: u32, wy1: u32) -> u32 {
    let top = a * (COEF_ONE - wx1) + b * wx1;
    let bottom = c * (COEF_ONE - wx1) + d * wx1;
    (top * (COEF_ONE - wy1) + bottom * wy1 + (1 << 21)) >> 22
}

#[inline]
fn toward_zero(v: i32, d: i32) -> i32 {
    if v > 0 {
        return (v - d).max(0);
    }
    (v + d).min(0)
}

/// The render shader's private sprite lists.
#[derive(Debug, Clone, Default)]
pub struct Sprites {
    sprites: [[i32; 4]; 9],
    num_sprites: usize,
}

impl Sprites {
    /// The sprites collected by the last `collect_sprites`: (x, y, sprite id, mirrored).
    pub fn list(&self) -> &[[i32; 4]] {
        &self.sprites[..self.num_sprites]
    }
}

/// The platformer on the CPU.
pub struct CpuPlatformer {
    prepared: Prepared,
    spec: EnvSpec,
    /// `states[0..n]` current, `states[n..2n]` the last finished state of each env.
    states: Vec<PlatState>,
    outs: Vec<StepOut>,
    obs: Vec<u8>,
    final_obs: Vec<u8>,
    finished: Vec<EpisodeSummary>,
    threads: usize,
}

impl CpuPlatformer {
    /// A batch of `prepared.params.num_envs` envs (call `reset` before stepping).
    pub fn new(prepared: Prepared) -> Self {
        let n = prepared.params.num_envs as usize;
        let spec = spec(&prepared);
        let threads = std::thread::available_parallelism()
            .map(|t| t.get())
            .unwrap_or(1)
            .min(n.div_ceil(32))
            .max(1);
        CpuPlatformer {
            prepared,
            spec,
            states: vec![PlatState::zeroed(); 2 * n],
            outs: vec![StepOut::default(); n],
            obs: vec![0; n * OBS_BYTES],
            final_obs: vec![0; n * OBS_BYTES],
            finished: Vec::new(),
            threads,
        }
    }

    /// Use at most `threads` threads (1 = the calling thread only).
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// The prepared level and params.
    pub fn prepared(&self) -> &Prepared {
        &self.prepared
    }

    /// The current state of each env.
    pub fn states(&self) -> &[PlatState] {
        &self.states[..self.spec.num_envs]
    }

    /// Run `f(kernels, first_env, cur, fin, outs, obs, final_obs)` over chunks of envs in
    /// parallel and collect what each chunk returns.
    fn par_chunks<F>(&mut self, f: F) -> Vec<EpisodeSummary>
    where
        F: Fn(
                &Kernels<'_>,
                usize,
                &mut [PlatState],
                &mut [PlatState],
                &mut [StepOut],
                &mut [u8],
                &mut [u8],
                &mut Vec<EpisodeSummary>,
            ) + Sync,
    {
        let n = self.spec.num_envs;
        let k = self.prepared.kernels();
        let (cur, fin) = self.states.split_at_mut(n);
        let per = n.div_ceil(self.threads);
        let mut out = Vec::new();
        if self.threads == 1 {
            f(
                &k,
                0,
                cur,
                fin,
                &mut self.outs,
                &mut self.obs,
                &mut self.final_obs,
                &mut out,
            );
            return out;
        }
        std::thread::scope(|scope| {
            let handles: Vec<_> = cur
                .chunks_mut(per)
                .zip(fin.chunks_mut(per))
                .zip(self.outs.chunks_mut(per))
                .zip(self.obs.chunks_mut(per * OBS_BYTES))
                .zip(self.final_obs.chunks_mut(per * OBS_BYTES))
                .enumerate()
                .map(|(c, ((((cur, fin), outs), obs), final_obs))| {
                    let f = &f;
                    let k = &k;
                    scope.spawn(move || {
                        let mut v = Vec::new();
                        f(k, c * per, cur, fin, outs, obs, final_obs, &mut v);
                        v
                    })
                })
                .collect();
            for h in handles {
                out.extend(h.join().expect("platformer worker thread panicked"));
            }
        });
        out
    }
}

impl VecEnv for CpuPlatformer {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u32) -> Result<()> {
        self.prepared.params.seed = seed;
        self.obs.fill(0);
        self.final_obs.fill(0);
        self.finished.clear();
        self.par_chunks(|k, e0, cur, fin, outs, obs, final_obs, _| {
            let mut sp = Sprites::default();
            for i in 0..cur.len() {
                k.reset_main((e0 + i) as u32, &mut cur[i], &mut outs[i]);
                let o = i * OBS_BYTES..(i + 1) * OBS_BYTES;
                k.render_env(
                    &cur[i],
                    &fin[i],
                    0,
                    &mut obs[o.clone()],
                    &mut final_obs[o],
                    &mut sp,
                );
            }
        });
        Ok(())
    }

    fn step(&mut self, actions: &[u32]) -> Result<()> {
        crate::env::check_actions(&self.spec, actions)?;
        let done = self.par_chunks(|k, e0, cur, fin, outs, obs, final_obs, sums| {
            let mut sp = Sprites::default();
            for i in 0..cur.len() {
                let e = e0 + i;
                if let Some(s) =
                    k.step_main(e as u32, actions[e], &mut cur[i], &mut fin[i], &mut outs[i])
                {
                    sums.push(s);
                }
                let d = outs[i].terminated | outs[i].truncated;
                let o = i * OBS_BYTES..(i + 1) * OBS_BYTES;
                k.render_env(
                    &cur[i],
                    &fin[i],
                    d,
                    &mut obs[o.clone()],
                    &mut final_obs[o],
                    &mut sp,
                );
            }
        });
        self.finished.extend(done);
        Ok(())
    }

    fn observations(&mut self) -> Result<Cow<'_, [u8]>> {
        Ok(Cow::Borrowed(&self.obs))
    }

    fn step_view(&mut self) -> Result<StepView<'_>> {
        Ok(StepView {
            rewards: Cow::Owned(self.outs.iter().map(|o| o.reward).collect()),
            terminated: Cow::Owned(self.outs.iter().map(|o| o.terminated).collect()),
            truncated: Cow::Owned(self.outs.iter().map(|o| o.truncated).collect()),
        })
    }

    fn take_finished(&mut self) -> Result<Vec<EpisodeSummary>> {
        let mut v = std::mem::take(&mut self.finished);
        v.sort_by_key(|s| (s.env, s.episode));
        Ok(v)
    }

    fn final_observation(&mut self, env: usize) -> Result<Vec<u8>> {
        if env >= self.spec.num_envs {
            return Err(Error::Usage(format!(
                "final_observation: env {env} is out of range ({} envs)",
                self.spec.num_envs
            )));
        }
        Ok(self.final_obs[env * OBS_BYTES..(env + 1) * OBS_BYTES].to_vec())
    }

    fn state_bytes(&mut self) -> Result<Vec<u8>> {
        Ok(bytemuck::cast_slice(self.states()).to_vec())
    }

    fn save_state(&mut self) -> Result<Vec<u8>> {
        Ok(crate::env::snapshot::EnvSnapshot {
            kind: crate::env::EnvKind::Platformer,
            params: bytemuck::bytes_of(&self.prepared.params).to_vec(),
            states: bytemuck::cast_slice(&self.states).to_vec(),
            extra: Vec::new(),
            obs: self.obs.clone(),
            final_obs: self.final_obs.clone(),
            rewards: self.outs.iter().map(|o| o.reward).collect(),
            terminated: self.outs.iter().map(|o| o.terminated).collect(),
            truncated: self.outs.iter().map(|o| o.truncated).collect(),
            pending: self.finished.clone(),
        }
        .to_bytes())
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<()> {
        let n = self.spec.num_envs;
        let e = crate::env::snapshot::EnvSnapshot::from_bytes(
            bytes,
            crate::env::EnvKind::Platformer,
            n,
            bytemuck::bytes_of(&self.prepared.params),
            std::mem::offset_of!(super::PlatParams, seed),
            2 * std::mem::size_of::<PlatState>(),
            0,
        )?;
        self.prepared.params = bytemuck::pod_read_unaligned(&e.params);
        self.states = bytemuck::pod_collect_to_vec(&e.states);
        self.obs = e.obs;
        self.final_obs = e.final_obs;
        for (i, o) in self.outs.iter_mut().enumerate() {
            *o = StepOut {
                reward: e.rewards[i],
                terminated: e.terminated[i],
                truncated: e.truncated[i],
            };
        }
        self.finished = e.pending;
        Ok(())
    }
}
