//! The one wgpu device of a process: picked once, then shared by the GPU sensor and by
//! Burn's wgpu backend ([`GpuContext::burn_device`]), so that simulator buffers become
//! Burn tensors with one device-side copy and no trip through host memory
//! ([`GpuContext::tensor_from_buffer`]).

use std::sync::{Arc, Mutex};

use anyhow::{Context, Result, anyhow, bail, ensure};
use burn::Tensor;
use burn::backend::Cube;
use burn::backend::wgpu::CubeTensor;
use burn::cubecl::wgpu::{AutoCompiler, WgpuServer};
use burn::tensor::wgpu::WgpuSetup;
use burn::tensor::{DType, Device};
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
    /// Burn's handle on this device, registered once on first use (Burn does not detect
    /// a second registration of the same handles).
    burn: Arc<Mutex<Option<Device>>>,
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
        Ok(Self { instance, adapter, device, queue, burn: Arc::default() })
    }

    pub fn report(&self) -> AdapterReport {
        let info = self.adapter.get_info();
        AdapterReport { name: info.name.clone(), device_type: format!("{:?}", info.device_type), driver: info.driver.clone() }
    }

    pub fn is_hardware(&self) -> bool {
        is_hardware(self.adapter.get_info().device_type)
    }

    /// Burn's wgpu device running on this very `wgpu::Device` and `Queue`.
    pub fn burn_device(&self) -> Result<Device> {
        let mut slot = self.burn.lock().expect("burn device lock");
        if let Some(device) = slot.as_ref() {
            return Ok(device.clone());
        }
        let setup = WgpuSetup {
            instance: self.instance.clone(),
            adapter: self.adapter.clone(),
            device: self.device.clone(),
            queue: self.queue.clone(),
            backend: self.adapter.get_info().backend,
        };
        let device = Device::wgpu_options().setup(setup).init().map_err(|e| anyhow!("sharing the simulator's wgpu device with Burn: {e}"))?;
        Ok(slot.insert(device).clone())
    }

    /// A new f32 tensor of `shape` on [`Self::burn_device`], filled from `src` (starting at
    /// byte `src_offset`) by one buffer-to-buffer copy on the shared queue.
    ///
    /// Ordering: Burn's pending work is flushed first, so none of it can run after the copy
    /// into memory it may have just released; every later Burn submission runs after the copy
    /// because both use the same queue.
    pub fn tensor_from_buffer<const D: usize>(&self, src: &wgpu::Buffer, src_offset: u64, shape: [usize; D]) -> Result<Tensor<D>> {
        let device = self.burn_device()?;
        let bytes = shape.iter().product::<usize>() as u64 * 4;
        ensure!(src_offset + bytes <= src.size(), "copying {bytes} bytes at {src_offset} from a buffer of {}", src.size());
        let tensor = Tensor::<D>::empty(shape, (&device, DType::F32));
        let primitive: CubeTensor = tensor.try_into_primitive::<Cube>().map_err(|_| anyhow!("the shared Burn device is not a cubecl (wgpu) device"))?;
        ensure!(primitive.is_contiguous(), "a fresh Burn tensor is expected to be contiguous");
        let managed = primitive
            .client
            .get_resource::<WgpuServer<AutoCompiler>>(primitive.handle.clone())
            .map_err(|e| anyhow!("locating the Burn tensor's buffer: {e:?}"))?;
        let target = managed.resource();
        ensure!(target.size >= bytes, "Burn allocated {} bytes for {bytes}", target.size);
        primitive.client.flush().map_err(|e| anyhow!("flushing Burn's queue: {e:?}"))?;
        let mut encoder = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("buffer to Burn tensor") });
        encoder.copy_buffer_to_buffer(src, src_offset, &target.buffer, target.offset, bytes);
        self.queue.submit([encoder.finish()]);
        drop(managed);
        Ok(Tensor::from_primitive::<Cube>(primitive))
    }
}

fn describe(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?})", info.name, info.device_type)
}
