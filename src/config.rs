//! Configuration: serde structs mirroring `configs/default.toml`, which is embedded in the
//! binary. A user file overrides any subset; an unknown field or an invalid value is an
//! error that names the field and the file.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// The embedded defaults, so no file is needed on a fresh machine.
pub const DEFAULT_TOML: &str = include_str!("../configs/default.toml");

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub world: WorldConfig,
    pub curriculum: CurriculumConfig,
    pub robot: RobotConfig,
    pub lidar: LidarConfig,
    pub grids: GridsConfig,
    pub episode: EpisodeConfig,
    pub reward: RewardConfig,
    pub sim: SimConfig,
    pub eval: EvalConfig,
    pub bench: BenchConfig,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum WorldKind {
    Rooms,
    Mazes,
    /// One room shaped like the paper's lab (§4.3), for transfer.
    Lab,
}

impl WorldKind {
    pub fn name(self) -> &'static str {
        match self {
            WorldKind::Rooms => "rooms",
            WorldKind::Mazes => "mazes",
            WorldKind::Lab => "lab",
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldConfig {
    pub kind: WorldKind,
    /// Radius of the target pole, m.
    pub target_radius: f32,
    /// Minimum distance from the pole's centre to any wall, m.
    pub target_wall_clearance: f32,
    /// Clearance between the robot's disc and any wall at the start pose, m.
    pub start_margin: f32,
    /// Cell size of the uniform acceleration grid for raycasts and collision queries, m.
    pub accel_cell: f32,
    pub mazes: MazeConfig,
    pub rooms: RoomsConfig,
    pub lab: LabConfig,
}

impl WorldConfig {
    /// The family's least start–target distance, m (`min_start_distance`).
    pub fn min_start_distance(&self, kind: WorldKind) -> f32 {
        match kind {
            WorldKind::Rooms => self.rooms.min_start_distance,
            WorldKind::Mazes => self.mazes.min_start_distance,
            WorldKind::Lab => self.lab.min_start_distance,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MazeConfig {
    pub cells_x: u32,
    pub cells_y: u32,
    /// Distance between wall centre lines, m.
    pub cell_size: f32,
    pub wall_thickness: f32,
    /// Interior walls removed after carving the perfect maze (creates loops).
    pub extra_openings: u32,
    /// Least straight-line distance between the robot's and the pole's centres at the start,
    /// m (never less than the reach distance plus `world.start_margin`). Not applied while a
    /// curriculum bounds the distance.
    pub min_start_distance: f32,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoomsConfig {
    pub pieces_min: u32,
    pub pieces_max: u32,
    pub room_size_min: f32,
    pub room_size_max: f32,
    pub corridor_width_min: f32,
    pub corridor_width_max: f32,
    pub corridor_length_min: f32,
    pub corridor_length_max: f32,
    pub corridor_probability: f32,
    pub door_width_min: f32,
    pub door_width_max: f32,
    pub open_junction_probability: f32,
    pub wall_thickness: f32,
    /// As `world.mazes.min_start_distance`, m.
    pub min_start_distance: f32,
}

/// `[world.lab]`: the lab room, in its own frame (x along `width`, y along `depth`, the
/// outer walls' centre lines on `[0, width] × [0, depth]`), m.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabConfig {
    pub width: f32,
    pub depth: f32,
    pub wall_thickness: f32,
    /// Fixed obstacles, boxes `[x_min, y_min, x_max, y_max]`.
    pub obstacles: Vec<[f32; 4]>,
    /// As `world.mazes.min_start_distance`, m.
    pub min_start_distance: f32,
}

/// Bounds on the geodesic start–target distance of newly drawn episodes, m.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurriculumConfig {
    pub min_geodesic: Option<f32>,
    pub max_geodesic: Option<f32>,
}

impl CurriculumConfig {
    pub fn is_bounded(&self) -> bool {
        self.min_geodesic.is_some() || self.max_geodesic.is_some()
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Radius of the robot's disc, m.
    pub radius: f32,
    /// Translational velocity limits, m/s.
    pub v_min: f32,
    pub v_max: f32,
    /// Angular velocity limit (symmetric), rad/s.
    pub omega_max: f32,
    /// Acceleration limits, m/s² and rad/s²; 0 = unlimited.
    pub lin_acc_max: f32,
    pub ang_acc_max: f32,
    /// Control rate, Hz (the paper's lowest layer runs at 5 Hz).
    pub control_hz: f32,
    /// Longest straight chord between two collision checks, m.
    pub max_substep_length: f32,
    /// Gaussian odometry noise per step: translation (m) and rotation (rad) std.
    pub odom_noise_xy: f32,
    pub odom_noise_theta: f32,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LidarConfig {
    pub angle_min: f32,
    pub angle_max: f32,
    /// Number of beams; give either this or `angle_increment`.
    pub beams: Option<u32>,
    pub angle_increment: Option<f32>,
    pub range_min: f32,
    pub range_max: f32,
}

/// The beams a [`LidarConfig`] describes, whichever of `beams` and `angle_increment` it gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamLayout {
    pub beams: u32,
    /// Between neighbouring beams, rad.
    pub angle_increment: f32,
    /// Whether the scan closes the circle (its last beam is not at `angle_max`).
    pub full_circle: bool,
}

impl LidarConfig {
    /// Its beams. A span of 2π gets `beams` evenly spaced beams without a duplicate at the
    /// end; a shorter span includes both ends (ROS). `angle_increment`, when given, overrides
    /// `beams`. Errors name the field.
    pub fn layout(&self) -> Result<BeamLayout> {
        let span = self.angle_max - self.angle_min;
        if !(span > 0.0 && span <= std::f32::consts::TAU + 1e-5) {
            bail!("fields `lidar.angle_min`/`angle_max` must span (0, 2π] (got {span})");
        }
        if !(self.range_min >= 0.0 && self.range_min < self.range_max) {
            bail!("fields `lidar.range_min`/`range_max` must satisfy 0 <= min < max");
        }
        let full_circle = span >= std::f32::consts::TAU - 1e-5;
        let (beams, angle_increment) = match (self.angle_increment, self.beams) {
            (Some(inc), _) => {
                if inc.is_nan() || inc <= 0.0 {
                    bail!("field `lidar.angle_increment` must be > 0 (got {inc})");
                }
                let n = if full_circle { (span / inc).round() as u32 } else { (span / inc + 1e-4).floor() as u32 + 1 };
                (n, inc)
            }
            (None, Some(n)) => {
                if n < 2 {
                    bail!("field `lidar.beams` must be >= 2 (got {n})");
                }
                (n, if full_circle { span / n as f32 } else { span / (n - 1) as f32 })
            }
            (None, None) => bail!("field `lidar.beams` or `lidar.angle_increment` must be given"),
        };
        if beams == 0 || beams > 16384 {
            bail!("field `lidar.beams` must be in 1..=16384 (got {beams})");
        }
        Ok(BeamLayout { beams, angle_increment, full_circle })
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridsConfig {
    pub far: GridConfig,
    pub near: GridConfig,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridConfig {
    /// Cells per side.
    pub size: u32,
    /// Half the side length, m: the grid covers [-extent, extent]² around the robot.
    pub extent: f32,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeConfig {
    pub max_steps_rooms: u32,
    pub max_steps_mazes: u32,
    pub max_steps_lab: u32,
    /// Distance from the robot's edge to the pole's centre that counts as reached, m.
    pub reach_radius: f32,
}

impl EpisodeConfig {
    pub fn max_steps(&self, kind: WorldKind) -> u32 {
        match kind {
            WorldKind::Rooms => self.max_steps_rooms,
            WorldKind::Mazes => self.max_steps_mazes,
            WorldKind::Lab => self.max_steps_lab,
        }
    }
}

/// `r_env`: reward from the environment (the paper's sparse term).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardConfig {
    pub reach: f32,
    pub collision: f32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// The reference: rayon over envs, bit-for-bit deterministic.
    Cpu,
    /// WGSL kernels on any Vulkan adapter, software drivers (lavapipe) included.
    Gpu,
    /// A hardware GPU if there is one, else the CPU.
    Auto,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    pub envs: u32,
    pub seed: u64,
    pub backend: BackendKind,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalConfig {
    pub trials: u32,
    pub seed: u64,
    pub envs: u32,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchConfig {
    pub envs: u32,
    pub steps: u32,
    pub seed: u64,
}

impl Config {
    /// Robot centre to pole centre distance at which the target counts as reached, m.
    pub fn reach_distance(&self) -> f32 {
        self.robot.radius + self.episode.reach_radius
    }
}

impl Default for Config {
    fn default() -> Self {
        Self::from_toml_str(DEFAULT_TOML, "<embedded defaults>").expect("embedded defaults are valid")
    }
}

impl Config {
    /// The defaults, overridden by `path` when given.
    pub fn load(path: Option<&Path>) -> Result<Self> {
        let cfg: Self = load_over_defaults(DEFAULT_TOML, path)?;
        validated(cfg, path.map_or("<embedded defaults>".into(), |p| p.display().to_string()))
    }

    /// Parses `text` (named `origin` in errors) over the embedded defaults.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self> {
        validated(parse_over_defaults(DEFAULT_TOML, text, origin)?, origin.to_string())
    }

    /// Checks values serde cannot; each error names its field.
    pub fn validate(&self) -> Result<()> {
        fn positive(name: &str, v: f32) -> Result<()> {
            if !(v > 0.0 && v.is_finite()) {
                bail!("field `{name}` must be a positive number (got {v})");
            }
            Ok(())
        }
        fn non_negative(name: &str, v: f32) -> Result<()> {
            if !(v >= 0.0 && v.is_finite()) {
                bail!("field `{name}` must be >= 0 (got {v})");
            }
            Ok(())
        }
        fn probability(name: &str, v: f32) -> Result<()> {
            if !(0.0..=1.0).contains(&v) {
                bail!("field `{name}` must be in [0, 1] (got {v})");
            }
            Ok(())
        }
        fn ordered(lo_name: &str, lo: f32, hi_name: &str, hi: f32) -> Result<()> {
            if lo > hi {
                bail!("field `{lo_name}` ({lo}) must not exceed `{hi_name}` ({hi})");
            }
            Ok(())
        }
        let w = &self.world;
        positive("world.target_radius", w.target_radius)?;
        non_negative("world.target_wall_clearance", w.target_wall_clearance)?;
        non_negative("world.start_margin", w.start_margin)?;
        positive("world.accel_cell", w.accel_cell)?;
        let m = &w.mazes;
        if m.cells_x < 2 || m.cells_y < 2 {
            bail!("fields `world.mazes.cells_x` and `cells_y` must be >= 2");
        }
        positive("world.mazes.cell_size", m.cell_size)?;
        positive("world.mazes.wall_thickness", m.wall_thickness)?;
        non_negative("world.mazes.min_start_distance", m.min_start_distance)?;
        if m.cell_size - m.wall_thickness < 2.0 * self.robot.radius + 0.1 {
            bail!("field `world.mazes.cell_size` leaves corridors too narrow for the robot");
        }
        let r = &w.rooms;
        if r.pieces_min < 1 || r.pieces_min > r.pieces_max || r.pieces_max > 3 {
            bail!("fields `world.rooms.pieces_min`/`pieces_max` must satisfy 1 <= min <= max <= 3");
        }
        positive("world.rooms.room_size_min", r.room_size_min)?;
        ordered("world.rooms.room_size_min", r.room_size_min, "world.rooms.room_size_max", r.room_size_max)?;
        positive("world.rooms.corridor_width_min", r.corridor_width_min)?;
        ordered("world.rooms.corridor_width_min", r.corridor_width_min, "world.rooms.corridor_width_max", r.corridor_width_max)?;
        ordered("world.rooms.corridor_length_min", r.corridor_length_min, "world.rooms.corridor_length_max", r.corridor_length_max)?;
        positive("world.rooms.door_width_min", r.door_width_min)?;
        ordered("world.rooms.door_width_min", r.door_width_min, "world.rooms.door_width_max", r.door_width_max)?;
        if r.door_width_min < 2.0 * self.robot.radius + 0.1 {
            bail!("field `world.rooms.door_width_min` ({}) is too narrow for the robot", r.door_width_min);
        }
        if r.door_width_min + 2.0 * r.wall_thickness > r.corridor_width_min.min(r.room_size_min) {
            bail!("field `world.rooms.door_width_min` plus two wall thicknesses must fit into the narrowest piece");
        }
        probability("world.rooms.corridor_probability", r.corridor_probability)?;
        probability("world.rooms.open_junction_probability", r.open_junction_probability)?;
        positive("world.rooms.wall_thickness", r.wall_thickness)?;
        non_negative("world.rooms.min_start_distance", r.min_start_distance)?;
        if let (Some(lo), Some(hi)) = (self.curriculum.min_geodesic, self.curriculum.max_geodesic) {
            ordered("curriculum.min_geodesic", lo, "curriculum.max_geodesic", hi)?;
        }
        let rb = &self.robot;
        positive("robot.radius", rb.radius)?;
        ordered("robot.v_min", rb.v_min, "robot.v_max", rb.v_max)?;
        non_negative("robot.omega_max", rb.omega_max)?;
        non_negative("robot.lin_acc_max", rb.lin_acc_max)?;
        non_negative("robot.ang_acc_max", rb.ang_acc_max)?;
        positive("robot.control_hz", rb.control_hz)?;
        positive("robot.max_substep_length", rb.max_substep_length)?;
        non_negative("robot.odom_noise_xy", rb.odom_noise_xy)?;
        non_negative("robot.odom_noise_theta", rb.odom_noise_theta)?;
        self.lidar.layout()?;
        for (name, g) in [("grids.far", &self.grids.far), ("grids.near", &self.grids.near)] {
            if g.size == 0 || g.size > 1024 {
                bail!("field `{name}.size` must be in 1..=1024 (got {})", g.size);
            }
            positive(&format!("{name}.extent"), g.extent)?;
        }
        let e = &self.episode;
        if e.max_steps_rooms == 0 || e.max_steps_mazes == 0 {
            bail!("fields `episode.max_steps_rooms`/`max_steps_mazes` must be >= 1");
        }
        non_negative("episode.reach_radius", e.reach_radius)?;
        if self.sim.envs == 0 || self.eval.envs == 0 || self.bench.envs == 0 {
            bail!("fields `sim.envs`, `eval.envs` and `bench.envs` must be >= 1");
        }
        Ok(())
    }
}

/// The sections of a config that make the task rather than the agent: what `--config` may
/// change under a trained agent, whose sensors, grids and robot must stay as it learned them.
pub const TASK_SECTIONS: [&str; 5] = ["world", "episode", "reward", "eval", "sim"];

impl Config {
    /// This config with the task sections ([`TASK_SECTIONS`]) of the TOML file at `path` on
    /// top; any other section is an error naming it and the file.
    pub fn with_task_from(&self, path: &Path) -> Result<Config> {
        let origin = path.display().to_string();
        let over = read_config_table(path)?;
        if let Some(k) = over.keys().find(|k| !TASK_SECTIONS.contains(&k.as_str())) {
            bail!("{origin}: section `{k}` cannot change under a trained agent (it learned on its run's); only {TASK_SECTIONS:?} can");
        }
        self.with_task(over, &origin)
    }

    /// This config with the embedded defaults' task sections, its world family kept.
    pub fn with_default_task(&self) -> Config {
        let mut defaults = toml::Table::try_from(Config::default()).expect("a config serialises to TOML");
        defaults.retain(|k, _| TASK_SECTIONS.contains(&k));
        let mut cfg = self.with_task(defaults, "<embedded defaults>").expect("the defaults' task fits any valid config");
        cfg.world.kind = self.world.kind;
        cfg
    }

    fn with_task(&self, over: toml::Table, origin: &str) -> Result<Config> {
        let mut base = toml::Table::try_from(self).context("a config serialises to TOML")?;
        merge(&mut base, over);
        let cfg = serde_path_to_error::deserialize(toml::Value::Table(base)).map_err(|e| anyhow::anyhow!("{origin}: field `{}`: {}", e.path(), e.inner()))?;
        validated(cfg, origin.to_string())
    }
}

fn validated(cfg: Config, origin: String) -> Result<Config> {
    cfg.validate().map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
    Ok(cfg)
}

/// `defaults` (embedded TOML), overridden by the TOML file at `path` when given; errors name
/// the file, and the field for unknown or ill-typed fields.
pub fn load_over_defaults<T: DeserializeOwned>(defaults: &str, path: Option<&Path>) -> Result<T> {
    match path {
        None => parse_over_defaults(defaults, "", "<embedded defaults>"),
        Some(p) => parse_over_defaults(defaults, &read_config_file(p)?, &p.display().to_string()),
    }
}

/// How many files a chain of `base` keys may hold, so that a loop is an error.
const MAX_BASES: usize = 8;

/// The TOML text of the config file at `path`. A file may start from another with `base =
/// "other.toml"` (relative to its own folder): the other is read first, the same way, and
/// this file's fields override it, so that a candidate recipe states only what it changes.
pub fn read_config_file(path: &Path) -> Result<String> {
    Ok(toml::to_string(&read_config_table(path)?).expect("a TOML table serialises"))
}

/// [`read_config_file`], parsed.
pub fn read_config_table(path: &Path) -> Result<toml::Table> {
    read_over_bases(path, MAX_BASES)
}

fn read_over_bases(path: &Path, bases_left: usize) -> Result<toml::Table> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read config file {}", path.display()))?;
    let mut table: toml::Table = text.parse().map_err(|e| anyhow::anyhow!("{}: invalid TOML: {e}", path.display()))?;
    let Some(base) = table.remove("base") else { return Ok(table) };
    let toml::Value::String(base) = base else { anyhow::bail!("{}: field `base`: expected the path of a config file", path.display()) };
    anyhow::ensure!(bases_left > 0, "{}: field `base`: more than {MAX_BASES} files deep (a loop?)", path.display());
    let base_path = path.parent().unwrap_or(Path::new("")).join(&base);
    let mut merged = read_over_bases(&base_path, bases_left - 1).with_context(|| format!("{}: field `base` = \"{base}\"", path.display()))?;
    merge(&mut merged, table);
    Ok(merged)
}

/// Parses `text` (named `origin` in errors) deep-merged over `defaults`.
pub fn parse_over_defaults<T: DeserializeOwned>(defaults: &str, text: &str, origin: &str) -> Result<T> {
    let mut merged: toml::Table = defaults.parse().expect("embedded defaults parse");
    let user: toml::Table = text.parse().map_err(|e| anyhow::anyhow!("{origin}: invalid TOML: {e}"))?;
    merge(&mut merged, user);
    serde_path_to_error::deserialize(toml::Value::Table(merged)).map_err(|e| anyhow::anyhow!("{origin}: field `{}`: {}", e.path(), e.inner()))
}

/// Moves `fields` of an older spelling into the table `table[name]` (made where missing),
/// where the file does not already set them in the new spelling; a `table[name]` that is not a
/// table is left for the parser to refuse, naming the field.
pub fn move_into(table: &mut toml::Table, name: &str, fields: toml::Table) {
    if let toml::Value::Table(t) = table.entry(name).or_insert_with(|| toml::Value::Table(toml::Table::new())) {
        for (k, v) in fields {
            t.entry(k).or_insert(v);
        }
    }
}

/// Deep-merges `over` into `base`: tables merge key by key, everything else replaces.
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}
