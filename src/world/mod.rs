//! Procedural, seeded worlds: wall geometry, the hidden target pole and the start pose of
//! one episode, all in the world frame (metres, radians).

pub mod accel;
pub mod geodesic;
pub mod geometry;
pub mod lab;
pub mod mazes;
pub mod rooms;

use glam::Vec2;
use rand::Rng;

use crate::config::{Config, CurriculumConfig, WorldKind};
use accel::AccelGrid;
use geometry::{Pose, Rect, Segment};

/// Wall boxes and the free areas where start and target may be drawn.
pub struct Layout {
    pub walls: Vec<Rect>,
    pub free: Vec<Rect>,
}

/// One episode's world.
#[derive(Debug, Clone)]
pub struct World {
    pub kind: WorldKind,
    /// Solid wall boxes.
    pub walls: Vec<Rect>,
    /// The walls' sides: what the lidar and the collision check see.
    pub segments: Vec<Segment>,
    pub accel: AccelGrid,
    /// Bounding box of all walls.
    pub bounds: Rect,
    /// Areas inside the walls where start and target are drawn.
    pub free: Vec<Rect>,
    /// Centre of the target pole.
    pub target: Vec2,
    pub target_radius: f32,
    pub start: Pose,
    /// Geodesic start–target distance when it was computed at generation (curriculum).
    pub geodesic: Option<f32>,
}

/// Everything world generation needs from the configuration.
#[derive(Debug, Clone)]
pub struct WorldParams {
    pub kind: WorldKind,
    pub config: crate::config::WorldConfig,
    pub robot_radius: f32,
    /// Distance from the pole's centre to the robot's centre that counts as reached.
    pub reach_distance: f32,
    pub curriculum: CurriculumConfig,
}

impl WorldParams {
    pub fn from_config(cfg: &Config, kind: WorldKind) -> Self {
        Self { kind, config: cfg.world.clone(), robot_radius: cfg.robot.radius, reach_distance: cfg.reach_distance(), curriculum: cfg.curriculum }
    }
}

/// Draws of a start or target position before a layout is given up (never seen in tests).
const POSITION_TRIES: usize = 10_000;
/// Targets drawn before a layout is given up when the start must keep a distance from it
/// (a small room may have no point far enough from its target).
const TARGET_TRIES: usize = 20;
/// Starts drawn per target.
const STARTS_PER_TARGET: usize = 500;
/// Targets tried per start when a curriculum bounds the geodesic distance.
const CURRICULUM_TARGET_TRIES: usize = 200;
/// Starts tried before the best candidate so far is taken.
const CURRICULUM_START_TRIES: usize = 20;

impl World {
    /// Draws a new world, start and target from `rng`.
    pub fn generate(p: &WorldParams, rng: &mut impl Rng) -> World {
        loop {
            let layout = match p.kind {
                WorldKind::Rooms => rooms::generate(&p.config.rooms, rng),
                WorldKind::Mazes => mazes::generate(&p.config.mazes, rng),
                WorldKind::Lab => lab::generate(&p.config.lab),
            };
            if let Some(world) = Self::populate(p, layout, rng) {
                return world;
            }
        }
    }

    fn populate(p: &WorldParams, layout: Layout, rng: &mut impl Rng) -> Option<World> {
        let segments: Vec<Segment> = layout.walls.iter().flat_map(|w| w.sides()).collect();
        let bounds = layout.walls.iter().skip(1).fold(layout.walls[0], |b, w| b.union(w));
        let accel = AccelGrid::build(&segments, bounds, p.config.accel_cell);
        let mut world = World {
            kind: p.kind,
            walls: layout.walls,
            segments,
            accel,
            bounds,
            free: layout.free,
            target: Vec2::ZERO,
            target_radius: p.config.target_radius,
            start: Pose::default(),
            geodesic: None,
        };
        let start_clearance = p.robot_radius + p.config.start_margin;
        let target_clearance = p.config.target_wall_clearance.max(p.config.target_radius);
        let min_separation = p.reach_distance + p.config.start_margin;
        if !p.curriculum.is_bounded() {
            let min_distance = min_separation.max(p.config.min_start_distance(p.kind));
            for _ in 0..TARGET_TRIES {
                world.target = world.sample_free(target_clearance, rng)?;
                for _ in 0..STARTS_PER_TARGET {
                    let s = world.sample_free(start_clearance, rng)?;
                    if s.distance(world.target) > min_distance {
                        world.start = Pose { position: s, theta: random_heading(rng) };
                        return Some(world);
                    }
                }
            }
            return None;
        }
        // Curriculum: a distance field from the start bounds the geodesic distance, and the
        // family's least start distance gives way so that the first targets are close.
        let lo = p.curriculum.min_geodesic.unwrap_or(0.0);
        let hi = p.curriculum.max_geodesic.unwrap_or(f32::INFINITY);
        let raster = geodesic::Raster::inflated(&world, p.robot_radius, false);
        let mut best: Option<(f32, Vec2, Vec2)> = None;
        for _ in 0..CURRICULUM_START_TRIES {
            let s = world.sample_free(start_clearance, rng)?;
            let field = geodesic::distance_field(&raster, s, hi + p.reach_distance + raster.cell);
            for _ in 0..CURRICULUM_TARGET_TRIES {
                let t = world.sample_free(target_clearance, rng)?;
                if t.distance(s) <= min_separation {
                    continue;
                }
                let Some(l) = geodesic::distance_to_reach(&raster, &field, t, p.reach_distance) else { continue };
                let miss = (lo - l).max(l - hi).max(0.0);
                if best.is_none_or(|(m, _, _)| miss < m) {
                    best = Some((miss, s, t));
                    world.geodesic = Some(l);
                }
                if miss == 0.0 {
                    break;
                }
            }
            if best.is_some_and(|(m, _, _)| m == 0.0) {
                break;
            }
        }
        let (_, s, t) = best?;
        world.start = Pose { position: s, theta: random_heading(rng) };
        world.target = t;
        Some(world)
    }

    /// A uniform point of the free areas at least `clearance` from every wall and outside
    /// every wall box (an obstacle standing in a free area).
    pub fn sample_free(&self, clearance: f32, rng: &mut impl Rng) -> Option<Vec2> {
        let total: f32 = self.free.iter().map(Rect::area).sum();
        for _ in 0..POSITION_TRIES {
            let mut pick = rng.random::<f32>() * total;
            let region = self.free.iter().find(|r| {
                pick -= r.area();
                pick <= 0.0
            });
            let r = region.unwrap_or(self.free.last().unwrap());
            let p = Vec2::new(rng.random_range(r.min.x..=r.max.x), rng.random_range(r.min.y..=r.max.y));
            if self.wall_distance_within(p, clearance) >= clearance && !self.walls.iter().any(|w| w.contains(p)) {
                return Some(p);
            }
        }
        None
    }

    /// Distance from `p` to the nearest wall surface, capped at `r_max`.
    #[inline]
    pub fn wall_distance_within(&self, p: Vec2, r_max: f32) -> f32 {
        self.accel.distance_within(p, r_max)
    }
}

fn random_heading(rng: &mut impl Rng) -> f32 {
    rng.random_range(-std::f32::consts::PI..std::f32::consts::PI)
}
