// Platformer step: one thread per env runs `action_repeat` tics of integer physics, writes the
// step outputs, appends the summary of a finished episode and auto-resets it (the finished
// state is kept in states[num_envs + env] for the final frame).
// Prepended: common/rng.wgsl, common/io.wgsl, platformer/types.wgsl.
// Twin: src/env/platformer/cpu.rs (same functions, same order).

@group(0) @binding(0) var<storage, read> params: PlatParams;
@group(0) @binding(1) var<storage, read_write> states: array<PlatState>;
@group(0) @binding(2) var<storage, read> actions: array<u32>;
@group(0) @binding(3) var<storage, read> level: array<u32>;
@group(0) @binding(4) var<storage, read_write> rewards: array<f32>;
@group(0) @binding(5) var<storage, read_write> terminated_out: array<u32>;
@group(0) @binding(6) var<storage, read_write> truncated_out: array<u32>;
@group(0) @binding(7) var<storage, read_write> summaries: array<EpisodeSummary>;
@group(0) @binding(8) var<storage, read_write> counter: array<atomic<u32>>;

// Buttons of each of the 14 actions (NOOP, Up, Down, Left, Left+A, Left+B, Left+A+B, Right,
// Right+A, Right+B, Right+A+B, A, B, A+B).
fn action_buttons(a: u32) -> u32 {
    var table = array<u32, 14>(
        0u, BTN_UP, BTN_DOWN,
        BTN_LEFT, BTN_LEFT | BTN_A, BTN_LEFT | BTN_B, BTN_LEFT | BTN_A | BTN_B,
        BTN_RIGHT, BTN_RIGHT | BTN_A, BTN_RIGHT | BTN_B, BTN_RIGHT | BTN_A | BTN_B,
        BTN_A, BTN_B, BTN_A | BTN_B);
    return table[a];
}

// Is the map tile at (column, row) solid? Outside the map: solid at the sides, empty above
// and below.
fn solid(tx: i32, ty: i32) -> bool {
    if tx < 0 || tx >= i32(params.level_w) {
        return true;
    }
    if ty < 0 || ty >= MAP_ROWS {
        return false;
    }
    let i = u32(tx) * 16u + u32(ty);
    let id = (level[i >> 2u] >> ((i & 3u) * 8u)) & 0xffu;
    return id >= TILE_SOLID_FROM;
}

// Any solid tile in column `col` between pixel rows `top` and `bottom` (a box at most 16 tall).
fn rows_solid(col: i32, top: i32, bottom: i32) -> bool {
    return solid(col, top >> 4u) || solid(col, bottom >> 4u);
}

// Any solid tile in row `row` between pixel columns `left` and `right` (at most 16 wide).
fn cols_solid(row: i32, left: i32, right: i32) -> bool {
    return solid(left >> 4u, row) || solid(right >> 4u, row);
}

fn toward_zero(v: i32, d: i32) -> i32 {
    if v > 0 {
        return max(v - d, 0);
    }
    return min(v + d, 0);
}

// Move a box [x + bx, x + bx + bw) × [y, y + 16) (pixels of sub-unit x, y) by vx and stop it at
// the first solid column. Returns (new x, 1 if it hit a wall).
fn move_x(x: i32, y: i32, vx: i32, bx: i32, bw: i32, sy0: i32, sy1: i32) -> vec2<i32> {
    let nx = x + vx;
    let top = (y >> SUB_BITS) + sy0;
    let bottom = (y >> SUB_BITS) + sy1;
    if vx > 0 {
        let col = ((nx + (bx + bw) * SUB_ONE - 1) >> SUB_BITS) >> 4u;
        if rows_solid(col, top, bottom) {
            return vec2<i32>((col * 16 - bx - bw) * SUB_ONE, 1);
        }
    } else if vx < 0 {
        let col = ((nx + bx * SUB_ONE) >> SUB_BITS) >> 4u;
        if rows_solid(col, top, bottom) {
            return vec2<i32>((col * 16 + 16 - bx) * SUB_ONE, 1);
        }
    }
    return vec2<i32>(nx, 0);
}

// Move the same box by vy. Returns (new y, 1 if it landed on a floor, 1 if it hit a ceiling).
fn move_y(x: i32, y: i32, vy: i32, bx: i32, bw: i32) -> vec3<i32> {
    let ny = y + vy;
    let left = (x + bx * SUB_ONE) >> SUB_BITS;
    let right = (x + (bx + bw) * SUB_ONE - 1) >> SUB_BITS;
    if vy > 0 {
        let row = ((ny + 16 * SUB_ONE - 1) >> SUB_BITS) >> 4u;
        if cols_solid(row, left, right) {
            return vec3<i32>((row * 16 - 16) * SUB_ONE, 1, 0);
        }
    } else if vy < 0 {
        let row = (ny >> SUB_BITS) >> 4u;
        if cols_solid(row, left, right) {
            return vec3<i32>((row * 16 + 16) * SUB_ONE, 0, 1);
        }
    }
    return vec3<i32>(ny, 0, 0);
}

// One tic of Mario: walk / run / skid, jump, gravity, tile collisions, camera.
fn mario_tic(s: ptr<function, PlatState>, buttons: u32) {
    let a = (buttons & BTN_A) != 0u;
    let b = (buttons & BTN_B) != 0u;
    var dir = 0;
    if (buttons & BTN_RIGHT) != 0u {
        dir = 1;
    } else if (buttons & BTN_LEFT) != 0u {
        dir = -1;
    }
    let max_speed = select(MAX_WALK, MAX_RUN, b);
    let acc = select(ACC_WALK, ACC_RUN, b);
    var vx = (*s).vx;
    (*s).skid = 0u;
    if (*s).on_ground != 0u {
        if dir == 0 {
            vx = toward_zero(vx, DEC_RELEASE);
        } else if vx * dir < 0 {
            vx = toward_zero(vx, DEC_SKID);
            (*s).skid = 1u;
        } else {
            var speed = abs(vx);
            if speed < max_speed {
                speed = min(speed + acc, max_speed);
            } else if speed > max_speed {
                speed = max(speed - DEC_RELEASE, max_speed);
            }
            vx = dir * speed;
        }
    } else if dir != 0 {
        if vx * dir < 0 {
            vx = vx + dir * AIR_BRAKE;
        } else {
            var speed = abs(vx);
            if speed < MAX_WALK {
                speed = min(speed + ACC_WALK, MAX_WALK);
            }
            vx = dir * speed;
        }
    }
    if dir != 0 {
        (*s).facing = select(0u, 1u, dir < 0);
    }
    // A pressed (not held from before) on the ground: take off; higher when running.
    if (*s).on_ground != 0u && a && (*s).a_prev == 0u {
        (*s).vy = -select(JUMP_V_WALK, JUMP_V_RUN, abs(vx) >= RUN_JUMP_SPEED);
        (*s).jumping = 1u;
        (*s).on_ground = 0u;
    }
    if !a {
        (*s).jumping = 0u;
    }
    let g = select(G_FALL, G_HELD, (*s).jumping != 0u && (*s).vy < 0);
    (*s).vy = min((*s).vy + g, MAX_FALL);
    let mx = move_x((*s).x, (*s).y, vx, MARIO_BOX_X, MARIO_BOX_W, MARIO_SIDE_Y, select(MARIO_SIDE_Y, MARIO_FALL_SIDE_Y, (*s).vy >= 0));
    var x = mx.x;
    if mx.y != 0 {
        vx = 0;
    }
    // The camera's left edge and the level's right end stop Mario.
    let cam_sub = (*s).cam_x * SUB_ONE;
    if x < cam_sub {
        x = cam_sub;
        if vx < 0 {
            vx = 0;
        }
    }
    let right_end = (i32(params.level_w) * 16 - 16) * SUB_ONE;
    if x > right_end {
        x = right_end;
        if vx > 0 {
            vx = 0;
        }
    }
    (*s).x = x;
    (*s).vx = vx;
    let my = move_y(x, (*s).y, (*s).vy, MARIO_BOX_X, MARIO_BOX_W);
    (*s).y = my.x;
    if my.y != 0 {
        (*s).vy = 0;
        (*s).on_ground = 1u;
        (*s).jumping = 0u;
    } else {
        (*s).on_ground = 0u;
        if my.z != 0 {
            (*s).vy = 0;
        }
    }
    (*s).a_prev = select(0u, 1u, a);
    // The camera follows Mario forward only.
    let px = x >> SUB_BITS;
    if px - (*s).cam_x > CAM_PUSH {
        (*s).cam_x = min(px - CAM_PUSH, i32(params.level_w) * 16 - SCREEN_W);
    }
}

// Place the level's next enemies once the camera is near them (in free slots, in x order).
fn spawn_enemies(s: ptr<function, PlatState>, env: u32) {
    loop {
        if (*s).next_spawn >= params.num_spawns {
            break;
        }
        let sp = level[params.spawn_offset + (*s).next_spawn];
        let tx = i32(sp & 0xffffu);
        if tx * 16 >= (*s).cam_x + SCREEN_W + SPAWN_AHEAD {
            break;
        }
        var slot = MAX_ENEMIES;
        for (var i = 0u; i < MAX_ENEMIES; i++) {
            if (*s).enemies[i].mode == MODE_EMPTY {
                slot = i;
                break;
            }
        }
        if slot == MAX_ENEMIES {
            break;
        }
        let key = rng_key(params.seed, env, (*s).episode, (*s).tic);
        var en: Enemy;
        en.x = tx * 16 * SUB_ONE;
        en.y = i32((sp >> 16u) & 0xffu) * 16 * SUB_ONE;
        en.vx = -ENEMY_SPEED;
        en.vy = 0;
        en.kind = sp >> 24u;
        en.mode = MODE_WALK;
        en.timer = rng_below(key, (*s).next_spawn, WAKE_MAX);
        en.on_ground = 0u;
        (*s).enemies[slot] = en;
        (*s).next_spawn += 1u;
    }
}

// One tic of enemy slot i: wait, fall, walk, turn at walls (koopas also at ledges), leave.
fn enemy_tic(s: ptr<function, PlatState>, i: u32) {
    var en = (*s).enemies[i];
    if en.mode == MODE_SQUASHED {
        en.timer -= 1u;
        if en.timer == 0u {
            en.mode = MODE_EMPTY;
        }
        (*s).enemies[i] = en;
        return;
    }
    if en.mode != MODE_WALK {
        return;
    }
    en.vy = min(en.vy + G_FALL, MAX_FALL);
    let my = move_y(en.x, en.y, en.vy, 0, 16);
    en.y = my.x;
    en.on_ground = 0u;
    if my.y != 0 {
        en.vy = 0;
        en.on_ground = 1u;
    } else if my.z != 0 {
        en.vy = 0;
    }
    if en.timer > 0u {
        en.timer -= 1u;
    } else {
        if en.kind == KIND_KOOPA && en.on_ground != 0u {
            let ex = en.x >> SUB_BITS;
            let ahead = select(ex - 1, ex + 16, en.vx > 0);
            let below = ((en.y >> SUB_BITS) + 16) >> 4u;
            if !solid(ahead >> 4u, below) {
                en.vx = -en.vx;
            }
        }
        let mx = move_x(en.x, en.y, en.vx, 0, 16, 0, 15);
        en.x = mx.x;
        if mx.y != 0 {
            en.vx = -en.vx;
        }
    }
    if (en.y >> SUB_BITS) >= SCREEN_H || (en.x >> SUB_BITS) + 16 <= (*s).cam_x {
        en.mode = MODE_EMPTY;
    }
    (*s).enemies[i] = en;
}

// Mario against the enemies: landing on one from above squashes it and bounces Mario; any
// other contact kills him. Returns the cause of death or CAUSE_NONE.
fn interact(s: ptr<function, PlatState>) -> u32 {
    let mx = ((*s).x >> SUB_BITS) + MARIO_BOX_X;
    let my = (*s).y >> SUB_BITS;
    var stomped = false;
    var walking = 0u;
    for (var i = 0u; i < MAX_ENEMIES; i++) {
        walking = walking | (select(0u, 1u, (*s).enemies[i].mode == MODE_WALK) << i);
    }
    for (; walking != 0u; walking = walking & (walking - 1u)) {
        let i = firstTrailingBit(walking);
        let en = (*s).enemies[i];
        let ex = (en.x >> SUB_BITS) + ENEMY_BOX_X;
        let ey = (en.y >> SUB_BITS) + ENEMY_BOX_Y;
        if mx < ex + ENEMY_BOX_W && ex < mx + MARIO_BOX_W && my < ey + (16 - ENEMY_BOX_Y) && ey < my + 16 {
            if stomped || ((*s).vy > 0 && my + 16 <= ey + STOMP_DEPTH) {
                (*s).enemies[i].mode = MODE_SQUASHED;
                (*s).enemies[i].timer = SQUASH_TICS;
                stomped = true;
            } else {
                return select(CAUSE_GOOMBA, CAUSE_KOOPA, en.kind == KIND_KOOPA);
            }
        }
    }
    if stomped {
        (*s).vy = -STOMP_V;
        (*s).jumping = (*s).a_prev;
        (*s).on_ground = 0u;
    }
    return CAUSE_NONE;
}

// One engine tic. Returns a cause of death, EVENT_FLAG, or 0.
fn tic(s: ptr<function, PlatState>, buttons: u32, env: u32) -> u32 {
    mario_tic(s, buttons);
    spawn_enemies(s, env);
    // Only the occupied slots, in slot order (a loop over set bits: lavapipe skips a loop
    // that no lane runs, but runs masked branches for all lanes).
    var used = 0u;
    for (var i = 0u; i < MAX_ENEMIES; i++) {
        used = used | (select(0u, 1u, (*s).enemies[i].mode != MODE_EMPTY) << i);
    }
    for (; used != 0u; used = used & (used - 1u)) {
        enemy_tic(s, firstTrailingBit(used));
    }
    (*s).tic += 1u;
    let px = (*s).x >> SUB_BITS;
    (*s).max_x = max((*s).max_x, px);
    let cause = interact(s);
    if cause != CAUSE_NONE {
        return cause;
    }
    if ((*s).y >> SUB_BITS) >= SCREEN_H {
        return CAUSE_PIT;
    }
    if px + MARIO_BOX_X + MARIO_BOX_W - 1 >= params.flag_px {
        return EVENT_FLAG;
    }
    return 0u;
}

// The first state of `episode` of `env`.
fn reset_state(env: u32, episode: u32) -> PlatState {
    var s: PlatState;
    s.x = params.start_x;
    s.y = params.start_y;
    s.episode = episode;
    let px = s.x >> SUB_BITS;
    s.cam_x = clamp(px - CAM_PUSH, 0, i32(params.level_w) * 16 - SCREEN_W);
    s.max_x = px;
    let below = ((s.y >> SUB_BITS) + 16) >> 4u;
    s.on_ground = select(0u, 1u, cols_solid(below, px + MARIO_BOX_X, px + MARIO_BOX_X + MARIO_BOX_W - 1));
    spawn_enemies(&s, env);
    return s;
}

fn env_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * 64u;
}

@compute @workgroup_size(64)
fn reset_main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let e = env_index(gid, nwg);
    if e >= params.num_envs {
        return;
    }
    states[e] = reset_state(e, 0u);
    rewards[e] = 0.0;
    terminated_out[e] = 0u;
    truncated_out[e] = 0u;
}

@compute @workgroup_size(64)
fn step_main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let e = env_index(gid, nwg);
    if e >= params.num_envs {
        return;
    }
    var s = states[e];
    var a = actions[e];
    if a >= NUM_ACTIONS {
        a = 0u;
    }
    let buttons = action_buttons(a);
    let x0 = s.x >> SUB_BITS;
    var lp = 0.0;
    var event = 0u;
    var truncated = 0u;
    for (var t = 0u; t < params.action_repeat; t++) {
        event = tic(&s, buttons, e);
        lp = lp + params.living_penalty;
        if event != 0u {
            break;
        }
        if s.tic >= params.timeout_tics {
            truncated = 1u;
            break;
        }
    }
    var reward = lp;
    if params.reward_mode == REWARD_DISTANCE {
        reward = f32((s.x >> SUB_BITS) - x0) + lp;
    }
    if params.no_reward != 0u {
        reward = 0.0;
    }
    s.ep_return = s.ep_return + reward;
    s.length += 1u;
    let terminated = select(0u, 1u, event != 0u);
    rewards[e] = reward;
    terminated_out[e] = terminated;
    truncated_out[e] = truncated;
    if terminated != 0u || truncated != 0u {
        var flags = FLAG_TRUNCATED;
        var cause = CAUSE_NONE;
        if event == EVENT_FLAG {
            flags = FLAG_SUCCESS | FLAG_TERMINATED;
        } else if terminated != 0u {
            flags = FLAG_TERMINATED;
            cause = event;
        }
        let idx = atomicAdd(&counter[0], 1u);
        if idx < params.summary_cap {
            summaries[idx] = EpisodeSummary(e, s.episode, s.ep_return, s.length, flags, 0u, s.max_x, cause);
        }
        states[params.num_envs + e] = s;
        s = reset_state(e, s.episode + 1u);
    }
    states[e] = s;
}
