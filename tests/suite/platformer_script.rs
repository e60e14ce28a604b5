//! Scripted sequences on the CPU twin: the route that beats level 1, the tallest pipe and the
//! pit of level 1 (only a run-up plus a held jump clears them), stomping and side contact,
//! falling into a pit, and the camera's left edge.

use gpucur::env::EnvConfig;
use gpucur::env::platformer::cpu::StepOut;
use gpucur::env::platformer::{self, PlatState, Prepared};

use crate::platformer_twin::cfg;

/// Actions by name.
pub const NOOP: u32 = 0;
pub const LEFT: u32 = 3;
pub const LEFT_B: u32 = 5;
pub const RIGHT: u32 = 7;
pub const RIGHT_A: u32 = 8;
pub const RIGHT_B: u32 = 9;
pub const RIGHT_AB: u32 = 10;
pub const A: u32 = 11;

/// One env driven through the twin's kernels directly (state in hand).
pub struct Driver {
    pub p: Prepared,
    pub s: PlatState,
    pub fin: PlatState,
    pub out: StepOut,
    pub ended: Option<gpucur::env::EpisodeSummary>,
}

impl Driver {
    pub fn new(c: &EnvConfig, seed: u32) -> Driver {
        let mut p = platformer::prepare(c, 1).unwrap();
        p.params.seed = seed;
        let s = p.kernels().reset_state(0, 0);
        Driver {
            p,
            s,
            fin: s,
            out: StepOut::default(),
            ended: None,
        }
    }
    /// One agent step; returns the summary if the episode ended.
    pub fn step(&mut self, a: u32) -> Option<gpucur::env::EpisodeSummary> {
        let k = self.p.kernels();
        let r = k.step_main(0, a, &mut self.s, &mut self.fin, &mut self.out);
        if r.is_some() {
            self.ended = r;
        }
        r
    }
    pub fn run(&mut self, a: u32, n: u32) -> Option<gpucur::env::EpisodeSummary> {
        for _ in 0..n {
            if let Some(s) = self.step(a) {
                return Some(s);
            }
        }
        None
    }
}

/// Parse a route "9x20 10x6 ..." (action x count).
pub fn parse_route(r: &str) -> Vec<u32> {
    r.split_whitespace()
        .flat_map(|t| {
            let (a, n) = t.split_once('x').unwrap();
            std::iter::repeat_n(a.parse::<u32>().unwrap(), n.parse().unwrap())
        })
        .collect()
}

fn encode_route(v: &[u32]) -> String {
    let mut out = Vec::new();
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j < v.len() && v[j] == v[i] {
            j += 1;
        }
        out.push(format!("{}x{}", v[i], j - i));
        i = j;
    }
    out.join(" ")
}

/// The route that beats level 1 under seed 0 (found by `find_route`): Right+B runs and held
/// Right+A+B jumps.
pub const LEVEL1_ROUTE: &str = "9x22 10x1 9x4 10x1 9x9 10x2 9x3 10x3 9x9 10x5 9x20 10x4 9x24 \
    10x1 9x5 10x4 9x13 10x1 9x6 10x5 9x1 7x1 9x1 10x6 9x4 8x1 9x6 10x4 9x2 10x6 9x12 10x5 9x1 \
    3x1 9x2 8x1 10x5 9x1 10x1 9x3 10x1 9x6";

/// Routes through levels 2 and 3 under seed 0 (found by `find_route`), used to drive part of
/// the envs of the twin tests deep into the levels.
pub const LEVEL2_ROUTE: &str = "9x15 10x1 9x6 10x2 9x13 10x5 9x6 10x1 9x15 10x2 9x5 10x1 9x3 \
    10x5 7x1 9x1 10x1 9x5 10x1 9x6 8x1 10x1 9x2 10x3 9x5 10x2 9x1 10x2 9x3 10x1 9x3 10x3 9x3 \
    10x5 9x8 8x1 9x3 10x1 9x5 10x4 3x1 9x1 10x3 9x5 10x2 9x7 7x1 8x1 10x1 9x2 10x4 9x3 10x1 \
    9x19 10x1 9x1";
/// See [`LEVEL2_ROUTE`].
pub const LEVEL3_ROUTE: &str = "9x17 10x1 9x6 10x1 9x4 10x1 9x4 10x1 9x6 10x2 9x4 10x1 9x5 \
    10x1 9x6 10x2 9x3 10x1 9x5 10x1 9x11 10x1 9x4 10x2 9x6 10x1 9x5 10x1 9x5 10x2 9x5 10x1 9x5 \
    10x1 9x4 10x1 9x7 10x2 9x3 10x1 9x5 10x1 9x6 10x1 9x5 10x1 9x10 10x1 9x4";

/// The route of a built-in level.
pub fn route(level: &str) -> Vec<u32> {
    parse_route(match level {
        "1" => LEVEL1_ROUTE,
        "2" => LEVEL2_ROUTE,
        "3" => LEVEL3_ROUTE,
        _ => panic!("no route for level {level}"),
    })
}

/// A one-off level file with `rows` (15 of them) under `name` in the temp dir.
pub fn mini_level(name: &str, rows: &[&str]) -> String {
    assert_eq!(rows.len(), 15);
    let text = format!("name: {name}\npalette: day\n---\n{}\n", rows.join("\n"));
    let dir = std::env::temp_dir().join(format!("gpucur-plat-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.txt"));
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().into_owned()
}

/// Flat ground with Mario at column 2 and `extra` placed on row 12 from column 0 (chars other
/// than '.'), a flag at the far right.
fn flat(name: &str, row12: &str) -> String {
    let w = 40;
    let mut rows: Vec<String> = vec![".".repeat(w); 15];
    let mut r12: Vec<char> = format!("{row12:.<w$}").chars().collect();
    r12[2] = 'M';
    r12[38] = 'X';
    rows[12] = r12.into_iter().collect();
    for y in 4..12 {
        let mut r: Vec<char> = rows[y].chars().collect();
        r[38] = 'F';
        rows[y] = r.into_iter().collect();
    }
    rows[13] = "#".repeat(w);
    rows[14] = "#".repeat(w);
    let refs: Vec<&str> = rows.iter().map(|s| s.as_str()).collect();
    mini_level(name, &refs)
}

fn with_level(level: &str) -> EnvConfig {
    EnvConfig {
        level: level.into(),
        ..cfg("1")
    }
}

#[test]
fn scripted_route_beats_level_1_on_both_paths() {
    let route = parse_route(LEVEL1_ROUTE);
    let mut d = Driver::new(&cfg("1"), 0);
    let mut end = None;
    for (i, &a) in route.iter().enumerate() {
        end = d.step(a);
        if end.is_some() {
            assert_eq!(
                i + 1,
                route.len(),
                "the route ended early at step {i}: {end:?}"
            );
        }
    }
    let s = end.expect("the route reaches the flag");
    assert!(s.success() && s.terminated() && !s.truncated(), "{s:?}");
    assert_eq!(s.cause, platformer::CAUSE_NONE);
    assert_eq!(s.length as usize, route.len());
    let flag = d.p.level.flag_px();
    assert!(
        s.metric + 14 > flag && s.metric > 3200,
        "max x {} vs flag {flag}",
        s.metric
    );
    // The same route through the trait on the CPU and on wgpu.
    let ctx = crate::common::gpu();
    for backend in [gpucur::gpu::Backend::Cpu, gpucur::gpu::Backend::Wgpu(ctx)] {
        let mut env = gpucur::env::make_env(&cfg("1"), &backend, 1).unwrap();
        env.reset(0).unwrap();
        for &a in &route {
            env.step(&[a]).unwrap();
        }
        let v = env.step_view().unwrap();
        assert_eq!(
            (v.terminated[0], v.truncated[0]),
            (1, 0),
            "{}",
            backend.name()
        );
        drop(v);
        assert_eq!(env.take_finished().unwrap(), vec![s], "{}", backend.name());
    }
}

/// Mario standing at tile column `col` of level 1 (on the ground, camera behind him), with
/// the enemies up to column `skip_to` left out so that only the terrain matters.
fn placed(col: i32, skip_to: u32) -> Driver {
    let mut d = Driver::new(&cfg("1"), 0);
    let s = &mut d.s;
    s.x = col * 16 * platformer::SUB_ONE;
    s.y = 12 * 16 * platformer::SUB_ONE;
    s.on_ground = 1;
    s.cam_x = col * 16 - platformer::CAM_PUSH;
    s.enemies = Default::default();
    s.next_spawn =
        d.p.level
            .spawns
            .iter()
            .position(|sp| sp.tx > skip_to)
            .unwrap_or(d.p.level.spawns.len()) as u32;
    d
}

/// From `col`, `run` steps of `run_action`, then `hold` steps of `jump`, then `after` steps of
/// `then`: where Mario ends (x in pixels) and how the episode ended, if it did.
fn attempt(
    col: i32,
    skip: u32,
    run_action: u32,
    run: u32,
    jump: u32,
    hold: u32,
    then: u32,
    after: u32,
) -> (i32, Option<gpucur::env::EpisodeSummary>) {
    let mut d = placed(col, skip);
    let end = d
        .run(run_action, run)
        .or_else(|| d.run(jump, hold))
        .or_else(|| d.run(then, after));
    (d.s.x_px(), end)
}

#[test]
fn tallest_pipe_needs_a_run_up_and_a_held_jump() {
    // The second 4-tile pipe of level 1 (columns 57-58, x 912..944), run-up from column 48.
    let (col, skip, beyond) = (48, 60, 944);
    let cleared = |run_action, run, jump, hold, then| {
        let (x, end) = attempt(col, skip, run_action, run, jump, hold, then, 8);
        assert!(end.is_none(), "no death near the pipe: {end:?}");
        x > beyond
    };
    let full: Vec<u32> = (0..=8)
        .filter(|&r| cleared(RIGHT_B, r, RIGHT_AB, 6, RIGHT_B))
        .collect();
    assert!(
        !full.is_empty(),
        "a running full jump clears the tallest pipe for some run-up"
    );
    // Mario's side probe is one sprite row 8 px above his feet (as small Mario's in SMB), so
    // a jump that lifts his feet to within 7 px of the pipe's top (4 px when falling) gets on:
    // A for 3 steps (18 tics, 62 px) can do it, as in SMB; 1-2 steps (≤ 51 px) cannot.
    for run in 0..=8 {
        for hold in 1..=2 {
            assert!(
                !cleared(RIGHT_B, run, RIGHT_AB, hold, RIGHT_B),
                "A released after {hold} steps (run {run}) cleared it"
            );
        }
        assert!(
            !cleared(RIGHT, run, RIGHT_A, 8, RIGHT),
            "a walking full jump (run {run}) cleared it"
        );
    }
    assert!(
        (0..=8).any(|r| cleared(RIGHT_B, r, RIGHT_AB, 3, RIGHT_B)),
        "A held 3 steps clears it for some run-up"
    );
}

#[test]
fn the_pit_needs_a_run_up_and_a_held_jump_and_falling_in_ends_the_episode() {
    // The 8-tile pit of level 1 at x 1200..1328 (38% of the way to the flag), run-up from 65.
    let (col, skip) = (65, 130);
    let p = platformer::prepare(&cfg("1"), 1).unwrap();
    let pit = (75..83).all(|c| p.level.tile(c, 13) == 0 && p.level.tile(c, 14) == 0);
    assert!(
        pit && p.level.tile(74, 13) != 0 && p.level.tile(83, 13) != 0,
        "level 1's pit moved"
    );
    let flag_x = p.level.flag_px() as f64;
    assert!(
        (0.33..0.43).contains(&((1200.0 - 40.0) / (flag_x - 40.0))),
        "the pit is at ~38% of the level"
    );
    let try_it =
        |run_action, run, jump, hold| attempt(col, skip, run_action, run, jump, hold, RIGHT_B, 30);
    let mut cleared = 0;
    for run in 0..=18 {
        let (x, end) = try_it(RIGHT_B, run, RIGHT_AB, 8);
        if end.is_none() && x > 1328 {
            cleared += 1;
        }
        for (ra, ja, hold) in [
            (RIGHT_B, RIGHT_AB, 1),
            (RIGHT_B, RIGHT_AB, 2),
            (RIGHT_B, RIGHT_AB, 3),
            (RIGHT, RIGHT_A, 10),
        ] {
            let (x, end) = try_it(ra, run, ja, hold);
            let end = end
                .unwrap_or_else(|| panic!("run {run}, hold {hold}: Mario at x {x} did not fall"));
            assert!(
                end.terminated() && !end.success() && !end.truncated(),
                "{end:?}"
            );
            assert_eq!(end.cause, platformer::CAUSE_PIT, "{end:?}");
        }
    }
    assert!(
        cleared > 0,
        "a running full jump clears the pit for some run-up"
    );
}

#[test]
fn stomping_kills_a_goomba_and_side_contact_kills_mario() {
    let level = flat("stomp", "..........g");
    // Side contact: stand still until the goomba walks into Mario.
    let mut d = Driver::new(&with_level(&level), 0);
    let end = d.run(NOOP, 200).expect("the goomba reaches Mario");
    assert!(end.terminated() && !end.success(), "{end:?}");
    assert_eq!(end.cause, platformer::CAUSE_GOOMBA);
    // Stomp: wait until the goomba is close, then jump straight up with A held.
    let mut d = Driver::new(&with_level(&level), 0);
    for _ in 0..200 {
        let g =
            d.s.enemies
                .iter()
                .find(|e| e.mode == platformer::MODE_WALK)
                .expect("goomba");
        if g.x / platformer::SUB_ONE - d.s.x_px() <= 26 {
            break;
        }
        assert!(d.step(NOOP).is_none());
    }
    let mut bounced = false;
    for _ in 0..12 {
        assert!(d.step(A).is_none(), "Mario died: {:?}", d.ended);
        if d.s
            .enemies
            .iter()
            .any(|e| e.mode == platformer::MODE_SQUASHED)
        {
            bounced = d.s.vy < 0;
            break;
        }
    }
    assert!(
        bounced,
        "the goomba was squashed and Mario bounced: {:?}",
        d.s
    );
    assert!(d.run(NOOP, 60).is_none(), "a squashed goomba is harmless");
    assert!(
        d.s.enemies.iter().all(|e| e.mode == platformer::MODE_EMPTY),
        "and then gone"
    );
}

#[test]
fn koopas_kill_by_contact_turn_at_ledges_and_goombas_fall_off() {
    let level = flat("koopa", "............k");
    let mut d = Driver::new(&with_level(&level), 0);
    let end = d.run(NOOP, 200).expect("the koopa reaches Mario");
    assert_eq!(end.cause, platformer::CAUSE_KOOPA, "{end:?}");
    // Ledges: a koopa and a goomba each on a 5-block shelf above the ground (both on the
    // first screen, so both are placed at the start).
    let mut rows: Vec<String> = vec![".".repeat(40); 15];
    rows[8] = format!("{:.<40}", "....XXXXX..XXXXX");
    rows[7] = format!("{:.<40}", "......k......g");
    rows[12] = format!("{:.<40}", "..M");
    rows[13] = "#".repeat(40);
    rows[14] = "#".repeat(40);
    for row in rows.iter_mut().take(12).skip(4) {
        row.replace_range(38..39, "F");
    }
    rows[12].replace_range(38..39, "X");
    let refs: Vec<&str> = rows.iter().map(|s| s.as_str()).collect();
    let level = mini_level("ledges", &refs);
    let mut d = Driver::new(&with_level(&level), 0);
    let mut koopa_xs = Vec::new();
    for _ in 0..40 {
        assert!(d.step(NOOP).is_none());
        let k =
            d.s.enemies
                .iter()
                .find(|e| e.kind == platformer::KIND_KOOPA)
                .expect("koopa");
        assert_eq!(
            k.y / platformer::SUB_ONE,
            7 * 16,
            "the koopa stays on its shelf"
        );
        koopa_xs.push(k.x / platformer::SUB_ONE);
    }
    let (lo, hi) = (
        *koopa_xs.iter().min().unwrap(),
        *koopa_xs.iter().max().unwrap(),
    );
    assert!(
        lo >= 64 && hi <= 128 && hi - lo > 48,
        "it walks the shelf both ways: {lo}..{hi}"
    );
    let g =
        d.s.enemies
            .iter()
            .find(|e| e.kind == platformer::KIND_GOOMBA)
            .expect("goomba");
    assert_eq!(g.mode, platformer::MODE_WALK);
    assert_eq!(
        g.y / platformer::SUB_ONE,
        12 * 16,
        "the goomba walked off its shelf to the ground"
    );
}

#[test]
fn goombas_turn_at_walls() {
    let level = flat("walls", "..........X....g....X");
    let mut d = Driver::new(&with_level(&level), 0);
    let mut xs = Vec::new();
    for _ in 0..200 {
        assert!(d.step(NOOP).is_none());
        xs.push(d.s.enemies[0].x / platformer::SUB_ONE);
    }
    let (lo, hi) = (*xs.iter().min().unwrap(), *xs.iter().max().unwrap());
    // Between the walls at columns 10 and 20 (x 176..304 for its left edge), both reached
    // (within the 3 pixels it walks in an agent step).
    assert!(
        lo >= 176 && lo <= 179 && hi <= 304 && hi >= 301,
        "{lo}..{hi}"
    );
}

#[test]
fn mario_cannot_go_back_past_the_camera_left_edge() {
    let mut d = placed(2, 300);
    assert!(d.run(RIGHT_B, 40).is_none());
    let cam = d.s.cam_x;
    assert!(cam > 200, "the camera scrolled: {cam}");
    for _ in 0..60 {
        assert!(d.step(LEFT_B).is_none());
        assert_eq!(d.s.cam_x, cam, "the camera never scrolls back");
        assert!(
            d.s.x_px() >= cam,
            "Mario at {} left of the camera {cam}",
            d.s.x_px()
        );
    }
    assert_eq!(d.s.x_px(), cam, "pressed against the left edge");
    assert_eq!(d.s.vx, 0);
}

/// Tool, not a test: beam search for a route through `GPUCUR_LEVEL` (default 1) under seed 0,
/// printed as "action x count" runs. `cargo test --release --test suite find_route -- --ignored --nocapture`.
#[test]
#[ignore]
fn find_route() {
    let level = std::env::var("GPUCUR_LEVEL").unwrap_or_else(|_| "1".into());
    let c = cfg(&level);
    let d = Driver::new(&c, 0);
    let p = d.p.clone();
    let k = p.kernels();
    let acts = [RIGHT_B, RIGHT_AB, RIGHT, RIGHT_A, NOOP, A, LEFT, LEFT_B];
    let mut beam: Vec<(PlatState, Vec<u32>)> = vec![(d.s, Vec::new())];
    for depth in 0..3000 {
        let mut next: Vec<(i64, PlatState, Vec<u32>)> = Vec::new();
        let mut seen = std::collections::HashSet::new();
        for (s, path) in &beam {
            for &a in &acts {
                let (mut s2, mut fin, mut out) = (*s, *s, StepOut::default());
                if let Some(sum) = k.step_main(0, a, &mut s2, &mut fin, &mut out) {
                    if sum.success() {
                        let mut p2 = path.clone();
                        p2.push(a);
                        println!(
                            "level {level}: {} steps, route:\n{}",
                            p2.len(),
                            encode_route(&p2)
                        );
                        return;
                    }
                    continue;
                }
                let key = (
                    s2.x >> 10,
                    s2.y >> 10,
                    s2.vx >> 9,
                    s2.vy >> 9,
                    s2.a_prev,
                    s2.on_ground,
                );
                if !seen.insert(key) {
                    continue;
                }
                let score = (s2.x as i64) + 64 * (s2.vx as i64);
                let mut p2 = path.clone();
                p2.push(a);
                next.push((score, s2, p2));
            }
        }
        next.sort_by_key(|t| -t.0);
        next.truncate(400);
        if depth % 100 == 0 {
            println!(
                "depth {depth}: best x {}",
                next.first().map(|t| t.1.x_px()).unwrap_or(-1)
            );
        }
        beam = next.into_iter().map(|t| (t.1, t.2)).collect();
        if beam.is_empty() {
            panic!("no surviving state at depth {depth}");
        }
    }
    panic!("no route found");
}
