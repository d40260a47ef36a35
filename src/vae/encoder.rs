//! [`GridEncoder`]: a trained VAE's encoder, frozen, as the agents read it.

use anyhow::{Context, Result};
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::{Device, Tensor, TensorData};

use super::{EncoderNet, GridKind, TrainedVae, Vae, VaeConfig, conv};
use crate::sim::sensor::GRID_CHANNELS;

/// A frozen encoder for the agents: grids in host memory → `μ` in host memory, in batch, on
/// any device (flex or wgpu). On the flex device it encodes with [`conv::CpuEncoder`], whose
/// latents are within 1e-4 of Burn's (`tests/fast_encoder.rs`) at several times the speed.
pub struct GridEncoder {
    pub grid: GridKind,
    pub config: VaeConfig,
    vae: Vae,
    device: Device,
    cpu: Option<conv::CpuEncoder>,
}

impl GridEncoder {
    pub fn new(trained: TrainedVae, device: &Device) -> Self {
        let cpu = (*device == Device::flex()).then(|| conv::CpuEncoder::new(&trained.vae.encoder, &trained.vae.mu, &trained.config));
        Self { grid: trained.grid, config: trained.config, vae: trained.vae, device: device.clone(), cpu }
    }

    /// The shipped encoder of `kind` on `device`.
    pub fn shipped(kind: GridKind, device: &Device) -> Result<Self> {
        Ok(Self::new(TrainedVae::shipped(kind, device)?, device))
    }

    pub fn latent(&self) -> usize {
        self.config.latent
    }

    /// `grids: [N, 2, S, S]` flat → `[N, z]` flat.
    pub fn encode(&self, grids: &[f32]) -> Vec<f32> {
        let s = self.config.size;
        let n = grids.len() / (GRID_CHANNELS * s * s);
        assert_eq!(grids.len(), n * GRID_CHANNELS * s * s, "grids are [N, 2, {s}, {s}]");
        if let Some(cpu) = &self.cpu {
            return cpu.encode(grids);
        }
        self.latents(Tensor::<4>::from_data(TensorData::new(grids.to_vec(), [n, GRID_CHANNELS, s, s]), &self.device))
    }

    /// The same on a tensor already on this encoder's device (e.g. the GPU sensor's grids).
    /// A row's latent must not depend on the rows encoded beside it (the hierarchy's trainer
    /// reuses latents across batches, `Hierarchy::act`): the flex device's fast path gives
    /// that by construction; elsewhere a single grid goes through as a batch of two copies,
    /// since flex's matmul takes another kernel for one row, whose latent differs in the last
    /// bits.
    pub fn encode_tensor(&self, grids: Tensor<4>) -> Tensor<2> {
        if let Some(cpu) = &self.cpu {
            let n = grids.dims()[0];
            let latents = cpu.encode(&grids.into_data().try_into_vec::<f32>().expect("f32 grids"));
            return Tensor::from_data(TensorData::new(latents, [n, self.config.latent]), &self.device);
        }
        if grids.dims()[0] == 1 {
            return self.vae.encode(Tensor::cat(vec![grids.clone(), grids], 0)).narrow(0, 0, 1);
        }
        self.vae.encode(grids)
    }

    /// The latents `[R, z]` of rows `rows` of `obs`'s grids of this encoder's kind: gathered
    /// and encoded on the device where the grids live there (only the latents come back),
    /// gathered on the host otherwise.
    pub fn encode_rows(&self, obs: &crate::sim::sensor::Observations, rows: &[usize]) -> Vec<f32> {
        if rows.is_empty() {
            return Vec::new();
        }
        if let Some(grids) = self.device_grids(obs) {
            return self.latents(crate::sim::sensor::select_rows(grids, rows));
        }
        let (grids, width) = match self.grid {
            GridKind::Far => (&obs.far, obs.far_floats),
            GridKind::Near => (&obs.near, obs.near_floats),
        };
        self.encode(&crate::sim::sensor::gather(grids, width, rows))
    }

    /// The latents `[N, z]` of every row of `obs`.
    pub fn encode_all(&self, obs: &crate::sim::sensor::Observations) -> Vec<f32> {
        match (self.device_grids(obs), self.grid) {
            (Some(grids), _) => self.latents(grids.clone()),
            (None, GridKind::Far) => self.encode(&obs.far),
            (None, GridKind::Near) => self.encode(&obs.near),
        }
    }

    /// This encoder's grids of `obs` when they live on a device.
    fn device_grids<'a>(&self, obs: &'a crate::sim::sensor::Observations) -> Option<&'a Tensor<4>> {
        obs.device.as_ref().map(|d| match self.grid {
            GridKind::Far => &d.far,
            GridKind::Near => &d.near,
        })
    }

    /// A trainable copy of its encoder on `device` (an autodiff device): the same weights,
    /// loaded as a resumed VAE's are, so that they require gradients there.
    pub fn trainable(&self, device: &Device) -> Result<EncoderNet> {
        let mut store = BurnpackStore::from_bytes(None);
        self.vae.clone().save_into(&mut store).context("cannot pack the VAE")?;
        let mut vae = self.config.init(device);
        vae.load_from(&mut BurnpackStore::from_bytes(Some(store.get_bytes().context("cannot pack the VAE")?))).context("cannot copy the VAE")?;
        Ok(EncoderNet { convs: vae.encoder, mu: vae.mu, size: self.config.size })
    }

    /// The latents of grids on this encoder's device, read back.
    fn latents(&self, grids: Tensor<4>) -> Vec<f32> {
        if let Some(cpu) = &self.cpu {
            return cpu.encode(&grids.into_data().try_into_vec::<f32>().expect("f32 grids"));
        }
        self.encode_tensor(grids).into_data().try_into_vec::<f32>().expect("f32 latents")
    }
}
