//! Helpers shared by the contract tests.
#![allow(dead_code)]

use glam::Vec2;
use hrlnav::config::{Config, WorldKind};
use hrlnav::world::accel::AccelGrid;
use hrlnav::world::geometry::{Pose, Rect, Segment};
use hrlnav::world::{World, WorldParams};
use rand::SeedableRng;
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

