//! `gpucur coverage` and `gpucur video` (src/viz/) and eval's per-room counts: the counts
//! against a direct count from the env's own visited masks, the pictures decode with the
//! stated size and frame count, and bad input gets a clear message.

use std::path::PathBuf;
use std::process::Command;

use gpucur::env::canvas::read_png;
use gpucur::env::maze::{MazeEnv, MazeMap, states_from_bytes};
use gpucur::env::{EnvConfig, EnvKind, VecEnv};
use gpucur::eval::{self, EvalPolicy};
use gpucur::gpu::Backend;
use gpucur::viz::RunSpec;
use gpucur::viz::coverage::{self, CELL_PX, Coverage};
use gpucur::viz::video;

fn tmp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("gpucur-viz-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(&p).unwrap();
    p
}

fn dense(timeout_tics: Option<u32>) -> EnvConfig {
    EnvConfig {
        task: "dense".into(),
        timeout_tics,
        ..Default::default()
    }
}

fn spec<'a>(cfg: &'a EnvConfig, episodes: usize, envs: usize, seed: u32) -> RunSpec<'a> {
    RunSpec {
        policy: &EvalPolicy::Random,
        label: "random".into(),
        cfg,
        backend: &Backend::Cpu,
        episodes,
        envs,
        seed,
    }
}

/// Per counted episode (each env's first `quota` ones): (visited mask, length), from the env's
/// states. A finished episode's mask is its state's mask before the final step plus the area
/// it ended in (that step's reset wipes the state), which must equal its summary's.
fn direct_episodes(cfg: &EnvConfig, episodes: usize, envs: usize, seed: u32) -> Vec<(u32, u32)> {
    let quota = eval::quotas(episodes, envs);
    let mut env = MazeEnv::new(cfg, &Backend::Cpu, envs).unwrap();
    env.reset(seed).unwrap();
    let mut got: Vec<Vec<(u32, u32)>> = vec![Vec::new(); envs];
    let mut step = 0u64;
    while got.iter().zip(&quota).any(|(g, q)| g.len() < *q) {
        let before = states_from_bytes(&env.state_bytes().unwrap()).unwrap();
        let a: Vec<u32> = eval::random_actions(seed, step, envs, 4)
            .into_iter()
            .map(|a| a as u32)
            .collect();
        env.step(&a).unwrap();
        step += 1;
        for s in env.take_finished().unwrap() {
            let e = s.env as usize;
            let mask = before[e].visited | 1 << s.cause;
            assert_eq!(mask, s.visited, "env {e} episode {}", s.episode);
            assert_eq!(before[e].length + 1, s.length);
            if got[e].len() < quota[e] {
                got[e].push((mask, s.length));
            }
        }
    }
    got.into_iter().flatten().collect()
}

#[test]
fn maze_coverage_counts_match_the_envs_visited_masks() {
    let cfg = dense(Some(600));
    let (episodes, envs, seed) = (7, 3, 11);
    let cov = coverage::maze_coverage(&spec(&cfg, episodes, envs, seed)).unwrap();
    let direct = direct_episodes(&cfg, episodes, envs, seed);
    let map = MazeMap::load("mywayhome").unwrap();
    let count = |a: usize| direct.iter().filter(|(m, _)| m >> a & 1 != 0).count() as u64;
    let areas: Vec<u64> = (0..map.areas.len()).map(count).collect();
    assert_eq!(cov.area_visits, areas);
    let rooms: Vec<usize> = eval::maze_rooms(&map).iter().map(|r| r.0).collect();
    assert_eq!(rooms.len(), 9);
    assert_eq!(cov.report.rooms, Some(9));
    let room_visits: Vec<u64> = rooms.iter().map(|&a| count(a)).collect();
    assert_eq!(cov.report.room_visits.as_ref(), Some(&room_visits));
    assert!(room_visits.iter().any(|&v| v > 0));
    // Every counted episode puts its spawn and the state after each step but the last in the
    // heat map: its length in positions.
    let lengths: u64 = direct.iter().map(|(_, l)| *l as u64).sum();
    assert_eq!(cov.heat.iter().sum::<u64>(), lengths);
    assert!(!cov.spawns.is_empty() && cov.spawns.len() <= episodes);
    // eval reports the same episodes' counts.
    let r = eval::evaluate(
        &EvalPolicy::Random,
        "random".into(),
        &cfg,
        &Backend::Cpu,
        episodes,
        envs,
        seed,
    )
    .unwrap();
    assert_eq!(r.room_visits, Some(room_visits));
    assert_eq!(r.episodes, episodes);
    let names = r.room_names.unwrap();
    assert_eq!(names.len(), 9);
    assert_eq!(names[0], "room0");
}

#[test]
fn platformer_eval_has_no_room_counts_and_coverage_a_histogram() {
    let cfg = EnvConfig {
        kind: EnvKind::Platformer,
        timeout_tics: Some(240),
        ..Default::default()
    };
    let cov = coverage::coverage(&spec(&cfg, 4, 2, 3)).unwrap();
    let s = cov.summary();
    assert_eq!(s.report.room_visits, None);
    assert_eq!(s.report.rooms, None);
    assert_eq!(s.distance_hist.as_ref().unwrap().iter().sum::<u64>(), 4);
    let dir = tmp("plat-cov");
    let out = dir.join("plat.png");
    cov.draw(&cfg).unwrap().save(&out).unwrap();
    let (w, h, ch, _) = read_png(&out).unwrap();
    let prepared = gpucur::env::platformer::prepare(&cfg, 1).unwrap();
    assert_eq!(w, prepared.level.width * 16 / 2 + 20);
    assert_eq!(ch, 3);
    assert!(h > 120, "height {h}");
}

#[test]
fn maze_coverage_png_decodes_with_the_maps_size() {
    let cfg = dense(Some(160));
    let cov = coverage::coverage(&spec(&cfg, 3, 3, 1)).unwrap();
    let Coverage::Maze(m) = &cov else {
        panic!("a maze coverage")
    };
    let dir = tmp("maze-cov");
    let out = dir.join("cov.png");
    cov.draw(&cfg).unwrap().save(&out).unwrap();
    let (w, h, ch, px) = read_png(&out).unwrap();
    let (cols, rows) = (m.map.cols, m.map.rows);
    // Two panels of the map at CELL_PX a cell, each with a colour bar and labels.
    let block = cols * CELL_PX + 8 + 12 + 5 + 15 * 2 + 16;
    assert_eq!((w, h, ch), (2 * block + 20, rows * CELL_PX + 20, 3));
    assert!(px.chunks(3).any(|p| p == [253, 231, 37] || p[0] != p[1]));
    let json = serde_json::to_value(cov.summary()).unwrap();
    assert_eq!(json["episodes"], 3);
    assert_eq!(json["room_visits"].as_array().unwrap().len(), 9);
    assert_eq!(
        json["area_visits"].as_array().unwrap().len(),
        m.map.areas.len()
    );
}

/// (screen width, height, frames) of a GIF, checking every frame lies inside the screen.
fn gif_frames(path: &std::path::Path) -> (u16, u16, usize) {
    let f = std::fs::File::open(path).unwrap();
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::Indexed);
    let mut dec = opts.read_info(std::io::BufReader::new(f)).unwrap();
    let (w, h) = (dec.width(), dec.height());
    let mut n = 0;
    while let Some(fr) = dec.read_next_frame().unwrap() {
        assert!(fr.left + fr.width <= w && fr.top + fr.height <= h);
        assert_eq!(fr.delay, 10);
        if n == 0 {
            assert_eq!((fr.width, fr.height), (w, h), "the first frame is whole");
        }
        n += 1;
    }
    (w, h, n)
}

#[test]
fn maze_video_has_one_frame_per_step_of_its_episodes() {
    // No reward: every episode runs to its 80-tic limit, 20 steps of 4 tics.
    let cfg = EnvConfig {
        no_reward: true,
        ..dense(Some(80))
    };
    let dir = tmp("maze-video");
    let out = dir.join("ep.gif");
    let s = video::record(&spec(&cfg, 2, 1, 4), None, 100, &out).unwrap();
    assert_eq!(s.frames, 40);
    assert_eq!(s.episodes, 2);
    // The 160×120 view beside the 60×52-cell map at 4 px a cell.
    assert_eq!((s.width, s.height), (4 * 3 + 160 + 60 * 4, 4 * 2 + 52 * 4));
    assert_eq!(gif_frames(&out), (s.width as u16, s.height as u16, 40));
    assert_eq!(s.bytes, std::fs::metadata(&out).unwrap().len());
    let short = video::record(&spec(&cfg, 2, 1, 4), Some(5), 100, &out).unwrap();
    assert_eq!(short.frames, 6);
    assert_eq!(gif_frames(&out).2, 6);
}

#[test]
fn platformer_video_decodes() {
    let cfg = EnvConfig {
        kind: EnvKind::Platformer,
        ..Default::default()
    };
    let dir = tmp("plat-video");
    let out = dir.join("ep.gif");
    let s = video::record(&spec(&cfg, 1, 1, 2), Some(12), 100, &out).unwrap();
    assert_eq!(s.frames, 13);
    assert_eq!(gif_frames(&out), (s.width as u16, s.height as u16, 13));
    assert!(s.width >= 240 + 8 && s.height >= 204);
}

fn gpucur(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_gpucur"))
        .args(args)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    assert!(
        !text.contains("panicked"),
        "gpucur {args:?} panicked:\n{text}"
    );
    (out.status.code(), text)
}

#[test]
fn coverage_and_video_reject_bad_input_clearly() {
    let dir = tmp("cli");
    for (cmd, file) in [("coverage", "c.png"), ("video", "v.gif")] {
        let out = dir.join(file);
        let out = out.to_str().unwrap();
        let common = ["--backend", "cpu", "--out", out];
        let cases: Vec<(Vec<&str>, i32, &str)> = vec![
            (
                vec![cmd, "--checkpoint", "/no/such/ckpt.bin"],
                1,
                "no such checkpoint file or run directory",
            ),
            (
                vec![cmd, "--random", "--episodes", "0"],
                1,
                "--episodes must be at least 1",
            ),
            (
                vec![cmd, "--random", "--checkpoint", "x.bin"],
                2,
                "cannot be used with",
            ),
            (vec![cmd], 2, "--checkpoint <CHECKPOINT>"),
            (
                vec![cmd, "--random", "--map", "/no/such.map"],
                1,
                "neither a built-in map",
            ),
        ];
        for (args, code, want) in cases {
            let all: Vec<&str> = args.iter().chain(&common).copied().collect();
            let (got, text) = gpucur(&all);
            assert_eq!(got, Some(code), "gpucur {all:?}:\n{text}");
            assert!(
                text.contains(want),
                "gpucur {all:?}: wanted {want:?} in\n{text}"
            );
        }
        assert!(!std::path::Path::new(out).exists(), "no file on bad input");
    }
    let (got, text) = gpucur(&["video", "--random", "--max-steps", "0", "--backend", "cpu"]);
    assert_eq!(got, Some(1), "{text}");
    assert!(text.contains("--max-steps must be at least 1"), "{text}");
}
