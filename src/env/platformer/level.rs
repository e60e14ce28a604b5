//! Level files of the platformer: a text tile map with a small header.
//!
//! ```text
//! ; comments start with ';' (the map uses '#')
//! name: World 1
//! palette: day          ; day | night
//! time: 400             ; level timer in timer units of 24 tics (default 400)
//! ---
//! <exactly 15 rows of tiles, all of the same width (16 to 1024 tiles)>
//! ```
//!
//! One character is one 16×16-unit tile; row 1 of the map is the top of the screen and row 15
//! the bottom, so a map is as tall as the NES screen (240 units). Tiles:
//!
//! | char | tile | solid |
//! |---|---|---|
//! | `.` | sky | no |
//! | `#` | ground | yes |
//! | `B` | brick | yes |
//! | `?` | question block | yes |
//! | `X` | hard block (stairs) | yes |
//! | `P` | pipe (runs of exactly 2 side by side; the top row gets the rim) | yes |
//! | `=` | platform (tree top) | yes |
//! | `c` `b` | cloud, bush (background) | no |
//! | `t` | tree trunk (background) | no |
//! | `C` `D` | castle wall, castle door (background) | no |
//! | `F` | flag pole: one column, the top tile carries the flag; touching it wins | no |
//! | `M` | Mario's start (exactly one) | no |
//! | `g` `k` | a goomba's, a koopa's start | no |
//!
//! Errors name the place: `file:line:col: what is wrong`.

use std::path::{Path, PathBuf};

use crate::{Error, Result};

/// Map rows (the NES screen is 15 tiles of 16 units tall).
pub const ROWS: usize = 15;
/// Narrowest map, in tiles (one screen).
pub const MIN_WIDTH: usize = 16;
/// Widest map, in tiles.
pub const MAX_WIDTH: usize = 1024;
/// Most enemies a level may place.
pub const MAX_SPAWNS: usize = 255;
/// Tics per unit of the level timer (as in Super Mario Bros.).
pub const TICS_PER_TIME_UNIT: u32 = 24;

/// The palettes a level can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Palette {
    /// Blue sky.
    Day,
    /// Black sky, dimmed background.
    Night,
}

/// Enemy kinds (the value stored in the state's `kind`).
pub const KIND_GOOMBA: u32 = 1;
/// The second enemy kind: walks, turns at walls and at ledges.
pub const KIND_KOOPA: u32 = 2;

/// One enemy's start tile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Spawn {
    /// Tile column.
    pub tx: u32,
    /// Tile row (0 = top).
    pub ty: u32,
    /// [`KIND_GOOMBA`] or [`KIND_KOOPA`].
    pub kind: u32,
}

/// Graphic tile ids (one byte per map tile in the level buffer). Ids below [`SOLID_FROM`] are
/// background; the rest are solid.
pub mod tile {
    /// Empty sky.
    pub const SKY: u8 = 0;
    /// Cloud pieces: `CLOUD + neighbour mask` (1 left, 2 right, 4 up, 8 down).
    pub const CLOUD: u8 = 1;
    /// Bush pieces: `BUSH + neighbour mask`.
    pub const BUSH: u8 = 17;
    /// Tree trunk.
    pub const TRUNK: u8 = 33;
    /// Flag pole.
    pub const POLE: u8 = 34;
    /// Top of the flag pole, with the flag.
    pub const POLE_TOP: u8 = 35;
    /// Castle wall.
    pub const CASTLE: u8 = 36;
    /// Castle wall with battlements (nothing of the castle above).
    pub const CASTLE_TOP: u8 = 37;
    /// Castle door.
    pub const DOOR: u8 = 38;
    /// First solid id.
    pub const SOLID_FROM: u8 = 40;
    /// Ground.
    pub const GROUND: u8 = 40;
    /// Brick.
    pub const BRICK: u8 = 41;
    /// Question block.
    pub const QUESTION: u8 = 42;
    /// Hard block.
    pub const BLOCK: u8 = 43;
    /// Pipe rim, left half.
    pub const PIPE_TOP_L: u8 = 44;
    /// Pipe rim, right half.
    pub const PIPE_TOP_R: u8 = 45;
    /// Pipe body, left half.
    pub const PIPE_L: u8 = 46;
    /// Pipe body, right half.
    pub const PIPE_R: u8 = 47;
    /// Platform, left end.
    pub const PLAT_L: u8 = 48;
    /// Platform, middle.
    pub const PLAT_M: u8 = 49;
    /// Platform, right end.
    pub const PLAT_R: u8 = 50;
    /// Number of graphic tile ids.
    pub const COUNT: usize = 51;
}
pub use tile::SOLID_FROM;

/// A parsed, validated level.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// The `name:` header (or the file name).
    pub name: String,
    /// Where it came from (`<builtin:1>` or the file's path).
    pub source: PathBuf,
    /// The `palette:` header.
    pub palette: Palette,
    /// The `time:` header, in timer units of [`TICS_PER_TIME_UNIT`] tics.
    pub time: u32,
    /// Width in tiles.
    pub width: usize,
    /// Graphic tile ids, column-major with 16 bytes a column (row 15 unused, 0):
    /// `tiles[tx * 16 + ty]`.
    pub tiles: Vec<u8>,
    /// Mario's start tile (column, row).
    pub start: (u32, u32),
    /// The flag pole's column.
    pub flag_col: u32,
    /// Enemy starts, sorted by column then row.
    pub spawns: Vec<Spawn>,
}

impl Level {
    /// The level timer in tics.
    pub fn timer_tics(&self) -> u32 {
        self.time * TICS_PER_TIME_UNIT
    }

    /// The graphic id at (column, row); outside the map: solid at the sides, sky above and
    /// below (as the physics sees it).
    pub fn tile(&self, tx: i32, ty: i32) -> u8 {
        if tx < 0 || tx >= self.width as i32 {
            return tile::BLOCK;
        }
        if !(0..ROWS as i32).contains(&ty) {
            return tile::SKY;
        }
        self.tiles[tx as usize * 16 + ty as usize]
    }

    /// Width in units (pixels).
    pub fn width_px(&self) -> i32 {
        self.width as i32 * 16
    }

    /// The x of the flag pole (its centre line), in units.
    pub fn flag_px(&self) -> i32 {
        self.flag_col as i32 * 16 + 8
    }
}

/// The built-in level files.
pub const BUILTIN: &[(&str, &str)] = &[
    ("1", include_str!("../../../levels/level1.txt")),
    ("2", include_str!("../../../levels/level2.txt")),
    ("3", include_str!("../../../levels/level3.txt")),
];

/// Load `name`: a built-in level (`1`, `2`, `3`) or the path of a level file.
pub fn load(name: &str) -> Result<Level> {
    if let Some((n, text)) = BUILTIN.iter().find(|(n, _)| *n == name) {
        return parse(text, Path::new(&format!("<builtin:{n}>")));
    }
    let path = Path::new(name);
    if !path.exists() {
        return Err(Error::config(format!(
            "level {name:?} is neither a built-in level (1, 2, 3) nor an existing file"
        )));
    }
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse(&text, path)
}

fn tile_char_known(c: char) -> bool {
    ".#B?XP=cbtCDFMgk".contains(c)
}

/// Parse and validate a level's text; `path` names it in errors.
pub fn parse(text: &str, path: &Path) -> Result<Level> {
    let err = |line: usize, col: usize, msg: String| Error::parse(path, line, col, msg);
    let lines: Vec<&str> = text.lines().collect();
    let mut name: Option<String> = None;
    let mut palette: Option<Palette> = None;
    let mut time: Option<u32> = None;
    let mut i = 0;
    let mut separator = None;
    // Header: `key: value` lines up to `---`.
    while i < lines.len() {
        let raw = lines[i];
        let line_no = i + 1;
        i += 1;
        let content = raw.split(';').next().unwrap_or("");
        let t = content.trim();
        if t.is_empty() {
            continue;
        }
        if t == "---" {
            separator = Some(line_no);
            break;
        }
        let col0 = raw.len() - raw.trim_start().len() + 1;
        let Some((key, value)) = t.split_once(':') else {
            return Err(err(
                line_no,
                col0,
                format!("expected a header line `key: value` or `---` before the map, got {t:?}"),
            ));
        };
        let key = key.trim();
        let value = value.trim();
        let vcol = raw.find(value).map(|p| p + 1).unwrap_or(col0);
        match key {
            "name" => {
                if name.is_some() {
                    return Err(err(line_no, col0, "duplicate header `name`".into()));
                }
                name = Some(value.to_string());
            }
            "palette" => {
                if palette.is_some() {
                    return Err(err(line_no, col0, "duplicate header `palette`".into()));
                }
                palette = Some(match value {
                    "day" => Palette::Day,
                    "night" => Palette::Night,
                    other => {
                        return Err(err(
                            line_no,
                            vcol,
                            format!("unknown palette {other:?} (known: day, night)"),
                        ));
                    }
                });
            }
            "time" => {
                if time.is_some() {
                    return Err(err(line_no, col0, "duplicate header `time`".into()));
                }
                let v: u32 = value.parse().map_err(|_| {
                    err(
                        line_no,
                        vcol,
                        format!("time {value:?} is not a whole number of timer units"),
                    )
                })?;
                if !(1..=9999).contains(&v) {
                    return Err(err(
                        line_no,
                        vcol,
                        format!("time {v} is out of range (1..=9999 timer units of 24 tics)"),
                    ));
                }
                time = Some(v);
            }
            other => {
                return Err(err(
                    line_no,
                    col0,
                    format!("unknown header {other:?} (known: name, palette, time)"),
                ));
            }
        }
    }
    let Some(sep_line) = separator else {
        return Err(err(
            lines.len().max(1),
            1,
            "no `---` line: the map must follow the header after a line `---`".into(),
        ));
    };
    // Map rows: the next 15 lines, then only blank lines.
    let first_row = sep_line; // 0-based index of the first map line
    let mut rows: Vec<(usize, Vec<char>)> = Vec::new();
    let mut j = first_row;
    while j < lines.len() && rows.len() < ROWS {
        let line = lines[j].trim_end();
        rows.push((j + 1, line.chars().collect()));
        j += 1;
    }
    if rows.len() < ROWS {
        return Err(err(
            lines.len().max(1),
            1,
            format!(
                "the map has {} rows after `---` (line {sep_line}), a level needs exactly {ROWS}",
                rows.len()
            ),
        ));
    }
    while j < lines.len() {
        if !lines[j].trim().is_empty() {
            return Err(err(
                j + 1,
                1,
                format!("text after the {ROWS} map rows (a level has exactly {ROWS} rows)"),
            ));
        }
        j += 1;
    }
    let width = rows[0].1.len();
    for (line_no, row) in &rows {
        if row.is_empty() {
            return Err(err(*line_no, 1, "empty map row".into()));
        }
        if row.len() != width {
            return Err(err(
                *line_no,
                row.len().min(width) + 1,
                format!(
                    "ragged map: this row has {} tiles, the first row (line {}) has {width}",
                    row.len(),
                    rows[0].0
                ),
            ));
        }
        if let Some((c, ch)) = row
            .iter()
            .enumerate()
            .find(|(_, ch)| !tile_char_known(**ch))
        {
            return Err(err(
                *line_no,
                c + 1,
                format!("unknown tile {ch:?} (known: . # B ? X P = c b t C D F M g k)"),
            ));
        }
    }
    let (line1, _) = rows[0];
    if width < MIN_WIDTH {
        return Err(err(
            line1,
            1,
            format!("the map is {width} tiles wide, at least {MIN_WIDTH} (one screen) are needed"),
        ));
    }
    if width > MAX_WIDTH {
        return Err(err(
            line1,
            MAX_WIDTH + 1,
            format!("the map is {width} tiles wide, at most {MAX_WIDTH} are allowed"),
        ));
    }
    let ch = |x: usize, y: usize| rows[y].1[x];
    let at = |x: usize, y: usize| (rows[y].0, x + 1);

    // Mario's start.
    let mut start = None;
    for y in 0..ROWS {
        for x in 0..width {
            if ch(x, y) == 'M' {
                if let Some((sx, sy)) = start {
                    let (l, c) = at(x, y);
                    let (l0, c0) = at(sx, sy);
                    return Err(err(
                        l,
                        c,
                        format!("a second Mario start 'M' (the first is at {l0}:{c0})"),
                    ));
                }
                start = Some((x, y));
            }
        }
    }
    let Some(start) = start else {
        return Err(err(line1, 1, "no Mario start 'M' in the map".into()));
    };
    // Pipes: every horizontal run of 'P' is exactly 2 tiles.
    for y in 0..ROWS {
        let mut x = 0;
        while x < width {
            if ch(x, y) == 'P' {
                let x0 = x;
                while x < width && ch(x, y) == 'P' {
                    x += 1;
                }
                if x - x0 != 2 {
                    let (l, c) = at(x0, y);
                    return Err(err(
                        l,
                        c,
                        format!(
                            "a pipe is {} tiles wide here; pipes are 2 tiles wide",
                            x - x0
                        ),
                    ));
                }
            } else {
                x += 1;
            }
        }
    }
    // Flag: one column, contiguous, standing on a solid tile, right of the start.
    let mut flag: Option<(usize, usize, usize)> = None; // column, top row, bottom row
    for x in 0..width {
        for y in 0..ROWS {
            if ch(x, y) != 'F' {
                continue;
            }
            match flag {
                None => flag = Some((x, y, y)),
                Some((fx, top, bottom)) if fx == x && y == bottom + 1 => flag = Some((fx, top, y)),
                Some((fx, top, _)) => {
                    let (l, c) = at(x, y);
                    let (l0, c0) = at(fx, top);
                    return Err(err(
                        l,
                        c,
                        format!(
                            "a second flag pole piece apart from the pole at {l0}:{c0} \
                             (a level has one pole, one column of contiguous 'F')"
                        ),
                    ));
                }
            }
        }
    }
    let Some((flag_col, _, flag_bottom)) = flag else {
        return Err(err(line1, 1, "no flag 'F' in the map".into()));
    };
    if flag_bottom + 1 >= ROWS || !"#B?XP=".contains(ch(flag_col, flag_bottom + 1)) {
        let (l, c) = at(flag_col, flag_bottom);
        return Err(err(
            l,
            c,
            "the flag pole must stand on a solid tile (# B ? X P =)".into(),
        ));
    }
    if flag_col <= start.0 + 1 {
        let (l, c) = at(flag_col, flag_bottom);
        return Err(err(
            l,
            c,
            "the flag pole must be at least 2 tiles right of Mario's start".into(),
        ));
    }
    if start.1 + 1 >= ROWS {
        let (l, c) = at(start.0, start.1);
        return Err(err(
            l,
            c,
            "Mario's start cannot be on the bottom row".into(),
        ));
    }
    // Enemies.
    let mut spawns = Vec::new();
    for x in 0..width {
        for y in 0..ROWS {
            let kind = match ch(x, y) {
                'g' => KIND_GOOMBA,
                'k' => KIND_KOOPA,
                _ => continue,
            };
            if spawns.len() == MAX_SPAWNS {
                let (l, c) = at(x, y);
                return Err(err(
                    l,
                    c,
                    format!("more than {MAX_SPAWNS} enemies in one level"),
                ));
            }
            spawns.push(Spawn {
                tx: x as u32,
                ty: y as u32,
                kind,
            });
        }
    }
    // Graphic ids.
    let is = |x: i64, y: i64, c: char| -> bool {
        x >= 0
            && y >= 0
            && (x as usize) < width
            && (y as usize) < ROWS
            && ch(x as usize, y as usize) == c
    };
    let mut tiles = vec![0u8; width * 16];
    for x in 0..width {
        for y in 0..ROWS {
            let (xi, yi) = (x as i64, y as i64);
            let c = ch(x, y);
            let mask = |c: char| -> u8 {
                (is(xi - 1, yi, c) as u8)
                    | (is(xi + 1, yi, c) as u8) << 1
                    | (is(xi, yi - 1, c) as u8) << 2
                    | (is(xi, yi + 1, c) as u8) << 3
            };
            tiles[x * 16 + y] = match c {
                '#' => tile::GROUND,
                'B' => tile::BRICK,
                '?' => tile::QUESTION,
                'X' => tile::BLOCK,
                'P' => {
                    // Runs are exactly 2 wide (checked above): the left half has no pipe
                    // on its left.
                    let left = !is(xi - 1, yi, 'P');
                    let top = !is(xi, yi - 1, 'P');
                    match (top, left) {
                        (true, true) => tile::PIPE_TOP_L,
                        (true, false) => tile::PIPE_TOP_R,
                        (false, true) => tile::PIPE_L,
                        (false, false) => tile::PIPE_R,
                    }
                }
                '=' => match (is(xi - 1, yi, '='), is(xi + 1, yi, '=')) {
                    (false, _) => tile::PLAT_L,
                    (true, true) => tile::PLAT_M,
                    (true, false) => tile::PLAT_R,
                },
                'c' => tile::CLOUD + mask('c'),
                'b' => tile::BUSH + mask('b'),
                't' => tile::TRUNK,
                'C' => {
                    if is(xi, yi - 1, 'C') || is(xi, yi - 1, 'D') {
                        tile::CASTLE
                    } else {
                        tile::CASTLE_TOP
                    }
                }
                'D' => tile::DOOR,
                'F' => {
                    if is(xi, yi - 1, 'F') {
                        tile::POLE
                    } else {
                        tile::POLE_TOP
                    }
                }
                _ => tile::SKY, // '.', 'M', 'g', 'k'
            };
        }
    }
    let name = name.unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    Ok(Level {
        name,
        source: path.to_path_buf(),
        palette: palette.unwrap_or(Palette::Day),
        time: time.unwrap_or(400),
        width,
        tiles,
        start: (start.0 as u32, start.1 as u32),
        flag_col: flag_col as u32,
        spawns,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_levels_parse() {
        for (n, _) in BUILTIN {
            let l = load(n).unwrap();
            assert!(l.width >= MIN_WIDTH);
        }
    }
}
