//! The sensor: a 2D lidar and the robot-centric occupancy grids built from its scan.
//!
//! [`SensorBackend`] is what the simulator calls; [`cpu::CpuSensor`] is the reference
//! implementation. The scan and grid formulation below (beam angles, the cell → beam table,
//! [`cell_state`]) is the single definition every backend follows.
//!
//! Layouts, all row-major `f32`/`u32` and shaped `[N, …]` for N envs:
//! - `ranges [N, B]`: metres, in `[range_min, range_max]`; `range_max` when nothing is hit.
//! - `hits [N, B]`: [`HitClass`] as `u32`.
//! - `far [N, 2, H, W]`, `near [N, 2, H, W]`: channel 0 occupancy ([`FREE`], [`UNKNOWN`],
//!   [`OCCUPIED`]), channel 1 target (1 where an occupied cell is the pole). Robot frame:
//!   heading = +x = towards column W-1; row 0 is the +y (left) edge, so the grid reads as
//!   a map seen from above with the robot facing right, at the centre.

pub mod cpu;
pub mod gpu;

use std::time::Duration;

use anyhow::{Result, bail};
use glam::Vec2;

use crate::config::{BackendKind, BeamLayout, Config, GridConfig, LidarConfig};
use crate::gpu::{AdapterChoice, AdapterReport, GpuContext};
use crate::sim::robot::RobotState;
use crate::world::World;

/// What a beam hit: the pole is recognisable from the sensor alone (like lidar intensity).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HitClass {
    None = 0,
    Wall = 1,
    Target = 2,
}

pub const FREE: f32 = 0.0;
pub const UNKNOWN: f32 = 0.5;
pub const OCCUPIED: f32 = 1.0;
/// Channels per grid: occupancy and target.
pub const GRID_CHANNELS: usize = 2;

/// A lidar configured like a ROS `LaserScan`: beam `k` points at
/// `angle_min + k * angle_increment` in the robot frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LidarSpec {
    pub angle_min: f32,
    pub angle_increment: f32,
    pub beams: u32,
    pub range_min: f32,
    pub range_max: f32,
    /// The beams cover the full circle, so beam angles wrap around.
    pub full_circle: bool,
}

impl LidarSpec {
    /// From `[lidar]`, its beams laid out as [`LidarConfig::layout`] says.
    pub fn from_config(c: &LidarConfig) -> Result<Self> {
        let BeamLayout { beams, angle_increment, full_circle } = c.layout()?;
        Ok(Self { angle_min: c.angle_min, angle_increment, beams, range_min: c.range_min, range_max: c.range_max, full_circle })
    }

    pub fn beam_angle(&self, k: u32) -> f32 {
        self.angle_min + k as f32 * self.angle_increment
    }

    /// Robot-frame unit direction of every beam: the table all backends rotate.
    pub fn beam_directions(&self) -> Vec<Vec2> {
        (0..self.beams).map(|k| Vec2::from_angle(self.beam_angle(k))).collect()
    }

    /// The beam nearest to robot-frame angle `phi`, if `phi` lies within the scan.
    pub fn beam_of_angle(&self, phi: f32) -> Option<u32> {
        let tau = std::f32::consts::TAU;
        let rel = (phi - self.angle_min).rem_euclid(tau);
        let k = (rel / self.angle_increment).round() as i64;
        if self.full_circle {
            Some(k.rem_euclid(self.beams as i64) as u32)
        } else if k < self.beams as i64 {
            Some(k as u32)
        } else {
            // Just below angle_min: the first beam is still the nearest within half a step.
            (((rel - tau) / self.angle_increment).round() == 0.0).then_some(0)
        }
    }
}

/// An occupancy grid's geometry: `size × size` cells over `[-extent, extent]²`, robot frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    pub size: u32,
    pub extent: f32,
}

impl GridSpec {
    pub fn from_config(c: &GridConfig) -> Self {
        Self { size: c.size, extent: c.extent }
    }

    pub fn cell_size(&self) -> f32 {
        2.0 * self.extent / self.size as f32
    }

    pub fn cells(&self) -> usize {
        (self.size * self.size) as usize
    }

    /// Floats per env: `[2, size, size]`.
    pub fn floats_per_env(&self) -> usize {
        GRID_CHANNELS * self.cells()
    }

    /// Robot-frame centre of the cell at `row`, `col`.
    pub fn cell_center(&self, row: u32, col: u32) -> Vec2 {
        let c = self.cell_size();
        Vec2::new(-self.extent + (col as f32 + 0.5) * c, self.extent - (row as f32 + 0.5) * c)
    }
}

/// Marks a cell whose direction lies outside the scan.
pub const NO_BEAM: u32 = u32::MAX;

/// The precomputed cell → polar → beam mapping of one grid, shared by all envs because
/// the grid lives in the robot frame.
#[derive(Debug, Clone)]
pub struct GridTable {
    /// Per cell (row-major): nearest beam (or [`NO_BEAM`]) and distance from the robot, m.
    pub cells: Vec<(u32, f32)>,
    /// Half a cell's side, m: the tolerance within which a hit makes a cell occupied.
    pub half_cell: f32,
}

impl GridTable {
    pub fn new(grid: &GridSpec, lidar: &LidarSpec) -> Self {
        let mut cells = Vec::with_capacity(grid.cells());
        for row in 0..grid.size {
            for col in 0..grid.size {
                let c = grid.cell_center(row, col);
                let beam = lidar.beam_of_angle(c.y.atan2(c.x)).unwrap_or(NO_BEAM);
                cells.push((beam, c.length()));
            }
        }
        Self { cells, half_cell: grid.cell_size() / 2.0 }
    }
}

/// The state of a cell at distance `r` whose nearest beam returned `range` and `class`:
/// `(occupancy, target)`. Free in front of the return, occupied within half a cell of a
/// hit, unknown behind it, beyond `range_max` and outside the scan.
#[inline]
pub fn cell_state(r: f32, half_cell: f32, range: f32, class: u32) -> (f32, f32) {
    if r < range - half_cell {
        (FREE, 0.0)
    } else if class != HitClass::None as u32 && r <= range + half_cell {
        (OCCUPIED, if class == HitClass::Target as u32 { 1.0 } else { 0.0 })
    } else {
        (UNKNOWN, 0.0)
    }
}

/// Lidar and grid geometry of one simulator.
#[derive(Debug, Clone)]
pub struct SensorSpec {
    pub lidar: LidarSpec,
    pub far: GridSpec,
    pub near: GridSpec,
}

impl SensorSpec {
    pub fn from_config(cfg: &Config) -> Result<Self> {
        Ok(Self { lidar: LidarSpec::from_config(&cfg.lidar)?, far: GridSpec::from_config(&cfg.grids.far), near: GridSpec::from_config(&cfg.grids.near) })
    }
}

/// Observations of N envs, flat and shaped `[N, …]` (layouts in the module docs).
#[derive(Debug, Clone, Default)]
pub struct Observations {
    pub n: usize,
    pub beams: usize,
    pub far_floats: usize,
    pub near_floats: usize,
    pub ranges: Vec<f32>,
    pub hits: Vec<u32>,
    pub far: Vec<f32>,
    pub near: Vec<f32>,
    /// `[N, 2]`: the applied `(v, ω)`.
    pub velocity: Vec<f32>,
    /// `[N, 3]`: pose change over the last step in the previous robot frame (dx, dy, dθ).
    pub odometry: Vec<f32>,
    /// The grids as Burn tensors on the learner's device, when the sensor keeps them there
    /// ([`gpu::GridReadback::Scans`]); `far` and `near` above are then not kept up to date.
    pub device: Option<DeviceGrids>,
}

/// Far and near grids `[N, 2, H, W]` of N envs, on a Burn device.
#[derive(Debug, Clone)]
pub struct DeviceGrids {
    pub far: burn::Tensor<4>,
    pub near: burn::Tensor<4>,
}

impl DeviceGrids {
    /// Rows `rows` of both, in that order (a gather on the device).
    pub fn select(&self, rows: &[usize]) -> DeviceGrids {
        DeviceGrids { far: select_rows(&self.far, rows), near: select_rows(&self.near, rows) }
    }
}

/// Rows `rows` of `[N, width]` host `data`, in that order.
pub fn gather(data: &[f32], width: usize, rows: &[usize]) -> Vec<f32> {
    rows.iter().flat_map(|&i| &data[i * width..(i + 1) * width]).copied().collect()
}

/// Rows `rows` `[R, width]` of `data` placed at those rows of `[n, width]` zeros: the inverse
/// of [`gather`].
pub fn scatter(data: &[f32], width: usize, rows: &[usize], n: usize) -> Vec<f32> {
    let mut out = vec![0.0; n * width];
    for (k, &i) in rows.iter().enumerate() {
        out[i * width..(i + 1) * width].copy_from_slice(&data[k * width..(k + 1) * width]);
    }
    out
}

/// Rows `rows` of one grid kind, on the host: from `device` where the grids live there, else
/// from the `[N, width]` host copy.
fn grid_rows(host: &[f32], width: usize, device: Option<&burn::Tensor<4>>, rows: &[usize]) -> Vec<f32> {
    match device {
        Some(d) if !rows.is_empty() => select_rows(d, rows).into_data().try_into_vec::<f32>().expect("f32 grids"),
        _ => gather(host, width, rows),
    }
}

/// Rows `rows` of `grids` `[N, …]`, in that order, gathered on its device.
pub fn select_rows(grids: &burn::Tensor<4>, rows: &[usize]) -> burn::Tensor<4> {
    let index = burn::tensor::TensorData::new(rows.iter().map(|&i| i as i64).collect(), [rows.len()]);
    grids.clone().select(0, burn::Tensor::<1, burn::tensor::Int>::from_data(index, &grids.device()))
}

impl Observations {
    pub fn new(n: usize, spec: &SensorSpec) -> Self {
        Self::with_host_grids(n, spec, true)
    }

    /// Observations whose grids live on the host (`far` and `near` sized `[N, …]`) or not
    /// (those two empty, zero floats per env: the grids come as [`Observations::device`]).
    pub fn with_host_grids(n: usize, spec: &SensorSpec, host_grids: bool) -> Self {
        let floats = |g: &GridSpec| if host_grids { g.floats_per_env() } else { 0 };
        let mut o = Self { n: 0, beams: spec.lidar.beams as usize, far_floats: floats(&spec.far), near_floats: floats(&spec.near), ..Default::default() };
        o.resize(n);
        o
    }

    pub fn resize(&mut self, n: usize) {
        self.n = n;
        self.ranges.resize(n * self.beams, 0.0);
        self.hits.resize(n * self.beams, 0);
        self.far.resize(n * self.far_floats, 0.0);
        self.near.resize(n * self.near_floats, 0.0);
        self.velocity.resize(n * 2, 0.0);
        self.odometry.resize(n * 3, 0.0);
    }

    /// The far grids `[R, 2, S, S]` of rows `rows`, on the host (read back from the device
    /// where they live there).
    pub fn far_rows(&self, rows: &[usize]) -> Vec<f32> {
        grid_rows(&self.far, self.far_floats, self.device.as_ref().map(|d| &d.far), rows)
    }

    /// The near grids `[R, 2, S, S]` of rows `rows`, on the host, as [`Self::far_rows`].
    pub fn near_rows(&self, rows: &[usize]) -> Vec<f32> {
        grid_rows(&self.near, self.near_floats, self.device.as_ref().map(|d| &d.near), rows)
    }

    /// A copy of row `k` alone.
    pub fn row(&self, k: usize) -> Observations {
        let mut o = Observations { beams: self.beams, far_floats: self.far_floats, near_floats: self.near_floats, ..Default::default() };
        o.resize(1);
        o.copy_row(0, self, k);
        o.device = self.device.as_ref().map(|d| d.select(&[k]));
        o
    }

    /// Copies row `src_row` of `src` into row `dst_row` of `self` (the host parts: device
    /// grids are gathered with [`DeviceGrids::select`]).
    pub fn copy_row(&mut self, dst_row: usize, src: &Observations, src_row: usize) {
        fn row<T: Copy>(dst: &mut [T], src: &[T], width: usize, d: usize, s: usize) {
            dst[d * width..(d + 1) * width].copy_from_slice(&src[s * width..(s + 1) * width]);
        }
        row(&mut self.ranges, &src.ranges, self.beams, dst_row, src_row);
        row(&mut self.hits, &src.hits, self.beams, dst_row, src_row);
        row(&mut self.far, &src.far, self.far_floats, dst_row, src_row);
        row(&mut self.near, &src.near, self.near_floats, dst_row, src_row);
        row(&mut self.velocity, &src.velocity, 2, dst_row, src_row);
        row(&mut self.odometry, &src.odometry, 3, dst_row, src_row);
    }
}

/// Which envs an operation applies to.
#[derive(Debug, Clone, Copy)]
pub enum Rows<'a> {
    All,
    /// `mask[i]` selects env `i`.
    Only(&'a [bool]),
}

impl Rows<'_> {
    #[inline]
    pub fn contains(&self, i: usize) -> bool {
        match self {
            Rows::All => true,
            Rows::Only(mask) => mask[i],
        }
    }
}

/// The robot heading `(cos θ, sin θ)` that rotates the beam table into the world frame;
/// every backend takes it from here, so all cast bit-identical beam directions.
#[inline]
pub fn heading(theta: f32) -> Vec2 {
    Vec2::from_angle(theta)
}

/// Time spent by a backend in one `sense` call.
#[derive(Debug, Clone, Copy, Default)]
pub struct SensorTiming {
    pub raycast: Duration,
    pub grids: Duration,
    /// Copying device results into [`Observations`] (zero on the CPU).
    pub readback: Duration,
}

/// A way to compute scans and grids for a batch of envs. Callers see only this trait, so
/// a GPU implementation can replace the CPU one.
pub trait SensorBackend: Send {
    /// Human-readable backend name (e.g. `cpu (rayon, 2 threads)`).
    fn name(&self) -> String;
    fn spec(&self) -> &SensorSpec;
    /// The worlds of the envs in `rows` were replaced (after a reset).
    fn worlds_changed(&mut self, worlds: &[World], rows: Rows) -> Result<()>;
    /// Scans and grids of the robots in `rows`, written into those rows of `obs`
    /// (`ranges`, `hits`, `far`, `near`).
    fn sense(&mut self, worlds: &[World], states: &[RobotState], rows: Rows, obs: &mut Observations) -> Result<SensorTiming>;
    /// The GPU adapter doing the work, if any.
    fn adapter(&self) -> Option<AdapterReport> {
        None
    }
    /// Whether `sense` writes the grids into `Observations::far` and `near` (false: they stay
    /// on the device, and the host copies are left empty rather than stale).
    fn grids_on_host(&self) -> bool {
        true
    }
}

/// Opens the backend `kind` names. `Auto` takes a hardware GPU if there is one and the CPU
/// backend otherwise, and says which on stderr; `Gpu` accepts software drivers too and
/// fails with a clear error when there is no adapter at all.
pub fn open_backend(cfg: &Config, kind: BackendKind, readback: gpu::GridReadback) -> Result<Box<dyn SensorBackend>> {
    let spec = SensorSpec::from_config(cfg)?;
    let ctx = match kind {
        BackendKind::Cpu => None,
        BackendKind::Gpu => Some(GpuContext::new(AdapterChoice::Any)?),
        BackendKind::Auto => match GpuContext::new(AdapterChoice::HardwareOnly) {
            Ok(ctx) => {
                eprintln!("backend auto: GPU {}", ctx.report().name);
                Some(ctx)
            }
            Err(e) => {
                eprintln!("backend auto: CPU ({e})");
                None
            }
        },
    };
    match ctx {
        Some(ctx) => Ok(Box::new(gpu::GpuSensor::new(spec, ctx, readback)?)),
        None if readback == gpu::GridReadback::Device => bail!("grids kept on the device need the GPU backend (--backend gpu)"),
        None => Ok(Box::new(cpu::CpuSensor::new(spec))),
    }
}
