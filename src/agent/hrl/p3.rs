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
    /// Whether it sees the far latent (the paper's input).
    #[serde(default = "default_true")]
    pub far_latent: bool,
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
        anyhow::ensure!(self.far_latent || self.target_sectors > 0, "fields `hrl.p3.far_latent` and `target_sectors` leave p3 no input");
        self.layout(0).validate()
    }

    /// Its inputs, over a far latent of `far_z` floats: the far latent (the paper's; with
    /// `far_latent`), then the target's returns in `target_sectors` sectors cut to
    /// `target_range` (none for 0).
    pub fn layout(&self, far_z: usize) -> ObsLayout {
        let mut features = Vec::new();
        if self.far_latent {
            features.push(Feature::FarLatent { z: far_z });
        }
        if self.target_sectors > 0 {
            features.push(Feature::TargetSectors(Sectors::new(self.target_sectors, self.target_range, "hrl.p3.target_sectors", "hrl.p3.target_range")));
        }
        ObsLayout { features }
    }
}

/// `p3`: the probability that an observation shows the target reached, one hidden layer
/// over its inputs ([`P3Settings::layout`]: the paper's far latent, and beyond it the target's
/// returns), trained with class-balanced batches (reaching is rare).
pub struct P3 {
    cfg: P3Settings,
    /// What it sees.
    pub layout: ObsLayout,
    /// On the autodiff device.
    net: MlpStack,
    optim: ModuleOptimizer,
    device: Device,
}

impl P3 {
    /// A fresh `p3` over far latents of `far_z` floats.
    pub fn new(cfg: P3Settings, far_z: usize, device: &Device, seed: u64) -> Self {
        let device = device.clone().inner();
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let layout = cfg.layout(far_z);
        let net = MlpStack::new(1, &[layout.dim(), cfg.hidden, 1], &mut rng, &device.clone().autodiff());
        Self { optim: AdamConfig::new().init(), net, layout, cfg, device }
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

    /// Its input rows `[R, dim]` for rows `rows` of `obs`, encoding their far grids with `far`
    /// only where it sees the far latent.
    pub fn encode_inputs(&self, far: &GridEncoder, obs: &Observations, rows: &[usize]) -> Vec<f32> {
        let sees_latent = self.layout.features.iter().any(|f| matches!(f, Feature::FarLatent { .. }));
        let latents = if sees_latent { far.encode_rows(obs, rows) } else { Vec::new() };
        self.inputs(obs, rows, &latents)
    }

    /// Its input row for row `i` of `obs`, where L3 observed `l3_row` there: the far latent is
    /// taken from L3's row where L3 sees it, encoded with `far` otherwise.
    pub fn l3_inputs(&self, far: &GridEncoder, obs: &Observations, i: usize, l3_row: &[f32], l3: &ObsLayout) -> Vec<f32> {
        match l3.features[0] {
            Feature::FarLatent { z } => self.inputs(obs, &[i], &l3_row[..z]),
            _ => self.encode_inputs(far, obs, &[i]),
        }
    }

    /// Its input rows `[R, dim]` for rows `rows` of `obs`, whose far latents are `latents`
    /// `[R, z]` (empty where it does not see them).
    pub fn inputs(&self, obs: &Observations, rows: &[usize], latents: &[f32]) -> Vec<f32> {
        let mut out = Vec::with_capacity(rows.len() * self.dim());
        let (b, z) = (obs.beams, latents.len() / rows.len().max(1));
        for (k, &i) in rows.iter().enumerate() {
            let mut row =
                Row { latent: &latents[k * z..(k + 1) * z], ranges: &obs.ranges[i * b..(i + 1) * b], hits: &obs.hits[i * b..(i + 1) * b], ..Row::default() };
            self.layout.write(&mut row, &mut out);
        }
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
