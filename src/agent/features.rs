//! Every input a layer of the hierarchy, or the flat agent, may see: one [`Feature`] each.
//! A layer's observation is the ordered list of its features ([`ObsLayout`]); its size is
//! the sum of theirs, and the floats of one env's row are the features' slices in order.
//!
//! Each feature knows its size, checks its config values ([`Feature::validate`], naming the
//! field) and the sensor ([`Feature::validate_sensor`]), writes its slice of a row
//! ([`ObsLayout::write`]) and says in words what it adds to the paper's design
//! ([`Feature::describe`], what `hrlnav report` prints). State kept over an episode (the
//! goal origins behind L3's trail and map of visits, the frontier map) lives in one
//! [`EnvMemory`] per env that the caller owns; [`EnvMemory::reset`] starts an episode and
//! [`EnvMemory::remember_goal`] follows L3 when it issues a goal.
//!
//! The config keeps one field per knob (`hrl.l3.observation.trail = 8`, `flat.lidar_sectors = 16`, …);
//! [`HrlSettings::layouts`](super::hrl::HrlSettings::layouts) and [`flat_layout`] are the one place where those fields become lists.

use glam::Vec2;

use super::frontier::{Destination, FrontierMap, FrontierMapper};
use super::{lidar_sectors, target_sectors};
use crate::sim::motion::{Motion, in_current_frame};
use crate::sim::robot::RobotParams;
use crate::vae::packed::{CELLS_PER_FLOAT, pack_grid};

/// The longest trail of goal origins L3 may see (`hrl.l3.observation.trail`).
pub const MAX_L3_TRAIL: usize = 16;
/// Goal origins an env remembers per episode, for L3's trail (the newest `hrl.l3.observation.trail`) and
/// map of visits (`hrl.l3.observation.visits`); the oldest are forgotten past this (an episode of 1000
/// steps issues about 150 goals).
pub const MAX_GOAL_ORIGINS: usize = 256;
/// The widest map of visits L3 may see, cells per side (`hrl.l3.observation.visits`).
pub const MAX_L3_VISITS: usize = 15;

/// One input of a layer's (or the flat agent's) observation.
#[derive(Debug, Clone, PartialEq)]
pub enum Feature {
    /// The far grid's frozen VAE latent, `z` floats (the paper's L3 and flat agent; `p3`
    /// sees it too).
    FarLatent { z: usize },
    /// Fig. 4's concurrent setup: the far grid itself, `[2, side, side]` packed
    /// [`CELLS_PER_FLOAT`] cells per float ([`pack_grid`]), in the far latent's place, for
    /// the encoder that L3's learner keeps training ([`unpack_grids`](crate::vae::packed::unpack_grids)).
    FarGrid { side: usize },
    /// The near grid's frozen VAE latent, `z` floats (the paper's L2).
    NearLatent { z: usize },
    /// The near grid's central `side × side` cells as they are, the occupancy channel then
    /// the target's ([`near_cells`]): the paper's observation without its encoder (`p3` with
    /// `hrl.p3.near_cells`; the paper's `p3` reads a latent).
    NearCells { side: usize },
    /// The flat agent's current velocity (measured by odometry) and last command, over the
    /// robot's limits: `[v, ω, v_cmd, ω_cmd]` (the paper's).
    Velocities,
    /// Beyond the paper: the nearest return of the scan per sector ([`lidar_sectors`]).
    LidarSectors(Sectors),
    /// Beyond the paper: the nearest return from the target pole per sector ([`target_sectors`]).
    TargetSectors(Sectors),
    /// Beyond the paper: where L3 issued its last goals ([`Trail`]).
    Trail(Trail),
    /// Beyond the paper: a map of where L3 issued goals this episode ([`Visits`]).
    Visits(Visits),
    /// Beyond the paper: the frontier cue ([`Frontier`]).
    Frontier(Frontier),
    /// Fig. 4's recurrent setup: L3's GRU state after its last goal this episode, `hidden`
    /// floats (zeros before the first); always last, where [`crate::rl::td3::Recurrent`]
    /// reads it.
    Recurrent { hidden: usize },
    /// L2's `prog2`: L3's goal in the current base frame over `goal_range` ([`prog2`]); the
    /// caller appends it (it follows the motion after a step).
    Prog2,
    /// L1's `prog1`: L2's subgoal in the current base frame over `subgoal_range` and its
    /// velocity over `v_max` ([`prog1`]); the caller writes it.
    Prog1,
}

/// Nearest returns per sector: `sectors` equal sectors of the scan, cut to `range` m and
/// divided by it.
#[derive(Debug, Clone, PartialEq)]
pub struct Sectors {
    pub sectors: usize,
    pub range: f32,
    /// The config field that asks for the feature, and the one of its range.
    pub field: &'static str,
    pub range_field: &'static str,
    /// The field the count comes from when it is not `field` (L2's target sectors share L2's
    /// lidar sectors).
    pub count_field: Option<&'static str>,
    /// Its words join the feature before it (`"… and the target's returns per sector"`).
    pub joins_previous: bool,
}

impl Sectors {
    /// `sectors` sectors cut to `range`, asked for by `field` with its range in `range_field`.
    pub fn new(sectors: usize, range: f32, field: &'static str, range_field: &'static str) -> Self {
        Self { sectors, range, field, range_field, count_field: None, joins_previous: false }
    }
}

/// Where L3 issued its last `len` goals (at most [`MAX_L3_TRAIL`]), seen from the current
/// base frame over `scale` m (`goal_range`), `[x, y]` each; the episode's start stands in
/// for goals not yet issued.
#[derive(Debug, Clone, PartialEq)]
pub struct Trail {
    pub len: usize,
    pub scale: f32,
}

/// How many of the goals issued this episode were issued in each of `side` × `side` cells
/// of `cell` m centred on the robot, in its current base frame (row `a`, column `b` centred
/// at `((a − side/2)·cell, (b − side/2)·cell)`, rows outer), as `min(count, 2) / 2`: once
/// passed, or passed again (a branch explored to its end and left).
#[derive(Debug, Clone, PartialEq)]
pub struct Visits {
    pub side: usize,
    pub cell: f32,
}

/// The frontier cue: the env's map ([`FrontierMap`], a new one each episode) with this scan
/// added, then the point `scale` m along its shortest path to the target or the nearest
/// frontier, over `scale` in the current base frame, and 1 when it leads to the target;
/// zeros when it knows no path. Adding the scan is part of writing the slice: the map grows
/// wherever L3 observes.
#[derive(Debug, Clone, PartialEq)]
pub struct Frontier {
    pub scale: f32,
}

impl Frontier {
    pub const SIZE: usize = 3;
}

/// What a feature's words add to the report.
#[derive(Debug, Clone, PartialEq)]
pub enum Description {
    /// A part of its own.
    Part(String),
    /// Words that continue the part before.
    Continues(String),
}

fn ensure(ok: bool, msg: impl FnOnce() -> String) -> anyhow::Result<()> {
    if ok { Ok(()) } else { Err(anyhow::anyhow!(msg())) }
}

impl Feature {
    /// Floats of its slice.
    pub const fn size(&self) -> usize {
        match self {
            Feature::FarLatent { z } | Feature::NearLatent { z } => *z,
            Feature::FarGrid { side } => *side * *side / CELLS_PER_FLOAT,
            Feature::NearCells { side } => 2 * *side * *side,
            Feature::Velocities => 4,
            Feature::LidarSectors(s) | Feature::TargetSectors(s) => s.sectors,
            Feature::Trail(t) => 2 * t.len,
            Feature::Visits(v) => v.side * v.side,
            Feature::Frontier(_) => Frontier::SIZE,
            Feature::Recurrent { hidden } => *hidden,
            Feature::Prog2 => 2,
            Feature::Prog1 => 3,
        }
    }

    /// Whether the caller writes it after the sensing features (it follows a (sub)goal's
    /// motion, not the scan).
    pub fn is_progress(&self) -> bool {
        matches!(self, Feature::Prog1 | Feature::Prog2)
    }

    /// Its config values; the error names the field.
    pub fn validate(&self) -> anyhow::Result<()> {
        match self {
            Feature::LidarSectors(s) | Feature::TargetSectors(s) => {
                ensure(s.sectors > 0, || match s.count_field {
                    Some(c) => format!("field `{}` needs `{c}` >= 1", s.field),
                    None => format!("field `{}` must be >= 1", s.field),
                })?;
                ensure(s.range > 0.0, || format!("field `{}` must be > 0", s.range_field))
            }
            Feature::Trail(t) => ensure(t.len <= MAX_L3_TRAIL, || format!("field `hrl.l3.observation.trail` must be at most {MAX_L3_TRAIL}")),
            Feature::Visits(v) => {
                ensure(v.side <= MAX_L3_VISITS && v.side % 2 == 1, || {
                    format!("field `hrl.l3.observation.visits` must be 0 or odd and at most {MAX_L3_VISITS}")
                })?;
                ensure(v.cell > 0.0, || "field `hrl.l3.observation.visit_cell` must be > 0".into())
            }
            Feature::NearCells { side } => {
                ensure(side.is_multiple_of(2), || format!("field `hrl.p3.near_cells` ({side}) must be even: a window centred on the robot"))
            }
            Feature::FarGrid { side } => ensure((side * side).is_multiple_of(CELLS_PER_FLOAT), || {
                format!("field `hrl.l3.train_encoder` needs a far grid of a multiple of {CELLS_PER_FLOAT} cells (`grids.far.size` = {side})")
            }),
            _ => Ok(()),
        }
    }

    /// Against a lidar of `beams` beams: a sector must hold at least one beam.
    pub fn validate_sensor(&self, beams: usize) -> anyhow::Result<()> {
        match self {
            Feature::LidarSectors(s) | Feature::TargetSectors(s) => {
                let field = s.count_field.unwrap_or(s.field);
                ensure(s.sectors <= beams, || format!("field `{field}` ({}) must not exceed the lidar's {beams} beams", s.sectors))
            }
            _ => Ok(()),
        }
    }

    /// What it adds to the paper's design, in words after `subject` ("L3 sees"); `None` for
    /// the paper's own inputs.
    pub fn describe(&self, subject: &str) -> Option<Description> {
        Some(match self {
            Feature::LidarSectors(s) => Description::Part(format!("{subject} {} lidar sectors", s.sectors)),
            Feature::TargetSectors(s) if s.joins_previous => Description::Continues(" and the target's returns per sector".into()),
            Feature::TargetSectors(s) => Description::Part(format!("{subject} the target's returns in {} sectors", s.sectors)),
            Feature::Trail(t) => Description::Part(format!("{subject} where it issued its last {} goals", t.len)),
            Feature::Visits(v) => Description::Part(format!("{subject} a {s} × {s} map of where it issued goals ({} m cells)", v.cell, s = v.side)),
            Feature::Recurrent { hidden } => Description::Part(format!("{subject} through a GRU of {hidden} units")),
            Feature::FarGrid { .. } => Description::Part(format!("{subject} the far grid through an encoder it keeps training")),
            Feature::NearCells { side } => Description::Part(format!("{subject} the near grid's central {side} × {side} cells, not a latent")),
            Feature::Frontier(_) => Description::Part(format!(
                "{subject} the first goal range of its path to the nearest frontier of its own lidar map, or to the target once seen"
            )),
            _ => return None,
        })
    }
}

/// Appends the central `side × side` cells of `grid` `[2, S, S]`, channel by channel, row by
/// row: the cells within `side / 2` cells of the robot, which stands at the grid's centre.
pub fn near_cells(grid: &[f32], side: usize, out: &mut Vec<f32>) {
    let s = ((grid.len() / 2) as f64).sqrt() as usize;
    assert!(2 * s * s == grid.len() && side <= s, "the near grid's central {side} × {side} cells: a grid of {} floats has no such window", grid.len());
    let lo = (s - side) / 2;
    for channel in grid.chunks_exact(s * s) {
        for r in lo..lo + side {
            out.extend_from_slice(&channel[r * s + lo..r * s + lo + side]);
        }
    }
}

/// `prog1` as L1 sees it: `[x, y, v]` of [`super::hrl::f1`] over `subgoal_range` and `v_max`.
pub fn prog1(prog1: [f32; 3], subgoal_range: f32, v_max: f32) -> [f32; 3] {
    let [x, y, v] = prog1;
    [x / subgoal_range, y / subgoal_range, v / v_max]
}

/// `prog2` as L2 sees it: over `goal_range`.
pub fn prog2(prog2: Vec2, goal_range: f32) -> [f32; 2] {
    [prog2.x / goal_range, prog2.y / goal_range]
}

/// One env's state kept over an episode for the features that remember: the goal origins
/// ([`Trail`], [`Visits`]) and the frontier map ([`Frontier`]).
pub struct EnvMemory {
    /// Where L3 issued its last [`MAX_GOAL_ORIGINS`] goals, newest first, in the base frame
    /// at the episode's start (whose origin fills the places of goals not yet issued).
    origins: Vec<Vec2>,
    /// Goals issued this episode.
    issued: u32,
    map: Option<FrontierMap>,
    /// L3's GRU state after its last goal ([`Feature::Recurrent`]); empty at an episode's start.
    pub l3_state: Vec<f32>,
}

impl Default for EnvMemory {
    fn default() -> Self {
        Self { origins: vec![Vec2::ZERO; MAX_GOAL_ORIGINS], issued: 0, map: None, l3_state: Vec::new() }
    }
}

impl EnvMemory {
    /// One fresh memory per env.
    pub fn many(n: usize) -> Vec<Self> {
        (0..n).map(|_| Self::default()).collect()
    }

    /// The goal origins remembered, newest first.
    pub fn origins(&self) -> &[Vec2] {
        &self.origins[..(self.issued as usize).min(MAX_GOAL_ORIGINS)]
    }

    /// A new episode: no goal origins (the trail's and the visits' alike), an empty map.
    pub fn reset(&mut self) {
        self.origins.fill(Vec2::ZERO);
        self.issued = 0;
        self.l3_state.clear();
        if let Some(map) = self.map.as_mut() {
            map.reset();
        }
    }

    /// L3 issues a goal where `episode_motion` brought the robot: the newest goal origin.
    pub fn remember_goal(&mut self, episode_motion: Motion) {
        self.origins.rotate_right(1);
        self.origins[0] = episode_motion.translation;
        self.issued += 1;
    }
}

/// What the features read to write env `i`'s row.
#[derive(Default)]
pub struct Row<'a> {
    /// Its grid's latent (the row of the batched encoding).
    pub latent: &'a [f32],
    /// Its far grid `[2, S, S]` ([`Feature::FarGrid`]).
    pub grid: &'a [f32],
    /// Its near grid `[2, S, S]` ([`Feature::NearCells`]).
    pub near_grid: &'a [f32],
    /// Its scan, `[B]` each.
    pub ranges: &'a [f32],
    pub hits: &'a [u32],
    /// The flat agent's: the last step's odometry `[dx, dy, dθ]`, the executed `(v, ω)`.
    pub odometry: &'a [f32],
    pub velocity: &'a [f32],
    pub robot: Option<&'a RobotParams>,
    /// L3's: the motion since the episode started, the env's memory and the frontier mapper.
    pub episode_motion: Motion,
    pub memory: Option<&'a mut EnvMemory>,
    pub mapper: Option<&'a FrontierMapper>,
}

/// A layer's observation: its features in order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ObsLayout {
    pub features: Vec<Feature>,
}

impl ObsLayout {
    /// Floats per row.
    pub fn dim(&self) -> usize {
        self.features.iter().map(Feature::size).sum()
    }

    /// Floats per row before the progress the caller appends.
    pub fn sensing_dim(&self) -> usize {
        self.features.iter().filter(|f| !f.is_progress()).map(Feature::size).sum()
    }

    pub fn validate(&self) -> anyhow::Result<()> {
        self.features.iter().try_for_each(Feature::validate)
    }

    pub fn validate_sensor(&self, beams: usize) -> anyhow::Result<()> {
        self.features.iter().try_for_each(|f| f.validate_sensor(beams))
    }

    /// Its words for the report, each beyond the paper's design, after `subject`.
    pub fn describe(&self, subject: &str) -> Vec<String> {
        let mut parts: Vec<String> = Vec::new();
        for d in self.features.iter().filter_map(|f| f.describe(subject)) {
            match (d, parts.last_mut()) {
                (Description::Continues(words), Some(last)) => last.push_str(&words),
                (Description::Part(words) | Description::Continues(words), _) => parts.push(words),
            }
        }
        parts
    }

    /// Appends the sensing features' slices of one row (every feature but the progress).
    pub fn write(&self, row: &mut Row, out: &mut Vec<f32>) {
        for f in &self.features {
            match f {
                Feature::FarLatent { .. } | Feature::NearLatent { .. } => out.extend_from_slice(row.latent),
                Feature::FarGrid { side } => pack_grid(row.grid, *side, out),
                Feature::NearCells { side } => near_cells(row.near_grid, *side, out),
                Feature::Velocities => {
                    let robot = row.robot.expect("the flat agent's velocities need its robot");
                    let odo = row.odometry;
                    out.push(odo[0] / robot.dt / robot.v_max);
                    out.push(odo[2] / robot.dt / robot.omega_max);
                    out.push(row.velocity[0] / robot.v_max);
                    out.push(row.velocity[1] / robot.omega_max);
                }
                Feature::LidarSectors(s) => out.extend(lidar_sectors(row.ranges, s.sectors, s.range)),
                Feature::TargetSectors(s) => out.extend(target_sectors(row.ranges, row.hits, s.sectors, s.range)),
                Feature::Trail(t) => out.extend(t.observe(row.memory.as_deref().expect("L3's trail needs the env's memory"), row.episode_motion)),
                Feature::Visits(v) => out.extend(v.observe(row.memory.as_deref().expect("L3's map of visits needs the env's memory"), row.episode_motion)),
                Feature::Frontier(f) => {
                    let mapper = row.mapper.expect("hrl.l3.observation.frontier needs HrlAgent::with_frontier");
                    let memory = row.memory.as_deref_mut().expect("L3's frontier cue needs the env's memory");
                    let map = memory.map.get_or_insert_with(|| mapper.new_map());
                    out.extend(f.cue(mapper, map, row.episode_motion, row.ranges, row.hits));
                }
                Feature::Recurrent { hidden } => {
                    let memory = row.memory.as_deref().expect("L3's GRU state lives in the env's memory");
                    match memory.l3_state.len() {
                        0 => out.extend(std::iter::repeat_n(0.0, *hidden)),
                        _ => out.extend_from_slice(&memory.l3_state),
                    }
                }
                Feature::Prog1 | Feature::Prog2 => {}
            }
        }
    }
}

impl Trail {
    /// Its slice for the goal origins in `memory` after the episode's `motion`.
    pub fn observe<'m>(&self, memory: &'m EnvMemory, motion: Motion) -> impl Iterator<Item = f32> + 'm {
        let scale = self.scale;
        memory.origins[..self.len].iter().flat_map(move |&p| {
            let seen = in_current_frame(p, motion) / scale;
            [seen.x, seen.y]
        })
    }
}

impl Visits {
    /// Its slice for the goal origins in `memory` after the episode's `motion`.
    pub fn observe(&self, memory: &EnvMemory, motion: Motion) -> Vec<f32> {
        let (side, cell) = (self.side, self.cell);
        let mut counts = vec![0u32; side * side];
        let half = (side / 2) as f32;
        for &p in memory.origins() {
            let seen = in_current_frame(p, motion) / cell + Vec2::splat(half + 0.5);
            if seen.min_element() >= 0.0 && seen.max_element() < side as f32 {
                counts[seen.x as usize * side + seen.y as usize] += 1;
            }
        }
        counts.iter().map(|&c| c.min(2) as f32 / 2.0).collect()
    }
}

impl Frontier {
    /// Its slice: `map` with the scan (`ranges`, `hits`) taken after the episode's `motion`
    /// added, then where the path `mapper` plans leads.
    pub fn cue(&self, mapper: &FrontierMapper, map: &mut FrontierMap, motion: Motion, ranges: &[f32], hits: &[u32]) -> [f32; Frontier::SIZE] {
        match mapper.aim(map, motion.pose(), ranges, hits, self.scale) {
            Some((point, to)) => {
                let p = in_current_frame(point, motion) / self.scale;
                [p.x, p.y, (to == Destination::Target) as u8 as f32]
            }
            None => [0.0; Frontier::SIZE],
        }
    }
}

/// The flat agent's observation from `[flat]`'s fields, over a far latent of `z` floats:
/// far latent, velocities, then `lidar_sectors` (none for 0).
pub fn flat_layout(z: usize, lidar_sectors: usize, lidar_range: f32) -> ObsLayout {
    let mut features = vec![Feature::FarLatent { z }, Feature::Velocities];
    if lidar_sectors > 0 {
        features.push(Feature::LidarSectors(Sectors::new(lidar_sectors, lidar_range, "flat.lidar_sectors", "flat.lidar_range")));
    }
    ObsLayout { features }
}
