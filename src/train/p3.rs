//! `hrlnav train-p3`: the target detector `p3` of a trained hierarchy, trained again after
//! the fact on what the frozen, deployed hierarchy sees.
//!
//! 1. The run's hierarchy drives `episodes` episodes from `seed` (training seeds, away from
//!    validation's and the table's), as `hrlnav eval` deploys it: the simulator ends an
//!    episode at the target, or, with `drive_through`, the robot drives on as under
//!    `eval --stop p3` until it leaves the reach distance again. Every observation it sees is
//!    a sample of `p3`'s inputs ([`P3::inputs`]), labelled with the ground truth: the robot
//!    within the reach distance, or not. Where the simulator stops the robot, the only
//!    observation within reach is a success's last, taken where it crossed the reach
//!    distance; driving through gives every one on the way in.
//! 2. A fresh `p3` with the requested inputs learns from class-balanced batches (reaching is
//!    one observation in a hundred).
//! 3. The same on `validation_episodes` from `validation_seed`: the threshold is the one
//!    with the best F1 there, or ([`ThresholdRule::Stop`]) the one whose first firing falls
//!    within reach in the most episodes. Its precision, recall and that stop success are
//!    reported, with its false positives by the robot's distance to the target
//!    ([`DistanceBand`]): where it errs.
//! 4. The detector goes to the run folder's `p3.bpk` ([`crate::run::P3_FILE`]), which
//!    replaces the `p3` of `policy.bpk` wherever the run is loaded; deleting it restores the
//!    one the hierarchy trained with.

use std::collections::HashMap;
use std::path::PathBuf;

use anyhow::{Context, Result};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::Serialize;

use crate::agent::hrl::{DetectorCounts, P3, P3Settings};
use crate::eval::{Agent, Deployment, SimChoice};
use crate::run::{RunFolder, save_p3};
use crate::sim::{Action, Arrival};
use crate::vae::{GridEncoder, GridKind};

/// What `hrlnav train-p3` trains, on what, and how: its command line.
#[derive(Debug, Clone, clap::Args)]
pub struct TrainP3Request {
    /// The hierarchy's run folder.
    #[arg(long)]
    pub run: PathBuf,
    /// Beyond the paper: the target's nearest return in this many sectors of the scan joins
    /// the far latent (0: the far latent alone, the paper's inputs).
    #[arg(long, default_value_t = 1)]
    pub target_sectors: usize,
    /// Range those returns are cut to, m.
    #[arg(long, default_value_t = 1.0)]
    pub target_range: f32,
    /// Leave out the far latent (the paper's input): the other inputs alone.
    #[arg(long)]
    pub no_far_latent: bool,
    /// The near latent (L2's external observation, the paper's input) joins its inputs:
    /// the near grid's cells are 0.125 m, the far grid's 0.31 m.
    #[arg(long)]
    pub near_latent: bool,
    /// The near grid's central SIDE × SIDE cells (both channels, as they are) join its
    /// inputs: the paper's observation, though the paper's `p3` reads a latent (0: none).
    #[arg(long, default_value_t = 0)]
    pub near_cells: usize,
    /// Width of its hidden layer; defaults to the run's `hrl.p3.hidden`.
    #[arg(long)]
    pub hidden: Option<usize>,
    /// Collect as `eval --stop p3` deploys the hierarchy: the simulator does not stop the
    /// robot at the target, and an episode ends once it leaves the reach distance again.
    #[arg(long)]
    pub drive_through: bool,
    /// What its threshold is chosen for on the validation episodes: the best F1 of its
    /// decisions on every observation, or the most episodes whose first firing is within
    /// reach (the success where it stops them, `eval --stop p3`).
    #[arg(long, value_enum, default_value_t = ThresholdRule::F1)]
    pub threshold_for: ThresholdRule,
    #[arg(long, default_value_t = 1000)]
    pub episodes: usize,
    /// First training seed: away from validation's (2000000) and the table's (1000000).
    #[arg(long, default_value_t = 3_000_000)]
    pub seed: u64,
    #[arg(long, default_value_t = 300)]
    pub validation_episodes: usize,
    #[arg(long, default_value_t = 2_000_000)]
    pub validation_seed: u64,
    /// Adam steps of `hrl.p3.batch_size` samples, half of them positive.
    #[arg(long, default_value_t = 20_000)]
    pub updates: usize,
    #[arg(long, default_value_t = 64)]
    pub envs: usize,
    /// Measure only; do not write `p3.bpk`.
    #[arg(long)]
    pub dry_run: bool,
}

/// What `train-p3` chooses the threshold for, on the validation episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ThresholdRule {
    /// The best F1 of its decisions on every observation (precision and recall as `eval`
    /// counts them).
    #[default]
    F1,
    /// The most episodes whose first firing is within reach: the success where it ends them
    /// (`eval --stop p3`).
    Stop,
}

/// What it measured.
#[derive(Debug, Clone, Serialize)]
pub struct P3Report {
    pub run: PathBuf,
    pub settings: P3Settings,
    /// Samples learnt from: reached, not reached.
    pub positives: usize,
    pub negatives: usize,
    pub final_loss: f32,
    /// On the validation episodes, at the chosen threshold.
    pub validation_positives: usize,
    pub validation_negatives: usize,
    pub precision: f64,
    pub recall: f64,
    /// Precision and recall at the threshold 0.5, for comparison.
    pub precision_at_half: f64,
    pub recall_at_half: f64,
    /// The validation negatives and the false positives among them at the chosen threshold,
    /// by the robot's distance to the target.
    pub validation_by_distance: Vec<DistanceBand>,
    /// Complete validation episodes; the share whose robot came within reach (the success
    /// where the simulator ends episodes there); the share whose first firing was within
    /// reach (the success where `p3` ends them, as `eval --stop p3` would count it).
    pub validation_episodes: usize,
    pub validation_reached: f64,
    pub validation_stop_success: f64,
    /// Precision, recall and stop success on the validation episodes at a few thresholds:
    /// what the choice trades.
    pub validation_curve: Vec<ThresholdPoint>,
    pub written: Option<PathBuf>,
}

/// `p3`'s figures on the validation episodes at one threshold.
#[derive(Debug, Clone, Serialize)]
pub struct ThresholdPoint {
    pub threshold: f32,
    pub precision: f64,
    pub recall: f64,
    pub stop_success: f64,
}

/// Upper ends of the bands of robot-centre-to-pole-centre distance, m, that the false
/// positives are counted in; the first holds the negatives just beyond the reach distance
/// (0.5 m by default), which a detector must tell from the positives just inside it.
const BAND_ENDS: [f32; 7] = [0.55, 0.6, 0.8, 1.0, 2.0, 5.0, f32::INFINITY];

/// A band of the robot's distance to the target: the validation observations there that are
/// not "reached", and those `p3` fired on.
#[derive(Debug, Clone, Serialize)]
pub struct DistanceBand {
    /// Its range, m: `"0.6-1"`.
    pub band: String,
    pub negatives: usize,
    pub false_positives: usize,
}

/// Labelled input rows of `p3`, and the robot's distance to the target at each.
#[derive(Default)]
struct Samples {
    x: [Vec<f32>; 2],
    distance: [Vec<f32>; 2],
    /// Each row's episode, its place in the order of collection, and whether a firing there
    /// would have ended the episode (not a final observation where the robot drives through:
    /// no action follows it).
    episode: [Vec<u32>; 2],
    seq: [Vec<u32>; 2],
    stops: [Vec<bool>; 2],
    /// The episodes that ended (the others were cut off when collection stopped).
    complete: Vec<u32>,
}

impl Samples {
    /// One row of class `reached` (true: index 0) of episode `episode`, where a firing would
    /// (`stops`) or would not have ended it.
    fn push(&mut self, row: &[f32], distance: f32, episode: u32, stops: bool, reached: bool) {
        let class = if reached { 0 } else { 1 };
        let seq = (self.seq[0].len() + self.seq[1].len()) as u32;
        self.x[class].extend_from_slice(row);
        self.distance[class].push(distance);
        self.episode[class].push(episode);
        self.seq[class].push(seq);
        self.stops[class].push(stops);
    }

    fn len(&self, class: usize, dim: usize) -> usize {
        self.x[class].len() / dim
    }
}

/// The deployed hierarchy's observations over `episodes` episodes from `seed`, as `p3`'s
/// inputs, labelled.
fn collect(d: &mut Deployment, [far, near]: [&GridEncoder; 2], p3: &P3, envs: usize, episodes: usize, seed: u64, drive_through: bool) -> Result<Samples> {
    let n = envs.min(episodes).max(1);
    let mut env = d.env(n)?;
    let reach = d.cfg.reach_distance();
    if drive_through {
        env.set_arrival(Arrival::Declared);
    }
    let policy = d.policy(&env, seed);
    let mut samples = Samples::default();
    let all: Vec<usize> = (0..n).collect();
    env.reset(seed)?;
    policy.begin(n);
    let mut actions = vec![Action::default(); n];
    let mut entered = vec![false; n];
    // Each env's current episode, numbered as they start.
    let mut episode: Vec<u32> = (0..n as u32).collect();
    let mut next_episode = n as u32;
    let mut ended = 0;
    let dim = p3.dim();
    let bar = crate::progress::bar(episodes as u64, "episodes");
    while ended < episodes {
        // The observation each env's robot is at now: never within reach where the simulator
        // ends episodes there, but near it before a success.
        let obs = env.obs();
        // The targets before the step: an ended episode's world is replaced within it.
        let targets: Vec<_> = env.worlds().iter().map(|w| w.target).collect();
        let distances: Vec<f32> = env.states().iter().zip(&targets).map(|(s, &t)| s.position().distance(t)).collect();
        let x = p3.encode_inputs(far, near, obs, &all);
        for i in 0..n {
            samples.push(&x[i * dim..(i + 1) * dim], distances[i], episode[i], true, distances[i] <= reach);
        }
        policy.act(obs, &mut actions);
        // Driving through, an episode ends once its robot has left the reach distance it entered.
        let stops: Vec<bool> = (0..n)
            .map(|i| {
                let inside = distances[i] <= reach;
                let stop = drive_through && entered[i] && !inside;
                entered[i] |= inside;
                stop
            })
            .collect();
        let out = env.step_with_stops(&actions, &stops)?;
        policy.observe(&out);
        let fin = out.final_obs;
        if !fin.env.is_empty() {
            let rows: Vec<usize> = (0..fin.env.len()).collect();
            let x = p3.encode_inputs(far, near, &fin.obs, &rows);
            for (k, &i) in fin.env.iter().enumerate() {
                entered[i] = false;
                samples.complete.push(episode[i]);
                let this = std::mem::replace(&mut episode[i], next_episode);
                next_episode += 1;
                // A stopped robot did not move: its final observation is the one just taken.
                if stops[i] {
                    continue;
                }
                let distance = fin.states[k].position().distance(targets[i]);
                // Where the simulator ends episodes at the target, p3 firing on the final
                // observation of a success is its stop there (`success_p3_stop`).
                samples.push(&x[k * dim..(k + 1) * dim], distance, this, !drive_through, out.at_target[i]);
            }
            ended += fin.env.len();
            bar.inc(fin.env.len() as u64);
        }
    }
    bar.finish_and_clear();
    Ok(samples)
}

/// `p3`'s counts at `threshold`, from its probabilities on the reached and the other samples.
fn counts([pos, neg]: &[Vec<f32>; 2], threshold: f32) -> DetectorCounts {
    let mut c = DetectorCounts::default();
    pos.iter().for_each(|&p| c.add(p >= threshold, true));
    neg.iter().for_each(|&p| c.add(p >= threshold, false));
    c
}

/// The negatives of `samples` and the false positives among them (`p3`'s probabilities
/// `negatives` at or above `threshold`) by [`BAND_ENDS`].
fn by_distance(samples: &Samples, negatives: &[f32], threshold: f32) -> Vec<DistanceBand> {
    let mut bands: Vec<DistanceBand> = BAND_ENDS
        .iter()
        .scan(0.0, |start, &end| {
            let band = if end.is_finite() { format!("{start}-{end}") } else { format!("{start}+") };
            *start = end;
            Some(DistanceBand { band, negatives: 0, false_positives: 0 })
        })
        .collect();
    for (&d, &p) in samples.distance[1].iter().zip(negatives) {
        let b = BAND_ENDS.iter().position(|&end| d < end).unwrap_or(BAND_ENDS.len() - 1);
        bands[b].negatives += 1;
        bands[b].false_positives += (p >= threshold) as usize;
    }
    bands
}

/// The share of the complete episodes of `samples` whose first row with a probability
/// (`probabilities`, per class) at or above `threshold` is within reach: those `p3` would end
/// in success where its firing ends them (`eval --stop p3`), up to the first firing the
/// hierarchy drives as it did here.
fn stop_success(samples: &Samples, probabilities: &[Vec<f32>; 2], threshold: f32) -> f64 {
    // Each episode's first firing: its place in the order of collection, and whether it was within reach.
    let mut first: HashMap<u32, (u32, bool)> = HashMap::new();
    for (class, probabilities) in probabilities.iter().enumerate() {
        let reached = class == 0;
        let rows = probabilities.iter().zip(&samples.episode[class]).zip(&samples.seq[class]).zip(&samples.stops[class]);
        for (((&p, &episode), &seq), &stops) in rows {
            if stops && p >= threshold {
                let e = first.entry(episode).or_insert((seq, reached));
                if seq < e.0 {
                    *e = (seq, reached);
                }
            }
        }
    }
    let successes = samples.complete.iter().filter(|e| first.get(e).is_some_and(|f| f.1)).count();
    successes as f64 / samples.complete.len().max(1) as f64
}

fn f1(c: &DetectorCounts) -> f64 {
    let (p, r) = (c.precision(), c.recall());
    if p.is_finite() && r.is_finite() && p + r > 0.0 { 2.0 * p * r / (p + r) } else { 0.0 }
}

/// `hrlnav train-p3`: see the module docs.
pub fn train_p3(req: &TrainP3Request) -> Result<P3Report> {
    anyhow::ensure!(req.episodes > 0 && req.validation_episodes > 0, "--episodes and --validation-episodes must be at least 1");
    anyhow::ensure!(req.updates > 0, "--updates must be at least 1");
    let folder = RunFolder::open(&req.run)?;
    let device = burn::tensor::Device::flex();
    let far = folder.cfg.encoder(&folder.encoder(GridKind::Far, &device)?, GridKind::Far, &device)?;
    let near = folder.cfg.encoder(&folder.encoder(GridKind::Near, &device)?, GridKind::Near, &device)?;
    let base = folder.cfg.run.hrl.p3.clone();
    let settings = P3Settings {
        target_sectors: req.target_sectors,
        target_range: req.target_range,
        far_latent: !req.no_far_latent,
        near_latent: req.near_latent,
        near_cells: req.near_cells,
        hidden: req.hidden.unwrap_or(base.hidden),
        ..base
    };
    settings.validate().with_context(|| format!("the detector asked of {}", req.run.display()))?;
    let mut p3 = P3::new(settings.clone(), far.latent(), near.latent(), &device, req.seed);
    let sim = SimChoice { task_defaults: true, ..Default::default() };
    let mut d = Deployment::new(Agent::Hrl, &sim, Some(&req.run), None)?;
    p3.layout.validate_sensor(crate::sim::sensor::LidarSpec::from_config(&d.cfg.lidar)?.beams as usize)?;
    eprintln!("train-p3: collecting {} training episodes", req.episodes);
    let train = collect(&mut d, [&far, &near], &p3, req.envs, req.episodes, req.seed, req.drive_through)?;
    eprintln!("train-p3: collecting {} validation episodes", req.validation_episodes);
    let val = collect(&mut d, [&far, &near], &p3, req.envs, req.validation_episodes, req.validation_seed, req.drive_through)?;
    let dim = p3.dim();
    let (pos, neg) = (train.len(0, dim), train.len(1, dim));
    anyhow::ensure!(pos > 0 && neg > 0, "{} episodes gave {pos} reached and {neg} other observations: p3 needs both", req.episodes);

    let mut rng = Pcg64Mcg::seed_from_u64(req.seed);
    let half = settings.batch_size / 2;
    let mut final_loss = f32::NAN;
    let bar = crate::progress::bar(req.updates as u64, "updates");
    for _ in 0..req.updates {
        let (mut x, mut y) = (Vec::with_capacity(2 * half * dim), Vec::with_capacity(2 * half));
        for (class, label) in [(0, 1.0), (1, 0.0)] {
            let rows = train.len(class, dim);
            for _ in 0..half {
                let r = rng.random_range(0..rows);
                x.extend_from_slice(&train.x[class][r * dim..(r + 1) * dim]);
                y.push(label);
            }
        }
        final_loss = p3.update(&x, &y);
        bar.inc(1);
    }
    bar.finish_and_clear();

    // The threshold: the best score on validation, over a grid of probabilities (finer near
    // 1: balanced batches leave the rare class's probabilities high).
    let probabilities = [p3.probability(&val.x[0]), p3.probability(&val.x[1])];
    let thresholds = (1..100).map(|k| k as f32 / 100.0).chain((10..=20).map(|k| 1.0 - 10f32.powf(-k as f32 / 4.0)));
    let score = |t: f32| match req.threshold_for {
        ThresholdRule::F1 => f1(&counts(&probabilities, t)),
        ThresholdRule::Stop => stop_success(&val, &probabilities, t),
    };
    // The first best, the lowest threshold among equals.
    let best = thresholds.map(|t| (score(t), t)).fold((f64::NEG_INFINITY, 0.5), |b, s| if s.0 > b.0 { s } else { b }).1;
    let (at_best, at_half) = (counts(&probabilities, best), counts(&probabilities, 0.5));
    p3.set_threshold(best);
    let written = if req.dry_run { None } else { Some(save_p3(&folder.dir, &p3)?) };
    Ok(P3Report {
        run: req.run.clone(),
        settings: p3.settings().clone(),
        positives: pos,
        negatives: neg,
        final_loss,
        validation_positives: val.len(0, dim),
        validation_negatives: val.len(1, dim),
        precision: at_best.precision(),
        recall: at_best.recall(),
        precision_at_half: at_half.precision(),
        recall_at_half: at_half.recall(),
        validation_by_distance: by_distance(&val, &probabilities[1], best),
        validation_episodes: val.complete.len(),
        validation_reached: stop_success(&val, &[vec![1.0; val.len(0, dim)], Vec::new()], 0.5),
        validation_stop_success: stop_success(&val, &probabilities, best),
        validation_curve: [0.5, 0.9, 0.99, 0.999, 0.9999]
            .into_iter()
            .map(|threshold| {
                let c = counts(&probabilities, threshold);
                ThresholdPoint { threshold, precision: c.precision(), recall: c.recall(), stop_success: stop_success(&val, &probabilities, threshold) }
            })
            .collect(),
        written,
    })
}
