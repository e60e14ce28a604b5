//! A run's directory: `config.json` (all resolved settings, the build and the host),
//! `metrics.jsonl` (one row per update), `sessions.jsonl` (one row per training session: its
//! first step, build and host), and `checkpoints/` written atomically (temp file + rename), so
//! a run that dies keeps its last checkpoint and its logs intact.

use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Checkpoint files kept per run (older ones are removed after a newer one is written).
pub const KEEP_CHECKPOINTS: usize = 3;

/// An open run directory.
pub struct RunDir {
    /// The directory.
    pub path: PathBuf,
    metrics: BufWriter<File>,
    open_tmp: OpenTmp,
}

/// The temporary file a checkpoint is written to before its rename.
pub trait TmpFile: Write {
    /// Flush to the disk (`fsync`).
    fn sync(&mut self) -> std::io::Result<()>;
}

impl TmpFile for File {
    fn sync(&mut self) -> std::io::Result<()> {
        self.sync_all()
    }
}

/// Opens a checkpoint's temporary file; [`RunDir::set_checkpoint_writer`] swaps it (tests use
/// one that fails, as a full disk would).
pub type OpenTmp = fn(&Path) -> std::io::Result<Box<dyn TmpFile>>;

fn open_file(p: &Path) -> std::io::Result<Box<dyn TmpFile>> {
    Ok(Box::new(File::create(p)?))
}

/// `{env}__{task}__{curiosity}__{seed}__{unix time}`, the default run name.
pub fn default_run_name(env: &str, task: &str, curiosity: &str, seed: u32) -> String {
    let t = crate::provenance::unix_secs();
    format!("{env}__{task}__{curiosity}__{seed}__{t}")
}

fn io<T>(path: &Path, r: std::io::Result<T>) -> Result<T> {
    r.map_err(|e| Error::io(path, e))
}

impl RunDir {
    /// Create a new run directory (it must not hold a run already) and write `config.json`.
    pub fn create(path: &Path, config: &serde_json::Value) -> Result<RunDir> {
        if path.join("config.json").exists() {
            return Err(Error::config(format!(
                "{} already holds a run (config.json exists); use --resume {} to continue it or choose another --out",
                path.display(),
                path.display()
            )));
        }
        io(path, fs::create_dir_all(path.join("checkpoints")))?;
        write_atomic(
            &path.join("config.json"),
            serde_json::to_string_pretty(config).unwrap().as_bytes(),
        )?;
        Self::open_metrics(path)
    }

    /// Open an existing run directory to continue it; returns it and its `config.json`.
    pub fn open(path: &Path) -> Result<(RunDir, serde_json::Value)> {
        let cfg = read_run_config(path)?;
        Ok((Self::open_metrics(path)?, cfg))
    }

    fn open_metrics(path: &Path) -> Result<RunDir> {
        let mp = path.join("metrics.jsonl");
        let f = io(&mp, OpenOptions::new().create(true).append(true).open(&mp))?;
        Ok(RunDir {
            path: path.to_path_buf(),
            metrics: BufWriter::new(f),
            open_tmp: open_file,
        })
    }

    /// Append one metrics row and flush it to the file.
    pub fn log(&mut self, row: &serde_json::Value) -> Result<()> {
        let mp = self.path.join("metrics.jsonl");
        io(&mp, writeln!(self.metrics, "{row}"))?;
        io(&mp, self.metrics.flush())
    }

    /// Append one line to `sessions.jsonl` (where and from which build a training session
    /// started; see [`crate::provenance::session_row`]).
    pub fn log_session(&self, row: &serde_json::Value) -> Result<()> {
        let p = self.path.join("sessions.jsonl");
        let mut f = io(&p, OpenOptions::new().create(true).append(true).open(&p))?;
        io(&p, writeln!(f, "{row}"))
    }

    /// Drop metrics rows whose `global_step` is beyond `global_step` (used on resume, so that
    /// rows written after the checkpoint a run continues from are not duplicated).
    pub fn truncate_metrics_after(&mut self, global_step: u64) -> Result<()> {
        let mp = self.path.join("metrics.jsonl");
        let text = io(&mp, fs::read(&mp))?;
        write_atomic(&mp, &metrics_up_to(&text, global_step))?;
        let open_tmp = self.open_tmp;
        *self = Self::open_metrics(&self.path)?;
        self.open_tmp = open_tmp;
        Ok(())
    }

    /// The checkpoint file for update `update`.
    pub fn checkpoint_path(&self, update: u64) -> PathBuf {
        self.path
            .join("checkpoints")
            .join(format!("ckpt_{update:09}.bin"))
    }

    /// Use `open` for the temporary files of checkpoints from now on.
    pub fn set_checkpoint_writer(&mut self, open: OpenTmp) {
        self.open_tmp = open;
    }

    /// Write a checkpoint atomically and prune old ones. A write that fails (disk full,
    /// read-only directory) is an error naming the checkpoint; the temporary file is removed
    /// and the checkpoints already there are untouched.
    pub fn save_checkpoint(&self, update: u64, bytes: &[u8]) -> Result<PathBuf> {
        let p = self.checkpoint_path(update);
        write_atomic_with(&p, bytes, self.open_tmp).map_err(|e| {
            let keep = list_checkpoints(&self.path).ok().and_then(|mut v| v.pop());
            let keep = match keep {
                Some(k) => format!("; the previous checkpoint {} is intact", k.display()),
                None => String::new(),
            };
            Error::checkpoint(&p, format!("writing the checkpoint failed: {e}{keep}"))
        })?;
        let mut all = list_checkpoints(&self.path)?;
        while all.len() > KEEP_CHECKPOINTS {
            let old = all.remove(0);
            io(&old, fs::remove_file(&old))?;
        }
        Ok(p)
    }
}

/// A run directory's `config.json`.
pub fn read_run_config(path: &Path) -> Result<serde_json::Value> {
    let cfg_path = path.join("config.json");
    let bytes = io(&cfg_path, fs::read(&cfg_path))?;
    parse_run_config(&bytes, &cfg_path)
}

/// The text of a `config.json` (`path` names it in errors); it must be a JSON object.
pub fn parse_run_config(bytes: &[u8], path: &Path) -> Result<serde_json::Value> {
    let v: serde_json::Value = serde_json::from_slice(bytes).map_err(|e| Error::Json {
        path: path.to_path_buf(),
        source: e,
    })?;
    if !v.is_object() {
        return Err(Error::Report {
            path: path.to_path_buf(),
            msg: "not a run's config.json (expected a JSON object)".into(),
        });
    }
    Ok(v)
}

/// The rows of a `metrics.jsonl` whose `global_step` is at most `global_step`, each ending in
/// a newline. Lines that are not a JSON object with an integer `global_step` (a row cut off by
/// a crash, bytes that are not UTF-8) are dropped; no input is an error.
pub fn metrics_up_to(text: &[u8], global_step: u64) -> Vec<u8> {
    let mut kept = Vec::new();
    for line in text.split(|b| *b == b'\n') {
        let Ok(v) = serde_json::from_slice::<serde_json::Value>(line) else {
            continue;
        };
        if v.get("global_step")
            .and_then(|g| g.as_u64())
            .is_some_and(|g| g <= global_step)
        {
            kept.extend_from_slice(line);
            kept.push(b'\n');
        }
    }
    kept
}

/// A checkpoint taken from a file or a run directory, with the newer ones of the directory
/// that did not load.
#[derive(Debug)]
pub struct Picked<T> {
    /// The checkpoint used.
    pub path: PathBuf,
    /// What the loader made of it.
    pub value: T,
    /// Newer checkpoints skipped, with why.
    pub skipped: Vec<(PathBuf, Error)>,
}

impl<T> Picked<T> {
    /// One `warning: …` line per skipped checkpoint (none when the newest loaded).
    pub fn warnings(&self) -> Vec<String> {
        self.skipped
            .iter()
            .map(|(p, e)| {
                let why = e.to_string();
                let why = why
                    .strip_prefix(&format!("{}: ", p.display()))
                    .unwrap_or(&why);
                format!(
                    "warning: skipping checkpoint {} ({why}); using {}",
                    p.display(),
                    self.path.display()
                )
            })
            .collect()
    }
}

/// Load a checkpoint file, or the newest checkpoint of a run directory that `load` accepts:
/// a corrupt newest one falls back to the one before (the run keeps [`KEEP_CHECKPOINTS`]).
/// A file named directly gets no fallback. An error when none loads names each one.
pub fn load_newest<T>(
    path: &Path,
    mut load: impl FnMut(&Path, Container) -> Result<T>,
) -> Result<Picked<T>> {
    if !path.is_dir() {
        let file = resolve_checkpoint(path)?;
        let value = load(&file, Container::read(&file)?)?;
        return Ok(Picked {
            path: file,
            value,
            skipped: Vec::new(),
        });
    }
    let all = list_checkpoints(path)?;
    if all.is_empty() {
        resolve_checkpoint(path)?;
    }
    let mut skipped = Vec::new();
    for file in all.into_iter().rev() {
        match Container::read(&file).and_then(|c| load(&file, c)) {
            Ok(value) => {
                return Ok(Picked {
                    path: file,
                    value,
                    skipped,
                });
            }
            Err(e) => skipped.push((file, e)),
        }
    }
    let why: Vec<String> = skipped.iter().map(|(_, e)| e.to_string()).collect();
    Err(Error::checkpoint(
        path,
        format!("no checkpoint of this run loads: {}", why.join("; ")),
    ))
}

/// Checkpoint files of a run directory, oldest first.
pub fn list_checkpoints(run: &Path) -> Result<Vec<PathBuf>> {
    let dir = run.join("checkpoints");
    if !dir.is_dir() {
        return Ok(Vec::new());
    }
    let mut out: Vec<PathBuf> = io(&dir, fs::read_dir(&dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("ckpt_") && n.ends_with(".bin"))
        })
        .collect();
    out.sort();
    Ok(out)
}

/// A checkpoint file, or the latest checkpoint of a run directory.
pub fn resolve_checkpoint(path: &Path) -> Result<PathBuf> {
    if path.is_file() {
        return Ok(path.to_path_buf());
    }
    if path.is_dir() {
        return list_checkpoints(path)?.pop().ok_or_else(|| {
            Error::config(format!(
                "{} holds no checkpoint (no checkpoints/ckpt_*.bin)",
                path.display()
            ))
        });
    }
    Err(Error::config(format!(
        "{}: no such checkpoint file or run directory",
        path.display()
    )))
}

/// Write `bytes` to `path` through a temporary file in the same directory and a rename, so a
/// crash leaves either the old file or the new one, never half of one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, bytes, open_file).map_err(|e| Error::io(path, e))
}

fn write_atomic_with(path: &Path, bytes: &[u8], open: OpenTmp) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(dir)?;
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("file"),
        std::process::id()
    ));
    let written = open(&tmp).and_then(|mut f| {
        f.write_all(bytes)?;
        f.flush()?;
        f.sync()
    });
    let done = written.and_then(|()| fs::rename(&tmp, path));
    if done.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    done
}

/// A checkpoint container: named binary sections behind a magic number, so one file holds the
/// learner, the envs' state and the loop's counters, and a reader can name what is missing.
///
/// Format 2 (written since 0.1): `GPUCURCK`, `u32` format, `u32` section count, then per
/// section `u32` name length, name, `u64` data length, data; then a CRC-32 (IEEE) of every
/// byte before it. CRC-32 detects every error burst of up to 32 bits, so any one changed
/// byte, anywhere, fails the check. Format 1 files (no checksum, written before) still load.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Container {
    /// `(name, bytes)` in file order.
    pub sections: Vec<(String, Vec<u8>)>,
}

const MAGIC: &[u8; 8] = b"GPUCURCK";
/// The format this build writes.
pub const FORMAT: u32 = 2;
/// The oldest format this build reads (format 1 has no checksum).
pub const OLDEST_FORMAT: u32 = 1;

impl Container {
    /// Add a section.
    pub fn put(&mut self, name: &str, bytes: Vec<u8>) {
        self.sections.push((name.to_string(), bytes));
    }

    /// A section by name.
    pub fn get(&self, name: &str) -> Option<&[u8]> {
        self.sections
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, b)| b.as_slice())
    }

    /// A section by name, or an error naming the file and the section.
    pub fn require(&self, name: &str, path: &Path) -> Result<&[u8]> {
        self.get(name)
            .ok_or_else(|| Error::checkpoint(path, format!("checkpoint has no {name:?} section")))
    }

    /// Serialise (format [`FORMAT`], with its checksum).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT.to_le_bytes());
        out.extend_from_slice(&(self.sections.len() as u32).to_le_bytes());
        for (name, data) in &self.sections {
            out.extend_from_slice(&(name.len() as u32).to_le_bytes());
            out.extend_from_slice(name.as_bytes());
            out.extend_from_slice(&(data.len() as u64).to_le_bytes());
            out.extend_from_slice(data);
        }
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    /// Parse; errors name the file and what is wrong. A format-2 file whose checksum does not
    /// match is an error, whatever else it holds.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Container> {
        let bad = |what: &str| Error::checkpoint(path, format!("not a gpucur checkpoint ({what})"));
        if bytes.len() < 12 {
            return Err(bad("truncated"));
        }
        if &bytes[..8] != MAGIC {
            return Err(bad("bad magic number"));
        }
        let format = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        let body = match format {
            1 => bytes,
            2 => {
                if bytes.len() < 16 {
                    return Err(bad("truncated"));
                }
                let (body, tail) = bytes.split_at(bytes.len() - 4);
                let stored = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
                let actual = crc32fast::hash(body);
                if stored != actual {
                    return Err(Error::checkpoint(
                        path,
                        format!(
                            "checkpoint is corrupt (checksum {actual:08x}, the file says \
                             {stored:08x}): a changed or cut-off file; use an older checkpoint"
                        ),
                    ));
                }
                body
            }
            f => {
                return Err(bad(&format!(
                    "format {f}, this build reads {OLDEST_FORMAT} to {FORMAT}"
                )));
            }
        };
        Self::parse_sections(&body[12..]).map_err(|what| bad(what))
    }

    /// The section table after the format number; the whole of `r` must be used.
    fn parse_sections(mut r: &[u8]) -> std::result::Result<Container, &'static str> {
        let mut take = |n: usize| -> std::result::Result<&[u8], &'static str> {
            if r.len() < n {
                return Err("truncated");
            }
            let (a, b) = r.split_at(n);
            r = b;
            Ok(a)
        };
        let le32 = |b: &[u8]| u32::from_le_bytes(b.try_into().expect("4 bytes"));
        let count = le32(take(4)?);
        let mut c = Container::default();
        for _ in 0..count {
            let nlen = le32(take(4)?) as usize;
            let name = String::from_utf8(take(nlen)?.to_vec()).map_err(|_| "section name")?;
            let dlen = u64::from_le_bytes(take(8)?.try_into().expect("8 bytes"));
            let dlen = usize::try_from(dlen).map_err(|_| "truncated")?;
            c.sections.push((name, take(dlen)?.to_vec()));
        }
        if !r.is_empty() {
            return Err("bytes after the last section");
        }
        Ok(c)
    }

    /// Read a container file.
    pub fn read(path: &Path) -> Result<Container> {
        let mut bytes = Vec::new();
        io(
            path,
            File::open(path).and_then(|mut f| f.read_to_end(&mut bytes)),
        )?;
        Self::from_bytes(&bytes, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn container_round_trips_and_rejects_garbage() {
        let mut c = Container::default();
        c.put("a", vec![1, 2, 3]);
        c.put("bb", vec![]);
        let b = c.to_bytes();
        assert_eq!(Container::from_bytes(&b, Path::new("x")).unwrap(), c);
        let e = Container::from_bytes(&b[..b.len() - 1], Path::new("x.bin")).unwrap_err();
        assert!(
            e.to_string().contains("x.bin: checkpoint is corrupt"),
            "{e}"
        );
        let e = Container::from_bytes(&b[..10], Path::new("x.bin")).unwrap_err();
        assert!(
            e.to_string()
                .contains("x.bin: not a gpucur checkpoint (truncated)"),
            "{e}"
        );
        let e = Container::from_bytes(b"NOTMAGIC....", Path::new("y")).unwrap_err();
        assert!(e.to_string().contains("bad magic"), "{e}");
    }

    /// Format 1 (before the checksum): the same layout without the trailing CRC.
    #[test]
    fn format_1_files_still_load() {
        let mut c = Container::default();
        c.put("a", vec![9; 5]);
        let mut b = c.to_bytes();
        b.truncate(b.len() - 4);
        b[8..12].copy_from_slice(&1u32.to_le_bytes());
        assert_eq!(Container::from_bytes(&b, Path::new("old")).unwrap(), c);
        b.push(0);
        let e = Container::from_bytes(&b, Path::new("old")).unwrap_err();
        assert!(
            e.to_string().contains("bytes after the last section"),
            "{e}"
        );
    }

    #[test]
    fn atomic_write_replaces_whole_file_and_prunes_checkpoints() {
        let dir = std::env::temp_dir().join(format!("gpucur-rundir-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        let rd = RunDir::create(&dir, &serde_json::json!({"a": 1})).unwrap();
        for u in 1..=5 {
            rd.save_checkpoint(u, &[u as u8; 10]).unwrap();
        }
        let all = list_checkpoints(&dir).unwrap();
        assert_eq!(all.len(), KEEP_CHECKPOINTS);
        assert_eq!(resolve_checkpoint(&dir).unwrap(), rd.checkpoint_path(5));
        assert_eq!(fs::read(rd.checkpoint_path(5)).unwrap(), vec![5u8; 10]);
        assert!(RunDir::create(&dir, &serde_json::json!({})).is_err());
        fs::remove_dir_all(&dir).unwrap();
    }
}
