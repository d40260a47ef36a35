//! `hrlnav train-p3`: the target detector `p3` of a trained hierarchy, trained again after
//! the fact on what the frozen, deployed hierarchy sees.
//!
//! 1. The run's hierarchy drives `episodes` episodes from `seed` (training seeds, away from
//!    validation's and the table's), as `hrlnav eval` deploys it. Every observation it sees
//!    is a sample of `p3`'s inputs ([`P3::inputs`]), labelled with the ground truth: the
//!    robot within the reach distance (the final observation of a success), or not.
//! 2. A fresh `p3` with the requested inputs learns from class-balanced batches (reaching is
//!    one observation in a hundred).
//! 3. The same on `validation_episodes` from `validation_seed`: the threshold is the one
//!    with the best F1 there, and its precision and recall are reported.
//! 4. The detector goes to the run folder's `p3.bpk` ([`crate::run::P3_FILE`]), which
//!    replaces the `p3` of `policy.bpk` wherever the run is loaded; deleting it restores the
//!    one the hierarchy trained with.

use std::path::PathBuf;

use anyhow::{Context, Result};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::Serialize;

use crate::agent::hrl::{DetectorCounts, P3, P3Settings};
use crate::eval::{Agent, Deployment, SimChoice};
use crate::run::{RunFolder, save_p3};
use crate::sim::Action;
use crate::vae::{GridEncoder, GridKind};

/// What `hrlnav train-p3` trains, on what, and how.
#[derive(Debug, Clone)]
pub struct TrainP3Request {
    /// The hierarchy's run folder.
    pub run: PathBuf,
    /// `hrl.p3.target_sectors` and `target_range` of the new detector.
    pub target_sectors: usize,
    pub target_range: f32,
    /// `hrl.p3.far_latent`: whether it sees the far latent too.
    pub far_latent: bool,
    /// Episodes whose observations it learns from, seeds `seed + i` per env.
    pub episodes: usize,
    pub seed: u64,
    /// Episodes it is judged on (and its threshold chosen), from `validation_seed`.
    pub validation_episodes: usize,
    pub validation_seed: u64,
    /// Adam steps of `p3.batch_size` samples, half of them positive.
    pub updates: usize,
    /// Parallel envs while collecting.
    pub envs: usize,
    /// Report only; `p3.bpk` is not written.
    pub dry_run: bool,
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
    pub written: Option<PathBuf>,
}

/// Labelled input rows of `p3`.
#[derive(Default)]
struct Samples {
    x: [Vec<f32>; 2],
}

impl Samples {
    /// Rows of class `reached` (true: index 0).
    fn push(&mut self, rows: &[f32], reached: bool) {
        self.x[if reached { 0 } else { 1 }].extend_from_slice(rows);
    }

    fn len(&self, class: usize, dim: usize) -> usize {
        self.x[class].len() / dim
    }
}

/// The deployed hierarchy's observations over `episodes` episodes from `seed`, as `p3`'s
/// inputs, labelled.
fn collect(d: &mut Deployment, far: &GridEncoder, p3: &P3, envs: usize, episodes: usize, seed: u64) -> Result<Samples> {
    let n = envs.min(episodes).max(1);
    let mut env = d.env(n)?;
    let policy = d.policy(&env, seed);
    let mut samples = Samples::default();
    let all: Vec<usize> = (0..n).collect();
    env.reset(seed)?;
    policy.begin(n);
    let mut actions = vec![Action::default(); n];
    let mut ended = 0;
    let bar = crate::progress::bar(episodes as u64, "episodes");
    while ended < episodes {
        // The observation each env's robot is at now: never within reach (reaching ends the
        // episode), but near it before a success.
        let obs = env.obs();
        samples.push(&p3.encode_inputs(far, obs, &all), false);
        policy.act(obs, &mut actions);
        let out = env.step(&actions)?;
        policy.observe(&out);
        let fin = out.final_obs;
        if !fin.env.is_empty() {
            let rows: Vec<usize> = (0..fin.env.len()).collect();
            let x = p3.encode_inputs(far, &fin.obs, &rows);
            for (k, &i) in fin.env.iter().enumerate() {
                samples.push(&x[k * p3.dim()..(k + 1) * p3.dim()], out.at_target[i]);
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
    let settings =
        P3Settings { target_sectors: req.target_sectors, target_range: req.target_range, far_latent: req.far_latent, ..folder.cfg.run.hrl.p3.clone() };
    settings.validate().with_context(|| format!("the detector asked of {}", req.run.display()))?;
    let mut p3 = P3::new(settings.clone(), far.latent(), &device, req.seed);
    let sim = SimChoice { task_defaults: true, ..Default::default() };
    let mut d = Deployment::new(Agent::Hrl, &sim, Some(&req.run), None)?;
    p3.layout.validate_sensor(crate::sim::sensor::LidarSpec::from_config(&d.cfg.lidar)?.beams as usize)?;
    eprintln!("train-p3: collecting {} training episodes", req.episodes);
    let train = collect(&mut d, &far, &p3, req.envs, req.episodes, req.seed)?;
    eprintln!("train-p3: collecting {} validation episodes", req.validation_episodes);
    let val = collect(&mut d, &far, &p3, req.envs, req.validation_episodes, req.validation_seed)?;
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

    // The threshold: the best F1 on validation, over a grid of probabilities (finer near 1:
    // balanced batches leave the rare class's probabilities high).
    let probabilities = [p3.probability(&val.x[0]), p3.probability(&val.x[1])];
    let thresholds = (1..100).map(|k| k as f32 / 100.0).chain([0.995, 0.999, 0.9995, 0.9999]);
    let (_, best) = thresholds.map(|t| (f1(&counts(&probabilities, t)), t)).max_by(|a, b| a.0.total_cmp(&b.0)).expect("thresholds");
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
        written,
    })
}
