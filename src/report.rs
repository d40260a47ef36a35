//! `hrlnav report`: the paper's Table 1 (random walker, flat agent, hierarchy × rooms,
//! mazes × success, SPL) with our evaluations beside the paper's numbers.

use std::path::{Path, PathBuf};

use anyhow::Result;

use serde::Serialize;

use crate::agent::features::flat_layout;
use crate::agent::hrl::P3Settings;
use crate::config::WorldKind;
use crate::eval::{Agent, EvalRequest, SimChoice, StopRule, Summary, evaluate};
use crate::fsutil::write_atomic;
use crate::run::{AgentKind, RunFolder, RunSections};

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

/// One evaluated cell: `summary` is `None` when its run folder does not exist.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// Its column's key ([`COLUMNS`]).
    pub agent: String,
    pub world: String,
    pub run: Option<PathBuf>,
    /// What the run adds to the paper's design ([`beyond_paper`]); empty for none.
    pub beyond_paper: String,
    pub summary: Option<Summary>,
    /// For the hierarchy: the same trials where its `p3` ends the episodes (`eval --stop p3`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub p3_stop: Option<Summary>,
}

/// What the run sections `run` add to the paper's design of their agent, in words, with
/// the safety filter it is `deployed` behind when it trained without one; empty for nothing.
pub fn beyond_paper(run: &RunSections, deployed: Option<f32>) -> String {
    let mut parts = Vec::new();
    match run.agent {
        AgentKind::Hrl => {
            let [_, l2, l3] = run.hrl.layouts(0, 0, 0);
            parts.extend(l2.describe("L2 sees"));
            parts.extend(l3.describe("L3 sees"));
            for (name, layer) in [("L1", &run.hrl.l1), ("L2", &run.hrl.l2), ("L3", &run.hrl.l3.learner)] {
                if let Some(g) = layer.gamma {
                    parts.push(format!("{name} discounts by {g}"));
                }
            }
        }
        AgentKind::Flat => parts.extend(flat_layout(0, run.flat.lidar_sectors, run.flat.lidar_range).describe("sees")),
    }
    if !run.train.collisions_end_episodes {
        parts.push("collisions did not end training episodes".into());
    }
    parts.extend(run.filter(deployed).describe());
    parts.join("; ")
}

/// What a detector trained after the fact (`hrlnav train-p3`, the run's `p3.bpk`) adds:
/// it decides only where `p3` ends the episodes. The far and the near latents are the
/// paper's; the near grid's cells read without an encoder and the target's returns are not.
pub fn p3_beyond_paper(p3: &P3Settings) -> Option<String> {
    let mut seen = Vec::new();
    if p3.near_cells > 0 {
        seen.push(format!("the near grid's central {0} × {0} cells", p3.near_cells));
    }
    match p3.target_sectors {
        0 => {}
        1 => seen.push("the target's nearest return".to_string()),
        k => seen.push(format!("the target's returns in {k} sectors")),
    }
    if seen.is_empty() {
        return None;
    }
    let latent = match (p3.far_latent, p3.near_latent) {
        (false, false) => " instead of the far latent",
        (true, false) => " beside the far latent",
        (false, true) => " beside the near latent",
        (true, true) => " beside the far and near latents",
    };
    Some(format!("p3 (retrained by train-p3) sees {}{latent}", seen.join(" and ")))
}

/// What `hrlnav report` evaluates and where it writes.
#[derive(Debug, Clone)]
pub struct ReportRequest {
    /// Folder holding the run folders `<runs>/<world>/` of [`COLUMNS`].
    pub results: PathBuf,
    /// Trials per cell; defaults to `eval.trials`.
    pub trials: Option<u32>,
    /// First evaluation seed; defaults to `eval.seed`.
    pub seed: Option<u64>,
    /// The Markdown table; the evaluations go beside it as JSON (`.json`), the per-trial rows
    /// into `trials/<column>-<env>.csv` beside that.
    pub out: PathBuf,
    /// Deploy every trained agent beyond the paper whose run has no safety filter behind one
    /// with this margin, m (the paper's design, the random walker and the explorer stay as
    /// they are).
    pub shield_margin: Option<f32>,
}

/// `hrlnav report`: evaluates every column in both world families on the same trials, in the
/// embedded defaults' worlds (a cell without its run folder stays empty), writes the table,
/// the evaluations and the per-trial rows, and returns the table. A paper's-design run that
/// adds anything to the paper's design is an error.
pub fn run(req: &ReportRequest) -> Result<String> {
    let mut cells = Vec::new();
    for world in [WorldKind::Rooms, WorldKind::Mazes] {
        for col in &COLUMNS {
            cells.push(evaluate_cell(req, col, world, world)?);
        }
    }
    // §4.3: the rooms hierarchies in the lab room.
    for col in COLUMNS.iter().filter(|c| c.agent == Agent::Hrl) {
        cells.push(evaluate_cell(req, col, WorldKind::Rooms, WorldKind::Lab)?);
    }
    let command = format!("cargo run --release -- report{}", req.shield_margin.map_or(String::new(), |m| format!(" --shield-margin {m}")));
    let table = table_md(&cells, &command);
    write_atomic(&req.out, table.as_bytes())?;
    write_atomic(&req.out.with_extension("json"), serde_json::to_string_pretty(&cells)?.as_bytes())?;
    Ok(table)
}

/// Column `col`'s cell for the runs trained in `trained` (their folder), evaluated in
/// `world`; the hierarchy also with `p3` stopping it. The evaluations go to the run folder:
/// `eval.json` (`eval-<world>.json` away from its own world) and `eval-p3-stop.json` beside.
fn evaluate_cell(req: &ReportRequest, col: &Column, trained: WorldKind, world: WorldKind) -> Result<Cell> {
    let run = col.runs.map(|r| req.results.join(r).join(trained.name()));
    let margin = req.shield_margin.filter(|_| col.runs.is_some() && !col.paper_design);
    let beyond_paper = match &run {
        Some(dir) if dir.join("config.toml").is_file() => {
            let folder = RunFolder::open(dir)?;
            let mut parts = vec![beyond_paper(&folder.cfg.run, margin)];
            if let Some((_, p3)) = folder.trained_p3()? {
                parts.extend(p3_beyond_paper(&p3));
            }
            parts.retain(|p| !p.is_empty());
            parts.join("; ")
        }
        _ if col.agent == Agent::Frontier => FRONTIER.into(),
        _ => String::new(),
    };
    if col.paper_design && !beyond_paper.is_empty() {
        anyhow::bail!("{}: the paper's design adds nothing, but this run has: {beyond_paper}", run.as_ref().expect("a run").display());
    }
    if run.as_ref().is_some_and(|dir| !dir.join("config.toml").is_file()) {
        eprintln!("report: no run folder {}; its cell stays empty", run.as_ref().expect("checked").display());
        return Ok(Cell { agent: col.key.into(), world: world.name().into(), run, beyond_paper, summary: None, p3_stop: None });
    }
    let suffix = if world == trained { String::new() } else { format!("-{}", world.name()) };
    let eval = |stop: StopRule, csv: String| {
        eprintln!("report: evaluating {} in {}{}", col.label, world.name(), if stop == StopRule::P3 { ", p3 stopping it" } else { "" });
        evaluate(&EvalRequest {
            agent: col.agent,
            sim: SimChoice { env: Some(world), task_defaults: true, ..Default::default() },
            run: run.clone(),
            trials: req.trials,
            seed: req.seed,
            envs: None,
            png: None,
            trials_csv: Some(req.out.with_file_name("trials").join(csv)),
            failures: None,
            shield_margin: margin,
            stop,
            quiet: false,
        })
    };
    let summary = eval(StopRule::Simulator, format!("{}-{}.csv", col.key, world.name()))?;
    let p3_stop = if col.agent == Agent::Hrl { Some(eval(StopRule::P3, format!("{}-{}-p3-stop.csv", col.key, world.name()))?) } else { None };
    if let Some(dir) = &run {
        write_eval(&dir.join(format!("eval{suffix}.json")), &summary)?;
        if let Some(s) = &p3_stop {
            write_eval(&dir.join(format!("eval{suffix}-p3-stop.json")), s)?;
        }
    }
    Ok(Cell { agent: col.key.into(), world: world.name().into(), run, beyond_paper, summary: Some(summary), p3_stop })
}

/// Records `summary` in `path` (a run folder's `eval.json`): the line `hrlnav eval --json`
/// prints.
pub fn write_eval(path: &Path, summary: &Summary) -> Result<()> {
    write_atomic(path, format!("{}\n", serde_json::to_string(summary)?).as_bytes())
}

fn paper(agent: &str, world: &str) -> (f64, f64) {
    PAPER.iter().find(|p| p.0 == agent && p.1 == world).map(|p| (p.2, p.3)).expect("the paper has every cell")
}

/// The Markdown table: per column and world, ours beside the paper's, success and SPL; bold
/// where ours reaches the paper's.
pub fn table_md(cells: &[Cell], command: &str) -> String {
    let label = |key: &str| column(key).map_or(key.to_string(), |c| c.label.to_string());
    let summary = |key: &str, world: &str| cells.iter().find(|c| c.agent == key && c.world == world).and_then(|c| c.summary.as_ref());
    let trials = cells.iter().filter_map(|c| c.summary.as_ref()).map(|s| (s.trials, s.seed)).next();
    let compared: Vec<&Column> = COLUMNS.iter().filter(|c| c.paper.is_some()).collect();
    let mut s = String::from("# Table 1: ours beside the paper's\n\n");
    if let Some((n, seed)) = trials {
        s += &format!(
            "Every cell: {n} trials, evaluation seeds {seed}…{} (disjoint from training), on the embedded defaults' worlds (calibrated to the \
                paper's random walker), deterministic policies, no curriculum. The paper's design is evaluated as the paper built it: its \
                observations only, no safety filter. The columns beyond the paper add what the Details' column \"beyond the paper\" names. Bold: \
                ours reaches the paper's; the random walker, which calibrates the worlds, is not marked. Regenerate with `{command}`.\n\n",
            seed + n as u64 - 1
        );
    }
    s += "| env | metric |";
    for c in &compared {
        s += &format!(" {} (ours / paper) |", c.label);
    }
    s += &format!("\n| --- | --- |{}\n", " --- |".repeat(compared.len()));
    for world in ["rooms", "mazes"] {
        for (metric, pick) in [("success", 0usize), ("SPL", 1)] {
            s += &format!("| {world} | {metric} |");
            for c in &compared {
                let p = paper(c.paper.expect("compared"), world);
                let p = if pick == 0 { p.0 } else { p.1 };
                s += &match summary(c.key, world) {
                    Some(o) => {
                        let v = if pick == 0 { o.success } else { o.spl };
                        // The random walker calibrates the worlds (results/random gives its band):
                        // neither a target to reach nor a shortfall.
                        if c.agent == Agent::Random {
                            format!(" {v:.3} / {p:.3} |")
                        } else if v >= p {
                            format!(" **{v:.3}** / {p:.3} |")
                        } else {
                            format!(" {v:.3} / {p:.3} (short) |")
                        }
                    }
                    None => format!(" not trained / {p:.3} |"),
                };
            }
            s.push('\n');
        }
    }
    let additions: Vec<String> = cells
        .iter()
        .filter(|c| column(&c.agent).is_some_and(|col| col.runs.is_some() && !col.paper_design) && c.summary.is_some() && c.world != "lab")
        .map(|c| format!("{} {}: {}", c.world, label(&c.agent), if c.beyond_paper.is_empty() { "nothing" } else { &c.beyond_paper }))
        .collect();
    if !additions.is_empty() {
        s += &format!("\nWhat the columns beyond the paper add: {}.\n", additions.join("; "));
    }
    if cells.iter().any(|c| c.agent == "frontier" && c.summary.is_some()) {
        s += "\nBeyond the paper, a yardstick that is not learned: the frontier explorer (`hrlnav eval --agent frontier`) maps everything its lidar \
            has shown it this episode and recognises the target without error; its rows below show what exploring without the target's position costs \
            in these worlds.\n";
    }
    s += &lab_section(cells);
    s += &details_section(cells);
    s += &bands_section(cells);
    s
}

/// The lab room's rows (§4.3), where the report evaluated the rooms hierarchies there.
fn lab_section(cells: &[Cell]) -> String {
    let label = |key: &str| column(key).map_or(key.to_string(), |c| c.label.to_string());
    let mut s = String::new();
    let lab: Vec<&Cell> = cells.iter().filter(|c| c.world == "lab" && c.summary.is_some()).collect();
    if !lab.is_empty() {
        let (ps, pspl) = PAPER_LAB;
        s += &format!(
            "\n## The lab room (§4.3)\n\nThe rooms hierarchies in one room shaped like the paper's lab (`[world.lab]`, our reading of its Fig. 5), the \
                same trials' seeds; the paper: {ps:.3} / {pspl:.3} over 1000 simulated trials (1.0 / 0.742 on the real robot over 15).\n\n\
                | agent | run | success (ours / paper) | SPL (ours / paper) | collision | timeout | success / SPL, p3 stops |\n\
                | --- | --- | --- | --- | --- | --- | --- |\n"
        );
        let mark = |v: f64, p: f64| if v >= p { format!("**{v:.3}** / {p:.3}") } else { format!("{v:.3} / {p:.3} (short)") };
        for c in lab {
            let o = c.summary.as_ref().expect("filtered");
            let run = c.run.as_ref().map_or("—".into(), |r| format!("`{}`", r.display()));
            let stop = c.p3_stop.as_ref().map_or(String::new(), |p| format!("{:.3} / {:.3}", p.success, p.spl));
            s += &format!(
                "| {} | {run} | {} | {} | {:.3} | {:.3} | {stop} |\n",
                label(&c.agent),
                mark(o.success, ps),
                mark(o.spl, pspl),
                o.collision,
                o.timeout
            );
        }
    }
    s
}

/// Every cell's figures, run folder and additions.
fn details_section(cells: &[Cell]) -> String {
    let label = |key: &str| column(key).map_or(key.to_string(), |c| c.label.to_string());
    let mut s = String::new();
    s += "\n## Details\n\n`success, p3 would stop` counts the trials that `p3` would have ended in success had it ended them (silent until the target, \
        firing there); `success / SPL, p3 stops` are the same trials where it did (`eval --stop p3`: the episode ends when it fires, a firing away \
        from the target is a failure).\n\n| env | agent | run | beyond the paper | success | SPL | collision | timeout | mean path [m] | p3 precision | \
        p3 recall | success, p3 would stop | success / SPL, p3 stops |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
    let extra = |sum: &Summary, k: &str| sum.extra.get(k).map_or("".into(), |v| if v.is_finite() { format!("{v:.3}") } else { "n/a".into() });
    for c in cells {
        let run = c.run.as_ref().map_or("—".into(), |r| format!("`{}`", r.display()));
        match &c.summary {
            Some(o) => {
                let stop = c.p3_stop.as_ref().map_or(String::new(), |p| format!("{:.3} / {:.3}", p.success, p.spl));
                s += &format!(
                    "| {} | {} | {run} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {} | {} | {} | {stop} |\n",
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
            None => s += &format!("| {} | {} | {run} | | not trained | | | | | | | | |\n", c.world, label(&c.agent)),
        }
    }
    s
}

/// Success per band of geodesic start–target distance.
fn bands_section(cells: &[Cell]) -> String {
    let label = |key: &str| column(key).map_or(key.to_string(), |c| c.label.to_string());
    let mut s = String::new();
    let bands = cells.iter().filter_map(|c| c.summary.as_ref()).map(|o| &o.by_distance).next();
    if let Some(bands) = bands {
        s += "\n## Success by geodesic start–target distance\n\
            \nSuccess rate (trials) per band; one row per trial is in `trials/<column>-<env>.csv` beside this file.\n\n| env | agent |";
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
