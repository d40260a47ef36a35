//! The VAE commands: `hrlnav collect-grids`, `train-vae` and `vae-eval`, each one function
//! that the command line calls.

use std::path::{Path, PathBuf};

use anyhow::Result;
use burn::tensor::Device;
use serde::Serialize;

use super::data::{CollectSettings, GridSet, collect};
use super::train::{EpochLog, Evaluation, VaeTrainConfig, VaeTrainer, evaluate, show};
use super::{GridKind, TrainedVae};
use crate::config::{Config, WorldKind};
use crate::sim::sensor::GridSpec;

/// `hrlnav collect-grids`: `samples` grids from random-walker rollouts in the world families
/// `worlds` (split evenly) of the simulator `config` names, seeded `seed`, saved into `out`;
/// returns the line that says what was collected.
pub fn collect_grids(config: Option<&Path>, worlds: &[WorldKind], samples: usize, seed: u64, out: &Path) -> Result<String> {
    let cfg = Config::load(config)?;
    anyhow::ensure!(samples > 0, "--samples must be at least 1");
    let bar = crate::progress::bar(samples as u64, "grids");
    let set = collect(&cfg, worlds, samples, seed, &CollectSettings::default(), |n| bar.set_position(n as u64))?;
    bar.finish_and_clear();
    set.save(out)?;
    let i = &set.info;
    Ok(format!(
        "{}: {} grids ({}), target in the far grid in {:.1} %, in the near grid in {:.1} %",
        GridSet::path(out).display(),
        i.samples,
        worlds.iter().map(|k| k.name()).collect::<Vec<_>>().join(", "),
        100.0 * i.target_in_far,
        100.0 * i.target_in_near
    ))
}

/// What `hrlnav train-vae` trains.
#[derive(Debug, Clone)]
pub struct TrainVaeRequest {
    pub grid: GridKind,
    /// Folder written by `collect-grids`.
    pub data: PathBuf,
    /// Run folder.
    pub out: PathBuf,
    /// TOML file overriding any subset of configs/vae-<grid>.toml (a new run only).
    pub config: Option<PathBuf>,
    /// Continue the run in `out` from its checkpoint (its config applies).
    pub resume: bool,
    /// Total epochs, overriding `train.epochs` (also when resuming).
    pub epochs: Option<usize>,
    /// Overrides `train.learning_rate` from the next epoch on (also when resuming).
    pub learning_rate: Option<f64>,
    /// Overrides `model.kl_weight` from the next epoch on (also when resuming).
    pub kl_weight: Option<f32>,
    /// Overrides `model.occupied_weight` from the next epoch on (also when resuming).
    pub occupied_weight: Option<f32>,
}

/// `hrlnav train-vae`: trains epoch by epoch on `device`, saving the run folder after each;
/// `on_epoch` sees every epoch's log line. Returns the last line.
pub fn train_vae(req: &TrainVaeRequest, device: &Device, mut on_epoch: impl FnMut(&str)) -> Result<String> {
    let set = GridSet::load(&req.data)?;
    let mut trainer =
        if req.resume { VaeTrainer::resume(&req.out, device)? } else { VaeTrainer::new(VaeTrainConfig::load(req.grid, req.config.as_deref())?, &set, device)? };
    anyhow::ensure!(
        trainer.cfg.grid == req.grid,
        "the run in {} trains the {} VAE, not the {} one",
        req.out.display(),
        trainer.cfg.grid.name(),
        req.grid.name()
    );
    if let Some(lr) = req.learning_rate {
        anyhow::ensure!(lr > 0.0 && lr.is_finite(), "--learning-rate must be > 0, got {lr}");
        trainer.cfg.train.learning_rate = lr;
    }
    if let Some(w) = req.kl_weight {
        anyhow::ensure!(w > 0.0 && w.is_finite(), "--kl-weight must be > 0, got {w}");
        trainer.cfg.model.kl_weight = w;
    }
    if let Some(w) = req.occupied_weight {
        anyhow::ensure!(w > 0.0 && w.is_finite(), "--occupied-weight must be > 0, got {w}");
        trainer.cfg.model.occupied_weight = w;
    }
    let total = req.epochs.unwrap_or(trainer.cfg.train.epochs);
    let per_epoch = trainer.split(&set).0.len() as u64;
    while trainer.epoch < total {
        let bar = crate::progress::bar(per_epoch, &format!("grids, epoch {}/{total}", trainer.epoch + 1));
        let log = trainer.train_epoch(&set, |n| bar.set_position(n as u64))?.clone();
        bar.finish_and_clear();
        trainer.save(&req.out)?;
        on_epoch(&epoch_line(&log));
    }
    Ok(format!("{}: weights after {} epochs", req.out.join("vae.bpk").display(), trainer.epoch))
}

fn epoch_line(log: &EpochLog) -> String {
    let v = &log.validation;
    format!(
        "epoch {:>3}: train recon {:.2} kl {:.2} | validation recon {:.2} kl {:.2}, occupied IoU {} (one cell off: {}), \
         target recall {} (precision {}) | {:.0} grids/s",
        log.epoch,
        log.train_recon,
        log.train_kl,
        v.recon_loss,
        v.kl,
        show(v.occupied_iou),
        show(v.occupied_iou_1cell),
        show(v.target_recall),
        show(v.target_precision),
        log.grids_per_sec
    )
}

/// What `hrlnav vae-eval` evaluates.
#[derive(Debug, Clone)]
pub struct VaeEvalRequest {
    pub grid: GridKind,
    /// Weights file (`vae.bpk` of a train-vae run); `None`: the shipped weights.
    pub weights: Option<PathBuf>,
    /// Grids from `collect-grids`; `None`: `samples` fresh ones from worlds seeded `seed` in
    /// both families, of the simulator `config` names.
    pub data: Option<PathBuf>,
    pub config: Option<PathBuf>,
    pub samples: usize,
    pub seed: u64,
    /// Draw 16 inputs beside their reconstructions into this PNG.
    pub png: Option<PathBuf>,
}

/// What `hrlnav vae-eval` prints.
#[derive(Debug, Clone, Serialize)]
pub struct VaeEvalReport {
    pub grid: &'static str,
    pub weights: String,
    pub data: String,
    pub latent: usize,
    #[serde(flatten)]
    pub eval: Evaluation,
}

impl VaeEvalReport {
    /// A readable table.
    pub fn table(&self) -> String {
        let e = &self.eval;
        format!(
            "{} VAE (latent {}) on {} grids ({})\n  occupied IoU      {}\n  ... one cell off  {}\n  occupied recall   {}\n  ... precision     {}\
                \n  target recall     {} ({} grids with a target)\n  target precision  {}\n  cell accuracy     {}\
                \n  recon loss        {:.2}\n  KL                {:.2}",
            self.grid,
            self.latent,
            e.samples,
            self.data,
            show(e.occupied_iou),
            show(e.occupied_iou_1cell),
            show(e.occupied_recall),
            show(e.occupied_precision),
            show(e.target_recall),
            e.samples_with_target,
            show(e.target_precision),
            show(e.cell_accuracy),
            e.recon_loss,
            e.kl
        )
    }
}

/// `hrlnav vae-eval`: reconstruction quality of a VAE on `device`.
pub fn vae_eval(req: &VaeEvalRequest, device: &Device) -> Result<VaeEvalReport> {
    let grid = req.grid;
    let trained = match &req.weights {
        Some(path) => TrainedVae::load(path, device)?,
        None => TrainedVae::shipped(grid, device)?,
    };
    anyhow::ensure!(trained.grid == grid, "the weights are of the {} VAE, not the {} one", trained.grid.name(), grid.name());
    let set = match &req.data {
        Some(dir) => GridSet::load(dir)?,
        None => {
            anyhow::ensure!(req.samples > 0, "--samples must be at least 1");
            let cfg = Config::load(req.config.as_deref())?;
            collect(&cfg, &[WorldKind::Rooms, WorldKind::Mazes], req.samples, req.seed, &CollectSettings::default(), |_| {})?
        }
    };
    anyhow::ensure!(
        set.size(grid) == trained.config.size,
        "the data's {} grids are {} cells wide, the VAE's {}",
        grid.name(),
        set.size(grid),
        trained.config.size
    );
    let grids = set.batch(grid, &(0..set.len()).collect::<Vec<_>>());
    let eval = evaluate(&trained.vae, &trained.config, &grids, device);
    let data = req.data.as_ref().map_or(format!("fresh: {} grids from rooms and mazes, seed {}", req.samples, req.seed), |d| d.display().to_string());
    if let Some(path) = &req.png {
        // The grid's extent in metres is the config's (`--config`, else the embedded defaults).
        let cfg = Config::load(req.config.as_deref())?;
        let spec = GridSpec::from_config(match grid {
            GridKind::Far => &cfg.grids.far,
            GridKind::Near => &cfg.grids.near,
        });
        let from =
            req.data.as_ref().map_or(format!("{} fresh grids from rooms and mazes, seed {}", req.samples, req.seed), |d| format!("grids of {}", d.display()));
        crate::render::reconstructions::save_reconstructions(&trained, &set, grid, spec, &from, device, path)?;
    }
    Ok(VaeEvalReport {
        grid: grid.name(),
        weights: req.weights.as_ref().map_or("shipped".into(), |p| p.display().to_string()),
        data,
        latent: trained.config.latent,
        eval,
    })
}
