//! Helpers shared by the contract tests.
#![allow(dead_code)]

use hrlnav::config::{Config, WorldKind};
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
