//! What built this binary and what it runs on: recorded in every run directory (`config.json`,
//! and one line per training session in `sessions.jsonl`) and printed by `gpucur bench`, so a
//! wall time can be traced to its code and its host.
//!
//! Why: wall times here depend on the host (the CPU kernels dispatch on AVX-512, and the
//! machines this project runs on differ from session to session), and a binary built from a
//! modified tree is a different program from its commit. A run that recorded neither could
//! not say which it was.

use serde::Serialize;

/// `git describe --always --abbrev=40 --dirty=-modified` of the source tree at build time
/// (a full commit hash, `-modified` appended when tracked files had uncommitted changes), or
/// `unknown` when the build had no git checkout.
pub const COMMIT: &str = git_version::git_version!(
    args = ["--always", "--abbrev=40", "--dirty=-modified"],
    fallback = "unknown"
);

/// The binary: crate version, commit and build profile.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Build {
    /// The crate version (`Cargo.toml`).
    pub version: &'static str,
    /// See [`COMMIT`].
    pub commit: &'static str,
    /// Whether tracked files had uncommitted changes when this binary was built.
    pub modified: bool,
    /// `release` or `debug`.
    pub profile: &'static str,
}

/// This binary's [`Build`].
pub fn build() -> Build {
    Build {
        version: crate::VERSION,
        commit: COMMIT,
        modified: COMMIT.ends_with("-modified"),
        profile: if cfg!(debug_assertions) {
            "debug"
        } else {
            "release"
        },
    }
}

/// The machine a run or benchmark ran on.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Host {
    /// The CPU's model name and, where given, its family and model numbers (`/proc/cpuinfo`;
    /// under KVM the name is often only `AMD EPYC`, and the numbers tell Zen 1 from Zen 3),
    /// or `unknown`.
    pub cpu: String,
    /// Logical CPUs this process may use.
    pub logical_cpus: usize,
    /// The vector extensions the CPU kernels dispatch on that this CPU has (x86-64:
    /// `avx512f`, `avx2`, `fma`).
    pub simd: Vec<&'static str>,
}

/// This machine's [`Host`].
pub fn host() -> Host {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| cpu_model(&t))
        .unwrap_or_else(|| "unknown".into());
    Host {
        cpu,
        logical_cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
        simd: simd(),
    }
}

impl std::fmt::Display for Host {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let simd = if self.simd.is_empty() {
            "none of avx512f/avx2/fma".to_string()
        } else {
            self.simd.join("+")
        };
        write!(
            f,
            "{}, {} logical CPUs, {simd}",
            self.cpu, self.logical_cpus
        )
    }
}

/// The first processor's `model name` in a `/proc/cpuinfo` text, followed by its `cpu family`
/// and `model` numbers where both are given.
pub fn cpu_model(cpuinfo: &str) -> Option<String> {
    let field = |name: &str| {
        cpuinfo.lines().find_map(|l| {
            let (key, value) = l.split_once(':')?;
            (key.trim() == name).then(|| value.trim().to_string())
        })
    };
    let name = field("model name")?;
    Some(match (field("cpu family"), field("model")) {
        (Some(family), Some(model)) => format!("{name} (family {family}, model {model})"),
        _ => name,
    })
}

fn simd() -> Vec<&'static str> {
    #[cfg(target_arch = "x86_64")]
    {
        let mut v = Vec::new();
        if std::arch::is_x86_feature_detected!("avx512f") {
            v.push("avx512f");
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            v.push("avx2");
        }
        if std::arch::is_x86_feature_detected!("fma") {
            v.push("fma");
        }
        v
    }
    #[cfg(not(target_arch = "x86_64"))]
    Vec::new()
}

/// Seconds since the Unix epoch now (0 if the clock is before it): run names, log stamps and
/// `sessions.jsonl` rows.
pub fn unix_secs() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// One line of `sessions.jsonl`: a training session's start (a new run or a `--resume`).
pub fn session_row(global_step: u64, update: u64, backend: &str) -> serde_json::Value {
    serde_json::json!({
        "unix_time": unix_secs(),
        "global_step": global_step,
        "update": update,
        "backend": backend,
        "build": build(),
        "host": host(),
    })
}

#[cfg(test)]
mod tests {
    use super::{build, cpu_model};

    #[test]
    fn cpu_model_is_the_first_model_name() {
        let text = "processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 23\n\
                    model\t\t: 1\nmodel name\t: AMD EPYC 7551 32-Core Processor\n\n\
                    processor\t: 1\ncpu family\t: 25\nmodel\t\t: 2\n\
                    model name\t: something else\n";
        assert_eq!(
            cpu_model(text).as_deref(),
            Some("AMD EPYC 7551 32-Core Processor (family 23, model 1)")
        );
        assert_eq!(
            cpu_model("model name : AMD EPYC\n").as_deref(),
            Some("AMD EPYC")
        );
        assert_eq!(cpu_model("processor : 0\nmodel : 1\n"), None);
    }

    #[test]
    fn modified_follows_the_commit_string() {
        let b = build();
        assert_eq!(b.modified, b.commit.ends_with("-modified"));
        assert!(!b.commit.is_empty());
    }
}
