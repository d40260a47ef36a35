//! `table.json` read back: each cell's figures as `table.md` shows them, so that a copy of a
//! cell elsewhere (README.md, docs/) can be checked against it (`tests/numbers.rs`). Both
//! layouts the report has written are read: a cell with its seeds and their mean
//! ([`SeedMean`], what [`super::run`] writes now), and the earlier one evaluation per cell
//! (`summary`, `p3_stop`).

use anyhow::{Context, Result};
use serde::Deserialize;
use serde::de::IgnoredAny;

use super::cell::SeedMean;

/// One cell of the table as `table.md` shows it: the mean over its seeds (one seed, or the
/// earlier layout: its one evaluation).
#[derive(Debug, Clone, PartialEq)]
pub struct CellFigures {
    /// Its column's key ([`super::COLUMNS`]).
    pub agent: String,
    /// `rooms`, `mazes` or `lab`.
    pub world: String,
    pub seeds: usize,
    pub success: f64,
    pub spl: f64,
    pub collision: f64,
    pub timeout: f64,
    /// Success and SPL where `p3` stopped the episodes (the hierarchies).
    pub p3_stop: Option<[f64; 2]>,
}

/// The names [`CellFigures::figure`] knows, in the order a quote lists them by default
/// (success, or success / SPL).
pub const FIGURES: [&str; 6] = ["success", "spl", "collision", "timeout", "p3_stop_success", "p3_stop_spl"];

impl CellFigures {
    /// The figure `name` (one of [`FIGURES`]); `None` for an unknown name or a `p3` figure of a
    /// cell without one.
    pub fn figure(&self, name: &str) -> Option<f64> {
        match name {
            "success" => Some(self.success),
            "spl" => Some(self.spl),
            "collision" => Some(self.collision),
            "timeout" => Some(self.timeout),
            "p3_stop_success" => self.p3_stop.map(|p| p[0]),
            "p3_stop_spl" => self.p3_stop.map(|p| p[1]),
            _ => None,
        }
    }
}

#[derive(Deserialize)]
struct Figures {
    success: f64,
    spl: f64,
    collision: f64,
    timeout: f64,
}

/// One entry of `table.json`, in either layout.
#[derive(Deserialize)]
#[serde(untagged)]
enum Written {
    Seeds {
        agent: String,
        world: String,
        #[serde(rename = "seeds")]
        _seeds: Vec<IgnoredAny>,
        mean: Option<SeedMean>,
    },
    One {
        agent: String,
        world: String,
        summary: Figures,
        p3_stop: Option<Figures>,
    },
}

/// The cells of `table.json`'s text `json` that hold figures (a cell not trained has none), in
/// the file's order.
pub fn read_table(json: &str) -> Result<Vec<CellFigures>> {
    let entries: Vec<serde_json::Value> = serde_json::from_str(json).context("table.json is not a JSON array")?;
    let mut cells = Vec::new();
    for (k, entry) in entries.into_iter().enumerate() {
        let written: Written = serde_json::from_value(entry).with_context(|| format!("table.json, cell {k}: neither layout the report writes"))?;
        cells.extend(match written {
            Written::Seeds { agent, world, mean, .. } => mean.map(|m| CellFigures {
                agent,
                world,
                seeds: m.seeds,
                success: m.success.mean,
                spl: m.spl.mean,
                collision: m.collision,
                timeout: m.timeout,
                p3_stop: m.p3_stop.map(|[s, p]| [s.mean, p.mean]),
            }),
            Written::One { agent, world, summary: s, p3_stop } => Some(CellFigures {
                agent,
                world,
                seeds: 1,
                success: s.success,
                spl: s.spl,
                collision: s.collision,
                timeout: s.timeout,
                p3_stop: p3_stop.map(|p| [p.success, p.spl]),
            }),
        });
    }
    Ok(cells)
}
