//! Stop requests: SIGINT (Ctrl-C) and SIGTERM (what cluster schedulers and `kill` send) both
//! ask the running command to stop cleanly; `train` finishes its update, writes a checkpoint,
//! and exits with `128 + signal`. A second signal exits at once, unless it comes within
//! [`REPEAT_GRACE`] of the first: GNU `timeout` (without `--foreground`) sends its signal to the
//! command and then to its own process group, which holds the command too, so one stop request
//! can arrive twice a few microseconds apart.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::iterator::Signals;

/// The stop flag the signal thread sets, and which signal set it.
#[derive(Clone)]
pub struct Stop {
    /// Set by the first signal.
    pub flag: Arc<AtomicBool>,
    signal: Arc<AtomicI32>,
}

/// A signal this soon after the first is the same stop request delivered twice (see the module
/// doc), not a request to exit at once.
pub const REPEAT_GRACE: Duration = Duration::from_secs(1);

/// A signal's name for messages.
fn name(sig: i32) -> &'static str {
    match sig {
        SIGINT => "Ctrl-C (SIGINT)",
        SIGTERM => "SIGTERM",
        _ => "signal",
    }
}

impl Stop {
    /// The signal that asked to stop, if one did.
    pub fn signal(&self) -> Option<i32> {
        Some(self.signal.load(Ordering::SeqCst)).filter(|s| *s != 0)
    }

    /// The name of the signal that asked to stop.
    pub fn signal_name(&self) -> &'static str {
        self.signal().map_or("a stop request", name)
    }

    /// The exit status after a stop by a signal: `128 + signal`, as shells report it.
    pub fn exit_code(&self) -> i32 {
        128 + self.signal().unwrap_or(SIGINT)
    }
}

/// Catch SIGINT and SIGTERM from now on. `what` says what the first one does (e.g. "stopping
/// after this update; a checkpoint will be written").
pub fn install(what: &'static str) -> Result<Stop> {
    let mut signals =
        Signals::new([SIGINT, SIGTERM]).context("installing the SIGINT/SIGTERM handlers")?;
    let stop = Stop {
        flag: Arc::new(AtomicBool::new(false)),
        signal: Arc::new(AtomicI32::new(0)),
    };
    let s = stop.clone();
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            let mut first: Option<Instant> = None;
            for sig in signals.forever() {
                if let Some(t) = first {
                    if t.elapsed() < REPEAT_GRACE {
                        continue;
                    }
                    eprintln!("second signal ({}): exiting at once", name(sig));
                    std::process::exit(128 + sig);
                }
                first = Some(Instant::now());
                s.signal.store(sig, Ordering::SeqCst);
                s.flag.store(true, Ordering::SeqCst);
                eprintln!(
                    "\n{}: {what} (signal again, a second or more from now, to exit at once)",
                    name(sig)
                );
            }
        })
        .context("starting the signal thread")?;
    Ok(stop)
}
