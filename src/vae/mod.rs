//! Variational autoencoders of the local occupancy grids: the paper's features (§3), built
//! like NavRep's VAE. A grid `[N, 2, S, S]` (occupancy: free 0, unknown 0.5, occupied 1;
//! target: 0 or 1) passes four stride-2 convolutions to `μ` and `log σ²` of a `z`-dimensional
//! latent; transposed convolutions decode a latent into per-cell logits of the three
//! occupancy classes and of the target. The agents read the frozen encoder's `μ`
//! ([`GridEncoder`]), the far grid's for the top layer and the flat agent, the near grid's
//! for the middle layer.
//!
//! [`data`] collects grids from the simulator, [`train`] fits a VAE to them and measures
//! reconstruction quality ([`Quality`]).

pub mod command;
mod conv;
pub mod data;
pub mod encoder;
pub mod packed;
pub mod train;

use std::path::Path;

use anyhow::{Context, Result};
use burn::module::{Module, ModuleMapper, Param};
use burn::nn::conv::{Conv2d, Conv2dConfig, ConvTranspose2d, ConvTranspose2dConfig};
use burn::nn::{Linear, LinearConfig, PaddingConfig2d};
use burn::store::burn_pack::Bytes;
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::activation::{log_softmax, relu, softplus};
use burn::tensor::{Device, Tensor, TensorData};
use rand::Rng;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use crate::sim::sensor::{FREE, GRID_CHANNELS, OCCUPIED, UNKNOWN};
pub use encoder::GridEncoder;

/// Which of the two grids a VAE encodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum GridKind {
    /// 64×64 cells over ±10 m: the top layer's and the flat agent's view.
    Far,
    /// 32×32 cells over ±2 m: the middle layer's view.
    Near,
}

impl GridKind {
    pub fn name(self) -> &'static str {
        match self {
            GridKind::Far => "far",
            GridKind::Near => "near",
        }
    }
}

/// Decoder output channels: logits of free, unknown, occupied, then the target's logit.
pub const LOGIT_CHANNELS: usize = 4;
/// Stride-2 convolutions in the encoder (and transposed ones in the decoder).
pub const CONV_LAYERS: usize = 4;

/// Shape and loss of one VAE (`[model]` of `configs/vae-*.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VaeConfig {
    /// Grid side in cells (far 64, near 32); a multiple of 16, which four halvings need.
    pub size: usize,
    /// Latent dimensions (far 32, near 8: the paper's "four times smaller").
    pub latent: usize,
    /// Output channels of the four stride-2 encoder convolutions.
    pub channels: Vec<usize>,
    /// Input channels of the four transposed decoder convolutions, listed as `channels` is (the
    /// first feeds the last, full-size layer); leave out to mirror the encoder. Only training
    /// and the quality figures decode, so a wide decoder costs the agents nothing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decoder_channels: Option<Vec<usize>>,
    /// Side of every (transposed) convolution's kernel, even: 4 overlaps neighbours (NavRep),
    /// 2 tiles the input and costs a quarter of the multiplies.
    pub kernel: usize,
    /// Free-bits floor of the KL term, nats per latent dimension (NavRep: 0.5): below it the
    /// KL has no gradient, so the latent keeps that much information for free.
    pub kl_tolerance: f32,
    /// Weight of the KL term (β-VAE; 1 is the plain VAE): below 1 the latent may carry more
    /// of the walls' exact course, which the agents read from `μ` and never sample.
    #[serde(default = "one")]
    pub kl_weight: f32,
    /// Weight of an occupied cell's cross-entropy against a free or unknown one's. Walls are
    /// one-cell lines between free and unknown space; unweighted, a decoder unsure of a wall's
    /// exact cell draws the free-unknown edge and no wall at all.
    pub occupied_weight: f32,
    /// Weight of a target cell's cross-entropy against a non-target cell's: the pole fills
    /// about one cell in thousands, and unweighted it is cheaper to never draw it.
    pub target_weight: f32,
}

fn one() -> f32 {
    1.0
}

impl VaeConfig {
    pub fn validate(&self) -> Result<()> {
        anyhow::ensure!(self.size >= 16 && self.size.is_multiple_of(16), "field `model.size` must be a multiple of 16, got {}", self.size);
        anyhow::ensure!(self.latent > 0, "field `model.latent` must be >= 1");
        anyhow::ensure!(
            self.channels.len() == CONV_LAYERS && self.channels.iter().all(|&c| c > 0),
            "field `model.channels` must list {CONV_LAYERS} positive widths"
        );
        if let Some(d) = &self.decoder_channels {
            anyhow::ensure!(d.len() == CONV_LAYERS && d.iter().all(|&c| c > 0), "field `model.decoder_channels` must list {CONV_LAYERS} positive widths");
        }
        anyhow::ensure!(self.kl_weight > 0.0 && self.kl_weight.is_finite(), "field `model.kl_weight` must be > 0");
        anyhow::ensure!(self.kernel >= 2 && self.kernel.is_multiple_of(2), "field `model.kernel` must be even and >= 2, got {}", self.kernel);
        anyhow::ensure!(self.kl_tolerance >= 0.0, "field `model.kl_tolerance` must be >= 0");
        anyhow::ensure!(self.occupied_weight > 0.0, "field `model.occupied_weight` must be > 0");
        anyhow::ensure!(self.target_weight > 0.0, "field `model.target_weight` must be > 0");
        Ok(())
    }

    /// Side of the encoder's last feature map.
    fn base(&self) -> usize {
        self.size >> CONV_LAYERS
    }

    /// Floats of the encoder's flattened output.
    fn flat(&self) -> usize {
        self.channels[CONV_LAYERS - 1] * self.base() * self.base()
    }

    /// The decoder's widths, as `channels` lists the encoder's.
    fn decoder_widths(&self) -> &[usize] {
        self.decoder_channels.as_deref().unwrap_or(&self.channels)
    }

    /// A fresh VAE whose initial weights are drawn from `rng` (see [`SeededInit`]).
    pub fn init_seeded(&self, device: &Device, rng: &mut Pcg64Mcg) -> Vae {
        self.init(device).map(&mut SeededInit { rng })
    }

    /// A VAE of this shape with Burn's own (lazy, globally seeded) initial weights, to load
    /// trained weights into.
    pub fn init(&self, device: &Device) -> Vae {
        let pad = (self.kernel - 2) / 2;
        let k = [self.kernel, self.kernel];
        let widths: Vec<usize> = [&[GRID_CHANNELS][..], &self.channels].concat();
        let encoder = widths
            .windows(2)
            .map(|w| Conv2dConfig::new([w[0], w[1]], k).with_stride([2, 2]).with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad)).init(device))
            .collect();
        let mut back: Vec<usize> = self.decoder_widths().iter().rev().copied().collect();
        back.push(LOGIT_CHANNELS);
        let decoder = back.windows(2).map(|w| ConvTranspose2dConfig::new([w[0], w[1]], k).with_stride([2, 2]).with_padding([pad, pad]).init(device)).collect();
        let base_channels = back[0];
        Vae {
            encoder,
            mu: LinearConfig::new(self.flat(), self.latent).init(device),
            log_var: LinearConfig::new(self.flat(), self.latent).init(device),
            decoder_in: LinearConfig::new(self.latent, base_channels * self.base() * self.base()).init(device),
            decoder,
            base: self.base(),
            base_channels,
        }
    }
}

/// `module` with its parameters drawn by [`SeededInit`] from `rng`.
pub(crate) fn seeded<M: Module>(module: M, rng: &mut Pcg64Mcg) -> M {
    module.map(&mut SeededInit { rng })
}

/// Draws every weight from `U(−1/√fan_in, 1/√fan_in)` (PyTorch's default for convolutions
/// and linear layers) and sets every bias to zero, from one RNG in module order. Burn draws
/// initial parameters lazily, at first use, from a global RNG that parallel tests and other
/// models share, so its own initialisation is not fixed by a seed.
struct SeededInit<'a> {
    rng: &'a mut Pcg64Mcg,
}

impl ModuleMapper for SeededInit<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let shape = param.lazy_shape();
        // Weights: linear `[in, out]`, convolution `[out, in, k, k]`, transposed convolution
        // `[in, out, k, k]` (whose fan-in PyTorch also takes from the second dimension).
        let fan_in = match shape.len() {
            2 => shape[0],
            4 => shape[1] * shape[2] * shape[3],
            _ => 0,
        };
        let bound = if fan_in > 0 { 1.0 / (fan_in as f32).sqrt() } else { 0.0 };
        let values: Vec<f32> = (0..shape.num_elements()).map(|_| if bound > 0.0 { self.rng.random_range(-bound..bound) } else { 0.0 }).collect();
        param.map(|t| {
            let fresh = Tensor::from_data(TensorData::new(values, shape.clone()), &t.device());
            if t.is_require_grad() { fresh.require_grad() } else { fresh }
        })
    }
}

/// The VAE; see the module docs for the architecture.
#[derive(Module, Debug)]
pub struct Vae {
    encoder: Vec<Conv2d>,
    mu: Linear,
    log_var: Linear,
    decoder_in: Linear,
    decoder: Vec<ConvTranspose2d>,
    /// Side and channels of the encoder's last feature map, where the decoder starts.
    base: usize,
    base_channels: usize,
}

/// The encoder's convolutions over `grids: [N, 2, S, S]`, flattened: `[N, flat]`.
fn conv_features(convs: &[Conv2d], grids: Tensor<4>) -> Tensor<2> {
    convs.iter().fold(grids, |x, conv| relu(conv.forward(x))).flatten(1, 3)
}

/// A VAE's encoder alone, `grids → μ`, as a module of its own: Fig. 4's concurrent setup,
/// where the top layer's critic loss keeps training it ([`GridEncoder::trainable`]).
#[derive(Module, Debug)]
pub struct EncoderNet {
    convs: Vec<Conv2d>,
    mu: Linear,
    /// Cells per side of the grids it reads.
    pub size: usize,
}

impl EncoderNet {
    /// `grids: [N, 2, S, S]` → `μ: [N, z]`, as [`Vae::encode`].
    pub fn forward(&self, grids: Tensor<4>) -> Tensor<2> {
        self.mu.forward(conv_features(&self.convs, grids))
    }

    /// Floats of `μ`.
    pub fn latent(&self) -> usize {
        self.mu.weight.dims()[1]
    }
}

/// What one forward pass gives.
pub struct VaeOutput {
    /// `[N, z]`
    pub mu: Tensor<2>,
    /// `[N, z]`
    pub log_var: Tensor<2>,
    /// `[N, 4, S, S]`: see [`LOGIT_CHANNELS`].
    pub logits: Tensor<4>,
}

/// The loss of one batch, averaged over grids.
pub struct VaeLoss {
    /// Weighted cross-entropy of the cell classes plus weighted target cross-entropy, summed
    /// over cells: `[1]`.
    pub recon: Tensor<1>,
    /// KL divergence from the unit Gaussian, summed over latent dimensions: `[1]`.
    pub kl: Tensor<1>,
    /// `recon + kl_weight · max(kl, kl_tolerance · z)`: `[1]`.
    pub total: Tensor<1>,
}

impl Vae {
    /// `grids: [N, 2, S, S]` → `(μ, log σ²)`, each `[N, z]`.
    pub fn encode_dist(&self, grids: Tensor<4>) -> (Tensor<2>, Tensor<2>) {
        let h = conv_features(&self.encoder, grids);
        (self.mu.forward(h.clone()), self.log_var.forward(h))
    }

    /// `grids: [N, 2, S, S]` → `μ: [N, z]`, the features the agents see.
    pub fn encode(&self, grids: Tensor<4>) -> Tensor<2> {
        self.encode_dist(grids).0
    }

    /// `z: [N, z]` → logits `[N, 4, S, S]`.
    pub fn decode(&self, z: Tensor<2>) -> Tensor<4> {
        let n = z.dims()[0];
        let h = relu(self.decoder_in.forward(z)).reshape([n, self.base_channels, self.base, self.base]);
        let last = self.decoder.len() - 1;
        self.decoder.iter().enumerate().fold(h, |x, (i, conv)| {
            let y = conv.forward(x);
            if i < last { relu(y) } else { y }
        })
    }

    /// Encodes, samples `z = μ + σ·ε` with the given standard normal `eps: [N, z]`, decodes.
    pub fn forward(&self, grids: Tensor<4>, eps: Tensor<2>) -> VaeOutput {
        let (mu, log_var) = self.encode_dist(grids);
        let z = mu.clone() + log_var.clone().mul_scalar(0.5).exp() * eps;
        VaeOutput { logits: self.decode(z), mu, log_var }
    }

    /// Decodes `μ` itself: the reconstruction the quality figures are measured on.
    pub fn reconstruct(&self, grids: Tensor<4>) -> Tensor<4> {
        self.decode(self.encode(grids))
    }
}

/// The VAE objective for `out` decoded from `grids: [N, 2, S, S]`.
pub fn loss(out: &VaeOutput, grids: Tensor<4>, cfg: &VaeConfig) -> VaeLoss {
    let [n, _, _, _] = grids.dims();
    let occupancy = grids.clone().narrow(1, 0, 1);
    let class = Tensor::cat(
        vec![
            occupancy.clone().lower_elem(UNKNOWN * 0.5).float(),
            occupancy.clone().equal_elem(UNKNOWN).float(),
            occupancy.greater_elem((UNKNOWN + OCCUPIED) * 0.5).float().mul_scalar(cfg.occupied_weight),
        ],
        1,
    );
    let log_p = log_softmax(out.logits.clone().narrow(1, 0, 3), 1);
    let cross_entropy = (class * log_p).sum().neg();
    let target = grids.narrow(1, 1, 1);
    let x = out.logits.clone().narrow(1, 3, 1);
    // Binary cross-entropy with logits: −log σ(x) = softplus(−x), −log(1 − σ(x)) = softplus(x).
    let target_ce = (target.clone().mul_scalar(cfg.target_weight) * softplus(x.clone().neg(), 1.0) + target.neg().add_scalar(1.0) * softplus(x, 1.0)).sum();
    let recon = (cross_entropy + target_ce).div_scalar(n as f32);
    let lv = out.log_var.clone();
    let kl = (lv.clone().exp() + out.mu.clone().square() - lv - 1.0).sum().mul_scalar(0.5).div_scalar(n as f32);
    let total = recon.clone() + kl.clone().clamp_min(cfg.kl_tolerance * cfg.latent as f32).mul_scalar(cfg.kl_weight);
    VaeLoss { recon, kl, total }
}

/// Reconstruction quality summed over many grids: occupied cells' intersection over union,
/// target cells' recall (and precision, so that recall cannot be bought by painting the
/// target everywhere), and the share of cells whose class is right.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Quality {
    pub grids: usize,
    occupied_both: u64,
    occupied_either: u64,
    /// Occupied input cells with an occupied reconstructed cell within one cell (8-neighbourhood).
    occupied_found_1cell: u64,
    occupied_true: u64,
    occupied_predicted: u64,
    /// Occupied reconstructed cells with no occupied input cell within one cell.
    occupied_stray_1cell: u64,
    target_true: u64,
    target_predicted: u64,
    target_both: u64,
    cells_right: u64,
    cells: u64,
}

impl Quality {
    /// Adds `grids: [N, 2, S, S]` and their decoded `logits: [N, 4, S, S]`, both flat.
    pub fn add(&mut self, grids: &[f32], logits: &[f32], size: usize) {
        let cells = size * size;
        assert_eq!(grids.len() % (GRID_CHANNELS * cells), 0, "grids are [N, 2, S, S]");
        let n = grids.len() / (GRID_CHANNELS * cells);
        assert_eq!(logits.len(), n * LOGIT_CHANNELS * cells, "logits are [N, 4, S, S]");
        let (mut truth_occ, mut pred_occ) = (vec![false; cells], vec![false; cells]);
        for (g, l) in grids.chunks_exact(GRID_CHANNELS * cells).zip(logits.chunks_exact(LOGIT_CHANNELS * cells)) {
            for c in 0..cells {
                let truth = occupancy_class(g[c]);
                let (predicted, p_tgt) = decoded_cell(l, cells, c);
                let (t_occ, p_occ) = (truth == 2, predicted == 2);
                (truth_occ[c], pred_occ[c]) = (t_occ, p_occ);
                self.occupied_both += (t_occ && p_occ) as u64;
                self.occupied_either += (t_occ || p_occ) as u64;
                self.cells_right += (truth == predicted) as u64;
                let t_tgt = g[cells + c] > 0.5;
                self.target_true += t_tgt as u64;
                self.target_predicted += p_tgt as u64;
                self.target_both += (t_tgt && p_tgt) as u64;
            }
            // The tolerant counts need the whole grid's occupancy, hence a second pass.
            for c in 0..cells {
                if truth_occ[c] {
                    self.occupied_true += 1;
                    self.occupied_found_1cell += any_within_one_cell(&pred_occ, size, c) as u64;
                }
                if pred_occ[c] {
                    self.occupied_predicted += 1;
                    self.occupied_stray_1cell += !any_within_one_cell(&truth_occ, size, c) as u64;
                }
            }
            self.cells += cells as u64;
        }
        self.grids += n;
    }

    /// `None` when nothing was counted (e.g. no target in any input).
    fn ratio(a: u64, b: u64) -> Option<f64> {
        (b > 0).then(|| a as f64 / b as f64)
    }

    /// Occupied cells in both input and reconstruction over those in either.
    pub fn occupied_iou(&self) -> Option<f64> {
        Self::ratio(self.occupied_both, self.occupied_either)
    }

    /// Occupied IoU where a wall drawn one cell off counts as found: occupied input cells with
    /// an occupied reconstructed cell in their 3×3 neighbourhood, over all occupied input cells
    /// plus the reconstructed occupied cells with none in theirs. 1 exactly when every wall is
    /// drawn and nothing is drawn more than a cell from a wall; a blurred wall three cells
    /// thick still scores 1 (the strict [`Quality::occupied_iou`] does not).
    pub fn occupied_iou_1cell(&self) -> Option<f64> {
        Self::ratio(self.occupied_found_1cell, self.occupied_true + self.occupied_stray_1cell)
    }

    /// Occupied input cells the reconstruction draws in the same cell: below the precision,
    /// the decoder draws walls too thin or misses them; above it, too thick.
    pub fn occupied_recall(&self) -> Option<f64> {
        Self::ratio(self.occupied_both, self.occupied_true)
    }

    /// Occupied reconstructed cells that are occupied in the input.
    pub fn occupied_precision(&self) -> Option<f64> {
        Self::ratio(self.occupied_both, self.occupied_predicted)
    }

    /// Target cells of the input that the reconstruction marks as target.
    pub fn target_recall(&self) -> Option<f64> {
        Self::ratio(self.target_both, self.target_true)
    }

    /// Target cells of the reconstruction that are target cells of the input.
    pub fn target_precision(&self) -> Option<f64> {
        Self::ratio(self.target_both, self.target_predicted)
    }

    pub fn cell_accuracy(&self) -> Option<f64> {
        Self::ratio(self.cells_right, self.cells)
    }
}

/// Whether `grid` (`size × size`, row-major) is set in cell `c` or one of its 8 neighbours.
fn any_within_one_cell(grid: &[bool], size: usize, c: usize) -> bool {
    let (x, y) = ((c % size) as isize, (c / size) as isize);
    (-1..=1).any(|dy| {
        (-1..=1).any(|dx| {
            let (nx, ny) = (x + dx, y + dy);
            (0..size as isize).contains(&nx) && (0..size as isize).contains(&ny) && grid[ny as usize * size + nx as usize]
        })
    })
}

/// The reconstruction of cell `c` from one grid's logits `[4, S, S]` (`cells = S²`): its
/// most likely occupancy class and whether it is more likely target than not.
fn decoded_cell(logits: &[f32], cells: usize, c: usize) -> (usize, bool) {
    let scores = [logits[c], logits[cells + c], logits[2 * cells + c]];
    let class = (0..3).fold(0, |best, k| if scores[k] > scores[best] { k } else { best });
    (class, logits[3 * cells + c] > 0.0)
}

/// Logits `[N, 4, S, S]` → the reconstructed grids `[N, 2, S, S]`, in the sensor's values.
pub fn decode_grids(logits: &[f32], size: usize) -> Vec<f32> {
    let cells = size * size;
    let mut out = Vec::with_capacity(logits.len() / LOGIT_CHANNELS * GRID_CHANNELS);
    for l in logits.chunks_exact(LOGIT_CHANNELS * cells) {
        let decoded: Vec<(usize, bool)> = (0..cells).map(|c| decoded_cell(l, cells, c)).collect();
        out.extend(decoded.iter().map(|&(class, _)| class_value(class)));
        out.extend(decoded.iter().map(|&(_, target)| target as u8 as f32));
    }
    out
}

/// The sensor's occupancy value of class 0 free, 1 unknown, 2 occupied.
pub fn class_value(class: usize) -> f32 {
    [FREE, UNKNOWN, OCCUPIED][class.min(2)]
}

/// 0 free, 1 unknown, 2 occupied.
pub fn occupancy_class(value: f32) -> usize {
    if value < UNKNOWN * 0.5 {
        0
    } else if value > (UNKNOWN + OCCUPIED) * 0.5 {
        2
    } else {
        1
    }
}

/// Value of the `format` metadata entry of a VAE weights file.
pub const WEIGHTS_FORMAT: &str = "hrlnav-vae-weights/1";

/// The weights `hrlnav train-vae` produced with `configs/vae-far.toml` and
/// `configs/vae-near.toml` (reproduced by the README's commands), embedded so that agents
/// need no pretraining step.
pub fn shipped_weights(kind: GridKind) -> &'static [u8] {
    match kind {
        GridKind::Far => include_bytes!("../../weights/vae-far.bpk"),
        GridKind::Near => include_bytes!("../../weights/vae-near.bpk"),
    }
}

/// A trained VAE with its config, as stored in a weights file (a burnpack: tensor `vae`
/// holds the module pack, metadata `format`, `grid` and `config`).
pub struct TrainedVae {
    pub grid: GridKind,
    pub config: VaeConfig,
    pub vae: Vae,
}

impl TrainedVae {
    /// The weights file's bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let mut store = BurnpackStore::from_bytes(None);
        self.vae.save_into(&mut store).context("cannot pack the VAE")?;
        let module = store.get_bytes().context("cannot pack the VAE")?;
        let tensor = burn::store::burn_pack::Tensor::new("vae".into(), burn::store::burn_pack::DType::U8, vec![module.len()], None, module);
        burn::store::burn_pack::Writer::new(vec![tensor])
            .with_metadata("format", WEIGHTS_FORMAT)
            .with_metadata("grid", self.grid.name())
            .with_metadata("config", &serde_json::to_string(&self.config)?)
            .into_bytes()
            .map(|b| b.to_vec())
            .context("cannot encode the weights")
    }

    /// Parses a weights file's bytes onto `device`; `origin` names it in errors.
    pub fn from_bytes(raw: &[u8], device: &Device, origin: &str) -> Result<Self> {
        Self::parse(raw, device).with_context(|| format!("cannot load VAE weights {origin}"))
    }

    /// Reads a weights file.
    pub fn load(path: &Path, device: &Device) -> Result<Self> {
        let raw = std::fs::read(path).with_context(|| format!("cannot read VAE weights {}", path.display()))?;
        Self::from_bytes(&raw, device, &path.display().to_string())
    }

    /// The shipped weights of `kind` on `device`.
    pub fn shipped(kind: GridKind, device: &Device) -> Result<Self> {
        Self::from_bytes(shipped_weights(kind), device, &format!("(shipped, {})", kind.name()))
    }

    fn parse(raw: &[u8], device: &Device) -> Result<Self> {
        let reader = crate::fsutil::read_burnpack(raw.to_vec(), WEIGHTS_FORMAT)?;
        let meta = |key: &str| reader.metadata().get(key).with_context(|| format!("no `{key}` entry"));
        let grid: GridKind = serde_json::from_value(serde_json::Value::String(meta("grid")?.clone())).context("invalid `grid` entry")?;
        let config: VaeConfig = serde_json::from_str(meta("config")?).context("invalid `config` entry")?;
        config.validate()?;
        let mut vae = config.init(device);
        let module = reader.tensor_data("vae").context("cannot read entry `vae`")?;
        vae.load_from(&mut BurnpackStore::from_bytes(Some(Bytes::from_bytes_vec(module)))).context("entry `vae` does not fit its config")?;
        Ok(Self { grid, config, vae })
    }
}
