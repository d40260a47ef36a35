//! Evaluations a report keeps for the next: beside each per-trial CSV `trials/<name>.csv` the
//! report writes `trials/<name>.json`, the evaluation's key (the SHA-256 of every file the
//! run deploys from, and the trials asked) with its summary. `hrlnav report
//! --reuse-evaluations` takes a seed's evaluation from there instead of running it again when
//! the key is the same, so that adding a training seed evaluates only that seed. The binary is
//! not in the key: a reused evaluation is the one an earlier build made (`evaluated_at` says
//! when), which is why reuse is asked for and never the default.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::eval::Summary;
use crate::fsutil::write_atomic;
use crate::sim::EpisodeInfo;

/// What an evaluation depends on besides the code.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalKey {
    /// `agent` and the world evaluated in (`rooms`, `mazes`, `lab`).
    pub agent: String,
    pub world: String,
    pub trials: Option<u32>,
    pub seed: Option<u64>,
    /// The safety filter's margin put in front of the run, m.
    pub shield_margin: Option<f32>,
    /// `simulator` or `p3`: who ends an episode at the target.
    pub stop: String,
    /// File name → SHA-256 (hex) of the run folder's `config.toml` and every `*.bpk` in it;
    /// empty for the agents that are not trained.
    pub files: BTreeMap<String, String>,
}

impl EvalKey {
    /// The key of evaluating the run in `run` (if any) as the other fields say.
    pub fn new(run: Option<&Path>, agent: &str, world: &str, trials: Option<u32>, seed: Option<u64>, shield_margin: Option<f32>, stop: &str) -> Result<Self> {
        let mut files = BTreeMap::new();
        if let Some(dir) = run {
            for entry in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
                let path = entry?.path();
                let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
                // checkpoint.bpk is the trainer's and never deployed.
                if name == "config.toml" || (name.ends_with(".bpk") && name != "checkpoint.bpk") {
                    let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
                    files.insert(name, format!("{:x}", Sha256::digest(&bytes)));
                }
            }
        }
        Ok(Self { agent: agent.into(), world: world.into(), trials, seed, shield_margin, stop: stop.into(), files })
    }
}

/// `trials/<name>.json`: an evaluation as the report last made it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Kept {
    pub key: EvalKey,
    /// UTC, RFC 3339.
    pub evaluated_at: String,
    pub summary: Summary,
}

/// The key file beside the per-trial CSV `csv`.
pub fn key_path(csv: &Path) -> std::path::PathBuf {
    csv.with_extension("json")
}

/// The evaluation kept beside `csv` under `key`, with its trials read back from `csv`;
/// `None` when there is none, its key differs, or the CSV does not hold its trials.
pub fn kept(csv: &Path, key: &EvalKey) -> Result<Option<(Kept, Vec<EpisodeInfo>)>> {
    let path = key_path(csv);
    if !path.is_file() || !csv.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let kept: Kept = serde_json::from_str(&text).with_context(|| format!("{}: not an evaluation the report kept", path.display()))?;
    if &kept.key != key {
        return Ok(None);
    }
    let episodes = read_trials_csv(&std::fs::read_to_string(csv).with_context(|| format!("reading {}", csv.display()))?)
        .with_context(|| format!("{}: not a per-trial CSV of `hrlnav eval --trials-csv`", csv.display()))?;
    Ok((episodes.len() == kept.summary.trials).then_some((kept, episodes)))
}

/// Records the evaluation `summary` under `key` beside `csv` (which the evaluation wrote).
pub fn keep(csv: &Path, key: EvalKey, summary: &Summary) -> Result<()> {
    let kept = Kept { key, evaluated_at: chrono_now(), summary: summary.clone() };
    write_atomic(&key_path(csv), serde_json::to_string_pretty(&kept)?.as_bytes())
}

fn chrono_now() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()
}

/// The trials of a per-trial CSV ([`crate::eval::trials_csv`]), in its row order. Paths come
/// back at the CSV's millimetres; `return_env` is not in it and reads 0.
pub fn read_trials_csv(text: &str) -> Result<Vec<EpisodeInfo>> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().context("no header")?.split(',').map(str::trim).collect();
    let col = |name: &str| header.iter().position(|h| *h == name).with_context(|| format!("no column {name}"));
    let [success, collision, timeout, steps, path, shortest] = ["success", "collision", "timeout", "steps", "path_length", "shortest_path"].map(col);
    let (success, collision, timeout, steps, path, shortest) = (success?, collision?, timeout?, steps?, path?, shortest?);
    let mut out = Vec::new();
    for (k, line) in lines.filter(|l| !l.trim().is_empty()).enumerate() {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let cell = |c: usize| cells.get(c).copied().unwrap_or_default();
        let num = |c: usize| -> Result<f32> { cell(c).parse().with_context(|| format!("row {k}: {} is no number", header[c])) };
        let shortest_path = match cell(shortest) {
            "" => None,
            _ => Some(num(shortest)?),
        };
        out.push(EpisodeInfo {
            success: cell(success) == "1",
            collision: cell(collision) == "1",
            timeout: cell(timeout) == "1",
            steps: num(steps)? as u32,
            return_env: 0.0,
            path_length: num(path)?,
            shortest_path,
        });
    }
    Ok(out)
}
