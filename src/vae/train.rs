//! [`VaeTrainer`]: fits a [`Vae`] to a [`GridSet`] with Adam, one epoch at a time, and
//! measures reconstruction on held-out samples after each; [`evaluate`] measures any VAE on
//! any grids. A run folder holds:
//!
//! | file | content |
//! | --- | --- |
//! | `config.toml` | the resolved config |
//! | `checkpoint.bpk` | model, Adam state, RNG, epoch and history: what `--resume` continues from |
//! | `vae.bpk` | the weights alone (what the agents load; see [`TrainedVae`]) |
//! | `metrics.csv` | one row per epoch |
//! | `loss.png` | training and validation loss per epoch: reconstruction, then the KL term (`hrlnav curves DIR` redraws it from `metrics.csv`) |
//!
//! Every file is written atomically after every epoch, so a killed run loses at most the
//! epoch in progress.

use std::path::Path;

use anyhow::{Context, Result, bail};
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::store::burn_pack::{Bytes, DType, Tensor as PackTensor, Writer};
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::{Device, Tensor, TensorData};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use super::data::{CollectInfo, GridSet};
use super::{GridKind, Quality, TrainedVae, Vae, VaeConfig, loss};
use crate::fsutil::{read_burnpack, write_atomic};
use crate::render::chart::{Chart, Series};
use crate::sim::sensor::GRID_CHANNELS;

/// Embedded defaults of `hrlnav train-vae --grid far`.
pub const FAR_TOML: &str = include_str!("../../configs/vae-far.toml");
/// Embedded defaults of `hrlnav train-vae --grid near`.
pub const NEAR_TOML: &str = include_str!("../../configs/vae-near.toml");
/// Value of the checkpoint's `format` metadata entry.
pub const CHECKPOINT_FORMAT: &str = "hrlnav-vae-checkpoint/1";
/// Grids per forward pass when only measuring.
const EVAL_BATCH: usize = 256;

/// A `configs/vae-*.toml` file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VaeTrainConfig {
    pub grid: GridKind,
    pub model: VaeConfig,
    pub train: VaeTrainSettings,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VaeTrainSettings {
    /// Passes over the training samples.
    pub epochs: usize,
    /// Grids per Adam step.
    pub batch: usize,
    /// Adam's step size.
    pub learning_rate: f64,
    /// Share of the dataset held out for the per-epoch validation figures.
    pub validation_share: f64,
    /// Initial weights, minibatch order and the reparameterisation noise; the split too.
    pub seed: u64,
}

impl VaeTrainConfig {
    /// The embedded defaults of `grid`, overridden by the TOML file at `path` when given.
    pub fn load(grid: GridKind, path: Option<&Path>) -> Result<Self> {
        let defaults = match grid {
            GridKind::Far => FAR_TOML,
            GridKind::Near => NEAR_TOML,
        };
        let cfg: Self = crate::config::load_over_defaults(defaults, path)?;
        let origin = path.map_or("<embedded defaults>".into(), |p| p.display().to_string());
        cfg.validate().map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
        if cfg.grid != grid {
            bail!("{origin}: field `grid` is `{}`, but --grid asks for `{}`", cfg.grid.name(), grid.name());
        }
        Ok(cfg)
    }

    pub fn validate(&self) -> Result<()> {
        self.model.validate()?;
        let t = &self.train;
        anyhow::ensure!(t.epochs > 0, "field `train.epochs` must be >= 1");
        anyhow::ensure!(t.batch > 0, "field `train.batch` must be >= 1");
        anyhow::ensure!(t.learning_rate > 0.0, "field `train.learning_rate` must be > 0");
        anyhow::ensure!((0.0..0.5).contains(&t.validation_share), "field `train.validation_share` must be in [0, 0.5)");
        Ok(())
    }
}

/// `x` with three decimals, or `n/a`.
pub fn show(x: Option<f64>) -> String {
    x.map_or("n/a".into(), |x| format!("{x:.3}"))
}

/// Losses and quality of a VAE on some grids.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Evaluation {
    pub samples: usize,
    /// Per grid, decoding `μ` (no sampling).
    pub recon_loss: f64,
    pub kl: f64,
    /// `None` (JSON `null`) where nothing was counted: no occupied cell, no target.
    pub occupied_iou: Option<f64>,
    /// [`super::Quality::occupied_iou_1cell`]: a wall drawn one cell off counts as found.
    #[serde(default)]
    pub occupied_iou_1cell: Option<f64>,
    /// [`super::Quality::occupied_recall`] and [`super::Quality::occupied_precision`]: which
    /// way the strict IoU errs.
    #[serde(default)]
    pub occupied_recall: Option<f64>,
    #[serde(default)]
    pub occupied_precision: Option<f64>,
    pub target_recall: Option<f64>,
    pub target_precision: Option<f64>,
    pub cell_accuracy: Option<f64>,
    /// Samples whose input has a target cell.
    pub samples_with_target: usize,
}

/// Measures `vae` (plain device) on `grids: [N, 2, S, S]`, flat, in batches.
pub fn evaluate(vae: &Vae, cfg: &VaeConfig, grids: &[f32], device: &Device) -> Evaluation {
    let s = cfg.size;
    let floats = GRID_CHANNELS * s * s;
    let n = grids.len() / floats;
    let (mut recon, mut kl, mut quality) = (0.0, 0.0, Quality::default());
    let mut with_target = 0;
    for chunk in grids.chunks(EVAL_BATCH * floats) {
        let b = chunk.len() / floats;
        with_target += chunk.chunks_exact(floats).filter(|g| g[s * s..].iter().any(|&t| t > 0.5)).count();
        let x = Tensor::<4>::from_data(TensorData::new(chunk.to_vec(), [b, GRID_CHANNELS, s, s]), device);
        let out = vae.forward(x.clone(), Tensor::zeros([b, cfg.latent], device));
        let l = loss(&out, x, cfg);
        recon += l.recon.into_scalar::<f32>() as f64 * b as f64;
        kl += l.kl.into_scalar::<f32>() as f64 * b as f64;
        quality.add(chunk, out.logits.into_data().as_slice::<f32>().expect("f32 logits"), s);
    }
    Evaluation {
        samples: n,
        recon_loss: recon / n.max(1) as f64,
        kl: kl / n.max(1) as f64,
        occupied_iou: quality.occupied_iou(),
        occupied_iou_1cell: quality.occupied_iou_1cell(),
        occupied_recall: quality.occupied_recall(),
        occupied_precision: quality.occupied_precision(),
        target_recall: quality.target_recall(),
        target_precision: quality.target_precision(),
        cell_accuracy: quality.cell_accuracy(),
        samples_with_target: with_target,
    }
}

/// One row of `metrics.csv`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EpochLog {
    pub epoch: usize,
    /// Mean over the epoch's minibatches.
    pub train_recon: f64,
    pub train_kl: f64,
    pub validation: Evaluation,
    /// Seconds this epoch took.
    pub wall_s: f64,
    pub grids_per_sec: f64,
    /// `model.kl_weight` during the epoch (`train-vae --kl-weight` changes it on resuming);
    /// unknown in runs logged before it was recorded.
    #[serde(default)]
    pub kl_weight: Option<f32>,
}

/// The non-tensor state of a checkpoint, JSON.
#[derive(Serialize, Deserialize)]
struct State {
    epoch: usize,
    rng: Pcg64Mcg,
    history: Vec<EpochLog>,
    dataset: CollectInfo,
}

/// A VAE in training.
pub struct VaeTrainer {
    pub cfg: VaeTrainConfig,
    /// On the autodiff device.
    vae: Vae,
    optim: ModuleOptimizer,
    rng: Pcg64Mcg,
    pub epoch: usize,
    pub history: Vec<EpochLog>,
    device: Device,
    dataset: CollectInfo,
}

impl VaeTrainer {
    /// A fresh VAE for `data`, trained on `device` (plain; gradients are turned on here).
    pub fn new(cfg: VaeTrainConfig, data: &GridSet, device: &Device) -> Result<Self> {
        anyhow::ensure!(
            data.size(cfg.grid) == cfg.model.size,
            "the dataset's {} grids are {} cells wide, the config's model.size is {}",
            cfg.grid.name(),
            data.size(cfg.grid),
            cfg.model.size
        );
        crate::rl::flush_subnormals();
        let mut rng = Pcg64Mcg::seed_from_u64(cfg.train.seed);
        Ok(Self {
            vae: cfg.model.init_seeded(&device.clone().autodiff(), &mut rng),
            optim: AdamConfig::new().init(),
            rng,
            epoch: 0,
            history: Vec::new(),
            device: device.clone(),
            dataset: data.info.clone(),
            cfg,
        })
    }

    /// `(train, validation)` sample indices: a fixed split of the dataset from the seed.
    pub fn split(&self, data: &GridSet) -> (Vec<usize>, Vec<usize>) {
        let mut idx: Vec<usize> = (0..data.len()).collect();
        idx.shuffle(&mut Pcg64Mcg::seed_from_u64(self.cfg.train.seed ^ 0x5EED));
        let val = (data.len() as f64 * self.cfg.train.validation_share).round() as usize;
        let train = idx.split_off(val);
        (train, idx)
    }

    /// One pass over the training split, then the validation figures; `progress` gets the
    /// grids done in this epoch.
    pub fn train_epoch(&mut self, data: &GridSet, mut progress: impl FnMut(usize)) -> Result<&EpochLog> {
        anyhow::ensure!(data.info == self.dataset, "this run was started on another dataset");
        let (mut train, val) = self.split(data);
        anyhow::ensure!(!train.is_empty(), "the dataset has no training samples");
        let t0 = std::time::Instant::now();
        train.shuffle(&mut self.rng);
        let (kind, m, b) = (self.cfg.grid, &self.cfg.model, self.cfg.train.batch);
        let ad = self.device.clone().autodiff();
        let (mut recon, mut kl, mut batches, mut done) = (0.0, 0.0, 0usize, 0usize);
        for idx in train.chunks(b) {
            let n = idx.len();
            let x = Tensor::<4>::from_data(TensorData::new(data.batch(kind, idx), [n, GRID_CHANNELS, m.size, m.size]), &ad);
            let noise: Vec<f32> = (0..n * m.latent).map(|_| StandardNormal.sample(&mut self.rng)).collect();
            let eps = Tensor::<2>::from_data(TensorData::new(noise, [n, m.latent]), &ad);
            let out = self.vae.forward(x.clone(), eps);
            let l = loss(&out, x, m);
            recon += l.recon.clone().into_scalar::<f32>() as f64;
            kl += l.kl.clone().into_scalar::<f32>() as f64;
            let grads = GradientsParams::from_grads(l.total.backward(), &self.vae);
            self.vae = self.optim.step(self.cfg.train.learning_rate, self.vae.clone(), grads);
            batches += 1;
            done += n;
            progress(done);
        }
        let wall_s = t0.elapsed().as_secs_f64();
        let validation = evaluate(&self.vae.valid(), m, &data.batch(kind, &val), &self.device);
        self.epoch += 1;
        self.history.push(EpochLog {
            epoch: self.epoch,
            train_recon: recon / batches as f64,
            train_kl: kl / batches as f64,
            validation,
            wall_s,
            grids_per_sec: done as f64 / wall_s,
            kl_weight: Some(m.kl_weight),
        });
        Ok(self.history.last().expect("just pushed"))
    }

    /// The trained weights, on the plain device.
    pub fn trained(&self) -> TrainedVae {
        TrainedVae { grid: self.cfg.grid, config: self.cfg.model.clone(), vae: self.vae.valid() }
    }

    /// Writes every file of the run folder `dir` (see the module docs), atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        write_atomic(&dir.join("config.toml"), toml::to_string(&self.cfg)?.as_bytes())?;
        write_atomic(&dir.join("vae.bpk"), &self.trained().to_bytes()?)?;
        let mut store = BurnpackStore::from_bytes(None);
        self.vae.save_into(&mut store).context("cannot pack the VAE")?;
        let bytes = |name: &str, b: Bytes| PackTensor::new(name.into(), DType::U8, vec![b.len()], None, b);
        let state = State { epoch: self.epoch, rng: self.rng.clone(), history: self.history.clone(), dataset: self.dataset.clone() };
        let packed = Writer::new(vec![
            bytes("vae", store.get_bytes().context("cannot pack the VAE")?),
            bytes("optim", self.optim.into_bytes().context("cannot pack Adam's state")?),
        ])
        .with_metadata("format", CHECKPOINT_FORMAT)
        .with_metadata("config", &serde_json::to_string(&self.cfg)?)
        .with_metadata("state", &serde_json::to_string(&state)?)
        .into_bytes()
        .context("cannot encode the checkpoint")?;
        write_atomic(&dir.join("checkpoint.bpk"), &packed)?;
        write_atomic(&dir.join("metrics.csv"), self.metrics_csv().as_bytes())?;
        crate::render::chart::save_stack(&self.loss_charts(), &dir.join("loss.png"))
    }

    /// Continues the run in folder `dir` on `device`; errors name the checkpoint.
    pub fn resume(dir: &Path, device: &Device) -> Result<Self> {
        let path = dir.join("checkpoint.bpk");
        Self::read(&path, device).with_context(|| format!("cannot resume from checkpoint {}", path.display()))
    }

    fn read(path: &Path, device: &Device) -> Result<Self> {
        let raw = std::fs::read(path).context("cannot read the file")?;
        let reader = read_burnpack(raw, CHECKPOINT_FORMAT)?;
        let meta = |key: &str| reader.metadata().get(key).with_context(|| format!("no `{key}` entry"));
        let cfg: VaeTrainConfig = serde_json::from_str(meta("config")?).context("invalid `config` entry")?;
        cfg.validate()?;
        let state: State = serde_json::from_str(meta("state")?).context("invalid `state` entry")?;
        let tensor = |name: &str| reader.tensor_data(name).with_context(|| format!("cannot read entry `{name}`"));
        crate::rl::flush_subnormals();
        let ad = device.clone().autodiff();
        let mut vae = cfg.model.init(&ad);
        vae.load_from(&mut BurnpackStore::from_bytes(Some(Bytes::from_bytes_vec(tensor("vae")?)))).context("entry `vae` does not fit the configured model")?;
        let optim = AdamConfig::new().init().from_bytes(Bytes::from_bytes_vec(tensor("optim")?)).context("invalid entry `optim`")?;
        Ok(Self { cfg, vae, optim, rng: state.rng, epoch: state.epoch, history: state.history, device: device.clone(), dataset: state.dataset })
    }

    fn metrics_csv(&self) -> String {
        let mut s = String::from(
            "epoch,train_recon,train_kl,val_recon,val_kl,val_occupied_iou,val_occupied_iou_1cell,val_target_recall,val_target_precision,\
             val_cell_accuracy,wall_s,grids_per_sec,kl_weight\n",
        );
        for h in &self.history {
            let v = &h.validation;
            let opt = |x: Option<f64>| x.map_or(String::new(), |x| format!("{x:.4}"));
            s += &format!(
                "{},{:.4},{:.4},{:.4},{:.4},{},{},{},{},{},{:.1},{:.1},{}\n",
                h.epoch,
                h.train_recon,
                h.train_kl,
                v.recon_loss,
                v.kl,
                opt(v.occupied_iou),
                opt(v.occupied_iou_1cell),
                opt(v.target_recall),
                opt(v.target_precision),
                opt(v.cell_accuracy),
                h.wall_s,
                h.grids_per_sec,
                h.kl_weight.map_or(String::new(), |w| w.to_string())
            );
        }
        s
    }

    /// `loss.png`'s panels from the history.
    fn loss_charts(&self) -> Vec<Chart> {
        let rows: Vec<LossRow> = self
            .history
            .iter()
            .map(|h| LossRow {
                epoch: h.epoch as f64,
                train_recon: h.train_recon,
                val_recon: h.validation.recon_loss,
                train_kl: h.train_kl,
                val_kl: h.validation.kl,
                kl_weight: h.kl_weight,
            })
            .collect();
        loss_charts(self.cfg.grid, &rows)
    }
}

/// `loss.png`'s rows read back from a `metrics.csv` that [`VaeTrainer`] wrote, through
/// `column` (a column by name as numbers, NaN for an empty cell; `None` where the file has no
/// such column): the format is this file's, the CSV reading the caller's.
pub fn loss_rows(column: impl Fn(&str) -> Result<Option<Vec<f64>>>) -> Result<Vec<LossRow>> {
    let require = |name: &str| column(name)?.with_context(|| format!("no column `{name}`"));
    let (epoch, train_recon, val_recon, train_kl, val_kl) =
        (require("epoch")?, require("train_recon")?, require("val_recon")?, require("train_kl")?, require("val_kl")?);
    let weight = column("kl_weight")?;
    Ok((0..epoch.len())
        .map(|i| LossRow {
            epoch: epoch[i],
            train_recon: train_recon[i],
            val_recon: val_recon[i],
            train_kl: train_kl[i],
            val_kl: val_kl[i],
            kl_weight: weight.as_ref().map(|w| w[i]).filter(|w| w.is_finite()).map(|w| w as f32),
        })
        .collect())
}

/// What `loss.png` draws of one epoch: its `metrics.csv` row.
#[derive(Debug, Clone, PartialEq)]
pub struct LossRow {
    pub epoch: f64,
    pub train_recon: f64,
    pub val_recon: f64,
    pub train_kl: f64,
    pub val_kl: f64,
    /// `None` in runs logged before the weight was recorded.
    pub kl_weight: Option<f32>,
}

/// `loss.png`'s panels: the reconstruction loss, then the KL term on an axis of its own, a
/// dashed mark at each epoch from which the KL weight changed.
pub fn loss_charts(grid: GridKind, rows: &[LossRow]) -> Vec<Chart> {
    let series = |name: &str, color: [u8; 3], f: fn(&LossRow) -> f64| Series {
        name: name.into(),
        color,
        points: rows.iter().map(|r| (r.epoch, f(r))).collect(),
        dashed: false,
    };
    let chart = |what: &str, series: Vec<Series>| Chart {
        title: format!("{} VAE: {what} per grid", grid.name()),
        x_label: "epoch".into(),
        y_label: format!("{what} per grid"),
        series,
        bands: Vec::new(),
        x_range: None,
    };
    let (blue, red) = ([30, 90, 220], [220, 30, 30]);
    let mut kl = vec![series("train", blue, |r| r.train_kl), series("validation", red, |r| r.val_kl)];
    let values = || kl[..2].iter().flat_map(|s| s.points.iter().map(|p| p.1)).filter(|y| y.is_finite());
    let (lo, hi) = (values().fold(f64::MAX, f64::min), values().fold(f64::MIN, f64::max));
    for w in rows.windows(2).filter(|w| w[1].kl_weight != w[0].kl_weight && w[0].kl_weight.is_some()) {
        let (at, to) = (w[1].epoch - 0.5, w[1].kl_weight.unwrap_or(f32::NAN));
        kl.push(Series { name: format!("KL weight {to}"), color: [110, 110, 110], points: vec![(at, lo), (at, hi)], dashed: true });
    }
    vec![chart("reconstruction loss", vec![series("train", blue, |r| r.train_recon), series("validation", red, |r| r.val_recon)]), chart("KL term", kl)]
}
