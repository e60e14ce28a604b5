//! The library's error type. Every fallible public function returns [`Result`]; the binary
//! wraps these in `anyhow` and prints them, so messages must name the problem (file, line,
//! value) on their own.

use std::path::PathBuf;

/// Errors of the gpucur library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A map or level file is malformed. `line` and `col` are 1-based.
    #[error("{}:{line}:{col}: {msg}", path.display())]
    Parse {
        /// File name (or `<builtin:NAME>` for built-in maps).
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column (1 where the whole line is meant).
        col: usize,
        /// What is wrong.
        msg: String,
    },
    /// A configuration value is out of range or two settings do not fit together.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// A requested GPU backend is not available.
    #[error("GPU backend unavailable: {0}")]
    Gpu(String),
    /// A call that does not fit the object's state (wrong number of actions, ...).
    #[error("{0}")]
    Usage(String),
    /// An I/O error with the path it concerns.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A JSON document could not be read or written.
    #[error("{}: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// Training diverged (NaN or Inf).
    #[error("training diverged: {0}")]
    Diverged(String),
    /// A run directory cannot be read as a run (no `config.json`, no metrics, a metric it
    /// lacks), or a report about runs cannot be drawn.
    #[error("{}: {msg}", path.display())]
    Report {
        /// The run directory, its file, or the report being written.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// A checkpoint file that cannot be used: not a checkpoint, a format this build does not
    /// read, a checksum that does not match, a section missing or malformed.
    #[error("{}: {msg}", path.display())]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
}

/// The library's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// A parse error at `path:line:col`.
    pub fn parse(
        path: impl Into<PathBuf>,
        line: usize,
        col: usize,
        msg: impl Into<String>,
    ) -> Self {
        Error::Parse {
            path: path.into(),
            line,
            col,
            msg: msg.into(),
        }
    }

    /// A checkpoint error about `path`.
    pub fn checkpoint(path: impl Into<PathBuf>, msg: impl Into<String>) -> Self {
        Error::Checkpoint {
            path: path.into(),
            msg: msg.into(),
        }
    }

    /// An I/O error about `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// A report error about `path` (a run directory or an output file).
    pub fn report(path: impl Into<PathBuf>, msg: impl Into<String>) -> Self {
        Error::Report {
            path: path.into(),
            msg: msg.into(),
        }
    }

    /// A configuration error.
    pub fn config(msg: impl Into<String>) -> Self {
        Error::Config(msg.into())
    }
}
