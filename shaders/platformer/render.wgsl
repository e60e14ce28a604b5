// Platformer render: one thread per (env, pair of observation rows). Shifts the env's frame
// stack by one and draws the newest 42×42 frame: the 256×240 screen at the camera, cropped
// to rows 24..228 and columns 8..248 as the reference code crops the NES frame, grey from
// the level's palette, downscaled with OpenCV-style bilinear taps. Only the source pixels the
// taps touch are read (the map's from the precomputed quads, the sprites' from their pixels). When the env's episode ended this step, the stack with the final
// frame (from states[num_envs + env]) goes to final_obs first and the new episode's stack
// starts from zeros.
// Prepended: platformer/types.wgsl. Twin: src/env/platformer/cpu.rs `render_main`.

@group(0) @binding(0) var<storage, read> params: PlatParams;
@group(0) @binding(1) var<storage, read> states: array<PlatState>;
@group(0) @binding(2) var<storage, read> level: array<u32>;
@group(0) @binding(3) var<storage, read> gfx: array<u32>;
@group(0) @binding(4) var<storage, read> terminated_in: array<u32>;
@group(0) @binding(5) var<storage, read> truncated_in: array<u32>;
@group(0) @binding(6) var<storage, read_write> obs: array<u32>;
@group(0) @binding(7) var<storage, read_write> final_obs: array<u32>;

// Sprites of the state being drawn (x, y, sprite id, mirrored).
var<private> sprites: array<vec4<i32>, 9>;
var<private> num_sprites: u32;

fn gfx_byte(i: u32) -> u32 {
    return (gfx[i >> 2u] >> ((i & 3u) * 8u)) & 0xffu;
}

// Collect the sprites of state `si`: enemies first, Mario last (drawn on top).
fn collect_sprites(si: u32) {
    num_sprites = 0u;
    let t = i32(states[si].tic >> 3u) & 1;
    for (var i = 0u; i < MAX_ENEMIES; i++) {
        let en = states[si].enemies[i];
        if en.mode == MODE_EMPTY {
            continue;
        }
        var id = i32(SPR_GOOMBA);
        var flip = t;
        if en.kind == KIND_KOOPA {
            id = i32(SPR_KOOPA1) + t;
            flip = select(0, 1, en.vx > 0);
            if en.mode == MODE_SQUASHED {
                id = i32(SPR_KOOPA_SHELL);
            }
        } else if en.mode == MODE_SQUASHED {
            id = i32(SPR_GOOMBA_FLAT);
            flip = 0;
        }
        sprites[num_sprites] = vec4<i32>(en.x >> SUB_BITS, en.y >> SUB_BITS, id, flip);
        num_sprites += 1u;
    }
    let m = states[si];
    var id = i32(SPR_MARIO_STAND);
    if m.on_ground == 0u {
        id = i32(SPR_MARIO_JUMP);
    } else if m.skid != 0u {
        id = i32(SPR_MARIO_SKID);
    } else if m.vx != 0 {
        id = i32(SPR_MARIO_WALK1) + ((m.x >> (SUB_BITS + 3u)) & 1);
    }
    sprites[num_sprites] = vec4<i32>(m.x >> SUB_BITS, m.y >> SUB_BITS, id, i32(m.facing));
    num_sprites += 1u;
}

// The map's pixel at (wx, wy) with its right, lower and lower-right neighbours, a byte each.
fn map_quad(wx: i32, wy: i32) -> u32 {
    return gfx[GFX_QUADS + u32(wy) * params.level_w * 16u + u32(wx)];
}

// Grey of the world pixel (wx, wy): the map, then the sprites over it.
fn pixel(wx: i32, wy: i32) -> u32 {
    var g = map_quad(wx, wy) & 0xffu;
    for (var k = 0u; k < num_sprites; k++) {
        let sp = sprites[k];
        let dx = wx - sp.x;
        let dy = wy - sp.y;
        if u32(dx) < 16u && u32(dy) < 16u {
            let fx = select(dx, 15 - dx, sp.w != 0);
            let sc = gfx_byte(GFX_SPRITES * 4u + u32(sp.z) * 256u + u32(dy) * 16u + u32(fx));
            if sc != 0u {
                g = gfx[GFX_PALETTE + sc];
            }
        }
    }
    return g;
}

// OpenCV-style fixed-point bilinear: 11-bit weights, horizontal then vertical, rounded.
fn bilinear(a: u32, b: u32, c: u32, d: u32, wx1: u32, wy1: u32) -> u32 {
    let top = a * (COEF_ONE - wx1) + b * wx1;
    let bottom = c * (COEF_ONE - wx1) + d * wx1;
    return (top * (COEF_ONE - wy1) + bottom * wy1 + (1u << 21u)) >> 22u;
}

// Observation rows 2p and 2p + 1 of state `si`, packed 4 pixels a word (84 bytes). Every
// column from the map alone (one load each), then again, with the sprites, the few columns
// whose taps reach a sprite on the row (no branch in the main loop: lavapipe runs masked
// branches for all lanes).
fn render_pair(si: u32, p: u32) -> array<u32, 21> {
    var out: array<u32, 21>;
    collect_sprites(si);
    let cam = states[si].cam_x;
    for (var r = 0u; r < 2u; r++) {
        let oy = 2u * p + r;
        let ty = gfx[GFX_TAPS_Y + oy];
        let wy1 = ty >> 16u;
        let ya = CROP_Y + i32(ty & 0xffffu);
        for (var ox = 0u; ox < FRAME; ox++) {
            let tx = gfx[GFX_TAPS_X + ox];
            let xa = cam + CROP_X + i32(tx & 0xffffu);
            let q = map_quad(xa, ya);
            let v = bilinear(q & 0xffu, (q >> 8u) & 0xffu, (q >> 16u) & 0xffu, q >> 24u, tx >> 16u, wy1);
            let i = r * FRAME + ox;
            out[i >> 2u] = out[i >> 2u] | (v << ((i & 3u) * 8u));
        }
        for (var k = 0u; k < num_sprites; k++) {
            // Output columns whose taps (s0, s0 + 1) reach the sprite's columns c0..c0 + 15,
            // none when the sprite is not on rows ya, ya + 1 (an empty loop, not a branch).
            let sp = sprites[k];
            let c0 = sp.x - cam - CROP_X;
            let lo = gfx[GFX_INV_X + u32(clamp(c0 - 1, 0, 256))];
            var hi = gfx[GFX_INV_X + u32(clamp(c0 + 16, 0, 256))];
            hi = select(lo, hi, sp.y <= ya + 1 && ya < sp.y + 16);
            for (var ox = lo; ox < hi; ox++) {
                let tx = gfx[GFX_TAPS_X + ox];
                let xa = cam + CROP_X + i32(tx & 0xffffu);
                let v = bilinear(pixel(xa, ya), pixel(xa + 1, ya), pixel(xa, ya + 1), pixel(xa + 1, ya + 1), tx >> 16u, wy1);
                let i = r * FRAME + ox;
                let sh = (i & 3u) * 8u;
                out[i >> 2u] = (out[i >> 2u] & ~(0xffu << sh)) | (v << sh);
            }
        }
    }
    return out;
}

@compute @workgroup_size(64)
fn render_main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = gid.x + gid.y * nwg.x * 64u;
    if t >= params.num_envs * PAIRS {
        return;
    }
    let e = t / PAIRS;
    let p = t % PAIRS;
    let base = e * OBS_WORDS + p * PAIR_WORDS;
    if (terminated_in[e] | truncated_in[e]) != 0u {
        for (var f = 0u; f < STACK - 1u; f++) {
            for (var w = 0u; w < PAIR_WORDS; w++) {
                final_obs[base + f * FRAME_WORDS + w] = obs[base + (f + 1u) * FRAME_WORDS + w];
                obs[base + f * FRAME_WORDS + w] = 0u;
            }
        }
        let last = render_pair(params.num_envs + e, p);
        for (var w = 0u; w < PAIR_WORDS; w++) {
            final_obs[base + (STACK - 1u) * FRAME_WORDS + w] = last[w];
        }
    } else {
        for (var f = 0u; f < STACK - 1u; f++) {
            for (var w = 0u; w < PAIR_WORDS; w++) {
                obs[base + f * FRAME_WORDS + w] = obs[base + (f + 1u) * FRAME_WORDS + w];
            }
        }
    }
    let frame = render_pair(e, p);
    for (var w = 0u; w < PAIR_WORDS; w++) {
        obs[base + (STACK - 1u) * FRAME_WORDS + w] = frame[w];
    }
}
