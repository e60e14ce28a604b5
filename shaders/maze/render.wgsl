// Maze render. A workgroup of 64 threads draws 3 envs, 21 threads each (one thread left
// over). Column phase: thread t of an env draws output columns 2t and 2t + 1: it casts their
// four rays (two bilinear source columns each) for each view, then walks the 42 output rows
// and stores the two pixels of each row, packed, in workgroup memory (step frame = max of
// views A and B in the low 16 bits, spawn frame of a new episode in the high 16). Word phase:
// each thread assembles frame words (4 pixels = two packed pairs), adds the noise distractor
// and writes the observation (the stack shift is done by the host's buffer copies or here,
// see SHIFT), and keeps the final observation of a finished episode. Twin: render_env and the
// functions of the same names in src/env/maze/cpu.rs.
//
// Written for both kinds of device. llvmpipe (lavapipe, CI) runs 8 threads as SIMD lanes,
// executes both sides of every `if` under a mask, runs a loop as long as any lane needs it,
// and turns every load from storage or workgroup memory with a per-lane address (and every
// dynamically indexed local array) into a scalar loop over the lanes, while a uniform-buffer
// load is one gather (all measured, docs/maze.md). So: no local arrays, the small tables in
// uniform memory, the texture banks in uniform memory on software adapters (storage on GPUs,
// where divergent uniform reads serialise; set by the host), the sprite only in the rows it
// can cover, no division per texel, and the restart work in its own loop. On a GPU the `if`s
// around the texel, the second view and the sprite skip that work where a warp agrees.
//
// Needs (prepended by the host, src/env/maze/gpu.rs): the table constants, the texture banks
// `bank0..` with `bank_word`, and SHIFT (1: the kernel shifts the stack).

const MAX_RAY_STEPS: u32 = 260u;
const TEX_H: u32 = 128u;
// Threads of one env, envs per workgroup (64 = 3 * 21 + 1; RENDER_WG in gpu.rs).
const PAIRS: u32 = 21u;
const ENVS_PER_WG: u32 = 3u;
// Packed pixel pairs of one frame: pair (oy, t) = pixels 2t, 2t + 1 of row oy at 21 * oy + t,
// so frame word w is pairs 2w and 2w + 1. The step frame's pair is the low half of the
// word, the spawn frame's the high half.
const PAIRS_PER_FRAME: u32 = 882u;
const U_ROWS: u32 = (OFF_ROWS - OFF_COLS) / 4u;

@group(0) @binding(0) var<uniform> params: MazeParams;
@group(0) @binding(1) var<storage, read> world: array<u32>;
@group(0) @binding(2) var<storage, read> views: array<MazeView>;
@group(0) @binding(3) var<storage, read_write> obs: array<u32>;
@group(0) @binding(4) var<storage, read_write> final_obs: array<u32>;
// world[OFF_COLS..FIXED_WORDS]: columns, rows, floor/ceiling, light, GE, sprite.
@group(0) @binding(5) var<uniform> tables: array<vec4<u32>, VIEW_VEC4S>;

var<workgroup> pairs: array<u32, 2646>; // ENVS_PER_WG * PAIRS_PER_FRAME

// Word i of the render tables (i an OFF_* index of the world buffer at or past OFF_COLS).
fn tab(i: u32) -> u32 {
    let j = i - OFF_COLS;
    return tables[j >> 2u][j & 3u];
}

struct Column {
    top: i32,
    bot: i32,
    iscale: i32,
    v0: i32,
    slot: u32,
    texcol: u32,
    light: u32,
    spr: bool,
    su: u32,
}

struct Sprite {
    on: bool,
    tz: i32,
    x1: i32,
    x2: i32,
    top: i32,
    bot: i32,
}

// Texel b (byte index u * TEX_H + v) of texture slot `slot`.
fn texel(slot: u32, b: u32) -> u32 {
    let i = (slot % BANK_SLOTS) * TEX_WORDS + (b >> 2u);
    return (bank_word(slot / BANK_SLOTS, i) >> ((b & 3u) * 8u)) & 255u;
}

fn sprite_texel(idx: u32) -> u32 {
    return (tab(OFF_SPRITE + (idx >> 2u)) >> ((idx & 3u) * 8u)) & 255u;
}

// Cast one ray from (px, py) (local, 1/32 unit) along (rdx, rdy) (2.14): integer DDA with
// crossing times scaled by |rdx|*|rdy|.
fn cast_column(px: i32, py: i32, rdx: i32, rdy: i32, sp: Sprite, cc: i32) -> Column {
    var cx = px >> 9u;
    var cy = py >> 9u;
    let ax = u32(abs(rdx));
    let ay = u32(abs(rdy));
    var stepx = -1;
    var distx = px - (cx << 9u);
    if rdx > 0 {
        stepx = 1;
        distx = ((cx + 1) << 9u) - px;
    }
    var stepy = -1;
    var disty = py - (cy << 9u);
    if rdy > 0 {
        stepy = 1;
        disty = ((cy + 1) << 9u) - py;
    }
    var tx = 0xFFFFFFFFu;
    var dtx = 0u;
    if ax != 0u {
        tx = u32(distx) * ay;
        dtx = 512u * ay;
    }
    var ty = 0xFFFFFFFFu;
    var dty = 0u;
    if ay != 0u {
        ty = u32(disty) * ax;
        dty = 512u * ax;
    }
    var slot = cell_at(cx, cy) >> 8u;
    var side = 0u;
    // Walk the bordered grid by index: the border is wall, so a ray from inside stops there.
    let pw = i32(params.cols + 2u);
    var idx = i32(params.off_cells) + (cy + 1) * pw + cx + 1;
    let dix = stepx;
    let diy = stepy * pw;
    var i = 0u;
    while i < MAX_RAY_STEPS {
        if tx <= ty {
            cx += stepx;
            idx += dix;
            tx += dtx;
            side = 0u;
        } else {
            cy += stepy;
            idx += diy;
            ty += dty;
            side = 1u;
        }
        let c = world[u32(idx)];
        if c == WALL {
            break;
        }
        slot = c >> 8u;
        i += 1u;
    }
    var perp: u32;
    var along: i32;
    if side == 0u {
        var line = (cx + 1) << 9u;
        if stepx > 0 {
            line = cx << 9u;
        }
        perp = (u32(abs(line - px)) * 16384u) / max(ax, 1u);
        let off = i32((perp * ay) >> 14u);
        along = py + off;
        if rdy < 0 {
            along = py - off;
        }
    } else {
        var line = (cy + 1) << 9u;
        if stepy > 0 {
            line = cy << 9u;
        }
        perp = (u32(abs(line - py)) * 16384u) / max(ay, 1u);
        let off = i32((perp * ax) >> 14u);
        along = px + off;
        if rdx < 0 {
            along = px - off;
        }
    }
    perp = max(perp, 1u);
    var u = u32((along >> 5u) & 63);
    if (side == 0u && stepx < 0) || (side == 1u && stepy > 0) {
        u = 63u - u;
    }
    let scale = i32(786432u / perp);
    var light = tab(OFF_LIGHT + min(perp >> 9u, LIGHT_N - 1u));
    if side == 1u {
        light = (light * 13u) >> 4u;
    }
    let spr = sp.on && cc >= sp.x1 && cc < sp.x2 && u32(sp.tz * 2) < perp;
    var su = 0u;
    if spr {
        su = u32(((cc - sp.x1) * i32(SPR_W)) / (sp.x2 - sp.x1));
    }
    var col: Column;
    col.top = CENTER_Y * 256 - (CEILING - VIEW_Z) * scale;
    col.bot = CENTER_Y * 256 + VIEW_Z * scale;
    col.iscale = i32((perp * 64u) / 3u);
    col.v0 = ((CEILING - VIEW_Z) << 16u) + ((-119 * i32((perp * 64u) / 3u)) >> 1u);
    col.slot = slot;
    col.texcol = u * TEX_H;
    col.light = light;
    col.spr = spr;
    col.su = su;
    return col;
}

// Shaded wall texel of source row r (a row inside the column's wall slice).
fn wall_texel(col: Column, r: u32) -> u32 {
    let v16 = col.v0 + i32(r) * col.iscale;
    let v = u32(clamp(v16 >> 16u, 0, i32(TEX_H) - 1));
    return (texel(col.slot, col.texcol + v) * col.light) >> 8u;
}

// Grey of source row r in column col without the sprite: the wall texel inside the wall
// slice, else fc, the floor / ceiling grey of that row.
fn shade(col: Column, r: u32, fc: u32) -> u32 {
    let rc = i32(r * 256u + 128u);
    var s = fc;
    if rc >= col.top && rc < col.bot {
        s = wall_texel(col, r);
    }
    return s;
}

// Grey of source row r in column col: the goal sprite's texel where it covers the row and is
// not transparent, else shade().
fn shade_spr(col: Column, sp: Sprite, r: u32, fc: u32) -> u32 {
    var s = shade(col, r, fc);
    let rc = i32(r * 256u + 128u);
    if col.spr && rc >= sp.top && rc < sp.bot {
        let sv = u32(((rc - sp.top) * i32(SPR_H)) / (sp.bot - sp.top));
        let t = sprite_texel(col.su * SPR_H + sv);
        if t != 0u {
            s = t;
        }
    }
    return s;
}

// The first source row whose centre is at or below y (1/256 pixel), in 0..=120.
fn ceil_row(y: i32) -> u32 {
    return u32(clamp((y - 128 + 255) >> 8u, 0, 120));
}

// The goal sprite's screen box for a camera at world (x, y) looking along (sn, cs).
fn project_sprite(x: i32, y: i32, sn: i32, cs: i32) -> Sprite {
    let gx = (params.goal_x - x) >> 12u;
    let gy = (params.goal_y - y) >> 12u;
    let tz = (gx * cs + gy * sn) >> 14u;
    let tx = (gx * sn - gy * cs) >> 14u;
    var sp: Sprite;
    sp.on = false;
    sp.tz = tz;
    sp.x1 = 0;
    sp.x2 = 0;
    sp.top = 0;
    sp.bot = 0;
    if tz >= 64 {
        let xc = FOCAL_X * 256 + (tx * (FOCAL_X * 256)) / tz;
        let hw = (16 * FOCAL_X * 256 * 16) / tz;
        sp.on = true;
        sp.x1 = xc - hw;
        sp.x2 = xc + hw;
        sp.top = CENTER_Y * 256 + ((VIEW_Z - i32(SPR_H)) * FOCAL_Y * 256 * 16) / tz;
        sp.bot = CENTER_Y * 256 + (VIEW_Z * FOCAL_Y * 256 * 16) / tz;
    }
    return sp;
}

// The output rows [x, y) whose taps can reach the sprite's source rows; (42, 0) when the
// sprite is not drawn.
fn sprite_rows(sp: Sprite) -> vec2<u32> {
    var rows = vec2<u32>(FRAME_W, 0u);
    if sp.on {
        let rs = ceil_row(sp.top);
        let re = ceil_row(sp.bot);
        rows = vec2<u32>(tab(OFF_GE + max(rs, 1u) - 1u), tab(OFF_GE + re));
    }
    return rows;
}

// A view set up once per frame: camera in local 1/32 units, sine, cosine, goal sprite.
struct Camera {
    px: i32,
    py: i32,
    sn: i32,
    cs: i32,
    sp: Sprite,
}

fn camera(x: i32, y: i32, h: u32) -> Camera {
    let fa = h >> 19u;
    let sn = sin14(fa);
    let cs = cos14(fa);
    var cam: Camera;
    cam.px = (x - params.origin_x) >> 11u;
    cam.py = (params.origin_y - y) >> 11u;
    cam.sn = sn;
    cam.cs = cs;
    cam.sp = project_sprite(x, y, sn, cs);
    return cam;
}

// The rays of one thread's two output columns ox and ox + 1: two source columns each.
struct Rays {
    a0: Column,
    a1: Column,
    b0: Column,
    b1: Column,
}

// The ray of source column k (0, 1) of output column ox.
fn ray(cam: Camera, ox: u32, k: u32) -> Column {
    let cb = OFF_COLS + 8u * ox;
    let camx = bitcast<i32>(tab(cb + k));
    let cc = bitcast<i32>(tab(cb + 4u + k));
    let rdx = cam.cs + ((cam.sn * camx) >> 14u);
    let rdy = -cam.sn + ((cam.cs * camx) >> 14u);
    return cast_column(cam.px, cam.py, rdx, rdy, cam.sp, cc);
}

fn cast_rays(cam: Camera, ox: u32) -> Rays {
    var r: Rays;
    r.a0 = ray(cam, ox, 0u);
    r.a1 = ray(cam, ox, 1u);
    r.b0 = ray(cam, ox + 1u, 0u);
    r.b1 = ray(cam, ox + 1u, 1u);
    return r;
}

// OpenCV-style integer bilinear (11-bit weights, one rounding): the output pixel of two
// source columns (weights wx.z, wx.w of the column table) from their taps s00, s01 (column
// 0, rows r0, r0 + 1) and s10, s11 (column 1), row weights row.y, row.z.
fn blend(wx: vec4<u32>, row: vec4<u32>, s00: u32, s01: u32, s10: u32, s11: u32) -> u32 {
    let acc0 = row.y * s00 + row.z * s01;
    let acc1 = row.y * s10 + row.z * s11;
    return (wx.z * acc0 + wx.w * acc1 + (1u << 21u)) >> 22u;
}

// Output pixel of columns c0, c1 in row `row` without the sprite.
fn pixel(c0: Column, c1: Column, wx: vec4<u32>, row: vec4<u32>) -> u32 {
    let r = row.x;
    let f0 = row.w & 0xFFFFu;
    let f1 = row.w >> 16u;
    return blend(wx, row, shade(c0, r, f0), shade(c0, r + 1u, f1), shade(c1, r, f0), shade(c1, r + 1u, f1));
}

// Output pixel of columns c0, c1 in row `row` with the sprite of their view.
fn pixel_spr(c0: Column, c1: Column, sp: Sprite, wx: vec4<u32>, row: vec4<u32>) -> u32 {
    let r = row.x;
    let f0 = row.w & 0xFFFFu;
    let f1 = row.w >> 16u;
    return blend(wx, row, shade_spr(c0, sp, r, f0), shade_spr(c0, sp, r + 1u, f1), shade_spr(c1, sp, r, f0), shade_spr(c1, sp, r + 1u, f1));
}

// The thread's packed pixel pair of output row oy: view b, or the max of views b and a when
// `two` (the last two tics saw different poses).
fn row_pair(rb: Rays, ra: Rays, two: bool, wxa: vec4<u32>, wxb: vec4<u32>, oy: u32) -> u32 {
    let row = tables[U_ROWS + oy];
    var p0 = pixel(rb.a0, rb.a1, wxa, row);
    var p1 = pixel(rb.b0, rb.b1, wxb, row);
    if two {
        p0 = max(p0, pixel(ra.a0, ra.a1, wxa, row));
        p1 = max(p1, pixel(ra.b0, ra.b1, wxb, row));
    }
    return p0 | (p1 << 8u);
}

// row_pair() with the goal sprite (for the rows it can cover).
fn row_pair_spr(rb: Rays, ra: Rays, two: bool, sb: Sprite, sa: Sprite, wxa: vec4<u32>, wxb: vec4<u32>, oy: u32) -> u32 {
    let row = tables[U_ROWS + oy];
    var p0 = pixel_spr(rb.a0, rb.a1, sb, wxa, row);
    var p1 = pixel_spr(rb.b0, rb.b1, sb, wxb, row);
    if two {
        p0 = max(p0, pixel_spr(ra.a0, ra.a1, sa, wxa, row));
        p1 = max(p1, pixel_spr(ra.b0, ra.b1, sa, wxb, row));
    }
    return p0 | (p1 << 8u);
}

// The noise bytes of frame word w: 255 << 8j where pixel 4w + j is in the noise rectangle.
fn noise_mask(w: u32, j: u32) -> u32 {
    let q = 4u * w + j;
    let x = q % FRAME_W;
    let y = q / FRAME_W;
    return select(0u, 255u << (8u * j), x >= NOISE_X0 && x < NOISE_X1 && y >= NOISE_Y0 && y < NOISE_Y1);
}

// Frame word w from its packed pairs, the noise rectangle replaced by bytes of
// rng_u32(key, 16 + w) when noise is on.
fn frame_word(lo: u32, hi: u32, w: u32, key: u32) -> u32 {
    var out = lo | (hi << 16u);
    if params.noise != 0u {
        let m = noise_mask(w, 0u) | noise_mask(w, 1u) | noise_mask(w, 2u) | noise_mask(w, 3u);
        out = (out & ~m) | (rng_u32(key, 16u + w) & m);
    }
    return out;
}

// 64 = RENDER_WG in src/env/maze/gpu.rs.
@compute @workgroup_size(64)
fn render_main(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) tid: u32,
) {
    let le = min(tid / PAIRS, ENVS_PER_WG - 1u);
    let t = tid - le * PAIRS;
    let e = (wid.x + wid.y * nwg.x) * ENVS_PER_WG + le;
    // Thread 63 and the envs past the batch's end only take part in the barrier.
    let live = e < params.num_envs && t < PAIRS;
    let pb = le * PAIRS_PER_FRAME;
    var v: MazeView;
    if live {
        v = views[e];
    }
    if live {
        let ox = 2u * t;
        let wxa = tables[2u * ox];
        let wxb = tables[2u * ox + 2u];
        if v.nviews > 0u {
            let cam_b = camera(v.bx, v.by, v.bh);
            let rb = cast_rays(cam_b, ox);
            // View A equals view B when the last tic moved nothing: its frame is the same.
            let two = v.nviews > 1u && (v.ax != v.bx || v.ay != v.by || v.ah != v.bh);
            var cam_a = cam_b;
            var ra = rb;
            if two {
                cam_a = camera(v.ax, v.ay, v.ah);
                ra = cast_rays(cam_a, ox);
            }
            let sb = sprite_rows(cam_b.sp);
            let sa = sprite_rows(cam_a.sp);
            let s0 = min(sb.x, sa.x);
            let s1 = max(max(sb.y, sa.y), s0);
            var oy = 0u;
            while oy < s0 {
                pairs[pb + oy * PAIRS + t] = row_pair(rb, ra, two, wxa, wxb, oy);
                oy += 1u;
            }
            while oy < s1 {
                pairs[pb + oy * PAIRS + t] = row_pair_spr(rb, ra, two, cam_b.sp, cam_a.sp, wxa, wxb, oy);
                oy += 1u;
            }
            while oy < FRAME_W {
                pairs[pb + oy * PAIRS + t] = row_pair(rb, ra, two, wxa, wxb, oy);
                oy += 1u;
            }
        }
        if v.spawn != 0u {
            let cam_s = camera(v.sx, v.sy, v.sh);
            let rs = cast_rays(cam_s, ox);
            let ss = sprite_rows(cam_s.sp);
            let s1 = max(ss.y, ss.x);
            var oy = 0u;
            while oy < ss.x {
                let i = pb + oy * PAIRS + t;
                pairs[i] = (pairs[i] & 0xFFFFu) | (row_pair(rs, rs, false, wxa, wxb, oy) << 16u);
                oy += 1u;
            }
            while oy < s1 {
                let i = pb + oy * PAIRS + t;
                pairs[i] = (pairs[i] & 0xFFFFu) | (row_pair_spr(rs, rs, false, cam_s.sp, cam_s.sp, wxa, wxb, oy) << 16u);
                oy += 1u;
            }
            while oy < FRAME_W {
                let i = pb + oy * PAIRS + t;
                pairs[i] = (pairs[i] & 0xFFFFu) | (row_pair(rs, rs, false, wxa, wxb, oy) << 16u);
                oy += 1u;
            }
        }
    }
    workgroupBarrier();
    if !live {
        return;
    }
    let base = e * 4u * FRAME_WORDS;
    // The new frame of an env that stepped on: with SHIFT the stack moves down a frame here,
    // else the host's copies already moved it.
    let n_step = select(0u, FRAME_WORDS, v.nviews > 0u && v.spawn == 0u);
    var w = t;
    while w < n_step {
        let o = base + w;
        if SHIFT != 0u {
            obs[o] = obs[o + FRAME_WORDS];
            obs[o + FRAME_WORDS] = obs[o + 2u * FRAME_WORDS];
            obs[o + 2u * FRAME_WORDS] = obs[o + 3u * FRAME_WORDS];
        }
        obs[o + 3u * FRAME_WORDS] = frame_word(pairs[pb + 2u * w] & 0xFFFFu, pairs[pb + 2u * w + 1u] & 0xFFFFu, w, v.key_frame);
        w += PAIRS;
    }
    // An env that restarted: the finished episode's last stack goes to final_obs, the new
    // episode's stack is zeros and its spawn frame.
    let n_spawn = select(0u, FRAME_WORDS, v.spawn != 0u);
    w = t;
    while w < n_spawn {
        let o = base + w;
        if v.nviews > 0u {
            let old = o + SHIFT * FRAME_WORDS;
            final_obs[o] = obs[old];
            final_obs[o + FRAME_WORDS] = obs[old + FRAME_WORDS];
            final_obs[o + 2u * FRAME_WORDS] = obs[old + 2u * FRAME_WORDS];
            final_obs[o + 3u * FRAME_WORDS] = frame_word(pairs[pb + 2u * w] & 0xFFFFu, pairs[pb + 2u * w + 1u] & 0xFFFFu, w, v.key_frame);
        }
        obs[o] = 0u;
        obs[o + FRAME_WORDS] = 0u;
        obs[o + 2u * FRAME_WORDS] = 0u;
        obs[o + 3u * FRAME_WORDS] = frame_word(pairs[pb + 2u * w] >> 16u, pairs[pb + 2u * w + 1u] >> 16u, w, v.key_spawn);
        w += PAIRS;
    }
}
