//! Where a training run's learners run (`hrlnav train --device`, `[train] device`). On the
//! CPU, Burn's `flex` backend, with the simulator on its own reference backend. On the GPU,
//! Burn's wgpu backend on the very `wgpu::Device` the GPU sensor uses
//! ([`GpuContext::burn_device`]): encoders, the TD3 nets and `p3` run there, and the grids
//! reach the encoders as device tensors ([`GridReadback::Scans`]), and each learner mirrors
//! its replay there ([`crate::rl::td3::DeviceReplay`]: minibatches are gathered on the
//! device). Scans, latents, actions and episode flags cross to the host, where the
//! hierarchy's bookkeeping and its observation features live (and the replay rings that
//! checkpoints save).

use anyhow::Result;
use burn::tensor::Device;
use serde::{Deserialize, Serialize};

use crate::gpu::{AdapterChoice, GpuContext};
use crate::sim::sensor::gpu::GridReadback;

/// `--device` / `[train] device`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum DeviceKind {
    /// Burn's `flex` CPU backend and the CPU sensor: the reference, deterministic per seed
    /// for a given thread count.
    #[default]
    Cpu,
    /// Burn's wgpu backend and the GPU sensor on one Vulkan adapter, software ones (lavapipe)
    /// included; an error without one.
    Gpu,
    /// A hardware GPU if there is one, else the CPU (says which on stderr).
    Auto,
}

/// An opened learner device.
#[derive(Debug, Clone)]
pub struct TrainDevice {
    /// The plain Burn device every network of the run lives on.
    pub burn: Device,
    /// The wgpu context the sensor shares with Burn, on the GPU.
    pub gpu: Option<GpuContext>,
}

impl TrainDevice {
    pub fn cpu() -> Self {
        Self { burn: Device::flex(), gpu: None }
    }

    pub fn open(kind: DeviceKind) -> Result<Self> {
        let gpu = match kind {
            DeviceKind::Cpu => return Ok(Self::cpu()),
            DeviceKind::Gpu => GpuContext::new(AdapterChoice::Any)?,
            DeviceKind::Auto => match GpuContext::new(AdapterChoice::HardwareOnly) {
                Ok(ctx) => ctx,
                Err(e) => {
                    eprintln!("device auto: CPU ({e})");
                    return Ok(Self::cpu());
                }
            },
        };
        eprintln!("device: GPU {} (learners and sensor share it)", gpu.report().name);
        Ok(Self { burn: gpu.burn_device()?, gpu: Some(gpu) })
    }

    /// Which kind this is, as a run's config records it.
    pub fn kind(&self) -> DeviceKind {
        if self.gpu.is_some() { DeviceKind::Gpu } else { DeviceKind::Cpu }
    }

    /// How the training env's sensor hands over grids on this device.
    pub fn readback(&self) -> GridReadback {
        if self.gpu.is_some() { GridReadback::Scans } else { GridReadback::Host }
    }
}
