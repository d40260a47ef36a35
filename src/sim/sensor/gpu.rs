//! The GPU sensor backend: the WGSL kernels in `shaders/` compute the scans and both grids
//! of many envs per dispatch, following the CPU reference ([`super::cpu::CpuSensor`])
//! operation for operation.
//!
//! Data flow per `sense` call:
//! 1. upload: poses of all envs (16 B each), the list of envs to sense, the parameters;
//! 2. `lidar` kernel, one invocation per (env, beam) → `ranges`, `hits`;
//! 3. `grid` kernel, one invocation per (env, far or near cell) → `far`, `near`;
//! 4. readback into [`Observations`] (unless [`GridReadback::Device`]).
//!
//! World geometry lives on the device in per-env slots of fixed capacity and is uploaded
//! only by [`SensorBackend::worlds_changed`], i.e. for envs that reset. Kinematics stay on
//! the CPU: they take about 2% of a CPU step, need the same per-env episode logic as
//! resets (which generate worlds on the CPU anyway), and keeping them there makes the
//! per-step upload just the poses.

use std::time::{Duration, Instant};

use anyhow::{Result, bail, ensure};
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::{DeviceGrids, GridTable, Observations, Rows, SensorBackend, SensorSpec, SensorTiming, heading};
use crate::gpu::{AdapterReport, GpuContext};
use crate::sim::robot::RobotState;
use crate::world::World;
use crate::world::geometry::Segment;

/// The kernels' source: `common.wgsl` (shared structs) prepended to each.
pub const LIDAR_WGSL: &str = concat!(include_str!("../../../shaders/common.wgsl"), include_str!("../../../shaders/lidar.wgsl"));
pub const GRID_WGSL: &str = concat!(include_str!("../../../shaders/common.wgsl"), include_str!("../../../shaders/grid.wgsl"));

/// Invocations per workgroup of both kernels (`WORKGROUP_SIZE` in common.wgsl).
pub const WORKGROUP_SIZE: u32 = 256;
/// WebGPU's limit on workgroups along one dispatch dimension.
const MAX_GROUPS_PER_DIMENSION: u32 = 65535;
/// Headroom of the per-env world slots over the largest world seen, so that later resets
/// rarely force a reallocation.
const SLOT_HEADROOM: f32 = 1.25;

/// `EnvWorld` in common.wgsl: one env's acceleration grid slot and target.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuEnvWorld {
    pub origin: [f32; 2],
    pub target_pos: [f32; 2],
    pub cell: f32,
    pub target_radius: f32,
    pub nx: u32,
    pub ny: u32,
    pub cell_base: u32,
    pub item_base: u32,
}

/// `Pose` in common.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuPose {
    pub position: [f32; 2],
    /// `(cos θ, sin θ)` from [`heading`], as the CPU backend uses it.
    pub heading: [f32; 2],
}

/// `GridCell` in common.wgsl: one entry of a [`GridTable`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuGridCell {
    pub beam: u32,
    pub r: f32,
}

/// `SenseParams` in common.wgsl (a uniform).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct SenseParams {
    pub row_count: u32,
    pub beams: u32,
    pub range_min: f32,
    pub range_max: f32,
    pub far_cells: u32,
    pub near_cells: u32,
    pub far_half_cell: f32,
    pub near_half_cell: f32,
}

/// Workgroups `(x, y)` covering `invocations`, as the kernels' `invocation_index` expects.
/// Rows are as long as the limit allows and as even as possible, so at most `y - 1` groups
/// have nothing to do.
pub fn dispatch_size(invocations: u32) -> (u32, u32) {
    let groups = invocations.div_ceil(WORKGROUP_SIZE).max(1);
    let y = groups.div_ceil(MAX_GROUPS_PER_DIMENSION);
    (groups.div_ceil(y), y)
}

/// Where the grids end up after `sense`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GridReadback {
    /// Scans and grids are copied into [`Observations`], like the CPU backend does.
    Host,
    /// Nothing is read back: scans and grids stay in device buffers for a learner on the
    /// same device ([`GpuSensor::grid_tensors`]); `Observations` keep their old contents.
    Device,
    /// Scans are read back (the agents' lidar features and the safety filter are host code,
    /// `[N, B]` is small); the grids stay on the device and reach `Observations::device` as
    /// Burn tensors on the shared device, one device-side copy per sense.
    Scans,
}

impl GridReadback {
    /// How many of the four outputs (ranges, hits, far, near) go through the host.
    fn outputs_read(self) -> usize {
        match self {
            GridReadback::Host => 4,
            GridReadback::Scans => 2,
            GridReadback::Device => 0,
        }
    }
}

/// Device buffers sized for one batch of `n` envs.
struct Batch {
    n: usize,
    /// Capacity of one env's slot in `cell_start` (u32s) and `items` (segments).
    cells_per_env: u32,
    items_per_env: u32,
    /// Indices of the envs to sense, `[n]` at most.
    rows: wgpu::Buffer,
    /// `[n]` [`GpuEnvWorld`].
    worlds: wgpu::Buffer,
    cell_start: wgpu::Buffer,
    items: wgpu::Buffer,
    /// `[n]` [`GpuPose`].
    poses: wgpu::Buffer,
    /// `[n, B]` f32 and u32.
    ranges: wgpu::Buffer,
    hits: wgpu::Buffer,
    /// `[n, 2, H, W]` f32.
    far: wgpu::Buffer,
    near: wgpu::Buffer,
    /// Host-visible copy target of the readback, laid out like the four outputs but with
    /// the sensed rows packed first; absent for [`GridReadback::Device`].
    staging: Option<wgpu::Buffer>,
    lidar_bind: wgpu::BindGroup,
    grid_bind: wgpu::BindGroup,
}

pub struct GpuSensor {
    spec: SensorSpec,
    ctx: GpuContext,
    readback: GridReadback,
    lidar: wgpu::ComputePipeline,
    grid: wgpu::ComputePipeline,
    /// The [`SenseParams`] uniform.
    params: wgpu::Buffer,
    /// `[B]` robot-frame beam directions, the CPU backend's table.
    beam_dirs: wgpu::Buffer,
    /// The far grid's [`GpuGridCell`]s, then the near grid's.
    table: wgpu::Buffer,
    base_params: SenseParams,
    batch: Option<Batch>,
    /// Host scratch for the rows list and the poses.
    row_list: Vec<u32>,
    poses: Vec<GpuPose>,
}

impl GpuSensor {
    pub fn new(spec: SensorSpec, ctx: GpuContext, readback: GridReadback) -> Result<Self> {
        let device = &ctx.device;
        let pipeline = |label: &str, source: &str, entry: &str| {
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor { label: Some(label), source: wgpu::ShaderSource::Wgsl(source.into()) });
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(label),
                layout: None,
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let lidar = pipeline("lidar kernel", LIDAR_WGSL, "lidar");
        let grid = pipeline("grid kernel", GRID_WGSL, "grid");

        let beam_dirs = spec.lidar.beam_directions();
        let far_table = GridTable::new(&spec.far, &spec.lidar);
        let near_table = GridTable::new(&spec.near, &spec.lidar);
        let table: Vec<GpuGridCell> = far_table.cells.iter().chain(&near_table.cells).map(|&(beam, r)| GpuGridCell { beam, r }).collect();
        let init = |label: &str, contents: &[u8], usage| device.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage });
        let beam_dirs = init("beam directions", bytemuck::cast_slice(&beam_dirs), wgpu::BufferUsages::STORAGE);
        let table = init("grid cell table", bytemuck::cast_slice(&table), wgpu::BufferUsages::STORAGE);
        let base_params = SenseParams {
            row_count: 0,
            beams: spec.lidar.beams,
            range_min: spec.lidar.range_min,
            range_max: spec.lidar.range_max,
            far_cells: spec.far.cells() as u32,
            near_cells: spec.near.cells() as u32,
            far_half_cell: far_table.half_cell,
            near_half_cell: near_table.half_cell,
        };
        let params = init("sense parameters", bytemuck::bytes_of(&base_params), wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST);
        Ok(Self { spec, ctx, readback, lidar, grid, params, beam_dirs, table, base_params, batch: None, row_list: Vec::new(), poses: Vec::new() })
    }

    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// The far and near grids of the last `sense`, `[N, 2, H, W]` each, as Burn tensors on
    /// the shared device ([`GpuContext::burn_device`]): one device-side copy per grid, no
    /// host memory.
    pub fn grid_tensors(&self) -> Result<(burn::Tensor<4>, burn::Tensor<4>)> {
        let Some(batch) = self.batch.as_ref() else { bail!("GPU sensor: no grids before the first sense") };
        let shape = |g: &super::GridSpec| [batch.n, super::GRID_CHANNELS, g.size as usize, g.size as usize];
        Ok((self.ctx.tensor_from_buffer(&batch.far, 0, shape(&self.spec.far))?, self.ctx.tensor_from_buffer(&batch.near, 0, shape(&self.spec.near))?))
    }

    /// Allocates the buffers of `n` envs whose world slots hold `cells_per_env` cell
    /// offsets and `items_per_env` segments.
    fn allocate(&self, n: usize, cells_per_env: u32, items_per_env: u32) -> Result<Batch> {
        let device = &self.ctx.device;
        let limits = device.limits();
        let beams = self.spec.lidar.beams as u64;
        let sizes = [
            ("world cell offsets", n as u64 * cells_per_env as u64 * 4),
            ("world segments", n as u64 * items_per_env as u64 * std::mem::size_of::<Segment>() as u64),
            ("ranges", n as u64 * beams * 4),
            ("far grids", n as u64 * self.spec.far.floats_per_env() as u64 * 4),
            ("near grids", n as u64 * self.spec.near.floats_per_env() as u64 * 4),
        ];
        for (what, bytes) in sizes {
            if bytes > limits.max_storage_buffer_binding_size || bytes > limits.max_buffer_size {
                bail!(
                    "{n} envs need {bytes} bytes of {what} in one buffer, more than the adapter allows \
                     ({} per binding, {} per buffer); use fewer envs",
                    limits.max_storage_buffer_binding_size,
                    limits.max_buffer_size
                );
            }
        }
        let storage = |label: &str, bytes: u64, extra: wgpu::BufferUsages| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(4),
                usage: wgpu::BufferUsages::STORAGE | extra,
                mapped_at_creation: false,
            })
        };
        let upload = wgpu::BufferUsages::COPY_DST;
        let output = wgpu::BufferUsages::COPY_SRC;
        let rows = storage("sensed env indices", n as u64 * 4, upload);
        let worlds = storage("env worlds", (n * std::mem::size_of::<GpuEnvWorld>()) as u64, upload);
        let cell_start = storage("world cell offsets", sizes[0].1, upload);
        let items = storage("world segments", sizes[1].1, upload);
        let poses = storage("robot poses", (n * std::mem::size_of::<GpuPose>()) as u64, upload);
        let ranges = storage("ranges", sizes[2].1, output);
        let hits = storage("hit classes", sizes[2].1, output);
        let far = storage("far grids", sizes[3].1, output);
        let near = storage("near grids", sizes[4].1, output);
        let staging = (self.readback.outputs_read() > 0).then(|| {
            let grids = if self.readback == GridReadback::Host { sizes[3].1 + sizes[4].1 } else { 0 };
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("observation readback"),
                size: sizes[2].1 * 2 + grids,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        });
        let bind = |label: &str, pipeline: &wgpu::ComputePipeline, buffers: &[&wgpu::Buffer]| {
            let entries: Vec<_> =
                buffers.iter().enumerate().map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() }).collect();
            device.create_bind_group(&wgpu::BindGroupDescriptor { label: Some(label), layout: &pipeline.get_bind_group_layout(0), entries: &entries })
        };
        // Binding order as declared in lidar.wgsl and grid.wgsl.
        let lidar_bind = bind("lidar bindings", &self.lidar, &[&self.params, &rows, &worlds, &cell_start, &items, &poses, &self.beam_dirs, &ranges, &hits]);
        let grid_bind = bind("grid bindings", &self.grid, &[&self.params, &rows, &self.table, &ranges, &hits, &far, &near]);
        Ok(Batch { n, cells_per_env, items_per_env, rows, worlds, cell_start, items, poses, ranges, hits, far, near, staging, lidar_bind, grid_bind })
    }

    fn upload_world(&self, batch: &Batch, i: usize, world: &World) {
        let queue = &self.ctx.queue;
        let accel = &world.accel;
        let header = GpuEnvWorld {
            origin: accel.origin.to_array(),
            target_pos: world.target.to_array(),
            cell: accel.cell,
            target_radius: world.target_radius,
            nx: accel.nx,
            ny: accel.ny,
            cell_base: i as u32 * batch.cells_per_env,
            item_base: i as u32 * batch.items_per_env,
        };
        queue.write_buffer(&batch.worlds, (i * std::mem::size_of::<GpuEnvWorld>()) as u64, bytemuck::bytes_of(&header));
        queue.write_buffer(&batch.cell_start, header.cell_base as u64 * 4, bytemuck::cast_slice(&accel.cell_start));
        if !accel.items.is_empty() {
            let offset = header.item_base as u64 * std::mem::size_of::<Segment>() as u64;
            queue.write_buffer(&batch.items, offset, bytemuck::cast_slice(&accel.items));
        }
    }

    /// Submits one kernel over `invocations` and waits for it.
    fn run_kernel(&self, label: &str, pipeline: &wgpu::ComputePipeline, bind: &wgpu::BindGroup, invocations: u32) -> Result<()> {
        let mut encoder = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(label), timestamp_writes: None });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, bind, &[]);
            let (x, y) = dispatch_size(invocations);
            pass.dispatch_workgroups(x, y, 1);
        }
        self.ctx.queue.submit([encoder.finish()]);
        self.wait()
    }

    fn wait(&self) -> Result<()> {
        self.ctx.device.poll(wgpu::PollType::Wait { submission_index: None, timeout: None })?;
        Ok(())
    }

    /// Copies the sensed rows' outputs into `obs` through the staging buffer: all four, or
    /// only the scans ([`GridReadback::outputs_read`]).
    fn read_back(&self, batch: &Batch, staging: &wgpu::Buffer, obs: &mut Observations) -> Result<()> {
        let n = batch.n as u64;
        let m = self.row_list.len();
        let read = self.readback.outputs_read();
        let widths = [obs.beams, obs.beams, obs.far_floats, obs.near_floats].map(|w| w as u64 * 4);
        let sources = [&batch.ranges, &batch.hits, &batch.far, &batch.near];
        let mut offsets = [0u64; 4];
        for k in 1..4 {
            offsets[k] = offsets[k - 1] + n * widths[k - 1];
        }
        let mut encoder = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
        for ((src, width), offset) in sources.iter().zip(widths).zip(offsets).take(read) {
            if m == batch.n {
                encoder.copy_buffer_to_buffer(src, 0, staging, offset, n * width);
            } else {
                for (k, &env) in self.row_list.iter().enumerate() {
                    encoder.copy_buffer_to_buffer(src, env as u64 * width, staging, offset + k as u64 * width, width);
                }
            }
        }
        self.ctx.queue.submit([encoder.finish()]);
        let used = offsets[read - 1] + n * widths[read - 1];
        let slice = staging.slice(..used);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.wait()?;
        rx.recv()??;
        {
            let view = slice.get_mapped_range()?;
            let block = |b: usize| &view[offsets[b] as usize..(offsets[b] + n * widths[b]) as usize];
            let ranges: &[f32] = bytemuck::cast_slice(block(0));
            let hits: &[u32] = bytemuck::cast_slice(block(1));
            let (b, f, nr) = (obs.beams, obs.far_floats, obs.near_floats);
            for (k, &env) in self.row_list.iter().enumerate() {
                let env = env as usize;
                obs.ranges[env * b..(env + 1) * b].copy_from_slice(&ranges[k * b..(k + 1) * b]);
                obs.hits[env * b..(env + 1) * b].copy_from_slice(&hits[k * b..(k + 1) * b]);
            }
            if read == 4 {
                let far: &[f32] = bytemuck::cast_slice(block(2));
                let near: &[f32] = bytemuck::cast_slice(block(3));
                for (k, &env) in self.row_list.iter().enumerate() {
                    let env = env as usize;
                    obs.far[env * f..(env + 1) * f].copy_from_slice(&far[k * f..(k + 1) * f]);
                    obs.near[env * nr..(env + 1) * nr].copy_from_slice(&near[k * nr..(k + 1) * nr]);
                }
            }
        }
        staging.unmap();
        Ok(())
    }
}

impl SensorBackend for GpuSensor {
    fn name(&self) -> String {
        let info = self.ctx.adapter.get_info();
        format!("gpu ({}, {:?})", info.name, info.device_type)
    }

    fn spec(&self) -> &SensorSpec {
        &self.spec
    }

    fn worlds_changed(&mut self, worlds: &[World], rows: Rows) -> Result<()> {
        let slot_need = |w: &World| (w.accel.cell_start.len() as u32, w.accel.items.len() as u32);
        let (cells, items) =
            (0..worlds.len()).filter(|&i| rows.contains(i)).map(|i| slot_need(&worlds[i])).fold((0, 0), |(c, s), (c2, s2)| (c.max(c2), s.max(s2)));
        let fits = self.batch.as_ref().is_some_and(|b| b.n == worlds.len() && cells <= b.cells_per_env && items <= b.items_per_env);
        if fits {
            let batch = self.batch.as_ref().expect("checked");
            for (i, w) in worlds.iter().enumerate().filter(|(i, _)| rows.contains(*i)) {
                self.upload_world(batch, i, w);
            }
        } else {
            // New size or a world too big for its slot: new slots for everyone.
            let (cells, items) = worlds.iter().map(slot_need).fold((cells, items), |(c, s), (c2, s2)| (c.max(c2), s.max(s2)));
            let grow = |x: u32| ((x as f32 * SLOT_HEADROOM).ceil() as u32).max(1);
            let batch = self.allocate(worlds.len(), grow(cells), grow(items))?;
            for (i, w) in worlds.iter().enumerate() {
                self.upload_world(&batch, i, w);
            }
            self.batch = Some(batch);
        }
        Ok(())
    }

    fn sense(&mut self, worlds: &[World], states: &[RobotState], rows: Rows, obs: &mut Observations) -> Result<SensorTiming> {
        let Some(batch) = self.batch.as_ref() else { bail!("GPU sensor: sense called before worlds_changed") };
        ensure!(batch.n == states.len() && worlds.len() == states.len(), "GPU sensor: worlds were uploaded for {} envs, not {}", batch.n, states.len());
        let t0 = Instant::now();
        self.row_list.clear();
        self.row_list.extend((0..states.len() as u32).filter(|&i| rows.contains(i as usize)));
        if self.row_list.is_empty() {
            return Ok(SensorTiming::default());
        }
        self.poses.clear();
        self.poses.extend(states.iter().map(|s| GpuPose { position: [s.x, s.y], heading: heading(s.theta).to_array() }));
        let queue = &self.ctx.queue;
        let m = self.row_list.len() as u32;
        queue.write_buffer(&batch.poses, 0, bytemuck::cast_slice(&self.poses));
        queue.write_buffer(&batch.rows, 0, bytemuck::cast_slice(&self.row_list));
        queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&SenseParams { row_count: m, ..self.base_params }));
        let p = &self.base_params;
        self.run_kernel("lidar", &self.lidar, &batch.lidar_bind, m * p.beams)?;
        let t1 = Instant::now();
        self.run_kernel("grids", &self.grid, &batch.grid_bind, m * (p.far_cells + p.near_cells))?;
        let t2 = Instant::now();
        let readback = match &batch.staging {
            Some(staging) => {
                self.read_back(batch, staging, obs)?;
                t2.elapsed()
            }
            None => Duration::ZERO,
        };
        if self.readback == GridReadback::Scans {
            let (far, near) = self.grid_tensors()?;
            obs.device = Some(DeviceGrids { far, near });
        }
        Ok(SensorTiming { raycast: t1 - t0, grids: t2 - t1, readback })
    }

    fn adapter(&self) -> Option<AdapterReport> {
        Some(self.ctx.report())
    }

    fn grids_on_host(&self) -> bool {
        self.readback == GridReadback::Host
    }
}
