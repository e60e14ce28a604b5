//! Golden frames of each built-in level, compared exactly. For each level a scripted start
//! (a prefix of its route, seed 0) is run on the CPU twin, then two PNGs are compared byte for byte:
//! `tests/golden/platformer_level{L}_view.png`, the grey 240×204 crop the observation is
//! downscaled from (drawn pixel by pixel, for people), and `..._obs.png`, the observation's
//! four 42×42 frames side by side (oldest first). `GPUCUR_BLESS=1` rewrites them.

use std::path::PathBuf;

use gpucur::env::platformer::{self, PlatState, render};
use gpucur::env::{OBS_BYTES, make_env};
use gpucur::gpu::Backend;

use crate::platformer_twin::cfg;

fn golden(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(name)
}

fn read_grey(path: &PathBuf) -> (u32, u32, Vec<u8>) {
    let (w, h, ch, px) = gpucur::env::canvas::read_png(path)
        .unwrap_or_else(|e| panic!("{e} (run with GPUCUR_BLESS=1 to create it)"));
    assert_eq!(ch, 1, "{}: not a grey PNG", path.display());
    (w as u32, h as u32, px)
}

fn write_grey(path: &PathBuf, w: u32, h: u32, data: &[u8]) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    gpucur::env::canvas::write_png(
        path,
        w as usize,
        h as usize,
        png::ColorType::Grayscale,
        data,
    )
    .unwrap();
}

fn check(name: &str, w: u32, h: u32, data: &[u8]) {
    let path = golden(name);
    if std::env::var("GPUCUR_BLESS").is_ok_and(|v| v == "1") {
        write_grey(&path, w, h, data);
        return;
    }
    let (gw, gh, g) = read_grey(&path);
    assert_eq!((gw, gh), (w, h), "{name}: size");
    if g != data {
        let out = std::env::temp_dir().join(format!("actual_{name}"));
        write_grey(&out, w, h, data);
        let diff = g.iter().zip(data).filter(|(a, b)| a != b).count();
        panic!(
            "{name}: {diff} pixels differ from the golden file; actual written to {}",
            out.display()
        );
    }
}

/// Steps of each level's known route (seed 0) before the golden frame: pipes and a goomba
/// (level 1), enemies at night (level 2), tree tops (level 3).
fn script_steps(level: &str) -> usize {
    match level {
        "1" => 60,
        "2" => 60,
        "3" => 45,
        _ => unreachable!(),
    }
}

#[test]
fn golden_frames_of_each_level() {
    for level in ["1", "2", "3"] {
        let c = cfg(level);
        let mut env = make_env(&c, &Backend::Cpu, 1).unwrap();
        env.reset(0).unwrap();
        for &a in crate::platformer_script::route(level)
            .iter()
            .take(script_steps(level))
        {
            env.step(&[a]).unwrap();
        }
        let s: PlatState = bytemuck::pod_read_unaligned(&env.state_bytes().unwrap());
        let p = platformer::prepare(&c, 1).unwrap();
        let k = p.kernels();
        let view = render::view_grey(&k, &s);
        let obs = env.observations().unwrap().into_owned();
        assert_eq!(obs.len(), OBS_BYTES);
        // The frame drawn from the bilinear taps alone equals the full view resized.
        let newest = &obs[3 * 42 * 42..];
        assert_eq!(
            render::resize_42(&view, 240, 204),
            newest,
            "level {level}: tap-only render vs full resize"
        );
        let mut side = vec![0u8; 4 * 42 * 42];
        for f in 0..4 {
            for y in 0..42 {
                side[y * 168 + f * 42..y * 168 + f * 42 + 42]
                    .copy_from_slice(&obs[f * 1764 + y * 42..f * 1764 + y * 42 + 42]);
            }
        }
        check(
            &format!("platformer_level{level}_view.png"),
            240,
            204,
            &view,
        );
        check(&format!("platformer_level{level}_obs.png"), 168, 42, &side);
    }
}
