// Maze render: one workgroup of 48 threads per env. Column phase: thread ox < 42 casts the
// two rays of its output column for each view (step frame = max of views A and B; spawn
// frame of a new episode) into workgroup memory. Word phase: each thread packs words
// (4 pixels), adds the noise distractor, shifts the stack, keeps the final observation of a
// finished episode. Twin: render_env / render_ox / cast_column / sample in
// src/env/maze/cpu.rs.

const MAX_RAY_STEPS: u32 = 260u;
const TEX_H: u32 = 128u;

@group(0) @binding(0) var<uniform> params: MazeParams;
@group(0) @binding(1) var<storage, read> world: array<u32>;
@group(0) @binding(2) var<storage, read> views: array<MazeView>;
@group(0) @binding(3) var<storage, read_write> obs: array<u32>;
@group(0) @binding(4) var<storage, read_write> final_obs: array<u32>;

var<workgroup> frame_px: array<u32, 1764>;
var<workgroup> spawn_px: array<u32, 1764>;

struct Column {
    top: i32,
    bot: i32,
    iscale: i32,
    v0: i32,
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

fn byte_at(b: u32) -> u32 {
    return (world[b >> 2u] >> ((b & 3u) * 8u)) & 255u;
}

fn sprite_texel(idx: u32) -> u32 {
    return byte_at(OFF_SPRITE * 4u + idx);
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
    var light = world[OFF_LIGHT + min(perp >> 9u, LIGHT_N - 1u)];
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
    col.texcol = (params.off_tex + slot * TEX_WORDS) * 4u + u * TEX_H;
    col.light = light;
    col.spr = spr;
    col.su = su;
    return col;
}

// Shaded wall texel of source row r (a row inside the column's wall slice).
fn wall_texel(col: Column, r: u32) -> u32 {
    let v16 = col.v0 + i32(r) * col.iscale;
    let v = u32(clamp(v16 >> 16u, 0, i32(TEX_H) - 1));
    return (byte_at(col.texcol + v) * col.light) >> 8u;
}

// Grey of source row r in column col (the 160x120 frame's pixel).
fn sample(col: Column, sp: Sprite, r: u32) -> u32 {
    let rc = i32(r * 256u + 128u);
    if col.spr && rc >= sp.top && rc < sp.bot {
        let sv = u32(((rc - sp.top) * i32(SPR_H)) / (sp.bot - sp.top));
        let t = sprite_texel(col.su * SPR_H + sv);
        if t != 0u {
            return t;
        }
    }
    if rc < col.top || rc >= col.bot {
        return world[OFF_FC + r];
    }
    return wall_texel(col, r);
}

// The first source row whose centre is at or below y (1/256 pixel), in 0..=120.
fn ceil_row(y: i32) -> u32 {
    return u32(clamp((y - 128 + 255) >> 8u, 0, 120));
}

// Vertical bilinear sums of one source column for the 42 output rows: ceiling and floor runs
// from the filtered table, the pure wall run from two wall texels, the rest from sample().
fn filter_column(col: Column, sp: Sprite, acc: ptr<function, array<u32, 42>>) {
    let rt = ceil_row(col.top);
    let rb = ceil_row(col.bot);
    var oy_a = world[OFF_GE + max(rt, 1u) - 1u];
    var oy_b = world[OFF_GE + rb];
    var lo = clamp(world[OFF_GE + rt], oy_a, oy_b);
    var hi = clamp(world[OFF_GE + max(rb, 1u) - 1u], lo, oy_b);
    if col.spr {
        oy_a = 0u;
        oy_b = FRAME_W;
        lo = 0u;
        hi = 0u;
    }
    var oy = 0u;
    // Ceiling run.
    while oy < oy_a {
        (*acc)[oy] = world[OFF_ROWS + 4u * oy + 3u];
        oy += 1u;
    }
    // Upper wall edge (and sprite columns).
    while oy < lo {
        let rb = OFF_ROWS + 4u * oy;
        let r0 = world[rb];
        (*acc)[oy] = world[rb + 1u] * sample(col, sp, r0) + world[rb + 2u] * sample(col, sp, r0 + 1u);
        oy += 1u;
    }
    // Pure wall run: both taps on the wall; v16 of row r0 + 1 is v16 of r0 plus iscale.
    while oy < hi {
        let rb = OFF_ROWS + 4u * oy;
        let r0 = world[rb];
        let v16 = col.v0 + i32(r0) * col.iscale;
        let t0 = byte_at(col.texcol + u32(clamp(v16 >> 16u, 0, i32(TEX_H) - 1)));
        let t1 = byte_at(col.texcol + u32(clamp((v16 + col.iscale) >> 16u, 0, i32(TEX_H) - 1)));
        (*acc)[oy] = world[rb + 1u] * ((t0 * col.light) >> 8u) + world[rb + 2u] * ((t1 * col.light) >> 8u);
        oy += 1u;
    }
    // Lower wall edge.
    while oy < oy_b {
        let rb = OFF_ROWS + 4u * oy;
        let r0 = world[rb];
        (*acc)[oy] = world[rb + 1u] * sample(col, sp, r0) + world[rb + 2u] * sample(col, sp, r0 + 1u);
        oy += 1u;
    }
    // Floor run.
    while oy < FRAME_W {
        (*acc)[oy] = world[OFF_ROWS + 4u * oy + 3u];
        oy += 1u;
    }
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

// Output column ox (42 pixels) of the frame seen by cam.
fn render_ox(cam: Camera, ox: u32, out: ptr<function, array<u32, 42>>) {
    let px = cam.px;
    let py = cam.py;
    let sn = cam.sn;
    let cs = cam.cs;
    let sp = cam.sp;
    let cb = OFF_COLS + 8u * ox;
    var acc0: array<u32, 42>;
    var acc1: array<u32, 42>;
    for (var k = 0u; k < 2u; k++) {
        let camx = bitcast<i32>(world[cb + k]);
        let cc = bitcast<i32>(world[cb + 4u + k]);
        let rdx = cs + ((sn * camx) >> 14u);
        let rdy = -sn + ((cs * camx) >> 14u);
        let col = cast_column(px, py, rdx, rdy, sp, cc);
        if k == 0u {
            filter_column(col, sp, &acc0);
        } else {
            filter_column(col, sp, &acc1);
        }
    }
    let wx0 = world[cb + 2u];
    let wx1 = world[cb + 3u];
    for (var oy = 0u; oy < FRAME_W; oy++) {
        (*out)[oy] = (wx0 * acc0[oy] + wx1 * acc1[oy] + (1u << 21u)) >> 22u;
    }
}

// Pack pixels 4w..4w+4 of frame `which` (0 step, 1 spawn) into a word, with the noise
// rectangle replaced by bytes of rng_u32(key, 16 + w) when noise is on.
fn frame_word(which: u32, w: u32, key: u32) -> u32 {
    let p = 4u * w;
    var out = frame_px[p] | (frame_px[p + 1u] << 8u) | (frame_px[p + 2u] << 16u) | (frame_px[p + 3u] << 24u);
    if which != 0u {
        out = spawn_px[p] | (spawn_px[p + 1u] << 8u) | (spawn_px[p + 2u] << 16u) | (spawn_px[p + 3u] << 24u);
    }
    if params.noise != 0u {
        let noise = rng_u32(key, 16u + w);
        var j = 0u;
        while j < 4u {
            let q = 4u * w + j;
            let x = q % FRAME_W;
            let y = q / FRAME_W;
            if x >= NOISE_X0 && x < NOISE_X1 && y >= NOISE_Y0 && y < NOISE_Y1 {
                out = (out & ~(255u << (8u * j))) | (noise & (255u << (8u * j)));
            }
            j += 1u;
        }
    }
    return out;
}

// 48 = RENDER_WG in src/env/maze/gpu.rs.
@compute @workgroup_size(48)
fn render_main(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) tid: u32,
) {
    let e = wid.x + wid.y * nwg.x;
    if e >= params.num_envs {
        return;
    }
    let v = views[e];
    if tid < FRAME_W {
        let ox = tid;
        var col: array<u32, 42>;
        var col_a: array<u32, 42>;
        if v.nviews > 0u {
            render_ox(camera(v.bx, v.by, v.bh), ox, &col);
            // View A equals view B when the last tic moved nothing: its frame is the same.
            if v.nviews > 1u && (v.ax != v.bx || v.ay != v.by || v.ah != v.bh) {
                render_ox(camera(v.ax, v.ay, v.ah), ox, &col_a);
                for (var oy = 0u; oy < FRAME_W; oy++) {
                    col[oy] = max(col[oy], col_a[oy]);
                }
            }
            for (var oy = 0u; oy < FRAME_W; oy++) {
                frame_px[oy * FRAME_W + ox] = col[oy];
            }
        }
        if v.spawn != 0u {
            render_ox(camera(v.sx, v.sy, v.sh), ox, &col);
            for (var oy = 0u; oy < FRAME_W; oy++) {
                spawn_px[oy * FRAME_W + ox] = col[oy];
            }
        }
    }
    workgroupBarrier();
    let base = e * 4u * FRAME_WORDS;
    var w = tid;
    while w < FRAME_WORDS {
        let o = base + w;
        if v.nviews > 0u {
            let nf = frame_word(0u, w, v.key_frame);
            if v.spawn != 0u {
                final_obs[o] = obs[o + FRAME_WORDS];
                final_obs[o + FRAME_WORDS] = obs[o + 2u * FRAME_WORDS];
                final_obs[o + 2u * FRAME_WORDS] = obs[o + 3u * FRAME_WORDS];
                final_obs[o + 3u * FRAME_WORDS] = nf;
            } else {
                obs[o] = obs[o + FRAME_WORDS];
                obs[o + FRAME_WORDS] = obs[o + 2u * FRAME_WORDS];
                obs[o + 2u * FRAME_WORDS] = obs[o + 3u * FRAME_WORDS];
                obs[o + 3u * FRAME_WORDS] = nf;
            }
        }
        if v.spawn != 0u {
            obs[o] = 0u;
            obs[o + FRAME_WORDS] = 0u;
            obs[o + 2u * FRAME_WORDS] = 0u;
            obs[o + 3u * FRAME_WORDS] = frame_word(1u, w, v.key_spawn);
        }
        w += 48u;
    }
}
