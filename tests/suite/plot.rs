//! `gpucur plot` and the report module: fake run directories shaped like `gpucur train`'s,
//! the binning and group statistics against numbers worked out by hand, the PNG (size, not
//! blank, text drawn with the embedded font), and the bad-input errors.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use gpucur::env::canvas::read_png;
use gpucur::report::curves::{self, CurvePoint, Series};
use gpucur::report::group::group_runs;
use gpucur::report::{Chart, PlotOptions, draw_curves, load_run, plot_runs};

fn tmp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("gpucur-plot-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(&p).unwrap();
    p
}

/// One metrics row: step, success rate (None: no episode ended), episodes, entropy.
type FakeRow = (u64, Option<f64>, u64, f64);

/// Write a run directory like `gpucur train`'s (the keys a report reads, real shapes).
fn write_run(dir: &Path, curiosity: &str, seed: u32, rows: &[FakeRow]) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let config = serde_json::json!({
        "adapter": "cpu (Rust twins, burn Flex)",
        "backend": "cpu",
        "config": {
            "backend": "cpu",
            "checkpoint_every": 500,
            "checkpoint_minutes": 3.0 + seed as f64,
            "env": { "kind": "maze", "task": "dense", "map": "mywayhome", "level": "1",
                     "noise": false, "no_reward": false, "action_repeat": null },
            "learner": { "algo": "ppo", "curiosity": curiosity, "policy": "ff", "epochs": 4,
                         "int_coef": 0.10000000149011612,
                         "model": { "channels": 16, "ff_hidden": 256 } },
            "num_envs": 16,
            "preset": "fast",
            "rollout": 128,
            "seed": seed,
            "total_steps": 200
        },
        "gpucur_version": "0.1.0"
    });
    std::fs::write(dir.join("config.json"), config.to_string()).unwrap();
    let mut text = String::new();
    for (i, &(step, sr, eps, ent)) in rows.iter().enumerate() {
        let row = serde_json::json!({
            "charts/SPS": 700.0,
            "charts/distance": null,
            "charts/episodes": eps,
            "charts/success_rate": sr,
            "charts/rooms_visited": sr.map(|s| 1.0 + s),
            "global_step": step,
            "losses/entropy": ent,
            "time": i as f64,
            "update": i + 1
        });
        text += &format!("{row}\n");
    }
    std::fs::write(dir.join("metrics.jsonl"), text).unwrap();
    dir.to_path_buf()
}

/// Three ICM seeds and one run without curiosity; window 100 gives two bins.
///
/// success_rate per run and bin (episode-weighted): bin 0 = steps (0, 100], bin 1 = (100, 200]
/// - s0: (1·1 + 0·3)/4 = 0.25, 0.5 (the null row at 150 is skipped)
/// - s1: (0.5·2 + 1·2)/4 = 0.75, 1.0
/// - s2: 0.5 (the null row at 50 is skipped), (0·1 + 0·1)/2 = 0.0
fn four_runs(root: &Path) -> Vec<PathBuf> {
    vec![
        write_run(
            &root.join("icm_s0"),
            "icm",
            0,
            &[
                (50, Some(1.0), 1, 1.0),
                (100, Some(0.0), 3, 0.8),
                (150, None, 0, 0.6),
                (200, Some(0.5), 2, 0.4),
            ],
        ),
        write_run(
            &root.join("icm_s1"),
            "icm",
            1,
            &[
                (50, Some(0.5), 2, 1.2),
                (100, Some(1.0), 2, 1.0),
                (150, Some(1.0), 1, 0.9),
                (200, None, 0, 0.7),
            ],
        ),
        write_run(
            &root.join("icm_s2"),
            "icm",
            2,
            &[
                (50, None, 0, 1.1),
                (100, Some(0.5), 4, 0.9),
                (150, Some(0.0), 1, 0.5),
                (200, Some(0.0), 1, 0.3),
            ],
        ),
        write_run(
            &root.join("none_s0"),
            "none",
            0,
            &[(100, Some(0.2), 5, 1.3), (200, Some(0.4), 5, 1.3)],
        ),
    ]
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn bins_runs_and_groups_match_hand_computed_numbers() {
    let root = tmp("math");
    let dirs = four_runs(&root);
    let runs: Vec<_> = dirs.iter().map(|d| load_run(d).unwrap()).collect();
    let binned: Vec<_> = runs[..3]
        .iter()
        .map(|r| curves::bin_samples(&r.samples("charts/success_rate").unwrap(), 100))
        .collect();
    let per_run: Vec<Vec<f64>> = binned
        .iter()
        .map(|b| b.values().copied().collect())
        .collect();
    assert_eq!(
        per_run,
        vec![vec![0.25, 0.5], vec![0.75, 1.0], vec![0.5, 0.0]]
    );
    let curve = curves::mean_curve(&binned, 100);
    assert_eq!(curve.len(), 2);
    // bin 0: mean 0.5, sd = sqrt((0.0625 + 0.0625 + 0) / 2) = 0.25, stderr 0.25/sqrt(3)
    assert_eq!((curve[0].step, curve[0].runs), (100.0, 3));
    assert!(close(curve[0].mean, 0.5) && close(curve[0].stderr, 0.25 / 3f64.sqrt()));
    // bin 1: mean 0.5, sd = sqrt((0 + 0.25 + 0.25) / 2) = 0.5, stderr 0.5/sqrt(3)
    assert_eq!((curve[1].step, curve[1].runs), (200.0, 3));
    assert!(close(curve[1].mean, 0.5) && close(curve[1].stderr, 0.5 / 3f64.sqrt()));
    // an unweighted metric: plain means of the rows; s0's bins are 0.9 and 0.5
    let ent = curves::bin_samples(&runs[0].samples("losses/entropy").unwrap(), 100);
    assert!(close(ent[&0], 0.9) && close(ent[&1], 0.5));
    // bin edges: (0, W] is bin 0, (W, 2W] bin 1
    assert_eq!(
        [0, 1, 100, 101, 200].map(|s| curves::bin_index(s, 100)),
        [0, 0, 0, 1, 1]
    );
    assert!(close(gpucur::eval::mean_stderr(&[2.0]).1, 0.0));
    // default window: 200 steps / 50 bins = 4 (nice: 5), but rows are 100 apart in none_s0
    assert_eq!(curves::default_window(&runs), 100);
    assert_eq!(
        [0, 4, 7, 30, 51_937, 70_000, 80_000].map(curves::nice_step),
        [1, 5, 5, 25, 50_000, 50_000, 100_000]
    );
}

#[test]
fn groups_by_what_differs_except_the_seed() {
    let root = tmp("groups");
    let dirs = four_runs(&root);
    let runs: Vec<_> = dirs.iter().map(|d| load_run(d).unwrap()).collect();
    let labels = |keys: &[&str], runs: &[gpucur::report::Run]| {
        let keys: Vec<String> = keys.iter().map(|k| k.to_string()).collect();
        group_runs(runs, &keys)
            .unwrap()
            .into_iter()
            .map(|g| (g.label, g.runs))
            .collect::<Vec<_>>()
    };
    // seed and checkpoint_minutes differ too but never split groups
    assert_eq!(
        labels(&[], &runs),
        vec![
            ("curiosity=icm".to_string(), vec![0, 1, 2]),
            ("curiosity=none".to_string(), vec![3])
        ]
    );
    assert_eq!(
        labels(&[], &runs[..3]),
        vec![("maze dense icm ppo".to_string(), vec![0, 1, 2])]
    );
    assert_eq!(
        labels(&["task"], &runs),
        vec![("task=dense".to_string(), vec![0, 1, 2, 3])]
    );
    assert_eq!(
        labels(&["algo", "model.channels", "int_coef"], &runs[..1]),
        vec![(
            "algo=ppo, model.channels=16, int_coef=0.1".to_string(),
            vec![0]
        )]
    );
    assert_eq!(labels(&["config.seed"], &runs).len(), 3);
    let err = group_runs(&runs, &["bogus".to_string()])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("\"bogus\"") && err.contains("curiosity"),
        "{err}"
    );
}

/// (width, height, distinct colours, pixels of `rgb`, dark pixels in the top `rows`).
fn png_stats(path: &Path, rgb: [u8; 3], rows: usize) -> (usize, usize, usize, usize, usize) {
    let (w, h, ch, px) = read_png(path).unwrap();
    assert_eq!(ch, 3);
    let pixels: Vec<&[u8]> = px.chunks(3).collect();
    let colours: BTreeSet<&[u8]> = pixels.iter().copied().collect();
    let of_rgb = pixels.iter().filter(|p| **p == rgb).count();
    let dark_top = pixels[..w * rows]
        .iter()
        .filter(|p| p.iter().all(|&c| c < 90))
        .count();
    (w, h, colours.len(), of_rgb, dark_top)
}

#[test]
fn plots_a_png_with_lines_bands_and_text() {
    let root = tmp("png");
    let dirs = four_runs(&root);
    let out = root.join("curves.png");
    let opts = PlotOptions {
        smooth: Some(100),
        size: (800, 500),
        ..PlotOptions::default()
    };
    let s = plot_runs(&dirs, &opts, &out).unwrap();
    assert_eq!((s.window, s.groups.len()), (100, 2));
    assert_eq!((s.groups[0].runs.len(), s.groups[1].runs.len()), (3, 1));
    let last = s.groups[0].last.unwrap();
    assert!(close(last.mean, 0.5) && close(last.stderr, 0.5 / 3f64.sqrt()) && last.runs == 3);
    let last = s.groups[1].last.unwrap();
    assert!(close(last.mean, 0.4) && last.stderr == 0.0);
    let (w, h, colours, blue, dark_top) = png_stats(&out, [31, 119, 180], 40);
    assert_eq!((w, h), (800, 500));
    assert!(colours >= 8, "{colours} colours: blank picture?");
    assert!(blue > 100, "{blue} pixels of the first line's colour");
    assert!(
        dark_top > 100,
        "{dark_top} dark pixels in the title rows: no text drawn?"
    );
    // default window and another metric
    let s = plot_runs(
        &dirs,
        &PlotOptions {
            metric: "losses/entropy".into(),
            ..opts
        },
        &out,
    );
    assert_eq!(s.unwrap().window, 100);
}

#[test]
fn draw_curves_takes_curves_computed_elsewhere() {
    let root = tmp("draw");
    let out = root.join("given.png");
    let pt = |step: f64, mean: f64| CurvePoint {
        step,
        mean,
        stderr: 0.1,
        runs: 2,
    };
    let series = vec![
        Series {
            label: "a".into(),
            runs: 2,
            points: vec![pt(0.0, 0.0), pt(1e6, 1.0)],
        },
        Series {
            label: "b".into(),
            runs: 0,
            points: vec![pt(5e5, 0.5)],
        },
    ];
    let chart = Chart {
        title: "given".into(),
        x_label: "agent steps".into(),
        y_label: "y".into(),
        size: (400, 300),
    };
    draw_curves(&series, &chart, &out).unwrap();
    let (w, h, colours, orange, _) = png_stats(&out, [255, 127, 14], 1);
    assert_eq!((w, h), (400, 300));
    assert!(
        colours >= 6 && orange > 10,
        "{colours} colours, {orange} orange"
    );
    let empty = vec![Series {
        label: "e".into(),
        runs: 1,
        points: vec![],
    }];
    let err = draw_curves(&empty, &chart, &out).unwrap_err().to_string();
    assert!(err.contains("no points"), "{err}");
}

fn plot_err(dirs: &[PathBuf], metric: &str, out: &Path) -> String {
    let opts = PlotOptions {
        metric: metric.into(),
        ..PlotOptions::default()
    };
    plot_runs(dirs, &opts, out).unwrap_err().to_string()
}

#[test]
fn bad_run_directories_are_named() {
    let root = tmp("bad");
    let out = root.join("x.png");
    let good = four_runs(&root.join("good")).remove(0);
    let empty = root.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = plot_err(&[good.clone(), empty.clone()], "charts/success_rate", &out);
    assert!(
        e.contains("empty") && e.contains(&*empty.to_string_lossy()),
        "{e}"
    );
    std::fs::write(root.join("notes.txt"), "x").unwrap();
    let e = plot_err(std::slice::from_ref(&root), "charts/success_rate", &out);
    assert!(e.contains("no config.json"), "{e}");
    let e = plot_err(&[root.join("missing")], "charts/success_rate", &out);
    assert!(e.contains("no such directory"), "{e}");
    let no_metrics = root.join("no_metrics");
    std::fs::create_dir_all(&no_metrics).unwrap();
    std::fs::copy(good.join("config.json"), no_metrics.join("config.json")).unwrap();
    let e = plot_err(&[no_metrics], "charts/success_rate", &out);
    assert!(e.contains("no metrics.jsonl"), "{e}");
    assert!(!out.exists());
}

#[test]
fn bad_metrics_lines_and_metrics_are_named() {
    let root = tmp("badlines");
    let run = four_runs(&root).remove(0);
    let mp = run.join("metrics.jsonl");
    let good = std::fs::read_to_string(&mp).unwrap();
    // a cut-off last line (a run writing it) is skipped
    std::fs::write(&mp, format!("{good}{{\"global_step\": 3")).unwrap();
    assert_eq!(load_run(&run).unwrap().rows.len(), 4);
    let mut lines: Vec<&str> = good.lines().collect();
    lines.insert(1, "{\"global_step\": 75, oops}");
    std::fs::write(&mp, lines.join("\n") + "\n").unwrap();
    let e = load_run(&run).unwrap_err().to_string();
    assert!(e.contains("metrics.jsonl:2:"), "{e}");
    lines[1] = "{\"update\": 2}";
    std::fs::write(&mp, lines.join("\n") + "\n").unwrap();
    let e = load_run(&run).unwrap_err().to_string();
    assert!(
        e.contains("metrics.jsonl:2:") && e.contains("global_step"),
        "{e}"
    );
    std::fs::write(&mp, good).unwrap();
    let out = root.join("x.png");
    let e = plot_err(std::slice::from_ref(&run), "charts/nope", &out);
    assert!(
        e.contains("charts/nope") && e.contains("charts/success_rate"),
        "{e}"
    );
    let e = plot_err(&[run], "charts/distance", &out);
    assert!(e.contains("null in every row"), "{e}");
}

#[test]
fn cli_plots_and_reports_bad_input() {
    let root = tmp("cli");
    let dirs = four_runs(&root);
    let out = root.join("cli.png");
    let run = |extra: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_gpucur"))
            .arg("plot")
            .args(&dirs)
            .args([
                "--out",
                out.to_str().unwrap(),
                "--width",
                "640",
                "--height",
                "400",
            ])
            .args(extra)
            .output()
            .unwrap();
        let text =
            String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
        (o.status.success(), text)
    };
    let (ok, text) = run(&["--group-by", "curiosity", "--smooth", "100", "--title", "t"]);
    assert!(ok, "{text}");
    assert!(
        text.contains("curiosity=icm: 3 run(s)") && text.contains("0.5000 ± 0.2887"),
        "{text}"
    );
    assert_eq!(read_png(&out).unwrap().0, 640);
    let (ok, text) = run(&["--group-by", "nonsense"]);
    assert!(!ok && text.contains("nonsense"), "{text}");
    let (ok, text) = run(&["--smooth", "abc"]);
    assert!(!ok && text.contains("abc"), "{text}");
}
