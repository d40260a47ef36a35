//! `p3`, the target detector (paper §3): the probability that an observation shows the
//! target reached, its settings, and the counts of its decisions against the ground truth.

use anyhow::Result;
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::store::burn_pack::{Reader, Tensor as PackTensor};
use burn::tensor::{Device, Tensor, TensorData, activation};
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use crate::agent::features::{Feature, ObsLayout, Row, Sectors};
use crate::rl::checkpoint::{load_module, load_optim, module_entry, optim_entry};
use crate::rl::mlp::MlpStack;
use crate::sim::sensor::Observations;
use crate::vae::GridEncoder;

/// `[hrl.p3]`: the target detector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct P3Settings {
    /// Width of its one hidden layer.
    pub hidden: usize,
    pub learning_rate: f64,
    /// Samples per update, half of them positive.
    pub batch_size: usize,
    /// `p3` fires at this probability or above.
    pub threshold: f32,
    /// Vec steps between updates.
    pub update_every: u64,
    /// Capacity of each of its two sample rings (reached / not reached).
    pub buffer_size: usize,
    /// Running envs per vec step whose current observation joins the "not reached" samples,
    /// so that they follow the states' own distribution (near-target states included).
    pub negatives_per_step: usize,
    /// Beyond the paper: the target pole's nearest return in this many equal sectors of the
    /// scan joins the far latent ([`P3Settings::layout`]); 0, the paper's
    /// `p3`, sees the far latent alone.
    #[serde(default)]
    pub target_sectors: usize,
    /// Whether it sees the far latent (the paper's `p3`: L3's observation).
    #[serde(default = "default_true")]
    pub far_latent: bool,
    /// Whether it sees the near latent too, after the far one: L2's external observation, so
    /// still the paper's input. Its grid's 0.125 m cells (the far grid's are 0.31 m) end the
    /// far latent's false positives beyond a metre of the pole, though not those just outside
    /// the reach distance (docs/experiments.md). False (the default) for detectors before it.
    #[serde(default)]
    pub near_latent: bool,
    /// A departure from the paper's `p3`, which reads a latent, though not from its inputs:
    /// the near grid's central `near_cells × near_cells` cells as they are, both channels,
    /// after the latents; 0 (the default) for none. The near VAE's 16 floats blur where
    /// the pole lies within a cell; the cells keep it.
    #[serde(default)]
    pub near_cells: usize,
    /// Range those returns are cut to, m: reaching is decided within a metre.
    #[serde(default = "default_p3_target_range")]
    pub target_range: f32,
}

fn default_p3_target_range() -> f32 {
    1.0
}

fn default_true() -> bool {
    true
}

impl P3Settings {
    pub fn validate(&self) -> anyhow::Result<()> {
        anyhow::ensure!(
            self.hidden > 0 && self.batch_size >= 2 && self.update_every > 0 && self.buffer_size > 0,
            "fields `hrl.p3.hidden`, `batch_size` (>= 2), `update_every` and `buffer_size` must be positive"
        );
        anyhow::ensure!((0.0..=1.0).contains(&self.threshold), "field `hrl.p3.threshold` must be in [0, 1]");
        anyhow::ensure!(
            self.far_latent || self.near_latent || self.near_cells > 0 || self.target_sectors > 0,
            "fields `hrl.p3.far_latent`, `near_latent`, `near_cells` and `target_sectors` leave p3 no input"
        );
        self.layout(0, 0).validate()
    }

    /// Its inputs, over latents of `far_z` and `near_z` floats: the far latent (with
    /// `far_latent`), the near latent (with `near_latent`), both the paper's; the near grid's
    /// central cells (`near_cells`); then, beyond the paper, the target's returns in
    /// `target_sectors` sectors cut to `target_range` (none for 0).
    pub fn layout(&self, far_z: usize, near_z: usize) -> ObsLayout {
        let mut features = Vec::new();
        if self.far_latent {
            features.push(Feature::FarLatent { z: far_z });
        }
        if self.near_latent {
            features.push(Feature::NearLatent { z: near_z });
        }
        if self.near_cells > 0 {
            features.push(Feature::NearCells { side: self.near_cells });
        }
        if self.target_sectors > 0 {
            features.push(Feature::TargetSectors(Sectors::new(self.target_sectors, self.target_range, "hrl.p3.target_sectors", "hrl.p3.target_range")));
        }
        ObsLayout { features }
    }
}

/// `p3`: the probability that an observation shows the target reached, one hidden layer
/// over its inputs ([`P3Settings::layout`]: the paper's far and near latents, the near grid's
/// cells, and beyond the paper the target's returns), trained with class-balanced batches
/// (reaching is rare).
pub struct P3 {
    cfg: P3Settings,
    /// What it sees.
    pub layout: ObsLayout,
    /// Its features after the latents (the near grid's cells, the target's returns), which
    /// [`ObsLayout::write`] writes from the observation; the latents come from two encoders,
    /// which one `Row` cannot hold.
    scan: ObsLayout,
    /// On the autodiff device.
    net: MlpStack,
    optim: ModuleOptimizer,
    device: Device,
}

impl P3 {
    /// A fresh `p3` over far latents of `far_z` floats and near latents of `near_z`.
    pub fn new(cfg: P3Settings, far_z: usize, near_z: usize, device: &Device, seed: u64) -> Self {
        let device = device.clone().inner();
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let layout = cfg.layout(far_z, near_z);
        let scan = ObsLayout { features: layout.features.iter().filter(|f| !is_latent(f)).cloned().collect() };
        let net = MlpStack::new(1, &[layout.dim(), cfg.hidden, 1], &mut rng, &device.clone().autodiff());
        Self { optim: AdamConfig::new().init(), net, layout, scan, cfg, device }
    }

    pub fn settings(&self) -> &P3Settings {
        &self.cfg
    }

    /// It fires at `threshold` or above from now on.
    pub fn set_threshold(&mut self, threshold: f32) {
        self.cfg.threshold = threshold;
    }

    /// Floats per input row.
    pub fn dim(&self) -> usize {
        self.layout.dim()
    }

    /// Its input rows `[R, dim]` for rows `rows` of `obs`, encoding their grids with `far`
    /// and `near` only where it sees their latents.
    pub fn encode_inputs(&self, far: &GridEncoder, near: &GridEncoder, obs: &Observations, rows: &[usize]) -> Vec<f32> {
        let far_latents = if self.cfg.far_latent { far.encode_rows(obs, rows) } else { Vec::new() };
        let near_latents = if self.cfg.near_latent { near.encode_rows(obs, rows) } else { Vec::new() };
        self.inputs(obs, rows, &far_latents, &near_latents)
    }

    /// Its input row for row `i` of `obs`, where L3 observed `l3_row` there: the far latent is
    /// taken from L3's row where L3 sees it, encoded with `far` otherwise; the near latent is
    /// encoded with `near` where it sees it.
    pub fn l3_inputs(&self, far: &GridEncoder, near: &GridEncoder, obs: &Observations, i: usize, l3_row: &[f32], l3: &ObsLayout) -> Vec<f32> {
        match l3.features[0] {
            Feature::FarLatent { z } => {
                let near_latent = if self.cfg.near_latent { near.encode_rows(obs, &[i]) } else { Vec::new() };
                self.inputs(obs, &[i], if self.cfg.far_latent { &l3_row[..z] } else { &[] }, &near_latent)
            }
            _ => self.encode_inputs(far, near, obs, &[i]),
        }
    }

    /// Its input rows `[R, dim]` for rows `rows` of `obs`, whose far latents are `far` `[R,
    /// z_far]` and near latents `near` `[R, z_near]` (each empty where it does not see them).
    pub fn inputs(&self, obs: &Observations, rows: &[usize], far: &[f32], near: &[f32]) -> Vec<f32> {
        let mut out = Vec::with_capacity(rows.len() * self.dim());
        let b = obs.beams;
        let (zf, zn) = (far.len() / rows.len().max(1), near.len() / rows.len().max(1));
        let grids = if self.cfg.near_cells > 0 { obs.near_rows(rows) } else { Vec::new() };
        let g = grids.len() / rows.len().max(1);
        for (k, &i) in rows.iter().enumerate() {
            // The order of `P3Settings::layout`: far latent, near latent, then the scan's features.
            out.extend_from_slice(&far[k * zf..(k + 1) * zf]);
            out.extend_from_slice(&near[k * zn..(k + 1) * zn]);
            let (ranges, hits, near_grid) = (&obs.ranges[i * b..(i + 1) * b], &obs.hits[i * b..(i + 1) * b], &grids[k * g..(k + 1) * g]);
            let mut row = Row { ranges, hits, near_grid, ..Row::default() };
            self.scan.write(&mut row, &mut out);
        }
        assert_eq!(out.len(), rows.len() * self.dim(), "p3's inputs: latents given that it does not see, or of the wrong width");
        out
    }

    fn logits(net: &MlpStack, x: &[f32], device: &Device) -> Tensor<3> {
        let d = net.layers[0].weight.dims()[1];
        let n = x.len() / d;
        net.forward(Tensor::<2>::from_data(TensorData::new(x.to_vec(), [n, d]), device).unsqueeze())
    }

    /// `[N, dim]` inputs → `[N]` probabilities.
    pub fn probability(&self, x: &[f32]) -> Vec<f32> {
        if x.is_empty() {
            return Vec::new();
        }
        let p = activation::sigmoid(Self::logits(&self.net.valid(), x, &self.device));
        p.into_data().try_to_vec::<f32>().expect("f32 probabilities")
    }

    /// `d3` for each input row.
    pub fn fires(&self, x: &[f32]) -> Vec<bool> {
        self.probability(x).into_iter().map(|p| p >= self.cfg.threshold).collect()
    }

    /// One Adam step on binary cross-entropy: inputs `[B, dim]`, `labels` `[B]` in {0, 1};
    /// returns the loss.
    pub fn update(&mut self, x: &[f32], labels: &[f32]) -> f32 {
        let ad = self.device.clone().autodiff();
        let l = Self::logits(&self.net, x, &ad).reshape([labels.len()]);
        let y = Tensor::<1>::from_data(TensorData::new(labels.to_vec(), [labels.len()]), &ad);
        // log(1 + e^l) − y·l, written stably.
        let loss = (l.clone().clamp_min(0.0) + l.clone().abs().neg().exp().log1p() - l * y).mean();
        let value = loss.clone().into_scalar::<f32>();
        let grads = GradientsParams::from_grads(loss.backward(), &self.net);
        self.net = self.optim.step(self.cfg.learning_rate, self.net.clone(), grads);
        value
    }

    /// Its entries of a checkpoint or policy file: `p3.net` (the network's burn-store pack)
    /// and, with `optim`, `p3.optim` (its Adam state).
    pub fn entries(&self, optim: bool) -> Result<Vec<PackTensor>> {
        let mut out = vec![module_entry("p3.net", &self.net, "p3")?];
        if optim {
            out.push(optim_entry("p3.optim", &self.optim, "p3's Adam state")?);
        }
        Ok(out)
    }

    /// Restores what [`Self::entries`] wrote (the Adam state only with `optim`).
    pub fn restore(&mut self, reader: &Reader, optim: bool) -> Result<()> {
        load_module(reader, "p3.net", &mut self.net, "the configured p3")?;
        if optim {
            load_optim(reader, "p3.optim", &mut self.optim)?;
        }
        Ok(())
    }
}

fn is_latent(f: &Feature) -> bool {
    matches!(f, Feature::FarLatent { .. } | Feature::NearLatent { .. })
}

/// Counts of `p3`'s decisions against the ground truth.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DetectorCounts {
    pub true_pos: u64,
    pub false_pos: u64,
    pub false_neg: u64,
}

impl DetectorCounts {
    pub fn add(&mut self, fired: bool, truth: bool) {
        self.true_pos += (fired && truth) as u64;
        self.false_pos += (fired && !truth) as u64;
        self.false_neg += (!fired && truth) as u64;
    }

    pub fn precision(&self) -> f64 {
        let n = self.true_pos + self.false_pos;
        if n == 0 { f64::NAN } else { self.true_pos as f64 / n as f64 }
    }

    pub fn recall(&self) -> f64 {
        let n = self.true_pos + self.false_neg;
        if n == 0 { f64::NAN } else { self.true_pos as f64 / n as f64 }
    }
}
