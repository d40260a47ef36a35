//! One cell of Table 1: a column in a world, evaluated once per training seed on the same
//! trials, and its mean over those seeds with 95 % intervals ([`crate::eval::bootstrap`]).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::seeds::Training;
use crate::eval::bootstrap::{BOOTSTRAP_SEED, Interval, RESAMPLES, stratified_bootstrap};
use crate::eval::{Summary, spl_term};
use crate::sim::EpisodeInfo;

/// One training seed of a cell, evaluated: for the agents that are not trained, the one
/// evaluation of the cell, without a run.
#[derive(Debug, Clone, Serialize)]
pub struct SeedRun {
    /// Its run folder; `None` for the random walker and the explorer.
    pub run: Option<PathBuf>,
    /// 0 for the cell's first run folder `<world>`, k for its sibling `<world>-seed<k>`.
    pub index: u32,
    /// What it trained under; `None` for the agents that are not trained.
    pub training: Option<Training>,
    /// Its figures on the table's trials: success, SPL, collision, timeout, trials, ….
    pub summary: Summary,
    /// For the hierarchy: the same trials where its `p3` ends the episodes (`eval --stop p3`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub p3_stop: Option<Summary>,
    /// The trials behind `summary`, in trial order, for the bootstrap (on disk they are the
    /// rows of `trials/<column>-<env>[-seed<k>].csv`).
    #[serde(skip)]
    pub episodes: Vec<EpisodeInfo>,
    /// The trials behind `p3_stop`.
    #[serde(skip)]
    pub p3_episodes: Vec<EpisodeInfo>,
}

/// A cell's figures as the mean over its seeds of each seed's figure; success and SPL with
/// 95 % intervals from the stratified bootstrap over seeds and trials. `table.json` holds it
/// as each cell's `mean`, and [`super::read_table`] reads it back.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SeedMean {
    pub seeds: usize,
    /// Trials per seed (the first seed's; every seed plays the same trials).
    pub trials: usize,
    pub success: Interval,
    pub spl: Interval,
    pub collision: f64,
    pub timeout: f64,
    /// Mean path driven per episode, m.
    pub mean_path_length: f64,
    /// Where every seed was also evaluated with `p3` stopping it: that evaluation's success
    /// and SPL.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub p3_stop: Option<[Interval; 2]>,
}

impl SeedMean {
    /// The mean over `seeds` (at least one, each with its episodes).
    pub fn of(seeds: &[SeedRun]) -> Self {
        let mean = |f: fn(&Summary) -> f64| seeds.iter().map(|s| f(&s.summary)).sum::<f64>() / seeds.len() as f64;
        let p3: Option<Vec<&[EpisodeInfo]>> = seeds.iter().map(|s| s.p3_stop.as_ref().map(|_| &s.p3_episodes[..])).collect();
        let [success, spl] = success_and_spl(&seeds.iter().map(|s| &s.episodes[..]).collect::<Vec<_>>());
        Self {
            seeds: seeds.len(),
            trials: seeds[0].summary.trials,
            success,
            spl,
            collision: mean(|s| s.collision),
            timeout: mean(|s| s.timeout),
            mean_path_length: mean(|s| s.mean_path_length),
            p3_stop: p3.map(|p3| success_and_spl(&p3)),
        }
    }
}

/// Success and SPL over seeds and trials, each with its interval; the two resample the same
/// trials (the same bootstrap seed and shapes).
pub fn success_and_spl(seeds: &[&[EpisodeInfo]]) -> [Interval; 2] {
    let success: Vec<Vec<f64>> = seeds.iter().map(|eps| eps.iter().map(|e| e.success as u8 as f64).collect()).collect();
    let spl: Vec<Vec<f64>> = seeds.iter().map(|eps| eps.iter().map(|e| spl_term(e.success, e.shortest_path, e.path_length)).collect()).collect();
    let interval = |per_trial: &[Vec<f64>]| stratified_bootstrap(&per_trial.iter().map(|t| &t[..]).collect::<Vec<_>>(), RESAMPLES, BOOTSTRAP_SEED);
    [interval(&success), interval(&spl)]
}

/// One evaluated cell: `seeds` is empty when no run folder of it exists.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// Its column's key ([`super::COLUMNS`]).
    pub agent: String,
    pub world: String,
    /// Its first seed's run folder `<results>/<runs>/<world trained in>`, where the report
    /// looked for its seeds; `None` for the agents that are not trained.
    pub run: Option<PathBuf>,
    /// What its runs add to the paper's design ([`super::beyond_paper`]); empty for none.
    pub beyond_paper: String,
    /// Its training seeds in the order of their index, each evaluated on the same trials.
    pub seeds: Vec<SeedRun>,
    /// The mean over `seeds`; `None` when there is none.
    pub mean: Option<SeedMean>,
}

impl Cell {
    /// The cell of `seeds`, its mean computed.
    pub fn new(agent: &str, world: &str, run: Option<PathBuf>, beyond_paper: &str, seeds: Vec<SeedRun>) -> Self {
        let mean = (!seeds.is_empty()).then(|| SeedMean::of(&seeds));
        Self { agent: agent.into(), world: world.into(), run, beyond_paper: beyond_paper.into(), seeds, mean }
    }

    /// The first seed's summary (the trials' count and seeds, the distance bands).
    pub fn first(&self) -> Option<&Summary> {
        self.seeds.first().map(|s| &s.summary)
    }
}
