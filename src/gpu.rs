//! The one wgpu device of a process: picked once, then shared by the GPU sensor and by
//! Burn's wgpu backend (see [`GpuContext::burn_device`]).

use anyhow::{Context, Result, bail};
use serde::Serialize;

/// Which adapters [`GpuContext::new`] may pick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AdapterChoice {
    /// Any Vulkan adapter, software ones (lavapipe) included: `--backend gpu`.
    Any,
    /// Only a hardware GPU: `--backend auto` falls back to the CPU backend without one.
    HardwareOnly,
}

/// The adapter's name and kind, as reported by `hrlnav bench`.
#[derive(Debug, Clone, Serialize, PartialEq, Eq)]
pub struct AdapterReport {
    pub name: String,
    /// `DiscreteGpu`, `IntegratedGpu`, `VirtualGpu`, `Cpu` (a software driver) or `Other`.
    #[serde(rename = "type")]
    pub device_type: String,
    pub driver: String,
}

/// An opened adapter, device and queue.
#[derive(Debug, Clone)]
pub struct GpuContext {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
}

/// Preference among adapters: discrete before integrated before virtual before software.
fn rank(t: wgpu::DeviceType) -> u8 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    }
}

pub fn is_hardware(t: wgpu::DeviceType) -> bool {
    rank(t) <= 2
}

impl GpuContext {
    /// Opens the best Vulkan adapter allowed by `choice`, with every feature and limit it
    /// offers (as Burn's own device setup requests them, so that Burn can share it).
    pub fn new(choice: AdapterChoice) -> Result<Self> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        desc.backends = wgpu::Backends::VULKAN;
        let instance = wgpu::Instance::new(desc);
        let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::VULKAN));
        let found: Vec<String> = adapters.iter().map(|a| describe(&a.get_info())).collect();
        let Some(adapter) = adapters
            .into_iter()
            .filter(|a| choice == AdapterChoice::Any || is_hardware(a.get_info().device_type))
            .min_by_key(|a| rank(a.get_info().device_type))
        else {
            let seen = if found.is_empty() { "none".to_string() } else { found.join(", ") };
            match choice {
                AdapterChoice::Any => bail!(
                    "no Vulkan adapter found for the GPU backend (adapters seen: {seen}); install a \
                     Vulkan driver (Debian: mesa-vulkan-drivers provides lavapipe) or use --backend cpu"
                ),
                AdapterChoice::HardwareOnly => bail!("no hardware GPU adapter (adapters seen: {seen})"),
            }
        };
        let features = adapter.features().difference(wgpu::Features::MAPPABLE_PRIMARY_BUFFERS);
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("hrlnav device"),
            required_features: features,
            required_limits: adapter.limits(),
            memory_hints: wgpu::MemoryHints::MemoryUsage,
            ..Default::default()
        }))
        .with_context(|| format!("opening device on {}", describe(&adapter.get_info())))?;
        Ok(Self { instance, adapter, device, queue })
    }

    pub fn report(&self) -> AdapterReport {
        let info = self.adapter.get_info();
        AdapterReport { name: info.name.clone(), device_type: format!("{:?}", info.device_type), driver: info.driver.clone() }
    }

    pub fn is_hardware(&self) -> bool {
        is_hardware(self.adapter.get_info().device_type)
    }
}

fn describe(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?})", info.name, info.device_type)
}
