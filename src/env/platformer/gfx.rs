//! The platformer's graphics, made once per level on the host and shared by both paths: the
//! palette (day / night, RGB and its grey), the 16×16 pixels of every graphic tile id and of
//! every sprite (palette indices; 0 is transparent in sprites), and the bilinear taps of the
//! 240×204 → 42×42 downscale. [`gfx_words`] packs what the render shader reads into the `gfx`
//! buffer (offsets `GFX_*` in `shaders/platformer/types.wgsl`): the palette's greys, the taps,
//! the sprites, and the whole map drawn once in grey as "quads" (each pixel with its three
//! bilinear neighbours in one word), so that a map sample costs one load.

use super::level::{Palette, tile};

/// Palette entries.
pub const PALETTE_LEN: usize = 16;

/// Palette indices.
mod pi {
    pub const SKY: u8 = 0;
    pub const BLACK: u8 = 1;
    pub const BROWN: u8 = 2;
    pub const LIGHT: u8 = 3;
    pub const GREEN: u8 = 4;
    pub const LGREEN: u8 = 5;
    pub const CLOUD: u8 = 6;
    pub const BUSH: u8 = 7;
    pub const TRUNK: u8 = 10;
    pub const YELLOW: u8 = 14;
}

/// RGB of each palette index.
pub fn palette_rgb(p: Palette) -> [[u8; 3]; PALETTE_LEN] {
    let mut c = [
        [92, 148, 252],  // 0 sky
        [0, 0, 0],       // 1 black (outlines)
        [200, 76, 12],   // 2 brown (ground, bricks)
        [252, 188, 176], // 3 light (highlights)
        [0, 128, 0],     // 4 dark green (pipes)
        [128, 208, 16],  // 5 light green (pipe shine, pole)
        [252, 252, 252], // 6 cloud white
        [0, 168, 0],     // 7 bush green
        [216, 40, 0],    // 8 red (Mario)
        [252, 152, 56],  // 9 skin
        [136, 112, 0],   // 10 dark brown (hair, boots, trunks)
        [153, 78, 0],    // 11 goomba brown
        [252, 204, 160], // 12 goomba tan
        [0, 168, 68],    // 13 koopa green
        [252, 160, 68],  // 14 yellow (question block, koopa skin)
        [252, 252, 252], // 15 white
    ];
    if p == Palette::Night {
        c[0] = [0, 0, 0];
        c[2] = [160, 60, 8];
        c[6] = [150, 150, 170];
        c[7] = [0, 104, 0];
        c[1] = [0, 0, 0];
    }
    c
}

/// Grey of an RGB colour (luma 0.299 / 0.587 / 0.114, rounded).
pub fn luma(c: [u8; 3]) -> u8 {
    ((299 * c[0] as u32 + 587 * c[1] as u32 + 114 * c[2] as u32 + 500) / 1000) as u8
}

/// Grey of each palette index.
pub fn palette_grey(p: Palette) -> [u8; PALETTE_LEN] {
    palette_rgb(p).map(luma)
}

/// Fill of a rounded blob (clouds, bushes) joined toward the neighbours in `mask`
/// (1 left, 2 right, 4 up, 8 down): 0 outside, 1 outline, 2 inside.
fn blob(mask: u8, px: i32, py: i32) -> u8 {
    // Half-unit coordinates of the pixel centre; the tile centre is (16, 16).
    let (hx, hy) = (2 * px + 1, 2 * py + 1);
    let quadrant_full = (hx < 16 && hy < 16 && mask & 1 != 0 && mask & 4 != 0)
        || (hx >= 16 && hy < 16 && mask & 2 != 0 && mask & 4 != 0)
        || (hx < 16 && hy >= 16 && mask & 1 != 0 && mask & 8 != 0)
        || (hx >= 16 && hy >= 16 && mask & 2 != 0 && mask & 8 != 0);
    if quadrant_full {
        return 2;
    }
    // Distance² to the skeleton: the centre plus a segment to each joined side.
    let mut d2 = (hx - 16).pow(2) + (hy - 16).pow(2);
    let seg_h = |d2: &mut i32, cond: bool, lo: i32, hi: i32| {
        if cond && hx >= lo && hx <= hi {
            *d2 = (*d2).min((hy - 16).pow(2));
        }
    };
    seg_h(&mut d2, mask & 1 != 0, 0, 16);
    seg_h(&mut d2, mask & 2 != 0, 16, 32);
    if mask & 4 != 0 && hy <= 16 {
        d2 = d2.min((hx - 16).pow(2));
    }
    if mask & 8 != 0 && hy >= 16 {
        d2 = d2.min((hx - 16).pow(2));
    }
    if d2 < 144 {
        2
    } else if d2 < 225 {
        1
    } else {
        0
    }
}

const QUESTION_GLYPH: [&str; 8] = [
    ".kkkk.", "kk..kk", "....kk", "...kk.", "..kk..", "......", "..kk..", "..kk..",
];

/// The 16×16 palette indices of graphic tile `id` (row-major, `[py * 16 + px]`).
pub fn tile_pixels(id: u8) -> [u8; 256] {
    use pi::*;
    let mut out = [SKY; 256];
    for py in 0..16i32 {
        for px in 0..16i32 {
            let c = match id {
                tile::SKY => SKY,
                i if (tile::CLOUD..tile::CLOUD + 16).contains(&i) => {
                    [SKY, BLACK, CLOUD][blob(i - tile::CLOUD, px, py) as usize]
                }
                i if (tile::BUSH..tile::BUSH + 16).contains(&i) => {
                    [SKY, BLACK, BUSH][blob(i - tile::BUSH, px, py) as usize]
                }
                tile::TRUNK => match px {
                    5..=10 if (px + py) % 5 == 0 => BROWN,
                    5..=10 => TRUNK,
                    _ => SKY,
                },
                tile::POLE => {
                    if px == 7 || px == 8 {
                        LGREEN
                    } else {
                        SKY
                    }
                }
                tile::POLE_TOP => {
                    let (dx, dy) = (2 * px - 15, 2 * py - 7);
                    let d2 = dx * dx + dy * dy;
                    if d2 <= 25 {
                        GREEN
                    } else if d2 <= 49 {
                        BLACK
                    } else if (px == 7 || px == 8) && py >= 7 {
                        LGREEN
                    } else if px < 7 && py >= 8 && (2 * py - 23).abs() <= px + 1 {
                        CLOUD
                    } else {
                        SKY
                    }
                }
                tile::CASTLE | tile::CASTLE_TOP | tile::DOOR => {
                    let brick =
                        if py % 8 == 7 || (py / 8 == 0 && px == 15) || (py / 8 == 1 && px == 7) {
                            BLACK
                        } else {
                            BROWN
                        };
                    match id {
                        tile::CASTLE_TOP if py < 6 && !(px < 5 || px > 10) => SKY,
                        tile::DOOR
                            if py >= 6 || (2 * px - 15).pow(2) + (2 * py - 12).pow(2) < 196 =>
                        {
                            BLACK
                        }
                        _ => brick,
                    }
                }
                tile::GROUND => {
                    if py == 0 || px == 0 {
                        LIGHT
                    } else if py == 15 || px == 15 {
                        BLACK
                    } else if (px == 9 && py <= 9) || (py == 9 && px >= 9) || (py == 4 && px <= 3) {
                        BLACK
                    } else if (px == 10 && py <= 8) || (py == 10 && px >= 10) {
                        LIGHT
                    } else {
                        BROWN
                    }
                }
                tile::BRICK => {
                    if py == 0 {
                        LIGHT
                    } else if py % 8 == 7 || (py / 8 == 0 && px == 15) || (py / 8 == 1 && px == 7) {
                        BLACK
                    } else {
                        BROWN
                    }
                }
                tile::QUESTION => {
                    let g = if (5..11).contains(&px) && (4..12).contains(&py) {
                        QUESTION_GLYPH[(py - 4) as usize].as_bytes()[(px - 5) as usize]
                    } else {
                        b'.'
                    };
                    if px == 15 || py == 15 {
                        BLACK
                    } else if px == 0 || py == 0 {
                        LIGHT
                    } else if g == b'k' {
                        BROWN
                    } else if (px == 2 || px == 13) && (py == 2 || py == 13) {
                        BLACK
                    } else {
                        YELLOW
                    }
                }
                tile::BLOCK => {
                    let d = px.min(py).min(15 - px).min(15 - py);
                    if d < 3 {
                        if px < 15 - py { LIGHT } else { BLACK }
                    } else {
                        BROWN
                    }
                }
                tile::PIPE_TOP_L | tile::PIPE_TOP_R => {
                    let x = if id == tile::PIPE_TOP_L { px } else { px + 16 };
                    if py == 0 || py == 15 || x == 0 || x == 31 {
                        BLACK
                    } else if x == 3 || x == 4 || x == 7 {
                        LGREEN
                    } else if x >= 26 && x % 2 == py % 2 {
                        BLACK
                    } else {
                        GREEN
                    }
                }
                tile::PIPE_L | tile::PIPE_R => {
                    let x = if id == tile::PIPE_L { px } else { px + 16 };
                    if !(2..=29).contains(&x) {
                        SKY
                    } else if x == 2 || x == 29 {
                        BLACK
                    } else if x == 5 || x == 6 || x == 9 {
                        LGREEN
                    } else if x >= 24 && x % 2 == py % 2 {
                        BLACK
                    } else {
                        GREEN
                    }
                }
                tile::PLAT_L | tile::PLAT_M | tile::PLAT_R => {
                    let corner = match id {
                        tile::PLAT_L => px + py < 3,
                        tile::PLAT_R => (15 - px) + py < 3,
                        _ => false,
                    };
                    if corner {
                        SKY
                    } else if py == 0
                        || (id == tile::PLAT_L && px == 0)
                        || (id == tile::PLAT_R && px == 15)
                        || (id == tile::PLAT_L && px + py == 3)
                        || (id == tile::PLAT_R && (15 - px) + py == 3)
                    {
                        BLACK
                    } else if (px * 3 + py * 5) % 11 == 0 {
                        LGREEN
                    } else {
                        BUSH
                    }
                }
                _ => SKY,
            };
            out[(py * 16 + px) as usize] = c;
        }
    }
    out
}

/// Sprite ids (rows of the sprite table).
pub mod sprite {
    /// Mario standing.
    pub const MARIO_STAND: u32 = 0;
    /// Mario walking, first frame.
    pub const MARIO_WALK1: u32 = 1;
    /// Mario walking, second frame.
    pub const MARIO_WALK2: u32 = 2;
    /// Mario in the air.
    pub const MARIO_JUMP: u32 = 3;
    /// Mario skidding.
    pub const MARIO_SKID: u32 = 4;
    /// Goomba.
    pub const GOOMBA: u32 = 5;
    /// Squashed goomba.
    pub const GOOMBA_FLAT: u32 = 6;
    /// Koopa, first frame.
    pub const KOOPA1: u32 = 7;
    /// Koopa, second frame.
    pub const KOOPA2: u32 = 8;
    /// Stomped koopa (its shell).
    pub const KOOPA_SHELL: u32 = 9;
    /// Number of sprites.
    pub const COUNT: usize = 10;
}

// Sprite art, 16×16, facing right (Mario) or left (enemies). '.' transparent, k black,
// R red, S skin, H dark brown, G goomba brown, T tan, K koopa green, W white, Y yellow,
// g light green.
const MARIO_TOP: [&str; 8] = [
    "................",
    ".....RRRRR......",
    "....RRRRRRRRR...",
    "....HHHSSkS.....",
    "...HSHSSSkSSS...",
    "...HSHHSSSkSSS..",
    "...HHSSSSkkkk...",
    ".....SSSSSSS....",
];
const MARIO_STAND_BOTTOM: [&str; 8] = [
    "....RRHRRR......",
    "...RRRHRRHRRR...",
    "..RRRRHHHHRRRR..",
    "..SSRHYHHYHRSS..",
    "..SSSHHHHHHSSS..",
    "..SSHHHHHHHHSS..",
    "....HHH..HHH....",
    "...HHHH..HHHH...",
];
const MARIO_WALK1_BOTTOM: [&str; 8] = [
    "....RRRHRR......",
    "..RRRRHHRRRRSS..",
    "..SSRRHYHHHRSS..",
    "..SS.HHHHHHH....",
    ".....HHHHHHH....",
    "....HHHH.HHH....",
    "...HHHH...HHH...",
    "...HHH.....HHH..",
];
const MARIO_WALK2_BOTTOM: [&str; 8] = [
    "....RRHRRR......",
    "...RRRRHHRR.....",
    "...RRRHYHHHSS...",
    "...RRHHHHHHSS...",
    "....HHHHHHH.....",
    ".....HHHHH......",
    ".....HHHH.......",
    ".....HHHHH......",
];
const MARIO_JUMP_ROWS: [&str; 16] = [
    ".............SSS",
    ".....RRRRR...SSS",
    "....RRRRRRRRRSS.",
    "....HHHSSkS.RRR.",
    "...HSHSSSkSSRRR.",
    "...HSHHSSSkSSSR.",
    "...HHSSSSkkkkRR.",
    ".....SSSSSSSRR..",
    "..RRRRRHRRRHR...",
    ".RRRRRRRHRRRH..H",
    "SSRRRRRRHHHHH..H",
    "SSS.HHYHHYHHH.HH",
    ".S.HHHHHHHHHHHHH",
    "..HHHHHHHHHHHHHH",
    ".HHHHHHH........",
    ".H..............",
];
const MARIO_SKID_BOTTOM: [&str; 8] = [
    "...RRRHRR.......",
    "..SSRRRHHRRR....",
    "..SSRRHYHHRRR...",
    "...SHHHHHHRRRR..",
    "....HHHHHHHRSS..",
    ".....HHHHHHSSS..",
    "....HHHHHHHH....",
    "...HHHH..HHHH...",
];
const GOOMBA_ROWS: [&str; 16] = [
    "......GGGG......",
    ".....GGGGGG.....",
    "....GGGGGGGG....",
    "...GGGGGGGGGG...",
    "..GkkGGGGGGkkG..",
    ".GGGWkGGGGkWGGG.",
    ".GGGWkkkkkkWGGG.",
    "GGGGWkWGGWkWGGGG",
    "GGGGWWWGGWWWGGGG",
    "GGGGGGGGGGGGGGGG",
    ".GGGGTTTTTTGGGG.",
    ".....TTTTTT.....",
    "....TTTTTTTTkk..",
    "...kkTTTTTTkkkk.",
    "..kkkkkTTkkkkkk.",
    "..kkkkkk..kkkk..",
];
const GOOMBA_FLAT_ROWS: [&str; 8] = [
    "......GGGG......",
    "...GGGGGGGGGG...",
    ".GGkkWGGGGWkkGG.",
    "GGGGWWWGGWWWGGGG",
    ".GGGGTTTTTTGGGG.",
    "....TTTTTTTT....",
    "..kkkkkk.kkkkkk.",
    "..kkkkkk.kkkkkk.",
];
const KOOPA_TOP: [&str; 8] = [
    ".....YY.........",
    "....YYYY........",
    "....YkYY........",
    "...YYkYY........",
    "...YYYYY........",
    "....YYYY.KKKK...",
    ".....YY.KKgKKK..",
    ".....YYKgKKgKKK.",
];
const KOOPA_BOTTOM1: [&str; 8] = [
    ".....YKKKgKKgKK.",
    "....WYKgKKgKKgK.",
    "....WWKKgKKgKKK.",
    "....WWWKKKKKKKW.",
    ".....WWWWWWWWW..",
    ".....YYY..YYY...",
    "....YYYY..YYYY..",
    "....YYY...YYY...",
];
const KOOPA_BOTTOM2: [&str; 8] = [
    ".....YKKKgKKgKK.",
    "....WYKgKKgKKgK.",
    "....WWKKgKKgKKK.",
    "....WWWKKKKKKKW.",
    ".....WWWWWWWWW..",
    "......YYYYYY....",
    ".....YYYYYY.....",
    "......YYYY......",
];
const KOOPA_SHELL_ROWS: [&str; 8] = [
    ".....KKKKKK.....",
    "...KKgKKgKKgK...",
    "..KgKKgKKgKKgK..",
    "..KKKgKKgKKgKK..",
    ".WKKKKKKKKKKKKW.",
    ".WWWWWWWWWWWWWW.",
    "..WWWWWWWWWWWW..",
    "................",
];

fn art_index(c: u8) -> u8 {
    match c {
        b'k' => 1,
        b'R' => 8,
        b'S' => 9,
        b'H' => 10,
        b'G' => 11,
        b'T' => 12,
        b'K' => 13,
        b'Y' => 14,
        b'W' => 15,
        b'g' => 5,
        _ => 0,
    }
}

fn art(rows: &[&str]) -> [u8; 256] {
    let mut out = [0u8; 256];
    let top = 16 - rows.len();
    for (y, row) in rows.iter().enumerate() {
        for (x, c) in row.bytes().enumerate() {
            out[(top + y) * 16 + x] = art_index(c);
        }
    }
    out
}

fn art2(top: &[&str; 8], bottom: &[&str; 8]) -> [u8; 256] {
    let rows: Vec<&str> = top.iter().chain(bottom.iter()).copied().collect();
    art(&rows)
}

/// The 16×16 palette indices of sprite `id` (0 transparent), bottom-aligned.
pub fn sprite_pixels(id: u32) -> [u8; 256] {
    match id {
        sprite::MARIO_STAND => art2(&MARIO_TOP, &MARIO_STAND_BOTTOM),
        sprite::MARIO_WALK1 => art2(&MARIO_TOP, &MARIO_WALK1_BOTTOM),
        sprite::MARIO_WALK2 => art2(&MARIO_TOP, &MARIO_WALK2_BOTTOM),
        sprite::MARIO_JUMP => art(&MARIO_JUMP_ROWS),
        sprite::MARIO_SKID => art2(&MARIO_TOP, &MARIO_SKID_BOTTOM),
        sprite::GOOMBA => art(&GOOMBA_ROWS),
        sprite::GOOMBA_FLAT => art(&GOOMBA_FLAT_ROWS),
        sprite::KOOPA1 => art2(&KOOPA_TOP, &KOOPA_BOTTOM1),
        sprite::KOOPA2 => art2(&KOOPA_TOP, &KOOPA_BOTTOM2),
        sprite::KOOPA_SHELL => art(&KOOPA_SHELL_ROWS),
        _ => [0; 256],
    }
}

/// Crop of the 256×240 screen, as the reference code crops the NES frame (rows 24..-12,
/// columns 8..-8): the first column and row, and the size.
pub const CROP_X: i32 = 8;
/// First cropped row.
pub const CROP_Y: i32 = 24;
/// Cropped width.
pub const CROP_W: u32 = 240;
/// Cropped height.
pub const CROP_H: u32 = 204;
/// Weight scale of the bilinear taps (OpenCV's `INTER_RESIZE_COEF_SCALE`).
pub const COEF_ONE: u32 = 2048;

/// The bilinear taps of a `src → dst` resize along one axis, OpenCV `INTER_LINEAR` style:
/// source coordinate `(d + 0.5) * src / dst - 0.5`, computed exactly in integers, weight of
/// the second tap rounded to 1/2048. Entry `d` is `s0 | w1 << 16` (taps `s0`, `s0 + 1`,
/// weights `2048 - w1`, `w1`).
pub fn taps(src: u32, dst: u32) -> Vec<u32> {
    (0..dst)
        .map(|d| {
            let num = (2 * d as i64 + 1) * src as i64 - dst as i64;
            let den = 2 * dst as i64;
            let (mut s0, mut w1) = if num <= 0 {
                (0, 0)
            } else {
                (num / den, ((num % den) * COEF_ONE as i64 + den / 2) / den)
            };
            if s0 >= src as i64 - 1 {
                s0 = src as i64 - 2;
                w1 = COEF_ONE as i64;
            }
            (s0 as u32) | (w1 as u32) << 16
        })
        .collect()
}

/// Word offsets inside the gfx buffer (twins of `GFX_*` in `types.wgsl`).
pub const GFX_PALETTE: usize = 0;
/// Horizontal taps (42 words).
pub const GFX_TAPS_X: usize = 16;
/// Vertical taps (42 words).
pub const GFX_TAPS_Y: usize = 58;
/// Inverse of the horizontal taps: word `m` (0..=256) is the first output column whose first
/// tap is at or right of source column `m` (42 when none), 257 words.
pub const GFX_INV_X: usize = 100;
/// Sprite pixels, as palette indices (0 transparent): 64 words (256 bytes) per sprite.
pub const GFX_SPRITES: usize = 384;
/// The map drawn once in grey, one word per pixel holding the pixel and its right, lower and
/// lower-right neighbours (the four taps of a bilinear sample there): word `y * width_px + x`
/// is `p(x, y) | p(x + 1, y) << 8 | p(x, y + 1) << 16 | p(x + 1, y + 1) << 24` (edges repeat).
pub const GFX_QUADS: usize = GFX_SPRITES + sprite::COUNT * 64;

/// [`GFX_INV_X`]'s table for the taps `tx`.
pub fn inverse_taps(tx: &[u32]) -> Vec<u32> {
    (0..=256u32)
        .map(|m| tx.iter().position(|t| t & 0xffff >= m).unwrap_or(tx.len()) as u32)
        .collect()
}

/// The gfx buffer of `level`.
pub fn gfx_words(level: &super::level::Level) -> Vec<u32> {
    let width_px = level.width * 16;
    let mut w = vec![0u32; GFX_QUADS + width_px * 240];
    let grey = palette_grey(level.palette);
    for (i, g) in grey.iter().enumerate() {
        w[GFX_PALETTE + i] = *g as u32;
    }
    let fr = super::super::FRAME as u32;
    w[GFX_TAPS_X..GFX_TAPS_X + 42].copy_from_slice(&taps(CROP_W, fr));
    w[GFX_TAPS_Y..GFX_TAPS_Y + 42].copy_from_slice(&taps(CROP_H, fr));
    w[GFX_INV_X..GFX_INV_X + 257].copy_from_slice(&inverse_taps(&taps(CROP_W, fr)));
    let tiles: Vec<[u8; 256]> = (0..tile::COUNT).map(|i| tile_pixels(i as u8)).collect();
    {
        let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut w);
        for id in 0..sprite::COUNT {
            let o = (GFX_SPRITES + id * 64) * 4;
            bytes[o..o + 256].copy_from_slice(&sprite_pixels(id as u32));
        }
    }
    let p = |x: usize, y: usize| -> u32 {
        let (x, y) = (x.min(width_px - 1), y.min(239));
        let t = level.tiles[(x / 16) * 16 + y / 16] as usize;
        grey[tiles[t][(y % 16) * 16 + x % 16] as usize] as u32
    };
    for y in 0..240 {
        for x in 0..width_px {
            w[GFX_QUADS + y * width_px + x] =
                p(x, y) | p(x + 1, y) << 8 | p(x, y + 1) << 16 | p(x + 1, y + 1) << 24;
        }
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn taps_stay_inside_the_source() {
        for (src, dst) in [(240, 42), (204, 42)] {
            for t in taps(src, dst) {
                let (s0, w1) = (t & 0xffff, t >> 16);
                assert!(s0 + 1 < src && w1 <= COEF_ONE, "{src}->{dst}: {s0} {w1}");
            }
        }
        // (0 + 0.5) * 240 / 42 - 0.5 = 2.357...: taps 2 and 3, weight 0.357 * 2048 = 731.4.
        assert_eq!(taps(240, 42)[0], 2 | 731 << 16);
    }

    #[test]
    fn sprite_art_is_16_wide_and_every_sprite_and_tile_is_drawn() {
        for rows in [
            &MARIO_TOP[..],
            &MARIO_STAND_BOTTOM,
            &MARIO_WALK1_BOTTOM,
            &MARIO_WALK2_BOTTOM,
            &MARIO_JUMP_ROWS,
            &MARIO_SKID_BOTTOM,
            &GOOMBA_ROWS,
            &GOOMBA_FLAT_ROWS,
            &KOOPA_TOP,
            &KOOPA_BOTTOM1,
            &KOOPA_BOTTOM2,
            &KOOPA_SHELL_ROWS,
        ] {
            for r in rows {
                assert_eq!(r.len(), 16, "{r:?}");
                assert!(r.bytes().all(|c| c == b'.' || art_index(c) != 0), "{r:?}");
            }
        }
        for id in 0..sprite::COUNT as u32 {
            assert!(
                sprite_pixels(id).iter().filter(|&&c| c != 0).count() > 40,
                "sprite {id}"
            );
        }
        for id in (1..tile::COUNT as u8).filter(|&i| i != tile::DOOR + 1) {
            // (id 39, between the background and the solid ids, is unused)
            assert!(
                tile_pixels(id).iter().any(|&c| c != 0),
                "tile {id} is blank"
            );
        }
    }

    #[test]
    fn night_sky_is_black_and_day_sky_is_not() {
        assert_eq!(palette_grey(Palette::Night)[0], 0);
        assert!(palette_grey(Palette::Day)[0] > 100);
    }
}
