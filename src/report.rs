//! `hrlnav report`: the paper's Table 1 (random walker, flat agent, hierarchy × rooms,
//! mazes × success, SPL) with our evaluations beside the paper's numbers.

use std::path::{Path, PathBuf};

use anyhow::Result;

use serde::Serialize;

use crate::eval::Summary;
use crate::train::{AgentKind, RunSections};

/// Table 1 of the paper: `(agent, world, success, SPL)`.
pub const PAPER: [(&str, &str, f64, f64); 6] = [
    ("random", "rooms", 0.016, 0.015),
    ("flat", "rooms", 0.664, 0.573),
    ("hrl", "rooms", 0.969, 0.782),
    ("random", "mazes", 0.003, 0.003),
    ("flat", "mazes", 0.342, 0.306),
    ("hrl", "mazes", 0.581, 0.452),
];

/// What the frontier explorer (src/agent/frontier.rs) has that the paper's agents lack.
pub const FRONTIER: &str = "not learned: a map of everything its lidar showed it this episode, the target recognised without error";

/// One evaluated cell: `summary` is `None` when its run folder does not exist.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    pub agent: String,
    pub world: String,
    pub run: Option<PathBuf>,
    /// What the run adds to the paper's design ([`beyond_paper`]); empty for none.
    pub beyond_paper: String,
    pub summary: Option<Summary>,
}

/// What the run sections `run` add to the paper's design of their agent, in words, with
/// the safety filter it is `deployed` behind when it trained without one; empty for nothing.
pub fn beyond_paper(run: &RunSections, deployed: Option<f32>) -> String {
    let mut parts = Vec::new();
    match run.agent {
        AgentKind::Hrl => {
            if run.hrl.l2_lidar_sectors > 0 {
                parts.push(format!(
                    "L2 sees {} lidar sectors{}",
                    run.hrl.l2_lidar_sectors,
                    if run.hrl.l2_target_sectors { " and the target's returns per sector" } else { "" }
                ));
            }
            if run.hrl.l3_lidar_sectors > 0 {
                parts.push(format!("L3 sees {} lidar sectors", run.hrl.l3_lidar_sectors));
            }
            if run.hrl.l3_target_sectors > 0 {
                parts.push(format!("L3 sees the target's returns in {} sectors", run.hrl.l3_target_sectors));
            }
            if run.hrl.l3_trail > 0 {
                parts.push(format!("L3 sees where it issued its last {} goals", run.hrl.l3_trail));
            }
            if run.hrl.l3_visits > 0 {
                parts.push(format!("L3 sees a {v} × {v} map of where it issued goals ({} m cells)", run.hrl.l3_visit_cell, v = run.hrl.l3_visits));
            }
            if run.hrl.l3_frontier {
                parts.push("L3 sees the first goal range of its path to the nearest frontier of its own lidar map, or to the target once seen".into());
            }
            for (name, layer) in [("L1", &run.hrl.l1), ("L2", &run.hrl.l2), ("L3", &run.hrl.l3)] {
                if let Some(g) = layer.gamma {
                    parts.push(format!("{name} discounts by {g}"));
                }
            }
        }
        AgentKind::Flat if run.flat.lidar_sectors > 0 => parts.push(format!("sees {} lidar sectors", run.flat.lidar_sectors)),
        _ => {}
    }
    if !run.train.collisions_end_episodes {
        parts.push("collisions did not end training episodes".into());
    }
    match (run.shield_margin(), deployed) {
        (Some(m), _) => parts.push(format!("safety filter ({:.0} cm)", m * 100.0)),
        (None, Some(m)) => parts.push(format!("safety filter at evaluation only ({:.0} cm)", m * 100.0)),
        (None, None) => {}
    }
    parts.join("; ")
}

/// Records `summary` as the run folder's `eval.json`: the line `hrlnav eval --json` prints.
pub fn write_eval(run: &Path, summary: &Summary) -> Result<()> {
    crate::fsutil::write_atomic(&run.join("eval.json"), format!("{}\n", serde_json::to_string(summary)?).as_bytes())
}

fn paper(agent: &str, world: &str) -> (f64, f64) {
    PAPER.iter().find(|p| p.0 == agent && p.1 == world).map(|p| (p.2, p.3)).expect("the paper has every cell")
}

/// The Markdown table: per agent and world, ours beside the paper's, success and SPL.
pub fn table_md(cells: &[Cell], command: &str) -> String {
    let label = |a: &str| match a {
        "random" => "random walker",
        "flat" => "flat",
        "frontier" => "frontier explorer",
        _ => "hierarchical",
    };
    let trials = cells.iter().filter_map(|c| c.summary.as_ref()).map(|s| (s.trials, s.seed)).next();
    let mut s = String::from("# Table 1: ours beside the paper's\n\n");
    if let Some((n, seed)) = trials {
        s += &format!(
            "Every cell: {n} trials, evaluation seeds {seed}…{} (disjoint from training), deterministic policies, no curriculum. Where a run goes beyond the paper's design, the Details' column \"beyond the paper\" says how. Regenerate with `{command}`.\n\n",
            seed + n as u64 - 1
        );
    }
    s += "| env | metric | random walker (ours / paper) | flat (ours / paper) | hierarchical (ours / paper) |\n| --- | --- | --- | --- | --- |\n";
    for world in ["rooms", "mazes"] {
        for (metric, pick) in [("success", 0usize), ("SPL", 1)] {
            s += &format!("| {world} | {metric} |");
            for agent in ["random", "flat", "hrl"] {
                let p = paper(agent, world);
                let p = if pick == 0 { p.0 } else { p.1 };
                let ours = cells.iter().find(|c| c.agent == agent && c.world == world).and_then(|c| c.summary.as_ref());
                s += &match ours {
                    Some(o) => {
                        let v = if pick == 0 { o.success } else { o.spl };
                        format!(" **{v:.3}** / {p:.3}{} |", if v >= p { "" } else { " (short)" })
                    }
                    None => format!(" not trained / {p:.3} |"),
                };
            }
            s.push('\n');
        }
    }
    if cells.iter().any(|c| c.agent == "frontier" && c.summary.is_some()) {
        s += "\nBeyond the paper, a yardstick that is not learned: the frontier explorer (`hrlnav eval --agent frontier`) maps everything its lidar has shown it this episode and recognises the target without error; its rows below show what exploring without the target's position costs in these worlds.\n";
    }
    s += "\n## Details\n\n| env | agent | run | beyond the paper | success | SPL | collision | timeout | mean path [m] | p3 precision | p3 recall | success, p3 stop |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
    let extra = |sum: &Summary, k: &str| sum.extra.get(k).map_or("".into(), |v| if v.is_finite() { format!("{v:.3}") } else { "n/a".into() });
    for c in cells {
        let run = c.run.as_ref().map_or("—".into(), |r| format!("`{}`", r.display()));
        match &c.summary {
            Some(o) => {
                s += &format!(
                    "| {} | {} | {run} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {} | {} | {} |\n",
                    c.world,
                    label(&c.agent),
                    c.beyond_paper,
                    o.success,
                    o.spl,
                    o.collision,
                    o.timeout,
                    o.mean_path_length,
                    extra(o, "p3_precision"),
                    extra(o, "p3_recall"),
                    extra(o, "success_p3_stop")
                )
            }
            None => s += &format!("| {} | {} | {run} | | not trained | | | | | | | |\n", c.world, label(&c.agent)),
        }
    }
    let bands = cells.iter().filter_map(|c| c.summary.as_ref()).map(|o| &o.by_distance).next();
    if let Some(bands) = bands {
        s += "\n## Success by geodesic start–target distance\n\nSuccess rate (trials) per band; one row per trial is in `trials/<agent>-<env>.csv` beside this file.\n\n| env | agent |";
        for b in bands {
            s += &format!(" {} |", b.label());
        }
        s += &format!("\n| --- | --- |{}\n", " --- |".repeat(bands.len()));
        for c in cells {
            let Some(o) = &c.summary else { continue };
            s += &format!("| {} | {} |", c.world, label(&c.agent));
            for b in &o.by_distance {
                s += &if b.trials == 0 { " — |".to_string() } else { format!(" {:.3} ({}) |", b.success, b.trials) };
            }
            s.push('\n');
        }
    }
    s
}
