//! The maze: map format errors, the built-in layouts, shortest paths, dynamics, scripted
//! play, determinism, golden frames and the env API (CPU path; the WGSL path is compared
//! against it in `maze_equiv`).

use std::path::PathBuf;

use gpucur::env::maze::map::{MazeMap, WALL};
use gpucur::env::maze::path::shortest_path_to_goal;
use gpucur::env::maze::{MazeEnv, MazeInfo, MazeView, cpu};
use gpucur::env::{EnvConfig, FRAME, OBS_BYTES, VecEnv};
use gpucur::gpu::Backend;

fn cfg(task: &str) -> EnvConfig {
    EnvConfig {
        task: task.into(),
        ..EnvConfig::default()
    }
}

/// Drive env 0 along the shortest path with a simple controller; returns the actions.
fn controller_actions(task: &str, max_steps: usize) -> Vec<u32> {
    let mut env = MazeEnv::new(&cfg(task), &Backend::Cpu, 1).unwrap();
    env.reset(0).unwrap();
    let i0 = env.infos().unwrap()[0].clone();
    let (_, way) = shortest_path_to_goal(env.map(), i0.x, i0.y).unwrap();
    let mut k = 1;
    let mut acts = Vec::new();
    for _ in 0..max_steps {
        let i = env.infos().unwrap()[0].clone();
        while k + 1 < way.len()
            && ((way[k].0 - i.x).powi(2) + (way[k].1 - i.y).powi(2)).sqrt() < 24.0
        {
            k += 1;
        }
        let want = (way[k].1 - i.y).atan2(way[k].0 - i.x).to_degrees();
        let mut err = want - i.heading_deg;
        while err > 180.0 {
            err -= 360.0;
        }
        while err < -180.0 {
            err += 360.0;
        }
        let a = if err > 8.0 {
            cpu::TURN_LEFT
        } else if err < -8.0 {
            cpu::TURN_RIGHT
        } else {
            cpu::FORWARD
        };
        acts.push(a);
        env.step(&[a]).unwrap();
        if env.step_view().unwrap().terminated[0] != 0 {
            return acts;
        }
    }
    panic!("controller did not reach the goal in {max_steps} steps");
}

#[test]
#[ignore]
fn print_scripted_sequences() {
    for task in ["sparse", "very-sparse"] {
        let acts = controller_actions(task, 2000);
        let mut s = String::new();
        let mut i = 0;
        while i < acts.len() {
            let mut j = i;
            while j < acts.len() && acts[j] == acts[i] {
                j += 1;
            }
            s += &format!("{}{} ", ["N", "F", "R", "L"][acts[i] as usize], j - i);
            i = j;
        }
        println!("{task} ({} steps): {s}", acts.len());
    }
}

// ---- map format -------------------------------------------------------------------------

const BASE: &str = "name t
origin 0 0
cell 16
area A a room brick
area B b corridor stone
grid
##########
#AAAAAAAA#
#AAAAAAAA#
#AAAAAAAA#
#AAAABBBB#
#AAAABBBB#
#AAAABBBB#
##########
end
spot 1 40 -40 0
goal 120 -88
task t spots=1 heading=0..0";

fn with_line(line: usize, text: Option<&str>) -> String {
    let mut lines: Vec<String> = BASE.lines().map(String::from).collect();
    match text {
        Some(t) => lines[line - 1] = t.to_string(),
        None => {
            lines.remove(line - 1);
        }
    }
    lines.join("\n")
}

fn appended(extra: &str) -> String {
    format!("{BASE}\n{extra}")
}

fn parse_err(text: &str) -> String {
    match MazeMap::parse(text, "t.map") {
        Ok(_) => panic!("map parsed but should not:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn base_test_map_parses() {
    let m = MazeMap::parse(BASE, "t.map").unwrap();
    assert_eq!(
        (m.cols, m.rows, m.areas.len(), m.spots.len()),
        (10, 8, 2, 1)
    );
    assert_eq!(m.tasks[0].heading, Some((0, 1)));
    assert_eq!(m.cell(4, 4), 0);
    assert_eq!(m.cell(5, 4), 1);
    assert_eq!(m.cell(0, 0), WALL);
    assert_eq!(m.cell(-1, 3), WALL);
}

#[test]
fn malformed_maps_name_file_line_col() {
    let mut many_areas = String::new();
    for (i, ch) in "CDEFGHIJKLMNOPQRSTUVWXYZabcdefg".chars().enumerate() {
        many_areas += &format!("area {ch} x{i} room brick\n");
    }
    // (text, expected prefix + message fragment)
    let cases: Vec<(String, &str)> = vec![
        (
            with_line(8, Some("#AAAAAAA#")),
            "t.map:8:10: ragged grid: this row has 9 cells, the first row has 10",
        ),
        (
            with_line(9, Some("#AAA?AAAA#")),
            "t.map:9:5: unknown grid character '?'",
        ),
        (
            with_line(10, Some("#AAAZAAAA#")),
            "t.map:10:5: area letter 'Z' is not defined",
        ),
        (with_line(17, None), "t.map:17:1: no `goal` line"),
        (
            appended("goal 120 -88"),
            "t.map:19:1: a second goal (the first is on line 17)",
        ),
        (
            with_line(17, Some("goal 8 -8")),
            "t.map:17:6: the goal (8, -8) is in a wall",
        ),
        (
            with_line(16, Some("spot 1 20 -20 0")),
            "t.map:16:8: spot 1 at (20, -20): the player's 32x32 box overlaps a wall",
        ),
        (
            appended("spot 1 60 -60 0"),
            "t.map:19:6: spot id 1 is used twice (first on line 16)",
        ),
        (
            with_line(18, Some("task t spots=2")),
            "t.map:18:14: task \"t\" names spot 2, which is not defined",
        ),
        (
            with_line(16, Some("spot 1 4x0 -40 0")),
            "t.map:16:8: spot x: \"4x0\" is not a number",
        ),
        (
            with_line(5, Some("area B b corridor velvet")),
            "t.map:5:19: unknown texture \"velvet\"",
        ),
        (
            with_line(5, Some("area A b corridor stone")),
            "t.map:5:6: area letter 'A' is defined twice",
        ),
        (
            with_line(5, Some("area B b hallway stone")),
            "t.map:5:10: area kind \"hallway\"",
        ),
        (
            with_line(2, Some("origen 0 0")),
            "t.map:2:1: unknown directive \"origen\"",
        ),
        (
            with_line(3, Some("cell 32")),
            "t.map:3:6: cell size 32 is not supported (only 16)",
        ),
        (
            with_line(15, None),
            "t.map:6:1: the grid block has no `end` line",
        ),
        (
            with_line(18, Some("task t spots=1 heading=10..5")),
            "t.map:18:24: heading range \"10..5\" must have LO <= HI",
        ),
        (
            appended("task t spots=1"),
            "t.map:19:6: task \"t\" is defined twice",
        ),
        (with_line(18, None), "t.map:17:1: no `task` line"),
        (
            with_line(16, Some("spot 1 40")),
            "t.map:16:10: `spot` takes 4 field(s)",
        ),
        (
            with_line(1, None).replacen("origin", "name u\norigin", 0),
            "t.map:1:1: no `name` line",
        ),
        (
            BASE.replacen(
                "area B b corridor stone\n",
                &format!("area B b corridor stone\n{many_areas}"),
                1,
            ),
            "t.map:36:1: too many areas: at most 32",
        ),
    ];
    for (text, want) in cases {
        let got = parse_err(&text);
        assert!(got.starts_with(want), "expected {want:?}\n     got {got:?}");
    }
}

#[test]
fn unreachable_goal_is_rejected() {
    let text = "name u
origin 0 0
cell 16
area A a room brick
area B b room stone
grid
##########
#AAA##BBB#
#AAA##BBB#
#AAA##BBB#
#AAA##BBB#
##########
end
spot 1 40 -48 0
goal 120 -48
task t spots=1";
    let got = parse_err(text);
    assert!(
        got.starts_with(
            "t.map:15:6: the goal is unreachable for the player (radius 16) from spot 1 (line 14)"
        ),
        "{got}"
    );
}

#[test]
fn map_file_and_missing_file() {
    let dir = std::env::temp_dir().join(format!("gpucur-maze-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("tiny.map");
    std::fs::write(&f, BASE).unwrap();
    let m = MazeMap::load(f.to_str().unwrap()).unwrap();
    assert_eq!(m.name, "t");
    std::fs::write(&f, with_line(9, Some("#AAA?AAAA#"))).unwrap();
    let e = MazeMap::load(f.to_str().unwrap()).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}:9:5:", f.display())), "{e}");
    let e = MazeMap::load("/no/such/file.map").unwrap_err().to_string();
    assert!(e.contains("neither a built-in map"), "{e}");
    let e = MazeEnv::new(&cfg("nope"), &Backend::Cpu, 1)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("has no task \"nope\" (its tasks: dense, sparse, very-sparse)"),
        "{e}"
    );
}

// ---- the built-in layouts ---------------------------------------------------------------

fn source_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("maps/source")
}

#[test]
fn mywayhome_matches_the_vizdoom_rasterisation_and_geometry() {
    let map = MazeMap::load("mywayhome").unwrap();
    let grid = std::fs::read_to_string(source_dir().join("mywayhome_grid16.txt")).unwrap();
    let lines: Vec<&str> = grid.lines().collect();
    let start = lines
        .iter()
        .position(|l| *l == "-- without path --")
        .unwrap()
        + 1;
    let rows = &lines[start..start + 52];
    assert_eq!(
        (map.cols, map.rows, map.origin_x, map.origin_y),
        (60, 52, 160, 128)
    );
    for (r, row) in rows.iter().enumerate() {
        for (c, ch) in row.chars().enumerate() {
            assert_eq!(
                ch == '#',
                map.cell(c as i32, r as i32) == WALL,
                "cell ({c}, {r})"
            );
        }
    }
    let geo: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(source_dir().join("mywayhome_geometry.json")).unwrap(),
    )
    .unwrap();
    let spots = geo["spots"].as_array().unwrap();
    assert_eq!(map.spots.len(), 17);
    for sp in spots {
        let id = sp["spot_tid"].as_u64().unwrap() as u32;
        let m = map.spot_by_id(id).unwrap();
        let to = |v: &serde_json::Value| (v.as_f64().unwrap() * 65536.0).round() as i32;
        assert_eq!((m.x, m.y), (to(&sp["x"]), to(&sp["y"])), "spot {id}");
    }
    assert_eq!(map.goal, (1040 << 16, -352 << 16));
    // Areas: the sector whose box holds the cell centre; 9 rooms (sectors 0..8).
    let boxes = geo["sectors_bbox"].as_array().unwrap();
    for r in 0..map.rows {
        for c in 0..map.cols {
            let v = map.cell(c as i32, r as i32);
            if v == WALL {
                continue;
            }
            let name = &map.areas[v as usize].name;
            let sector: usize = name
                .trim_start_matches(|ch: char| ch.is_alphabetic())
                .parse()
                .unwrap();
            let b: Vec<f64> = boxes[sector]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            let (cx, cy) = (160.0 + 16.0 * c as f64 + 8.0, 128.0 - 16.0 * r as f64 - 8.0);
            assert!(
                b[1] < cx && cx < b[2] && b[3] < cy && cy < b[4],
                "cell ({c}, {r}) in {name}"
            );
        }
    }
    let rooms = map
        .areas
        .iter()
        .filter(|a| a.kind == gpucur::env::maze::map::AreaKind::Room)
        .count();
    assert_eq!((rooms, map.areas.len()), (9, 18));
    let t = |n: &str| map.task(n).unwrap().clone();
    assert_eq!(t("dense").spots.len(), 17);
    assert_eq!(t("dense").heading, Some((0, 65536)));
    assert_eq!(map.spots[t("sparse").spots[0]].id, 10);
    assert_eq!(t("sparse").heading, Some((0, 1)));
    assert_eq!(map.spots[t("very-sparse").spots[0]].id, 15);
    assert_eq!(t("very-sparse").heading, Some((32768, 1)));
}

#[test]
fn pretrain_is_a_different_layout_of_similar_size() {
    let a = MazeMap::load("mywayhome").unwrap();
    let b = MazeMap::load("pretrain").unwrap();
    let rooms = b
        .areas
        .iter()
        .filter(|x| x.kind == gpucur::env::maze::map::AreaKind::Room)
        .count();
    assert!(rooms >= 9, "{rooms} rooms");
    assert!(b.cols.abs_diff(a.cols) <= 15 && b.rows.abs_diff(a.rows) <= 15);
    for x in &b.areas {
        assert!(
            a.areas.iter().all(|y| y.texture != x.texture),
            "texture {} shared",
            x.texture
        );
    }
    let floor = |m: &MazeMap| m.cells.iter().filter(|c| **c != WALL).count();
    assert!(a.cells != b.cells);
    let (fa, fb) = (floor(&a) as f64, floor(&b) as f64);
    assert!((fb / fa - 1.0).abs() < 0.5, "floor {fa} vs {fb}");
    for t in ["dense", "sparse", "very-sparse"] {
        b.task(t).unwrap();
    }
}

#[test]
fn shortest_paths_match_vizdoom_within_5_percent() {
    let map = MazeMap::load("mywayhome").unwrap();
    for (id, want) in [(10u32, 1213.0), (15, 1480.0)] {
        let s = map.spot_by_id(id).unwrap();
        let (len, way) = shortest_path_to_goal(
            &map,
            gpucur::env::maze::map::from_fixed(s.x),
            gpucur::env::maze::map::from_fixed(s.y),
        )
        .unwrap();
        assert!(
            (len / want - 1.0).abs() < 0.05,
            "spot {id}: {len} vs {want} ({way:?})"
        );
    }
}

// ---- dynamics ---------------------------------------------------------------------------

fn one_env(c: EnvConfig) -> MazeEnv {
    let mut env = MazeEnv::new(&c, &Backend::Cpu, 1).unwrap();
    env.reset(0).unwrap();
    env
}

fn info(env: &mut MazeEnv) -> MazeInfo {
    env.infos().unwrap()[0].clone()
}

#[test]
fn walking_speed_turning_and_stopping_follow_doom() {
    let tic = EnvConfig {
        action_repeat: Some(1),
        ..cfg("sparse")
    };
    let mut env = one_env(tic.clone());
    let mut last = info(&mut env).x;
    let mut speed = 0.0;
    for _ in 0..50 {
        env.step(&[cpu::FORWARD]).unwrap();
        let x = info(&mut env).x;
        speed = x - last;
        last = x;
    }
    // Top speed 0.78125 / (1 - 0.90625) = 8.333 units/tic; after 50 tics 8.333 * (1 - 0.90625^50).
    assert!((speed - 8.272).abs() < 0.02, "speed {speed}");
    // Without thrust it slows by 0.90625 a tic and stops below 1/16 unit/tic.
    let mut stopped_after = None;
    for t in 0..80 {
        env.step(&[cpu::NOOP]).unwrap();
        let s = env.states().unwrap()[0];
        if s.mom_x == 0 && s.mom_y == 0 {
            stopped_after = Some(t);
            break;
        }
    }
    let t = stopped_after.expect("momentum never stopped");
    assert!((40..60).contains(&t), "stopped after {t} tics");
    // Turning: 320 << 16 for the first 5 tics held, then 640 << 16.
    let mut env = one_env(tic);
    let h0 = env.states().unwrap()[0].heading;
    let mut hs = vec![];
    for _ in 0..8 {
        env.step(&[cpu::TURN_LEFT]).unwrap();
        hs.push(env.states().unwrap()[0].heading.wrapping_sub(h0) >> 16);
    }
    assert_eq!(hs, vec![320, 640, 960, 1280, 1600, 2240, 2880, 3520]);
    env.step(&[cpu::TURN_RIGHT]).unwrap(); // still held (either turn key): fast
    assert_eq!(
        env.states().unwrap()[0].heading.wrapping_sub(h0) >> 16,
        2880
    );
    env.step(&[cpu::NOOP]).unwrap();
    env.step(&[cpu::TURN_RIGHT]).unwrap(); // released: slow again
    assert_eq!(
        env.states().unwrap()[0].heading.wrapping_sub(h0) >> 16,
        2560
    );
}

#[test]
fn walls_block_and_the_player_slides() {
    // From the sparse spawn (240, -176) facing 30° north of east: the north wall of room 0
    // (y = -96) stops y at -112 while x keeps increasing.
    let mut env = MazeEnv::new(
        &EnvConfig {
            action_repeat: Some(1),
            ..cfg("sparse")
        },
        &Backend::Cpu,
        1,
    )
    .unwrap();
    env.reset(0).unwrap();
    for _ in 0..17 {
        env.step(&[cpu::TURN_LEFT]).unwrap(); // 5 * 1.758 + 12 * 3.516 = 50.98 degrees
    }
    let mut prev = info(&mut env);
    for _ in 0..30 {
        env.step(&[cpu::FORWARD]).unwrap();
        let i = info(&mut env);
        assert!(i.y <= -112.0, "crossed the north wall: {i:?}");
        assert!(i.x >= prev.x);
        prev = i;
    }
    assert_eq!(prev.y, -112.0);
    assert!(prev.x > 300.0, "did not slide along the wall: {prev:?}");
}

mod props {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]
        /// No action sequence moves the player's box into a wall or more than 15 units a tic.
        #[test]
        fn no_action_sequence_crosses_a_wall(
            seed in 0u32..1000,
            map in prop_oneof![Just("mywayhome"), Just("pretrain")],
            runs in proptest::collection::vec((0u32..4, 1usize..40), 1..30),
        ) {
            let c = EnvConfig { task: "dense".into(), map: map.into(), action_repeat: Some(1), ..EnvConfig::default() };
            let mut env = MazeEnv::new(&c, &Backend::Cpu, 1).unwrap();
            env.reset(seed).unwrap();
            let m = env.map().clone();
            let mut prev = env.states().unwrap()[0];
            for (a, n) in runs {
                for _ in 0..n {
                    env.step(&[a]).unwrap();
                    let s = env.states().unwrap()[0];
                    prop_assert!(m.box_is_free(s.x, s.y), "box in a wall at {:?}", s);
                    if s.episode == prev.episode {
                        prop_assert!((s.x - prev.x).abs() < 16 << 16 && (s.y - prev.y).abs() < 16 << 16);
                    }
                    prev = s;
                }
            }
        }
    }
}

// ---- scripted play ----------------------------------------------------------------------

/// Run-length action script: F = forward, L / R = turn, N = noop.
fn script(s: &str) -> Vec<u32> {
    let mut out = Vec::new();
    for tok in s.split_whitespace() {
        let a = match &tok[..1] {
            "N" => cpu::NOOP,
            "F" => cpu::FORWARD,
            "R" => cpu::TURN_RIGHT,
            "L" => cpu::TURN_LEFT,
            other => panic!("bad script token {other}"),
        };
        out.extend(std::iter::repeat_n(a, tok[1..].parse().unwrap()));
    }
    out
}

const SPARSE_SCRIPT: &str =
    "F11 L1 F1 L4 F3 L2 F2 L1 F1 L1 R4 F3 R3 F2 R1 F4 R3 F1 R2 F2 R3 F10 R2";
const VERY_SPARSE_SCRIPT: &str = "R1 F2 R6 F3 R1 F9 R1 F1 R3 F1 R1 F1 R3 F4 L1 F1 L5 F1 L2 R1 F3 R1 F1 R4 F3 R3 F6 R4 F3 R3 F1 R1 F6 R1 F2 R4";

#[test]
fn scripted_sequences_reach_the_goal_and_get_plus_one() {
    for (task, s) in [
        ("sparse", SPARSE_SCRIPT),
        ("very-sparse", VERY_SPARSE_SCRIPT),
    ] {
        let acts = script(s);
        let mut env = one_env(cfg(task));
        for (k, a) in acts.iter().enumerate() {
            env.step(&[*a]).unwrap();
            let v = env.step_view().unwrap();
            let last = k + 1 == acts.len();
            assert_eq!(v.terminated[0], last as u32, "{task} step {k}");
            assert_eq!(
                v.rewards[0],
                if last { 1.0 } else { 0.0 },
                "{task} step {k}"
            );
            assert_eq!(v.truncated[0], 0);
        }
        let done = env.take_finished().unwrap();
        assert_eq!(done.len(), 1);
        assert!(done[0].success() && done[0].terminated() && !done[0].truncated());
        assert_eq!(
            (done[0].episode_return, done[0].length),
            (1.0, acts.len() as u32)
        );
        assert_eq!(
            done[0].cause,
            env.map()
                .areas
                .iter()
                .position(|a| a.name == "room8")
                .unwrap() as u32
        );
        // The new episode started at the task's spawn.
        assert_eq!(info(&mut env).episode, 1);
        // With --no-reward the same walk gets nothing and the episode goes on.
        let mut env = one_env(EnvConfig {
            no_reward: true,
            ..cfg(task)
        });
        for a in &acts {
            env.step(&[*a]).unwrap();
            assert_eq!(env.step_view().unwrap().rewards[0], 0.0);
            assert_eq!(env.step_view().unwrap().terminated[0], 0);
        }
        assert!(env.take_finished().unwrap().is_empty());
    }
}

#[test]
fn rooms_visited_living_penalty_and_timeout() {
    let acts = script(SPARSE_SCRIPT);
    let mut env = one_env(EnvConfig {
        no_reward: false,
        living_penalty: -0.0001,
        ..cfg("sparse")
    });
    for a in &acts {
        env.step(&[*a]).unwrap();
    }
    let s = env.take_finished().unwrap()[0];
    // Rooms 0, 1, 3, 4, 6, 7, 8 along the path.
    assert_eq!(s.metric, 7, "{s:?}");
    // Every tic played costs 0.0001 (summed in f32 in tic order); the last step stops at the
    // tic the goal is reached.
    let wants: Vec<f32> = (1..=4)
        .map(|last_tics| {
            let mut want = 0.0f32;
            for k in 0..acts.len() {
                let mut r = 0.0f32;
                let tics = if k + 1 == acts.len() { last_tics } else { 4 };
                for _ in 0..tics {
                    r += -0.0001;
                }
                if k + 1 == acts.len() {
                    r += 1.0;
                }
                want += r;
            }
            want
        })
        .collect();
    assert!(
        wants.contains(&s.episode_return),
        "{} not in {wants:?}",
        s.episode_return
    );
    // Timeout: 2100 tics = 525 steps, truncated, not terminated.
    let mut env = one_env(cfg("very-sparse"));
    for k in 0..525 {
        env.step(&[cpu::NOOP]).unwrap();
        let v = env.step_view().unwrap();
        assert_eq!(v.truncated[0], (k == 524) as u32, "step {k}");
        assert_eq!(v.terminated[0], 0);
    }
    let s = env.take_finished().unwrap()[0];
    assert!(s.truncated() && !s.success());
    assert_eq!((s.length, s.metric), (525, 0));
    // A time limit that is not a multiple of the repeat ends mid-step.
    let mut env = one_env(EnvConfig {
        timeout_tics: Some(10),
        ..cfg("sparse")
    });
    env.step(&[0]).unwrap();
    env.step(&[0]).unwrap();
    assert_eq!(env.step_view().unwrap().truncated[0], 0);
    env.step(&[0]).unwrap();
    assert_eq!(env.step_view().unwrap().truncated[0], 1);
}

// ---- observations, determinism and the env API ---------------------------------------

const FB: usize = FRAME * FRAME;

#[test]
fn stack_shifts_resets_and_keeps_the_final_observation() {
    let c = EnvConfig {
        timeout_tics: Some(40),
        task: "dense".into(),
        ..EnvConfig::default()
    };
    let mut env = MazeEnv::new(&c, &Backend::Cpu, 3).unwrap();
    env.reset(5).unwrap();
    let o0 = env.observations().unwrap().into_owned();
    for e in 0..3 {
        let ob = &o0[e * OBS_BYTES..(e + 1) * OBS_BYTES];
        assert!(
            ob[..3 * FB].iter().all(|b| *b == 0),
            "older frames zero after reset"
        );
        assert!(
            ob[3 * FB..].iter().any(|b| *b != 0),
            "newest frame is the spawn view"
        );
    }
    let mut prev = o0;
    for t in 0..10 {
        env.step(&[1, 2, 3]).unwrap();
        let o = env.observations().unwrap().into_owned();
        let done = env.step_view().unwrap().truncated.to_vec();
        for e in 0..3 {
            let (a, b) = (
                &prev[e * OBS_BYTES..(e + 1) * OBS_BYTES],
                &o[e * OBS_BYTES..(e + 1) * OBS_BYTES],
            );
            if done[e] == 0 {
                assert_eq!(&b[..3 * FB], &a[FB..], "step {t} env {e}: stack shift");
            } else {
                assert_eq!(t, 9, "40 tics = 10 steps");
                let f = env.final_observation(e).unwrap();
                assert_eq!(&f[..3 * FB], &a[FB..], "final observation = shifted stack");
                assert!(f[3 * FB..].iter().any(|x| *x != 0));
                assert!(b[..3 * FB].iter().all(|x| *x == 0), "new episode: zeros");
            }
        }
        prev = o;
    }
    let fin = env.take_finished().unwrap();
    assert_eq!(
        fin.iter()
            .map(|s| (s.env, s.episode, s.length))
            .collect::<Vec<_>>(),
        vec![(0, 0, 10), (1, 0, 10), (2, 0, 10)]
    );
    // API misuse is an error, not a panic.
    assert!(
        env.step(&[1, 2])
            .unwrap_err()
            .to_string()
            .contains("got 2 actions for 3 envs")
    );
    assert!(
        env.step(&[1, 2, 4])
            .unwrap_err()
            .to_string()
            .contains("action 4 of env 2 is out of range")
    );
    assert!(env.final_observation(3).is_err());
    let mut fresh = MazeEnv::new(&c, &Backend::Cpu, 1).unwrap();
    assert!(fresh.step(&[0]).unwrap_err().to_string().contains("reset"));
    for bad in [
        EnvConfig {
            action_repeat: Some(0),
            ..EnvConfig::default()
        },
        EnvConfig {
            timeout_tics: Some(0),
            ..EnvConfig::default()
        },
        EnvConfig {
            level: "2".into(),
            ..EnvConfig::default()
        },
        EnvConfig {
            living_penalty: f32::NAN,
            ..EnvConfig::default()
        },
        EnvConfig {
            map: "nowhere".into(),
            ..EnvConfig::default()
        },
    ] {
        assert!(MazeEnv::new(&bad, &Backend::Cpu, 1).is_err(), "{bad:?}");
    }
}

fn run_bytes(seed: u32, steps: usize) -> (Vec<u8>, Vec<u8>, Vec<gpucur::env::EpisodeSummary>) {
    let c = EnvConfig {
        task: "dense".into(),
        noise: true,
        timeout_tics: Some(120),
        ..EnvConfig::default()
    };
    let mut env = MazeEnv::new(&c, &Backend::Cpu, 32).unwrap();
    env.reset(seed).unwrap();
    for t in 0..steps {
        let a: Vec<u32> = (0..32u32).map(|e| (e + t as u32 / 5) % 4).collect();
        env.step(&a).unwrap();
    }
    (
        env.state_bytes().unwrap(),
        env.observations().unwrap().into_owned(),
        env.take_finished().unwrap(),
    )
}

#[test]
fn same_seed_same_bytes_other_seed_differs() {
    let a = run_bytes(0, 80);
    let b = run_bytes(0, 80);
    let c = run_bytes(1, 80);
    assert!(a == b, "seed 0 twice differs");
    assert!(a.0 != c.0 && a.1 != c.1, "seed 1 gives the same run");
    assert!(!a.2.is_empty());
    // Dense spawns use many spots and headings.
    let infos = gpucur::env::maze::infos_from_bytes(&run_bytes(3, 0).0).unwrap();
    let spots: std::collections::HashSet<i64> = infos.iter().map(|i| (i.x * 16.0) as i64).collect();
    assert!(spots.len() >= 8, "{spots:?}");
}

// ---- golden frames ----------------------------------------------------------------------

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// Compare a grey image with `tests/golden/NAME` exactly; `GPUCUR_BLESS=1` (re)writes it.
fn check_golden(name: &str, w: usize, h: usize, px: &[u8]) {
    let path = golden_dir().join(name);
    if std::env::var("GPUCUR_BLESS").is_ok_and(|v| v == "1") {
        gpucur::env::canvas::write_png(&path, w, h, png::ColorType::Grayscale, px).unwrap();
        return;
    }
    let (gw, gh, ch, g) = gpucur::env::canvas::read_png(&path)
        .unwrap_or_else(|e| panic!("{e} (run with GPUCUR_BLESS=1 to create it)"));
    assert_eq!((gw, gh, ch), (w, h, 1), "{name}: size");
    let diff = g.iter().zip(px).filter(|(a, b)| a != b).count();
    assert_eq!(
        diff, 0,
        "{name}: {diff} pixels differ from the golden image"
    );
}

/// The 42x42 frame and the 160x120 source frame seen from a pose.
fn frames_at(env: &MazeEnv, x: f64, y: f64, deg: f64) -> (Vec<u8>, Vec<u8>) {
    let p = *env.params();
    let wd = cpu::World::new(env.world(), &p);
    let (xf, yf) = ((x * 65536.0) as i32, (y * 65536.0) as i32);
    let h = gpucur::env::maze::map::degrees_to_bam(deg);
    let mut small = vec![0u8; FB];
    let mut col = [0u32; FRAME];
    let cam = cpu::camera(wd, xf, yf, h);
    for ox in 0..FRAME as u32 {
        cpu::render_ox(wd, &cam, ox, &mut col);
        for oy in 0..FRAME {
            small[oy * FRAME + ox as usize] = col[oy] as u8;
        }
    }
    (small, cpu::full_frame(wd, xf, yf, h))
}

#[test]
fn golden_frames() {
    let env = one_env(cfg("sparse"));
    // The sparse spawn looking east down the corridors; the goal room seen from its door
    // (the armour sprite in the middle); very-sparse's spawn facing west.
    for (name, x, y, deg) in [
        ("sparse_spawn", 240.0, -176.0, 0.0),
        ("goal_room", 1024.0, -160.0, 270.0),
        ("very_sparse_spawn", 543.986, -672.089, 180.0),
        ("corridor_corner", 700.0, -40.0, 60.0),
    ] {
        let (small, big) = frames_at(&env, x, y, deg);
        check_golden(&format!("maze_{name}_42.png"), FRAME, FRAME, &small);
        check_golden(&format!("maze_{name}_160x120.png"), 160, 120, &big);
    }
    // Observations as the env produces them: dense with noise (env 3), pretrain's spawn.
    let mut env = MazeEnv::new(
        &EnvConfig {
            task: "dense".into(),
            noise: true,
            ..EnvConfig::default()
        },
        &Backend::Cpu,
        4,
    )
    .unwrap();
    env.reset(0).unwrap();
    let o = env.observations().unwrap().into_owned();
    check_golden(
        "maze_dense_noise_obs.png",
        FRAME,
        FRAME,
        &o[3 * OBS_BYTES + 3 * FB..4 * OBS_BYTES],
    );
    let mut env = one_env(EnvConfig {
        map: "pretrain".into(),
        ..cfg("sparse")
    });
    let o = env.observations().unwrap().into_owned();
    check_golden("maze_pretrain_sparse_obs.png", FRAME, FRAME, &o[3 * FB..]);
}

#[test]
fn the_goal_sprite_is_visible_across_its_room() {
    let env = one_env(cfg("sparse"));
    // From the goal room's north door, 190 units away: bright pixels near the centre.
    let (small, _) = frames_at(&env, 1040.0, -160.0, 270.0);
    let bright = small.iter().filter(|v| **v >= 200).count();
    let (blank, _) = frames_at(&env, 1040.0, -160.0, 90.0);
    let none = blank.iter().filter(|v| **v >= 200).count();
    assert!(
        bright >= 4 && none == 0,
        "bright {bright} facing the goal, {none} facing away"
    );
}

#[test]
fn every_cpu_render_variant_gives_the_same_bytes() {
    // The twin's row loops are compiled for the baseline target and for wider vector
    // instructions (picked at run time); each variant must draw the same frames. Views from
    // a dense run with noise, and the goal room (sprite) with two poses and a spawn.
    let mut env = MazeEnv::new(
        &EnvConfig {
            task: "dense".into(),
            noise: true,
            ..EnvConfig::default()
        },
        &Backend::Cpu,
        32,
    )
    .unwrap();
    env.reset(5).unwrap();
    let mut poses: Vec<(i32, i32, u32)> = Vec::new();
    let deg = gpucur::env::maze::map::degrees_to_bam;
    for d in [265.0, 270.0, 275.0] {
        poses.push((1024 << 16, -160 << 16, deg(d)));
    }
    // More of the goal room: the sprite seen from several places and angles, so that columns
    // with and without it meet in one thread (the VBMI variant takes the sprite's rows as
    // plain rows only where none of a thread's columns shows it).
    for (dx, dy) in [(-48, 0), (48, 0), (0, -40), (-32, 32), (32, 32)] {
        for d in [240.0, 255.0, 262.0, 270.0, 281.0, 300.0] {
            poses.push(((1024 + dx) << 16, (-160 + dy) << 16, deg(d)));
        }
    }
    for k in 0..12u32 {
        let acts: Vec<u32> = (0..32u32).map(|e| (e * 7 + k * 3) % 4).collect();
        env.step(&acts).unwrap();
        poses.extend(env.states().unwrap().iter().map(|s| (s.x, s.y, s.heading)));
    }
    let p = *env.params();
    let wd = cpu::World::new(env.world(), &p);
    let tex = cpu::texels(wd);
    let draw = |isa: cpu::Isa, v: &MazeView| {
        let mut obs: Vec<u8> = (0..OBS_BYTES).map(|i| (i * 31 % 251) as u8).collect();
        let mut fin = vec![0u8; OBS_BYTES];
        cpu::render_env(isa, wd, &tex, v, &mut obs, &mut fin);
        (obs, fin)
    };
    let variants: Vec<cpu::Isa> = [cpu::Isa::Avx512, cpu::Isa::Avx512Vbmi]
        .into_iter()
        .filter(|i| i.available())
        .collect();
    let mut drawn = 0;
    for (i, w) in poses.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        let v = MazeView {
            ax: a.0,
            ay: a.1,
            ah: a.2,
            bx: b.0,
            by: b.1,
            bh: b.2,
            nviews: 1 + (i % 3 != 0) as u32,
            spawn: (i % 5 == 0) as u32,
            sx: a.0,
            sy: a.1,
            sh: a.2,
            key_frame: i as u32 * 977,
            key_spawn: i as u32 * 131,
            ..MazeView::default()
        };
        let base = draw(cpu::Isa::Base, &v);
        for &isa in &variants {
            assert!(
                draw(isa, &v) == base,
                "{isa:?} differs from the baseline at view {i}"
            );
        }
        drawn += 1;
    }
    assert!(drawn > 300, "{drawn} views");
    eprintln!("variants checked against the baseline: {variants:?}");
}
