//! Table 1's columns and the paper's figures they stand beside.

use crate::eval::Agent;

/// Table 1 of the paper: `(agent, world, success, SPL)`.
pub const PAPER: [(&str, &str, f64, f64); 6] = [
    ("random", "rooms", 0.016, 0.015),
    ("flat", "rooms", 0.664, 0.573),
    ("hrl", "rooms", 0.969, 0.782),
    ("random", "mazes", 0.003, 0.003),
    ("flat", "mazes", 0.342, 0.306),
    ("hrl", "mazes", 0.581, 0.452),
];

/// §4.3: the hierarchy in a room shaped like the authors' lab, success and SPL over 1000
/// simulated trials (the real robot: 1.0 / 0.742 over 15).
pub const PAPER_LAB: (f64, f64) = (1.0, 0.738);

/// What the frontier explorer (src/agent/frontier.rs) has that the paper's agents lack.
pub const FRONTIER: &str = "not learned: a map of everything its lidar showed it this episode, the target recognised without error";

/// One column of the table (a row group of its Details): an agent, where its run folders lie
/// and which of the paper's rows it stands beside.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Column {
    /// Its key in `table.json` and `trials/<key>-<env>.csv`.
    pub key: &'static str,
    pub label: &'static str,
    pub agent: Agent,
    /// Its run folders `<results>/<runs>/<world>/`; `None` for the agents that are not trained.
    pub runs: Option<&'static str>,
    /// The paper's row it is compared with; `None` for the frontier explorer, a yardstick.
    pub paper: Option<&'static str>,
    /// The paper's own design: its runs may add nothing, and no safety filter is put in front
    /// of them at evaluation.
    pub paper_design: bool,
}

/// The table's columns, in order: the paper's three rows as the paper built them, then ours
/// with what we added, then the yardstick.
pub const COLUMNS: [Column; 6] = [
    Column { key: "random", label: "random walker", agent: Agent::Random, runs: None, paper: Some("random"), paper_design: true },
    Column { key: "flat-paper", label: "flat, paper's design", agent: Agent::Flat, runs: Some("flat-paper"), paper: Some("flat"), paper_design: true },
    Column { key: "hrl-paper", label: "hierarchical, paper's design", agent: Agent::Hrl, runs: Some("hrl-paper"), paper: Some("hrl"), paper_design: true },
    Column { key: "flat", label: "flat, beyond the paper", agent: Agent::Flat, runs: Some("flat"), paper: Some("flat"), paper_design: false },
    Column { key: "hrl", label: "hierarchical, beyond the paper", agent: Agent::Hrl, runs: Some("hrl"), paper: Some("hrl"), paper_design: false },
    Column { key: "frontier", label: "frontier explorer", agent: Agent::Frontier, runs: None, paper: None, paper_design: false },
];

/// The column of `key`.
pub fn column(key: &str) -> Option<&'static Column> {
    COLUMNS.iter().find(|c| c.key == key)
}

/// The paper's `(success, SPL)` of its row `agent` in `world`.
pub fn paper(agent: &str, world: &str) -> (f64, f64) {
    PAPER.iter().find(|p| p.0 == agent && p.1 == world).map(|p| (p.2, p.3)).expect("the paper has every cell")
}

/// The label of the column `key`, or the key itself for a column the table does not know.
pub fn label(key: &str) -> String {
    column(key).map_or(key.to_string(), |c| c.label.to_string())
}
