//! Helpers shared by the contract tests.
#![allow(dead_code)]

use glam::Vec2;
use hrlnav::config::{Config, WorldKind};
use hrlnav::gpu::{AdapterChoice, GpuContext};
use hrlnav::sim::RobotState;
use hrlnav::sim::sensor::gpu::{GpuSensor, GridReadback};
use hrlnav::sim::sensor::{Observations, Rows, SensorBackend, SensorSpec};
use hrlnav::world::accel::AccelGrid;
use hrlnav::world::geometry::{Pose, Rect, Segment};
use hrlnav::world::{World, WorldParams};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

pub const KINDS: [WorldKind; 2] = [WorldKind::Rooms, WorldKind::Mazes];

/// The world env 0 of a VecEnv seeded `seed` would start with.
pub fn world(cfg: &Config, kind: WorldKind, seed: u64) -> World {
    World::generate(&WorldParams::from_config(cfg, kind), &mut Pcg64Mcg::seed_from_u64(seed))
}

pub fn rng(seed: u64) -> Pcg64Mcg {
    Pcg64Mcg::seed_from_u64(seed)
}

/// A closed box room of inner size `w × h` with extra interior walls, start and target.
pub fn box_world(w: f32, h: f32, extra: &[Rect], start: Vec2, target: Vec2) -> World {
    let t = 0.1;
    let mut walls = vec![
        Rect::new(Vec2::new(-t, -t), Vec2::new(w + t, 0.0)),
        Rect::new(Vec2::new(-t, h), Vec2::new(w + t, h + t)),
        Rect::new(Vec2::new(-t, 0.0), Vec2::new(0.0, h)),
        Rect::new(Vec2::new(w, 0.0), Vec2::new(w + t, h)),
    ];
    walls.extend_from_slice(extra);
    let segments: Vec<Segment> = walls.iter().flat_map(|r| r.sides()).collect();
    let bounds = Rect::new(Vec2::new(-t, -t), Vec2::new(w + t, h + t));
    World {
        kind: WorldKind::Rooms,
        accel: AccelGrid::build(&segments, bounds, 0.75),
        walls,
        segments,
        bounds,
        free: vec![Rect::new(Vec2::ZERO, Vec2::new(w, h))],
        target,
        target_radius: 0.1,
        start: Pose { position: start, theta: 0.0 },
        geodesic: None,
    }
}


/// A GPU sensor (host readback) with `worlds` uploaded, after one `sense` of `states`.
pub fn gpu_sensed(cfg: &Config, ctx: &GpuContext, worlds: &[World], states: &[RobotState]) -> (GpuSensor, Observations) {
    let spec = SensorSpec::from_config(cfg).unwrap();
    let mut sensor = GpuSensor::new(spec.clone(), ctx.clone(), GridReadback::Host).unwrap();
    let mut obs = Observations::new(worlds.len(), &spec);
    sensor.worlds_changed(worlds, Rows::All).unwrap();
    sensor.sense(worlds, states, Rows::All, &mut obs).unwrap();
    (sensor, obs)
}

/// A random collision-free pose in `world`, sometimes right next to a wall or the pole.
pub fn random_pose(world: &World, cfg: &Config, rng: &mut impl Rng) -> RobotState {
    let r = cfg.robot.radius;
    loop {
        let p = world.sample_free(r, rng).unwrap();
        let p = if rng.random::<f32>() < 0.2 { world.target + (p - world.target).normalize() * (r + 0.1 + 0.05) } else { p };
        if world.wall_distance_within(p, r) >= r && p.distance(world.target) >= r + world.target_radius {
            return RobotState { x: p.x, y: p.y, theta: rng.random_range(-3.2..3.2), v: 0.0, omega: 0.0 };
        }
    }
}


/// The GPU for a `gpu` test, or `None` (the test then skips, saying why). With
/// `HRLNAV_REQUIRE_GPU=1` (as in CI, on lavapipe) a missing adapter fails the test instead.
pub fn gpu_or_skip(test: &str) -> Option<GpuContext> {
    match GpuContext::new(AdapterChoice::Any) {
        Ok(ctx) => Some(ctx),
        Err(e) if std::env::var("HRLNAV_REQUIRE_GPU").as_deref() == Ok("1") => {
            panic!("{test}: HRLNAV_REQUIRE_GPU=1 but no GPU adapter: {e:#}")
        }
        Err(e) => {
            eprintln!("skipping {test}: {e:#}");
            None
        }
    }
}
