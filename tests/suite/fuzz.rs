//! Mutation fuzzing of every parser and loader that reads a user's files: map files, level
//! files, checkpoints (the container, and behind a valid checksum its config, learner and env
//! sections), a run's `config.json` and `metrics.jsonl`. Each starts from real files, mutated
//! (flips, insertions, deletions, duplicated spans, truncation); every input must give `Ok` or
//! an error, never a panic. Fixed case counts and a time cap per target keep the whole module
//! under 60 s in CI (each target stops generating new work once its cap is spent).

use std::path::Path;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use gpucur::env::maze::MazeMap;
use gpucur::env::platformer::level;
use gpucur::env::{VecEnv, make_env};
use gpucur::gpu::Backend;
use gpucur::learner::Learner;
use gpucur::train::run_dir::{self, Container, RunDir};
use gpucur::train::{self, Trainer};
use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence};

use crate::reliability::{tiny, tmp};

/// Time each target may spend on its cases.
const CAP: Duration = Duration::from_secs(7);

fn config(cases: u32) -> Config {
    Config {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::Off)),
        ..Config::default()
    }
}

/// One edit of a byte string; positions are taken modulo the length.
#[derive(Debug, Clone)]
enum Edit {
    Flip(usize, u8),
    Set(usize, u8),
    Insert(usize, Vec<u8>),
    Delete(usize, usize),
    Duplicate(usize, usize),
    Truncate(usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    let interesting = prop::sample::select(vec![
        b'0', b'9', b'-', b'.', b'#', b'\n', b' ', b'"', b'{', b'}', b'[', b']', b',', b':', 0,
        0xff, 0x7f, 0x80,
    ]);
    prop_oneof![
        (any::<usize>(), 1u8..).prop_map(|(p, x)| Edit::Flip(p, x)),
        (any::<usize>(), interesting.clone()).prop_map(|(p, x)| Edit::Set(p, x)),
        (any::<usize>(), prop::collection::vec(interesting, 1..6))
            .prop_map(|(p, v)| Edit::Insert(p, v)),
        (any::<usize>(), 1usize..64).prop_map(|(p, n)| Edit::Delete(p, n)),
        (any::<usize>(), 1usize..64).prop_map(|(p, n)| Edit::Duplicate(p, n)),
        any::<usize>().prop_map(Edit::Truncate),
    ]
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec(edit(), 1..6)
}

fn apply(bytes: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for e in edits {
        let len = b.len().max(1);
        match e {
            Edit::Flip(p, x) if !b.is_empty() => b[p % len] ^= x,
            Edit::Set(p, x) if !b.is_empty() => b[p % len] = *x,
            Edit::Insert(p, v) => {
                let at = p % (b.len() + 1);
                b.splice(at..at, v.iter().copied());
            }
            Edit::Delete(p, n) if !b.is_empty() => {
                let at = p % len;
                let end = (at + n).min(b.len());
                b.drain(at..end);
            }
            Edit::Duplicate(p, n) if !b.is_empty() => {
                let at = p % len;
                let span: Vec<u8> = b[at..(at + n).min(b.len())].to_vec();
                b.splice(at..at, span);
            }
            Edit::Truncate(p) => b.truncate(p % (b.len() + 1)),
            _ => {}
        }
    }
    b
}

/// Real files of a real (tiny) run: a checkpoint, its `config.json` and `metrics.jsonl`.
struct RunFiles {
    checkpoint: Vec<u8>,
    config_json: Vec<u8>,
    metrics: Vec<u8>,
}

fn run_files() -> &'static RunFiles {
    static FILES: OnceLock<RunFiles> = OnceLock::new();
    FILES.get_or_init(|| {
        let dir = tmp("fuzz-run");
        let mut t = Trainer::new(tiny(2, 5, 3), Backend::Cpu).unwrap();
        let mut rd = RunDir::create(&dir, &train::config_json(&t)).unwrap();
        let stop = std::sync::atomic::AtomicBool::new(false);
        train::run(&mut t, &mut rd, &stop, &mut |_, _| {}).unwrap();
        let ckpt = run_dir::list_checkpoints(&dir).unwrap().pop().unwrap();
        let files = RunFiles {
            checkpoint: std::fs::read(ckpt).unwrap(),
            config_json: std::fs::read(dir.join("config.json")).unwrap(),
            metrics: std::fs::read(dir.join("metrics.jsonl")).unwrap(),
        };
        std::fs::remove_dir_all(&dir).unwrap();
        files
    })
}

/// Counts the cases a target ran, and reports them when it ends.
struct Budget {
    start: Instant,
    ran: std::sync::atomic::AtomicU32,
    name: &'static str,
    cases: u32,
}

impl Budget {
    fn new(name: &'static str, cases: u32) -> Budget {
        Budget {
            start: Instant::now(),
            ran: 0.into(),
            name,
            cases,
        }
    }

    /// True while the time cap is not spent (and counts the case).
    fn go(&self) -> bool {
        let ok = self.start.elapsed() < CAP;
        if ok {
            self.ran.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        ok
    }
}

impl Drop for Budget {
    fn drop(&mut self) {
        let ran = self.ran.load(std::sync::atomic::Ordering::Relaxed);
        eprintln!(
            "fuzz {}: {ran} of {} cases in {:.2} s",
            self.name,
            self.cases,
            self.start.elapsed().as_secs_f64()
        );
        if !std::thread::panicking() {
            assert!(ran > 0, "fuzz {}: no case ran", self.name);
        }
    }
}

fn text_files(dir: &str, ext: &str) -> Vec<(String, Vec<u8>)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .map(|p| (p.display().to_string(), std::fs::read(&p).unwrap()))
        .collect();
    out.sort();
    assert!(!out.is_empty(), "no {ext} files in {}", root.display());
    out
}

#[test]
fn fuzz_map_files() {
    let maps = text_files("maps", "map");
    let budget = Budget::new("map_files", 4000);
    proptest!(config(4000), |(which in any::<usize>(), e in edits())| {
        if budget.go() {
            let (name, bytes) = &maps[which % maps.len()];
            let text = String::from_utf8_lossy(&apply(bytes, &e)).into_owned();
            let _ = MazeMap::parse(&text, name);
        }
    });
}

#[test]
fn fuzz_level_files() {
    let levels = text_files("levels", "txt");
    let budget = Budget::new("level_files", 10000);
    proptest!(config(10000), |(which in any::<usize>(), e in edits())| {
        if budget.go() {
            let (name, bytes) = &levels[which % levels.len()];
            let text = String::from_utf8_lossy(&apply(bytes, &e)).into_owned();
            let _ = level::parse(&text, Path::new(name));
        }
    });
}

/// The whole file mutated: the checksum (or the format checks) reject every change.
#[test]
fn fuzz_checkpoint_files() {
    let f = run_files();
    let p = Path::new("ckpt_fuzz.bin");
    let budget = Budget::new("checkpoint_files", 5000);
    proptest!(config(5000), |(e in edits())| {
        if budget.go() {
            let b = apply(&f.checkpoint, &e);
            match Container::from_bytes(&b, p) {
                Ok(c) => prop_assert_eq!(b, c.to_bytes(), "a changed checkpoint loaded"),
                Err(err) => prop_assert!(err.to_string().contains("ckpt_fuzz.bin"), "{}", err),
            }
        }
    });
}

/// Behind a valid checksum (as a buggy writer would produce): each section mutated alone and
/// loaded the way resume and eval load it.
#[test]
fn fuzz_checkpoint_sections() {
    let f = run_files();
    let p = Path::new("ckpt_sections.bin");
    let c = Container::from_bytes(&f.checkpoint, p).unwrap();
    let cfg = train::trainer::load_config(&c, p).unwrap();
    let env: Box<dyn VecEnv> = make_env(&cfg.env, &Backend::Cpu, cfg.num_envs).unwrap();
    let env = std::cell::RefCell::new(env);
    let names: Vec<String> = c.sections.iter().map(|(n, _)| n.clone()).collect();
    let dev = burn::tensor::Device::flex();
    let budget = Budget::new("checkpoint_sections", 3000);
    proptest!(config(3000), |(which in any::<usize>(), e in edits())| {
        if budget.go() {
            let name = &names[which % names.len()];
            let mut m = c.clone();
            let sec = m.sections.iter_mut().find(|(n, _)| n == name).unwrap();
            sec.1 = apply(&sec.1, &e);
            let bytes = m.sections.iter().find(|(n, _)| n == name).unwrap().1.clone();
            match name.as_str() {
                "config" => drop(train::trainer::load_config(&m, p)),
                "learner" => drop(Learner::from_bytes(&bytes, p, dev.clone())),
                "env" => drop(env.borrow_mut().load_state(&bytes)),
                "progress" => drop(serde_json::from_slice::<train::Progress>(&bytes)),
                _ => {}
            }
        }
    });
}

#[test]
fn fuzz_config_json() {
    let f = run_files();
    let p = Path::new("config.json");
    let budget = Budget::new("config_json", 10000);
    proptest!(config(10000), |(e in edits())| {
        if budget.go() {
            if let Ok(v) = run_dir::parse_run_config(&apply(&f.config_json, &e), p) {
                let _ = train::recorded_backend(&v);
                let _ = train::config_from_json(&v, Path::new("run"));
            }
        }
    });
}

#[test]
fn fuzz_metrics_jsonl() {
    let f = run_files();
    let budget = Budget::new("metrics_jsonl", 5000);
    proptest!(config(5000), |(e in edits(), step in 0u64..40)| {
        if budget.go() {
            let kept = run_dir::metrics_up_to(&apply(&f.metrics, &e), step);
            for line in kept.split(|b| *b == b'\n').filter(|l| !l.is_empty()) {
                let v: serde_json::Value = serde_json::from_slice(line).unwrap();
                prop_assert!(v["global_step"].as_u64().unwrap() <= step);
            }
        }
    });
}
