//! Validation during training: at the first checkpoint after every `train.validate_every` env
//! transitions, the checkpoint's deterministic policy plays `train.validate_trials` trials
//! from `train.validate_seed` exactly as `hrlnav eval --run RUN --trials N --seed S` would
//! (the run's own task without its curriculum, its own safety filter), and one row goes to
//! `validation.csv`. A learning curve then shows what is evaluated, not training success under
//! the curriculum and exploration noise. The config refuses seeds that overlap the table's
//! ([`crate::run::table_seeds`]).

use std::path::Path;

use anyhow::{Context, Result};

use crate::eval::{Agent, EvalRequest, SimChoice, StopRule, Summary, evaluate};
use crate::fsutil::write_atomic;
use crate::run::{AgentKind, TrainSettings};

/// The run folder's file.
pub const VALIDATION_CSV: &str = "validation.csv";

const HEADER: &str = "step,wall_s,trials,seed,success,spl,collision,timeout,mean_steps,eval_s";

/// Whether the checkpoint at `steps` validates, the last validation having been at `last`.
pub fn due(train: &TrainSettings, last: u64, steps: u64) -> bool {
    train.validate_every > 0 && steps / train.validate_every > last / train.validate_every
}

/// The step of the last row of `dir`'s `validation.csv` (0 without one).
pub fn last_step(dir: &Path) -> Result<u64> {
    let path = dir.join(VALIDATION_CSV);
    if !path.is_file() {
        return Ok(0);
    }
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    Ok(read_points(&text).last().map_or(0, |p| p.0 as u64))
}

/// Validates the run just saved in `dir` at `step` (`wall_s` of training so far) and appends
/// its row to `validation.csv`; the summary.
pub fn validate(dir: &Path, agent: AgentKind, train: &TrainSettings, step: u64, wall_s: f64) -> Result<Summary> {
    let started = std::time::Instant::now();
    let agent = match agent {
        AgentKind::Flat => Agent::Flat,
        AgentKind::Hrl => Agent::Hrl,
    };
    let summary = evaluate(&EvalRequest {
        agent,
        sim: SimChoice::default(),
        run: Some(dir.to_path_buf()),
        trials: Some(train.validate_trials),
        seed: Some(train.validate_seed),
        envs: None,
        png: None,
        trials_csv: None,
        failures: None,
        shield_margin: None,
        stop: StopRule::Simulator,
        quiet: true,
    })
    .context("validating the checkpoint")?;
    let path = dir.join(VALIDATION_CSV);
    let mut text = if path.is_file() { std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))? } else { format!("{HEADER}\n") };
    text += &format!(
        "{step},{wall_s:.1},{},{},{:.4},{:.4},{:.4},{:.4},{:.1},{:.1}\n",
        summary.trials,
        train.validate_seed,
        summary.success,
        summary.spl,
        summary.collision,
        summary.timeout,
        summary.mean_steps,
        started.elapsed().as_secs_f64()
    );
    write_atomic(&path, text.as_bytes())?;
    Ok(summary)
}

/// `(step, success, spl)` of every row of a `validation.csv`, for the curves.
pub fn read_points(text: &str) -> Vec<(f64, f64, f64)> {
    let mut lines = text.lines();
    let Some(header) = lines.next() else { return Vec::new() };
    let cols: Vec<&str> = header.split(',').collect();
    let at = |name: &str| cols.iter().position(|c| *c == name);
    let (Some(step), Some(success), Some(spl)) = (at("step"), at("success"), at("spl")) else { return Vec::new() };
    lines
        .filter_map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            let num = |k: usize| cells.get(k)?.trim().parse::<f64>().ok();
            Some((num(step)?, num(success)?, num(spl)?))
        })
        .collect()
}
