// Maze structs and helpers shared by step.wgsl and render.wgsl. Twins: MazeParams,
// MazeState, MazeView in src/env/maze/mod.rs; functions in src/env/maze/cpu.rs (same names).
// Needs: the constants of tables.rs (wgsl_consts), common/rng.wgsl, and module-scope
// `params: MazeParams` (uniform) and `world: array<u32>` (storage) declared by each kernel.

const WALL: u32 = 0xFFFFFFFFu;
const NOOP: u32 = 0u;
const FORWARD: u32 = 1u;
const TURN_RIGHT: u32 = 2u;
const TURN_LEFT: u32 = 3u;

struct MazeParams {
    num_envs: u32,
    seed: u32,
    repeat: u32,
    timeout: u32,
    no_reward: u32,
    noise: u32,
    living_penalty: f32,
    room_mask: u32,
    cols: u32,
    rows: u32,
    origin_x: i32,
    origin_y: i32,
    goal_x: i32,
    goal_y: i32,
    num_spots: u32,
    heading_lo: u32,
    heading_n: u32,
    has_heading: u32,
    off_cells: u32,
    off_spots: u32,
    off_tex: u32,
    ring_capacity: u32,
    _pad0: u32,
    _pad1: u32,
}

struct MazeState {
    x: i32,
    y: i32,
    mom_x: i32,
    mom_y: i32,
    heading: u32,
    turn_held: u32,
    tic: u32,
    episode: u32,
    length: u32,
    ret: f32,
    area: u32,
    visited: u32,
    success: u32,
    spot: u32,
    _pad0: u32,
    _pad1: u32,
}

struct MazeView {
    ax: i32,
    ay: i32,
    ah: u32,
    bx: i32,
    by: i32,
    bh: u32,
    nviews: u32,
    spawn: u32,
    sx: i32,
    sy: i32,
    sh: u32,
    key_frame: u32,
    key_spawn: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

fn sin14(fa: u32) -> i32 {
    return bitcast<i32>(world[OFF_SIN + fa]);
}

fn cos14(fa: u32) -> i32 {
    return bitcast<i32>(world[OFF_SIN + fa + FINE / 4u]);
}

// The cell at (col, row), WALL outside the grid (the world holds a one-cell wall border).
fn cell_at(col: i32, row: i32) -> u32 {
    if col < -1 || row < -1 || col > i32(params.cols) || row > i32(params.rows) {
        return WALL;
    }
    return world[params.off_cells + u32(row + 1) * (params.cols + 2u) + u32(col + 1)];
}

// Spawn episode k of env e: spot and heading from rng_key(seed, e, k, 0).
fn spawn(e: u32, k: u32) -> MazeState {
    let key = rng_key(params.seed, e, k, 0u);
    let spot = rng_below(key, 0u, params.num_spots);
    let base = params.off_spots + spot * SPOT_WORDS;
    var heading = world[base + 2u];
    if params.has_heading != 0u {
        heading = (params.heading_lo + rng_below(key, 1u, params.heading_n)) << 16u;
    }
    let x = bitcast<i32>(world[base]);
    let y = bitcast<i32>(world[base + 1u]);
    let lx = x - params.origin_x;
    let ly = params.origin_y - y;
    let area = cell_at(lx >> 20u, ly >> 20u) & 0xFFu;
    var s: MazeState;
    s.x = x;
    s.y = y;
    s.mom_x = 0;
    s.mom_y = 0;
    s.heading = heading;
    s.turn_held = 0u;
    s.tic = 0u;
    s.episode = k;
    s.length = 0u;
    s.ret = 0.0;
    s.area = area;
    s.visited = 1u << area;
    s.success = 0u;
    s.spot = spot;
    s._pad0 = 0u;
    s._pad1 = 0u;
    return s;
}
