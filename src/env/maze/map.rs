//! The maze map format: parse, validate (every error is `file:line:col: what is wrong`), and
//! the built-in maps (`mywayhome`, `pretrain`, embedded from `maps/`).
//!
//! ```text
//! # comment (outside the grid block)
//! name mywayhome
//! origin 160 128            world x of column 0's left edge, world y of row 0's top edge
//! cell 16                   cell size in map units (only 16 is supported)
//! area A room0 room brick   letter, name, room|corridor, wall texture (see TEXTURES)
//! grid                      one line per row, north first: '#' wall, a letter = floor of that area
//! ##AAAA##
//! end
//! spot 10 240 -176 0        id, x, y (map units, decimals allowed), heading in degrees
//! goal 1040 -352            the goal's centre (picked up at Chebyshev distance < 36)
//! task sparse spots=10 heading=0..0    spots: ids and ranges (10..26,30); heading optional
//! ```
//!
//! World coordinates are Doom's: x east, y north, in map units; fixed point 16.16 inside.

use std::path::{Path, PathBuf};

use crate::{Error, Result};

/// Cell size in map units (the only one supported: the physics shifts by 20 = 16 << 16).
pub const CELL: i32 = 16;
/// Largest grid side in cells (the raycaster's 32-bit time counters are sized for it).
pub const MAX_SIDE: usize = 128;
/// Most areas a map may define (the visited mask is a `u32`).
pub const MAX_AREAS: usize = 32;
/// Cell value of a wall. A floor cell holds `area | texture_slot << 8`.
pub const WALL: u32 = 0xFFFF_FFFF;
/// Player radius in map units (Doom's player: an axis-aligned box of half-side 16).
pub const RADIUS: i32 = 16;
/// The goal is picked up when both |dx| and |dy| are below this (player 16 + item 20).
pub const PICKUP: i32 = 36;
/// Largest |world coordinate| in map units (16.16 fixed point in an `i32`, with room to spare).
pub const MAX_COORD: i32 = 30000;
/// Most spawn spots a map may define.
pub const MAX_SPOTS: usize = 256;

/// The procedural wall textures a map may name (see `tables::texture_texel`).
pub const TEXTURES: &[&str] = &[
    // mywayhome's rooms and corridors
    "brick", "stone", "panel", "tile", "wood", "marble", "metal", "rock", "grate", "concrete",
    // pretrain's
    "circuit", "hex", "stripe", "plank", "cobble", "ribbed", "dots", "wave", "checker", "slate",
    "slab",
];

/// Room or corridor (rooms count towards the "rooms visited" metric).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AreaKind {
    /// A room.
    Room,
    /// A corridor (or any other non-room area).
    Corridor,
}

/// One area (Doom sector): its grid letter, name, kind and wall texture.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Area {
    /// The grid letter.
    pub letter: char,
    /// Name (for tables and pictures).
    pub name: String,
    /// Room or corridor.
    pub kind: AreaKind,
    /// Index into [`TEXTURES`].
    pub texture: usize,
}

/// A spawn spot, exact position (ViZDoom's MapSpots are not cell-aligned).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Spot {
    /// The spot id (Doom thing tid).
    pub id: u32,
    /// World x, 16.16 fixed point.
    pub x: i32,
    /// World y, 16.16 fixed point.
    pub y: i32,
    /// Heading (binary angle, 2^32 = 360°), a multiple of 2^16.
    pub heading: u32,
}

/// A named task: which spots an episode may start at, and the start heading.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Task {
    /// Name (`dense`, `sparse`, ...).
    pub name: String,
    /// Indices into [`MazeMap::spots`], in the order given.
    pub spots: Vec<usize>,
    /// `Some((lo, n))`: heading = `(lo + uniform[0, n)) << 16` (units of 2^16 BAM);
    /// `None`: the spot's own heading.
    pub heading: Option<(u32, u32)>,
}

/// A parsed and validated map.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MazeMap {
    /// Name from the header.
    pub name: String,
    /// Where it came from (`<builtin:NAME>` or a path), for messages.
    pub source: PathBuf,
    /// World x of column 0's left edge (map units).
    pub origin_x: i32,
    /// World y of row 0's top edge (map units).
    pub origin_y: i32,
    /// Grid width in cells.
    pub cols: usize,
    /// Grid height in cells.
    pub rows: usize,
    /// Row-major cells: [`WALL`] or the area index (texture slot added by the env).
    pub cells: Vec<u32>,
    /// Areas, in definition order (index = area id).
    pub areas: Vec<Area>,
    /// Spawn spots, in file order.
    pub spots: Vec<Spot>,
    /// Goal centre, world 16.16.
    pub goal: (i32, i32),
    /// Tasks, in file order.
    pub tasks: Vec<Task>,
}

const MYWAYHOME: &str = include_str!("../../../maps/mywayhome.map");
const PRETRAIN: &str = include_str!("../../../maps/pretrain.map");

/// Map units (f64) to 16.16.
pub fn to_fixed(v: f64) -> i32 {
    (v * 65536.0).round() as i32
}

/// 16.16 to map units.
pub fn from_fixed(v: i32) -> f64 {
    v as f64 / 65536.0
}

/// Degrees to binary angle, rounded to a multiple of 2^16.
pub fn degrees_to_bam(deg: f64) -> u32 {
    let units = (deg / 360.0 * 65536.0).round() as i64;
    (units.rem_euclid(65536) as u32) << 16
}

/// Binary angle to degrees in [0, 360).
pub fn bam_to_degrees(a: u32) -> f64 {
    a as f64 / 4294967296.0 * 360.0
}

struct Tok<'a> {
    col: usize,
    text: &'a str,
}

fn tokens(line: &str) -> Vec<Tok<'_>> {
    let mut out = Vec::new();
    let mut start: Option<usize> = None;
    let chars: Vec<(usize, char)> = line.char_indices().collect();
    for (ci, &(bi, ch)) in chars.iter().enumerate() {
        if ch.is_whitespace() {
            if let Some(s) = start.take() {
                let sb = chars[s].0;
                out.push(Tok {
                    col: s + 1,
                    text: &line[sb..bi],
                });
            }
        } else if start.is_none() {
            start = Some(ci);
        }
    }
    if let Some(s) = start {
        out.push(Tok {
            col: s + 1,
            text: &line[chars[s].0..],
        });
    }
    out
}

impl MazeMap {
    /// A built-in map (`mywayhome`, `pretrain`) or, failing that, the map file at `name`.
    pub fn load(name: &str) -> Result<MazeMap> {
        match name {
            "mywayhome" => MazeMap::parse(MYWAYHOME, "<builtin:mywayhome>"),
            "pretrain" => MazeMap::parse(PRETRAIN, "<builtin:pretrain>"),
            path => {
                let p = Path::new(path);
                if !p.exists() {
                    return Err(Error::config(format!(
                        "map {path:?} is neither a built-in map (mywayhome, pretrain) nor an \
                         existing file"
                    )));
                }
                let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
                MazeMap::parse(&text, p)
            }
        }
    }

    /// The text of a built-in map.
    pub fn builtin_text(name: &str) -> Option<&'static str> {
        match name {
            "mywayhome" => Some(MYWAYHOME),
            "pretrain" => Some(PRETRAIN),
            _ => None,
        }
    }

    /// Parse and validate map text; `source` names it in error messages.
    pub fn parse(text: &str, source: impl AsRef<Path>) -> Result<MazeMap> {
        let source = source.as_ref().to_path_buf();
        let err = |line: usize, col: usize, msg: String| Error::parse(&source, line, col, msg);
        let lines: Vec<&str> = text.lines().collect();
        let last_line = lines.len().max(1);

        let mut name: Option<String> = None;
        let mut origin: Option<(i32, i32)> = None;
        let mut origin_line: Option<usize> = None;
        let mut cell_seen = false;
        let mut areas: Vec<Area> = Vec::new();
        let mut grid: Vec<(usize, &str)> = Vec::new();
        let mut grid_line: Option<usize> = None;
        let mut spots: Vec<(Spot, usize, usize)> = Vec::new(); // spot, line, col of x
        let mut goal: Option<((i32, i32), usize, usize)> = None;
        // name, spot ids with their columns, heading, line
        type RawTask<'a> = (String, Vec<(u32, usize)>, Option<(u32, u32)>, usize);
        let mut raw_tasks: Vec<RawTask> = Vec::new();

        let num = |t: &Tok, line: usize, what: &str| -> Result<f64> {
            match t.text.parse::<f64>() {
                Ok(v) if v.is_finite() && v.abs() < 1e6 => Ok(v),
                _ => Err(err(
                    line,
                    t.col,
                    format!("{what}: {:?} is not a number (or is out of range)", t.text),
                )),
            }
        };
        let int = |t: &Tok, line: usize, what: &str| -> Result<i64> {
            match t.text.parse::<i64>() {
                Ok(v) if v.abs() < 1_000_000 => Ok(v),
                _ => Err(err(
                    line,
                    t.col,
                    format!(
                        "{what}: {:?} is not an integer (or is out of range)",
                        t.text
                    ),
                )),
            }
        };

        let mut i = 0;
        while i < lines.len() {
            let lno = i + 1;
            let line = lines[i];
            i += 1;
            let toks = tokens(line);
            if toks.is_empty() || toks[0].text.starts_with('#') {
                continue;
            }
            let want = |n: usize, usage: &str| -> Result<()> {
                if toks.len() != n {
                    let col = if toks.len() > n {
                        toks[n].col
                    } else {
                        line.trim_end().chars().count() + 1
                    };
                    Err(err(
                        lno,
                        col,
                        format!("`{}` takes {} field(s): {usage}", toks[0].text, n - 1),
                    ))
                } else {
                    Ok(())
                }
            };
            match toks[0].text {
                "name" => {
                    want(2, "name NAME")?;
                    if name.is_some() {
                        return Err(err(lno, 1, "a second `name` line".into()));
                    }
                    name = Some(toks[1].text.to_string());
                }
                "origin" => {
                    want(3, "origin X Y (integers, map units)")?;
                    if origin.is_some() {
                        return Err(err(lno, 1, "a second `origin` line".into()));
                    }
                    origin = Some((
                        int(&toks[1], lno, "origin x")? as i32,
                        int(&toks[2], lno, "origin y")? as i32,
                    ));
                    origin_line = Some(lno);
                }
                "cell" => {
                    want(2, "cell 16")?;
                    let c = int(&toks[1], lno, "cell size")?;
                    if c != CELL as i64 {
                        return Err(err(
                            lno,
                            toks[1].col,
                            format!("cell size {c} is not supported (only 16)"),
                        ));
                    }
                    cell_seen = true;
                }
                "area" => {
                    want(5, "area LETTER NAME room|corridor TEXTURE")?;
                    let lt = &toks[1];
                    let mut chars = lt.text.chars();
                    let letter = chars.next().unwrap();
                    if chars.next().is_some() || !letter.is_ascii_alphabetic() {
                        return Err(err(
                            lno,
                            lt.col,
                            format!("area letter {:?} must be one ASCII letter", lt.text),
                        ));
                    }
                    if areas.iter().any(|a| a.letter == letter) {
                        return Err(err(
                            lno,
                            lt.col,
                            format!("area letter '{letter}' is defined twice"),
                        ));
                    }
                    if areas.len() == MAX_AREAS {
                        return Err(err(
                            lno,
                            1,
                            format!(
                                "too many areas: at most {MAX_AREAS} (the visited mask is 32 bits)"
                            ),
                        ));
                    }
                    let kind = match toks[3].text {
                        "room" => AreaKind::Room,
                        "corridor" => AreaKind::Corridor,
                        other => {
                            return Err(err(
                                lno,
                                toks[3].col,
                                format!("area kind {other:?} is neither `room` nor `corridor`"),
                            ));
                        }
                    };
                    let texture = TEXTURES
                        .iter()
                        .position(|t| *t == toks[4].text)
                        .ok_or_else(|| {
                            err(
                                lno,
                                toks[4].col,
                                format!(
                                    "unknown texture {:?} (built-in textures: {})",
                                    toks[4].text,
                                    TEXTURES.join(", ")
                                ),
                            )
                        })?;
                    areas.push(Area {
                        letter,
                        name: toks[2].text.to_string(),
                        kind,
                        texture,
                    });
                }
                "grid" => {
                    want(1, "grid (then one line per row, then `end`)")?;
                    if grid_line.is_some() {
                        return Err(err(lno, 1, "a second `grid` block".into()));
                    }
                    grid_line = Some(lno);
                    loop {
                        if i >= lines.len() {
                            return Err(err(lno, 1, "the grid block has no `end` line".into()));
                        }
                        let row = lines[i].trim_end();
                        i += 1;
                        if row.trim() == "end" {
                            break;
                        }
                        grid.push((i, row));
                    }
                }
                "spot" => {
                    want(5, "spot ID X Y HEADING_DEG")?;
                    let id = int(&toks[1], lno, "spot id")?;
                    if id < 0 {
                        return Err(err(lno, toks[1].col, format!("spot id {id} is negative")));
                    }
                    let x = num(&toks[2], lno, "spot x")?;
                    let y = num(&toks[3], lno, "spot y")?;
                    let h = num(&toks[4], lno, "spot heading")?;
                    if let Some((_, l, _)) = spots.iter().find(|(s, _, _)| s.id == id as u32) {
                        return Err(err(
                            lno,
                            toks[1].col,
                            format!("spot id {id} is used twice (first on line {l})"),
                        ));
                    }
                    if spots.len() == MAX_SPOTS {
                        return Err(err(lno, 1, format!("too many spots (at most {MAX_SPOTS})")));
                    }
                    spots.push((
                        Spot {
                            id: id as u32,
                            x: to_fixed(x),
                            y: to_fixed(y),
                            heading: degrees_to_bam(h),
                        },
                        lno,
                        toks[2].col,
                    ));
                }
                "goal" => {
                    want(3, "goal X Y")?;
                    if let Some((_, l, _)) = goal {
                        return Err(err(
                            lno,
                            1,
                            format!("a second goal (the first is on line {l})"),
                        ));
                    }
                    let x = num(&toks[1], lno, "goal x")?;
                    let y = num(&toks[2], lno, "goal y")?;
                    goal = Some(((to_fixed(x), to_fixed(y)), lno, toks[1].col));
                }
                "task" => {
                    if toks.len() < 3 || toks.len() > 4 {
                        want(3, "task NAME spots=IDS [heading=LO..HI]")?;
                    }
                    let tname = toks[1].text.to_string();
                    if raw_tasks.iter().any(|t| t.0 == tname) {
                        return Err(err(
                            lno,
                            toks[1].col,
                            format!("task {tname:?} is defined twice"),
                        ));
                    }
                    let mut ids: Option<Vec<(u32, usize)>> = None;
                    let mut heading = None;
                    for t in &toks[2..] {
                        if let Some(v) = t.text.strip_prefix("spots=") {
                            ids = Some(parse_ids(v, t.col + 6).map_err(|(c, m)| err(lno, c, m))?);
                        } else if let Some(v) = t.text.strip_prefix("heading=") {
                            heading =
                                Some(parse_heading(v, t.col + 8).map_err(|(c, m)| err(lno, c, m))?);
                        } else {
                            return Err(err(
                                lno,
                                t.col,
                                format!("{:?}: expected spots=IDS or heading=LO..HI", t.text),
                            ));
                        }
                    }
                    let ids =
                        ids.ok_or_else(|| err(lno, 1, format!("task {tname:?} has no spots=...")))?;
                    raw_tasks.push((tname, ids, heading, lno));
                }
                other => {
                    return Err(err(
                        lno,
                        toks[0].col,
                        format!(
                            "unknown directive {other:?} (expected name, origin, cell, area, \
                             grid, spot, goal, task)"
                        ),
                    ));
                }
            }
        }

        let name = name.ok_or_else(|| err(1, 1, "no `name` line".into()))?;
        let (origin_x, origin_y) = origin.ok_or_else(|| err(1, 1, "no `origin` line".into()))?;
        if !cell_seen {
            return Err(err(1, 1, "no `cell 16` line".into()));
        }
        let gl = grid_line.ok_or_else(|| err(last_line, 1, "no `grid` block".into()))?;
        if grid.is_empty() {
            return Err(err(gl, 1, "the grid block is empty".into()));
        }
        let cols = grid[0].1.chars().count();
        if cols == 0 {
            return Err(err(grid[0].0, 1, "the first grid row is empty".into()));
        }
        let rows = grid.len();
        if cols > MAX_SIDE || rows > MAX_SIDE {
            return Err(err(
                gl,
                1,
                format!("the grid is {cols}x{rows} cells; at most {MAX_SIDE}x{MAX_SIDE}"),
            ));
        }
        // 16.16 fixed point holds world coordinates up to ±32767 units.
        let (x1, y1) = (
            origin_x as i64 + (CELL as i64) * cols as i64,
            origin_y as i64 - (CELL as i64) * rows as i64,
        );
        if origin_x.abs() > MAX_COORD
            || origin_y.abs() > MAX_COORD
            || x1 > MAX_COORD as i64
            || y1 < -(MAX_COORD as i64)
        {
            let ol = origin_line.unwrap_or(1);
            return Err(err(
                ol,
                1,
                format!(
                    "the map spans x {origin_x}..{x1}, y {y1}..{origin_y}: world coordinates must                      stay within ±{MAX_COORD} units (16.16 fixed point)"
                ),
            ));
        }
        let mut cells = Vec::with_capacity(cols * rows);
        for (lno, row) in &grid {
            let n = row.chars().count();
            if n != cols {
                return Err(err(
                    *lno,
                    n.min(cols) + 1,
                    format!("ragged grid: this row has {n} cells, the first row has {cols}"),
                ));
            }
            for (c, ch) in row.chars().enumerate() {
                if ch == '#' {
                    cells.push(WALL);
                } else if ch.is_ascii_alphabetic() {
                    let a = areas.iter().position(|a| a.letter == ch).ok_or_else(|| {
                        err(
                            *lno,
                            c + 1,
                            format!("area letter '{ch}' is not defined by an `area` line"),
                        )
                    })?;
                    cells.push(a as u32);
                } else {
                    return Err(err(
                        *lno,
                        c + 1,
                        format!("unknown grid character {ch:?} (expected '#' or an area letter)"),
                    ));
                }
            }
        }
        if !cells.iter().any(|&c| c != WALL) {
            return Err(err(gl, 1, "the grid has no floor cell".into()));
        }
        let (goal, goal_line, goal_col) =
            goal.ok_or_else(|| err(last_line, 1, "no `goal` line".into()))?;
        let mut map = MazeMap {
            name,
            source: source.clone(),
            origin_x,
            origin_y,
            cols,
            rows,
            cells,
            areas,
            spots: spots.iter().map(|s| s.0).collect(),
            goal,
            tasks: Vec::new(),
        };
        if map.cell_at_world(goal.0, goal.1) == WALL {
            return Err(err(
                goal_line,
                goal_col,
                format!(
                    "the goal ({}, {}) is in a wall or outside the grid",
                    from_fixed(goal.0),
                    from_fixed(goal.1)
                ),
            ));
        }
        if spots.is_empty() {
            return Err(err(last_line, 1, "no `spot` line".into()));
        }
        for (s, l, c) in &spots {
            if !map.box_is_free(s.x, s.y) {
                return Err(err(
                    *l,
                    *c,
                    format!(
                        "spot {} at ({}, {}): the player's 32x32 box overlaps a wall or leaves the grid",
                        s.id,
                        from_fixed(s.x),
                        from_fixed(s.y)
                    ),
                ));
            }
            if !map.goal_reachable_from(s.x, s.y) {
                return Err(err(
                    goal_line,
                    goal_col,
                    format!(
                        "the goal is unreachable for the player (radius {RADIUS}) from spot {} \
                         (line {l})",
                        s.id
                    ),
                ));
            }
        }
        if raw_tasks.is_empty() {
            return Err(err(last_line, 1, "no `task` line".into()));
        }
        for (tname, ids, heading, lno) in raw_tasks {
            let mut idx = Vec::new();
            for (id, col) in ids {
                let k = map.spots.iter().position(|s| s.id == id).ok_or_else(|| {
                    err(
                        lno,
                        col,
                        format!("task {tname:?} names spot {id}, which is not defined"),
                    )
                })?;
                idx.push(k);
            }
            map.tasks.push(Task {
                name: tname,
                spots: idx,
                heading,
            });
        }
        Ok(map)
    }

    /// The task called `name`.
    pub fn task(&self, name: &str) -> Result<&Task> {
        self.tasks.iter().find(|t| t.name == name).ok_or_else(|| {
            Error::config(format!(
                "map {} has no task {name:?} (its tasks: {})",
                self.name,
                self.tasks
                    .iter()
                    .map(|t| t.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })
    }

    /// The cell at (col, row), [`WALL`] outside the grid.
    pub fn cell(&self, col: i32, row: i32) -> u32 {
        if col < 0 || row < 0 || col as usize >= self.cols || row as usize >= self.rows {
            WALL
        } else {
            self.cells[row as usize * self.cols + col as usize]
        }
    }

    /// Local fixed-point coordinates (x right from column 0, y down from row 0) of a world point.
    pub fn local(&self, x: i32, y: i32) -> (i32, i32) {
        (x - (self.origin_x << 16), (self.origin_y << 16) - y)
    }

    /// The cell holding a world 16.16 point.
    pub fn cell_at_world(&self, x: i32, y: i32) -> u32 {
        let (lx, ly) = self.local(x, y);
        self.cell(lx >> 20, ly >> 20)
    }

    /// True when the player's box (half-side 16) at world (x, y) overlaps no wall cell.
    /// Same half-open box as the physics: `[lx - R, lx + R) x [ly - R, ly + R)`.
    pub fn box_is_free(&self, x: i32, y: i32) -> bool {
        let (lx, ly) = self.local(x, y);
        let r = RADIUS << 16;
        let (c0, c1) = ((lx - r) >> 20, (lx + r - 1) >> 20);
        let (r0, r1) = ((ly - r) >> 20, (ly + r - 1) >> 20);
        (r0..=r1).all(|row| (c0..=c1).all(|col| self.cell(col, row) != WALL))
    }

    /// Whether the player's centre may be anywhere inside "fat cell" (col, row): true when
    /// the 3x3 cells around it are all floor (the player's box is one cell on each side).
    pub fn fat_free(&self, col: i32, row: i32) -> bool {
        (row - 1..=row + 1).all(|r| (col - 1..=col + 1).all(|c| self.cell(c, r) != WALL))
    }

    fn goal_reachable_from(&self, x: i32, y: i32) -> bool {
        let (cols, rows) = (self.cols as i32, self.rows as i32);
        let (lx, ly) = self.local(x, y);
        let mut seen = vec![false; self.cols * self.rows];
        let mut queue = Vec::new();
        // Fat cells whose closed square holds the spot (two per axis on a cell edge).
        let around = |v: i32| {
            if v & 0xFFFFF == 0 {
                vec![(v >> 20) - 1, v >> 20]
            } else {
                vec![v >> 20]
            }
        };
        for &c in &around(lx) {
            for &r in &around(ly) {
                if c >= 0 && r >= 0 && c < cols && r < rows && self.fat_free(c, r) {
                    let k = (r * cols + c) as usize;
                    if !seen[k] {
                        seen[k] = true;
                        queue.push((c, r));
                    }
                }
            }
        }
        let (glx, gly) = self.local(self.goal.0, self.goal.1);
        let pick = (PICKUP as i64) << 16;
        while let Some((c, r)) = queue.pop() {
            let (cx, cy) = (
                ((c as i64) << 20) + (8 << 16),
                ((r as i64) << 20) + (8 << 16),
            );
            if (cx - glx as i64).abs() < pick && (cy - gly as i64).abs() < pick {
                return true;
            }
            for (dc, dr) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                let (nc, nr) = (c + dc, r + dr);
                if nc < 0 || nr < 0 || nc >= cols || nr >= rows {
                    continue;
                }
                let k = (nr * cols + nc) as usize;
                if !seen[k] && self.fat_free(nc, nr) {
                    seen[k] = true;
                    queue.push((nc, nr));
                }
            }
        }
        false
    }

    /// Bitmask of the areas that are rooms.
    pub fn room_mask(&self) -> u32 {
        self.areas
            .iter()
            .enumerate()
            .filter(|(_, a)| a.kind == AreaKind::Room)
            .fold(0, |m, (i, _)| m | (1 << i))
    }

    /// The spot with id `id`.
    pub fn spot_by_id(&self, id: u32) -> Option<&Spot> {
        self.spots.iter().find(|s| s.id == id)
    }
}

/// `10..26,30` → ids with their columns; errors as (column, message).
fn parse_ids(v: &str, col0: usize) -> std::result::Result<Vec<(u32, usize)>, (usize, String)> {
    let mut out = Vec::new();
    let mut col = col0;
    if v.is_empty() {
        return Err((col, "spots= is empty".into()));
    }
    for part in v.split(',') {
        let bad = |c: usize| (c, format!("{part:?} is not a spot id or a range LO..HI"));
        if let Some((a, b)) = part.split_once("..") {
            let a: u32 = a.parse().map_err(|_| bad(col))?;
            let b: u32 = b.parse().map_err(|_| bad(col))?;
            if b < a || b - a > MAX_SPOTS as u32 {
                return Err((col, format!("spot range {part:?} is empty or too long")));
            }
            for id in a..=b {
                out.push((id, col));
            }
        } else {
            let id: u32 = part.parse().map_err(|_| bad(col))?;
            out.push((id, col));
        }
        col += part.chars().count() + 1;
    }
    Ok(out)
}

/// `LO..HI` in degrees → (lo, n) in units of 2^16 BAM.
fn parse_heading(v: &str, col: usize) -> std::result::Result<(u32, u32), (usize, String)> {
    let bad = || {
        (
            col,
            format!("heading {v:?} is not LO..HI in degrees (e.g. 0..360, 180..180)"),
        )
    };
    let (a, b) = v.split_once("..").ok_or_else(bad)?;
    let a: f64 = a.parse().map_err(|_| bad())?;
    let b: f64 = b.parse().map_err(|_| bad())?;
    if !a.is_finite() || !b.is_finite() || b < a || b - a > 360.0 {
        return Err((
            col,
            format!("heading range {v:?} must have LO <= HI <= LO + 360"),
        ));
    }
    let lo = (degrees_to_bam(a)) >> 16;
    let span = ((b - a) / 360.0 * 65536.0).round() as u32;
    Ok((lo, (span + 1).min(65536)))
}
