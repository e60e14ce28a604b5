// Maze step: one thread per env. `repeat` tics of Doom's player movement, reward, episode end,
// the summary of a finished episode (appended to the ring), auto-reset, and the views the
// render pass draws. Twin: step_env / reset_env / tic_physics in src/env/maze/cpu.rs.

const SLOW_TURN_TICS: u32 = 6u;
const TURN_SLOW: u32 = 20971520u; // 320 << 16
const TURN_FAST: u32 = 41943040u; // 640 << 16
const STOP_SPEED: i32 = 0x1000;
const MAX_MOVE: i32 = 983040; // 15 << 16
const RADIUS16: i32 = 1048576; // 16 << 16
const PICKUP16: i32 = 2359296; // 36 << 16

struct Ring {
    count: atomic<u32>,
    _p0: u32,
    _p1: u32,
    _p2: u32,
    items: array<EpisodeSummary>,
}

@group(0) @binding(0) var<uniform> params: MazeParams;
@group(0) @binding(1) var<storage, read> world: array<u32>;
@group(0) @binding(2) var<storage, read> actions: array<u32>;
@group(0) @binding(3) var<storage, read_write> states: array<MazeState>;
@group(0) @binding(4) var<storage, read_write> views: array<MazeView>;
@group(0) @binding(5) var<storage, read_write> rewards: array<f32>;
@group(0) @binding(6) var<storage, read_write> terminated: array<u32>;
@group(0) @binding(7) var<storage, read_write> truncated: array<u32>;
@group(0) @binding(8) var<storage, read_write> ring: Ring;

// Whether column `col` holds a wall in any row the box at local `ly` covers.
fn column_blocked(col: i32, ly: i32) -> bool {
    let r0 = (ly - RADIUS16) >> 20u;
    let r1 = (ly + RADIUS16 - 1) >> 20u;
    var r = r0;
    while r <= r1 {
        if cell_at(col, r) == WALL {
            return true;
        }
        r += 1;
    }
    return false;
}

// Whether row `row` holds a wall in any column the box at local `lx` covers.
fn row_blocked(row: i32, lx: i32) -> bool {
    let c0 = (lx - RADIUS16) >> 20u;
    let c1 = (lx + RADIUS16 - 1) >> 20u;
    var c = c0;
    while c <= c1 {
        if cell_at(c, row) == WALL {
            return true;
        }
        c += 1;
    }
    return false;
}

// One tic: turn, thrust, move x then y (clamped to the blocking cell), friction.
fn tic_physics(s: ptr<function, MazeState>, a: u32) {
    if a == TURN_RIGHT || a == TURN_LEFT {
        (*s).turn_held += 1u;
    } else {
        (*s).turn_held = 0u;
    }
    var turn = TURN_FAST;
    if (*s).turn_held < SLOW_TURN_TICS {
        turn = TURN_SLOW;
    }
    if a == TURN_RIGHT {
        (*s).heading = (*s).heading - turn;
    }
    if a == TURN_LEFT {
        (*s).heading = (*s).heading + turn;
    }
    if a == FORWARD {
        let fa = (*s).heading >> 19u;
        (*s).mom_x += bitcast<i32>(world[OFF_THRUST + 2u * fa]);
        (*s).mom_y += bitcast<i32>(world[OFF_THRUST + 2u * fa + 1u]);
    }
    (*s).mom_x = clamp((*s).mom_x, -MAX_MOVE, MAX_MOVE);
    (*s).mom_y = clamp((*s).mom_y, -MAX_MOVE, MAX_MOVE);

    var lx = (*s).x - params.origin_x;
    var ly = params.origin_y - (*s).y;
    // x
    let nx = lx + (*s).mom_x;
    if (*s).mom_x > 0 {
        let c = (nx + RADIUS16 - 1) >> 20u;
        if c != ((lx + RADIUS16 - 1) >> 20u) && column_blocked(c, ly) {
            lx = (c << 20u) - RADIUS16;
            (*s).mom_x = 0;
        } else {
            lx = nx;
        }
    } else if (*s).mom_x < 0 {
        let c = (nx - RADIUS16) >> 20u;
        if c != ((lx - RADIUS16) >> 20u) && column_blocked(c, ly) {
            lx = ((c + 1) << 20u) + RADIUS16;
            (*s).mom_x = 0;
        } else {
            lx = nx;
        }
    }
    // y (world y up = local y down)
    let ny = ly - (*s).mom_y;
    if (*s).mom_y < 0 {
        let r = (ny + RADIUS16 - 1) >> 20u;
        if r != ((ly + RADIUS16 - 1) >> 20u) && row_blocked(r, lx) {
            ly = (r << 20u) - RADIUS16;
            (*s).mom_y = 0;
        } else {
            ly = ny;
        }
    } else if (*s).mom_y > 0 {
        let r = (ny - RADIUS16) >> 20u;
        if r != ((ly - RADIUS16) >> 20u) && row_blocked(r, lx) {
            ly = ((r + 1) << 20u) + RADIUS16;
            (*s).mom_y = 0;
        } else {
            ly = ny;
        }
    }
    (*s).x = lx + params.origin_x;
    (*s).y = params.origin_y - ly;
    // Friction: FixedMul(m, 0xE800) = (m * 59392) >> 16 = (m * 29) >> 5 exactly.
    if (*s).mom_x > -STOP_SPEED && (*s).mom_x < STOP_SPEED && (*s).mom_y > -STOP_SPEED
        && (*s).mom_y < STOP_SPEED && a != FORWARD {
        (*s).mom_x = 0;
        (*s).mom_y = 0;
    } else {
        (*s).mom_x = ((*s).mom_x * 29) >> 5u;
        (*s).mom_y = ((*s).mom_y * 29) >> 5u;
    }
    (*s).area = cell_at(lx >> 20u, ly >> 20u) & 0xFFu;
    (*s).visited |= 1u << (*s).area;
}

fn env_index(wid: vec3<u32>, nwg: vec3<u32>, lid: vec3<u32>) -> u32 {
    return (wid.x + wid.y * nwg.x) * 64u + lid.x;
}

@compute @workgroup_size(64)
fn step_main(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_id) lid: vec3<u32>,
) {
    let e = env_index(wid, nwg, lid);
    if e >= params.num_envs {
        return;
    }
    var s = states[e];
    var v = views[e];
    var a = actions[e];
    if a > TURN_LEFT {
        a = NOOP;
    }
    var reward = 0.0;
    var term = 0u;
    var trunc = 0u;
    var played = 0u;
    var ax = s.x;
    var ay = s.y;
    var ah = s.heading;
    var t = 0u;
    while t < params.repeat {
        if term != 0u || trunc != 0u {
            break;
        }
        ax = s.x;
        ay = s.y;
        ah = s.heading;
        tic_physics(&s, a);
        s.tic += 1u;
        played += 1u;
        if params.no_reward == 0u {
            reward += params.living_penalty;
            if abs(s.x - params.goal_x) < PICKUP16 && abs(s.y - params.goal_y) < PICKUP16 {
                reward += 1.0;
                term = 1u;
                s.success = 1u;
            }
        }
        if term == 0u && s.tic >= params.timeout {
            trunc = 1u;
        }
        t += 1u;
    }
    s.length += 1u;
    s.ret += reward;
    v.ax = ax;
    v.ay = ay;
    v.ah = ah;
    v.bx = s.x;
    v.by = s.y;
    v.bh = s.heading;
    v.nviews = min(played, 2u);
    v.key_frame = rng_key(params.seed, e, s.episode, s.tic);
    v.spawn = 0u;
    if term != 0u || trunc != 0u {
        var flags = 0u;
        if s.success != 0u {
            flags |= FLAG_SUCCESS;
        }
        if term != 0u {
            flags |= FLAG_TERMINATED;
        }
        if trunc != 0u {
            flags |= FLAG_TRUNCATED;
        }
        var summary: EpisodeSummary;
        summary.env = e;
        summary.episode = s.episode;
        summary.episode_return = s.ret;
        summary.length = s.length;
        summary.flags = flags;
        summary.visited = s.visited;
        summary.metric = i32(countOneBits(s.visited & params.room_mask));
        summary.cause = s.area;
        let idx = atomicAdd(&ring.count, 1u);
        if idx < params.ring_capacity {
            ring.items[idx] = summary;
        }
        s = spawn(e, s.episode + 1u);
        v.spawn = 1u;
        v.sx = s.x;
        v.sy = s.y;
        v.sh = s.heading;
        v.key_spawn = rng_key(params.seed, e, s.episode, 0u);
    }
    states[e] = s;
    views[e] = v;
    rewards[e] = reward;
    terminated[e] = term;
    truncated[e] = trunc;
}

@compute @workgroup_size(64)
fn reset_main(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_id) lid: vec3<u32>,
) {
    let e = env_index(wid, nwg, lid);
    if e >= params.num_envs {
        return;
    }
    let s = spawn(e, 0u);
    var v: MazeView;
    v.ax = 0;
    v.ay = 0;
    v.ah = 0u;
    v.bx = 0;
    v.by = 0;
    v.bh = 0u;
    v.nviews = 0u;
    v.spawn = 1u;
    v.sx = s.x;
    v.sy = s.y;
    v.sh = s.heading;
    v.key_frame = 0u;
    v.key_spawn = rng_key(params.seed, e, 0u, 0u);
    v._pad0 = 0u;
    v._pad1 = 0u;
    v._pad2 = 0u;
    states[e] = s;
    views[e] = v;
    rewards[e] = 0.0;
    terminated[e] = 0u;
    truncated[e] = 0u;
}
