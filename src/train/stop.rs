//! When a training session stops before `train.steps`: a wall-clock budget (`hrlnav train
//! --minutes M` stops at the first checkpoint after M minutes) and SIGINT / SIGTERM (a
//! checkpoint, then a clean exit). Every stop is recorded in the run folder's `stops.json`,
//! so a reader can tell a finished run from one that ran out of time or was interrupted.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use crate::fsutil::write_atomic;

/// The run folder's record of its stops.
pub const STOPS_FILE: &str = "stops.json";

/// Set by the first SIGINT or SIGTERM once [`stop_on_signals`] ran; the training loop then
/// checkpoints and returns.
static INTERRUPTED: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// Why a training session stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The run reached `train.steps`.
    Steps,
    /// The first checkpoint after `--minutes` of this session.
    Minutes,
    /// SIGINT or SIGTERM.
    Signal,
}

/// One stop of a run, as `stops.json` lists them (oldest first).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StopRecord {
    pub reason: StopReason,
    /// Env transitions of the run at the stop (the checkpoint written then holds them).
    pub step: u64,
    /// Wall seconds of the whole run, resumed sessions included.
    pub wall_s: f64,
    /// The session's budget, when it had one.
    pub minutes: Option<f64>,
    /// Threads the session trained with (its rayon pool); absent in runs from before this
    /// field.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threads: Option<usize>,
}

/// What may end a training session besides `train.steps`.
#[derive(Debug, Clone)]
pub struct Budget {
    deadline: Option<Instant>,
    minutes: Option<f64>,
}

impl Budget {
    /// A session that stops at the first checkpoint after `minutes` of wall time (none: only
    /// at `train.steps` or on a signal).
    pub fn new(minutes: Option<f64>) -> Result<Self> {
        if let Some(m) = minutes {
            anyhow::ensure!(m.is_finite() && m > 0.0, "--minutes must be a positive number of minutes, got {m}");
        }
        Ok(Self { deadline: minutes.map(|m| Instant::now() + Duration::from_secs_f64(m * 60.0)), minutes })
    }

    /// Whether the budget is spent (checked at checkpoints).
    pub fn spent(&self) -> bool {
        self.deadline.is_some_and(|d| Instant::now() >= d)
    }

    /// Moves the deadline `by` later: time that is not training's (a validation).
    pub fn extend(&mut self, by: Duration) {
        self.deadline = self.deadline.map(|d| d + by);
    }

    pub fn minutes(&self) -> Option<f64> {
        self.minutes
    }
}

/// From now on, SIGINT and SIGTERM ask the training loop to checkpoint and stop; a second
/// one exits at once, without a checkpoint (status 130).
pub fn stop_on_signals() -> Result<()> {
    if INTERRUPTED.get().is_some() {
        return Ok(());
    }
    let flag = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // Registered first, so that it sees the flag the first signal set.
        signal_hook::flag::register_conditional_shutdown(signal, 130, flag.clone()).context("cannot install a signal handler")?;
        signal_hook::flag::register(signal, flag.clone()).context("cannot install a signal handler")?;
    }
    let _ = INTERRUPTED.set(flag);
    Ok(())
}

/// Whether a signal asked training to stop.
pub fn interrupted() -> bool {
    INTERRUPTED.get().is_some_and(|f| f.load(Ordering::SeqCst))
}

/// The stops a `stops.json` lists.
pub fn parse(text: &str) -> serde_json::Result<Vec<StopRecord>> {
    serde_json::from_str(text)
}

/// The stops of the run folder `dir` (none before its first).
pub fn read(dir: &Path) -> Result<Vec<StopRecord>> {
    let path = dir.join(STOPS_FILE);
    match std::fs::read_to_string(&path) {
        Ok(text) => parse(&text).with_context(|| format!("{} is not a list of stops", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
    }
}

/// Appends `stop` to the run folder's `stops.json` (written atomically).
pub fn record(dir: &Path, stop: StopRecord) -> Result<()> {
    let path = dir.join(STOPS_FILE);
    let mut stops = read(dir)?;
    stops.push(stop);
    write_atomic(&path, (serde_json::to_string_pretty(&stops)? + "\n").as_bytes())
}
