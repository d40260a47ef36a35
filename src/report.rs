//! `hrlnav report`: the paper's Table 1 (random walker, flat agent, hierarchy × rooms,
//! mazes × success, SPL) with our evaluations beside the paper's numbers, each learned cell
//! the mean over its training seeds with a 95 % interval.

mod cell;
mod columns;
mod read;
pub mod reuse;
pub mod seeds;
mod table;

use std::path::{Path, PathBuf};

use anyhow::Result;

pub use cell::{Cell, SeedMean, SeedRun, success_and_spl};
pub use columns::{COLUMNS, Column, FRONTIER, PAPER, PAPER_LAB, column};
pub use read::{CellFigures, FIGURES, read_table};
pub use table::{SHORT, table_md};

use crate::agent::features::flat_layout;
use crate::agent::hrl::P3Settings;
use crate::config::WorldKind;
use crate::eval::{Agent, EvalRequest, SimChoice, StopRule, Summary, evaluate_episodes};
use crate::fsutil::write_atomic;
use crate::run::{AgentKind, RunFolder, RunSections};
use crate::sim::EpisodeInfo;
use seeds::{SeedFolder, Training, check_same_recipe, seed_folders};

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
    /// Folder holding the run folders `<runs>/<world>/` of [`COLUMNS`] and their further
    /// training seeds `<runs>/<world>-seed<k>/`.
    pub results: PathBuf,
    /// Trials per cell; defaults to `eval.trials`.
    pub trials: Option<u32>,
    /// First evaluation seed; defaults to `eval.seed`.
    pub seed: Option<u64>,
    /// The Markdown table; the evaluations go beside it as JSON (`.json`), the per-trial rows
    /// into `trials/<column>-<env>.csv` beside that (`<column>-<env>-seed<k>.csv` for the
    /// seed `<world>-seed<k>`).
    pub out: PathBuf,
    /// Deploy every trained agent beyond the paper whose run has no safety filter behind one
    /// with this margin, m (the paper's design, the random walker and the explorer stay as
    /// they are).
    pub shield_margin: Option<f32>,
    /// Take a seed's evaluation from the last report where the files its run deploys from and
    /// the trials asked are the same ([`reuse`]), instead of running it again.
    pub reuse_evaluations: bool,
}

/// `hrlnav report`: evaluates every column in both world families on the same trials, in the
/// embedded defaults' worlds, each learned cell once per training seed (a cell without a run
/// folder stays empty), writes the table, the evaluations and the per-trial rows, and returns
/// the table. A paper's-design run that adds anything to the paper's design is an error, and
/// so is a further seed that is not its cell's recipe with a seed of its own; both are found
/// before the first evaluation.
pub fn run(req: &ReportRequest) -> Result<String> {
    let mut plans = Vec::new();
    for world in [WorldKind::Rooms, WorldKind::Mazes] {
        for col in &COLUMNS {
            plans.push(plan_cell(req, col, world, world)?);
        }
    }
    // §4.3: the rooms hierarchies in the lab room.
    for col in COLUMNS.iter().filter(|c| c.agent == Agent::Hrl) {
        plans.push(plan_cell(req, col, WorldKind::Rooms, WorldKind::Lab)?);
    }
    let cells = plans.iter().map(|p| evaluate_cell(req, p)).collect::<Result<Vec<Cell>>>()?;
    let command = format!("cargo run --release -- report{}", req.shield_margin.map_or(String::new(), |m| format!(" --shield-margin {m}")));
    let table = table_md(&cells, &command);
    write_atomic(&req.out, table.as_bytes())?;
    write_atomic(&req.out.with_extension("json"), serde_json::to_string_pretty(&cells)?.as_bytes())?;
    Ok(table)
}

/// A cell found and checked, not yet evaluated.
struct CellPlan {
    col: &'static Column,
    /// The world family its runs trained in (their folders' name).
    trained: WorldKind,
    /// Where it is evaluated.
    world: WorldKind,
    /// Its first seed's run folder; `None` for the agents that are not trained.
    run: Option<PathBuf>,
    beyond_paper: String,
    /// The safety filter margin its runs are deployed behind where they trained without one.
    margin: Option<f32>,
    /// Its training seeds, each with what it trained under.
    seeds: Vec<(SeedFolder, Training)>,
}

/// What the run in `folder` adds to the paper's design, deployed behind `margin`.
fn describe(folder: &RunFolder, margin: Option<f32>) -> Result<String> {
    let mut parts = vec![beyond_paper(&folder.cfg.run, margin)];
    if let Some((_, p3)) = folder.trained_p3()? {
        parts.extend(p3_beyond_paper(&p3));
    }
    parts.retain(|p| !p.is_empty());
    Ok(parts.join("; "))
}

/// Column `col`'s cell for the runs trained in `trained`, to be evaluated in `world`: its
/// seeds found, each checked to be the paper's design where the column is, and every further
/// seed checked to be the first's recipe with a seed of its own.
fn plan_cell(req: &ReportRequest, col: &'static Column, trained: WorldKind, world: WorldKind) -> Result<CellPlan> {
    let run = col.runs.map(|r| req.results.join(r).join(trained.name()));
    let margin = req.shield_margin.filter(|_| col.runs.is_some() && !col.paper_design);
    let mut plan = CellPlan { col, trained, world, run: run.clone(), beyond_paper: String::new(), margin, seeds: Vec::new() };
    if col.agent == Agent::Frontier {
        plan.beyond_paper = FRONTIER.into();
    }
    let Some(first) = &run else { return Ok(plan) };
    let mut opened: Vec<RunFolder> = Vec::new();
    for seed in seed_folders(first)? {
        let folder = RunFolder::open(&seed.dir)?;
        let adds = describe(&folder, margin)?;
        if col.paper_design && !adds.is_empty() {
            anyhow::bail!("{}: the paper's design adds nothing, but this run has: {adds}", seed.dir.display());
        }
        if let Some(earlier) = opened.iter().find(|o| o.cfg.run.train.seed == folder.cfg.run.train.seed) {
            anyhow::bail!(
                "{} trained with train.seed = {}, as {} did: a further training seed of a cell needs a seed of its own (hrlnav train --seed)",
                seed.dir.display(),
                folder.cfg.run.train.seed,
                earlier.dir.display()
            );
        }
        match opened.first() {
            Some(f) => {
                check_same_recipe(f, &folder)?;
                // The same config, but a detector trained after the fact may differ.
                anyhow::ensure!(
                    adds == plan.beyond_paper,
                    "{} adds \"{adds}\" to the paper's design, {} \"{}\": the seeds of a cell must be one design",
                    seed.dir.display(),
                    f.dir.display(),
                    plan.beyond_paper
                );
            }
            None => plan.beyond_paper = adds,
        }
        plan.seeds.push((seed, Training::of(&folder)?));
        opened.push(folder);
    }
    if plan.seeds.is_empty() {
        eprintln!("report: no run folder {}; its cell stays empty", first.display());
    }
    Ok(plan)
}

/// The cell `plan` names, evaluated: each training seed on the same trials (an agent that is
/// not trained once).
fn evaluate_cell(req: &ReportRequest, plan: &CellPlan) -> Result<Cell> {
    let seeds = if plan.col.runs.is_none() {
        vec![evaluate_seed(req, plan, None)?]
    } else {
        plan.seeds.iter().map(|s| evaluate_seed(req, plan, Some(s))).collect::<Result<Vec<_>>>()?
    };
    Ok(Cell::new(plan.col.key, plan.world.name(), plan.run.clone(), &plan.beyond_paper, seeds))
}

/// One seed of the cell `plan` (`None`: the agent is not trained), evaluated on the table's
/// trials; the hierarchy also with `p3` stopping it. The evaluations go to its run folder:
/// `eval.json` (`eval-<world>.json` away from its own world) and `eval-p3-stop.json` beside;
/// the per-trial rows to `trials/<column>-<env>[-seed<k>][-p3-stop].csv`.
fn evaluate_seed(req: &ReportRequest, plan: &CellPlan, seed: Option<&(SeedFolder, Training)>) -> Result<SeedRun> {
    let (col, world) = (plan.col, plan.world);
    let run = seed.map(|(s, _)| s.dir.clone());
    let index = seed.map_or(0, |(s, _)| s.index);
    let tag = if index == 0 { String::new() } else { format!("-seed{index}") };
    let eval = |stop: StopRule, csv: String| -> Result<(Summary, Vec<EpisodeInfo>)> {
        let p3 = if stop == StopRule::P3 { ", p3 stopping it" } else { "" };
        let csv = req.out.with_file_name("trials").join(csv);
        let stop_name = if stop == StopRule::P3 { "p3" } else { "simulator" };
        let key = reuse::EvalKey::new(run.as_deref(), col.agent.name(), world.name(), req.trials, req.seed, plan.margin, stop_name)?;
        if req.reuse_evaluations
            && let Some((kept, episodes)) = reuse::kept(&csv, &key)?
        {
            eprintln!("report: {}{tag} in {}{p3}: the evaluation of {} again", col.label, world.name(), kept.evaluated_at);
            return Ok((kept.summary, episodes));
        }
        eprintln!("report: evaluating {}{tag} in {}{p3}", col.label, world.name());
        let (summary, episodes) = evaluate_episodes(&EvalRequest {
            agent: col.agent,
            sim: SimChoice { env: Some(world), task_defaults: true, ..Default::default() },
            run: run.clone(),
            trials: req.trials,
            seed: req.seed,
            envs: None,
            png: None,
            trials_csv: Some(csv.clone()),
            failures: None,
            shield_margin: plan.margin,
            stop,
            quiet: false,
        })?;
        reuse::keep(&csv, key, &summary)?;
        Ok((summary, episodes))
    };
    let (summary, episodes) = eval(StopRule::Simulator, format!("{}-{}{tag}.csv", col.key, world.name()))?;
    let (p3_stop, p3_episodes) = if col.agent == Agent::Hrl {
        let (s, e) = eval(StopRule::P3, format!("{}-{}{tag}-p3-stop.csv", col.key, world.name()))?;
        (Some(s), e)
    } else {
        (None, Vec::new())
    };
    if let Some(dir) = &run {
        let suffix = if world == plan.trained { String::new() } else { format!("-{}", world.name()) };
        write_eval(&dir.join(format!("eval{suffix}.json")), &summary)?;
        if let Some(s) = &p3_stop {
            write_eval(&dir.join(format!("eval{suffix}-p3-stop.json")), s)?;
        }
    }
    Ok(SeedRun { run, index, training: seed.map(|(_, t)| t.clone()), summary, p3_stop, episodes, p3_episodes })
}

/// Records `summary` in `path` (a run folder's `eval.json`): the line `hrlnav eval --json`
/// prints.
pub fn write_eval(path: &Path, summary: &Summary) -> Result<()> {
    write_atomic(path, format!("{}\n", serde_json::to_string(summary)?).as_bytes())
}
