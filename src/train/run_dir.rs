//! A run's directory: `config.json` (all resolved settings), `metrics.jsonl` (one row per
//! update), and `checkpoints/` written atomically (temp file + rename), so a run that dies
//! keeps its last checkpoint and its logs intact.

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
}

/// `{env}__{task}__{curiosity}__{seed}__{unix time}`, the default run name.
pub fn default_run_name(env: &str, task: &str, curiosity: &str, seed: u32) -> String {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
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
        let cfg_path = path.join("config.json");
        let text = io(&cfg_path, fs::read_to_string(&cfg_path))?;
        let cfg = serde_json::from_str(&text).map_err(|e| Error::Json {
            path: cfg_path.clone(),
            source: e,
        })?;
        Ok((Self::open_metrics(path)?, cfg))
    }

    fn open_metrics(path: &Path) -> Result<RunDir> {
        let mp = path.join("metrics.jsonl");
        let f = io(&mp, OpenOptions::new().create(true).append(true).open(&mp))?;
        Ok(RunDir {
            path: path.to_path_buf(),
            metrics: BufWriter::new(f),
        })
    }

    /// Append one metrics row and flush it to the file.
    pub fn log(&mut self, row: &serde_json::Value) -> Result<()> {
        let mp = self.path.join("metrics.jsonl");
        io(&mp, writeln!(self.metrics, "{row}"))?;
        io(&mp, self.metrics.flush())
    }

    /// Drop metrics rows whose `global_step` is beyond `global_step` (used on resume, so that
    /// rows written after the checkpoint a run continues from are not duplicated).
    pub fn truncate_metrics_after(&mut self, global_step: u64) -> Result<()> {
        let mp = self.path.join("metrics.jsonl");
        let text = io(&mp, fs::read_to_string(&mp))?;
        let mut kept = String::new();
        for line in text.lines() {
            let v: serde_json::Value = match serde_json::from_str(line) {
                Ok(v) => v,
                Err(_) => continue, // a row cut off by a crash
            };
            if v.get("global_step")
                .and_then(|g| g.as_u64())
                .is_some_and(|g| g <= global_step)
            {
                kept.push_str(line);
                kept.push('\n');
            }
        }
        write_atomic(&mp, kept.as_bytes())?;
        *self = Self::open_metrics(&self.path)?;
        Ok(())
    }

    /// The checkpoint file for update `update`.
    pub fn checkpoint_path(&self, update: u64) -> PathBuf {
        self.path
            .join("checkpoints")
            .join(format!("ckpt_{update:09}.bin"))
    }

    /// Write a checkpoint atomically and prune old ones.
    pub fn save_checkpoint(&self, update: u64, bytes: &[u8]) -> Result<PathBuf> {
        let p = self.checkpoint_path(update);
        write_atomic(&p, bytes)?;
        let mut all = list_checkpoints(&self.path)?;
        while all.len() > KEEP_CHECKPOINTS {
            let old = all.remove(0);
            io(&old, fs::remove_file(&old))?;
        }
        Ok(p)
    }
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
    let dir = path.parent().unwrap_or(Path::new("."));
    io(dir, fs::create_dir_all(dir))?;
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("file"),
        std::process::id()
    ));
    {
        let mut f = io(&tmp, File::create(&tmp))?;
        io(&tmp, f.write_all(bytes))?;
        io(&tmp, f.sync_all())?;
    }
    io(path, fs::rename(&tmp, path))
}

/// A checkpoint container: named binary sections behind a magic number, so one file holds the
/// learner, the envs' state and the loop's counters, and a reader can name what is missing.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Container {
    /// `(name, bytes)` in file order.
    pub sections: Vec<(String, Vec<u8>)>,
}

const MAGIC: &[u8; 8] = b"GPUCURCK";
const FORMAT: u32 = 1;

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
        self.get(name).ok_or_else(|| {
            Error::config(format!(
                "{}: checkpoint has no {name:?} section",
                path.display()
            ))
        })
    }

    /// Serialise.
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
        out
    }

    /// Parse; errors name the file and what is wrong.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Container> {
        let bad = |what: &str| {
            Error::config(format!(
                "{}: not a gpucur checkpoint ({what})",
                path.display()
            ))
        };
        let mut r = bytes;
        let mut take = |n: usize| -> Result<&[u8]> {
            if r.len() < n {
                return Err(bad("truncated"));
            }
            let (a, b) = r.split_at(n);
            r = b;
            Ok(a)
        };
        if take(8)? != MAGIC {
            return Err(bad("bad magic number"));
        }
        let format = u32::from_le_bytes(take(4)?.try_into().unwrap());
        if format != FORMAT {
            return Err(bad(&format!("format {format}, this build reads {FORMAT}")));
        }
        let count = u32::from_le_bytes(take(4)?.try_into().unwrap());
        let mut c = Container::default();
        for _ in 0..count {
            let nlen = u32::from_le_bytes(take(4)?.try_into().unwrap()) as usize;
            let name = String::from_utf8(take(nlen)?.to_vec()).map_err(|_| bad("section name"))?;
            let dlen = u64::from_le_bytes(take(8)?.try_into().unwrap()) as usize;
            let data = take(dlen)?.to_vec();
            c.sections.push((name, data));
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
            e.to_string()
                .contains("x.bin: not a gpucur checkpoint (truncated)"),
            "{e}"
        );
        let e = Container::from_bytes(b"NOTMAGIC....", Path::new("y")).unwrap_err();
        assert!(e.to_string().contains("bad magic"), "{e}");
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
