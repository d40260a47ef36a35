//! World generation: every world is solvable for the robot's radius, sizes and clearances
//! are as configured, the start keeps its family's distance from the target, the curriculum
//! bounds the geodesic distance (lifting that distance), a seed fixes a world, and the lab is
//! one fixed room.

mod common;

use common::{KINDS, world};
use hrlnav::config::{Config, CurriculumConfig, WorldKind};
use hrlnav::world::geodesic;
use rayon::prelude::*;

const SEEDS: u64 = 10_000;

#[test]
fn every_world_is_solvable_over_ten_thousand_seeds_per_kind() {
    let cfg = Config::default();
    let reach = cfg.reach_distance();
    for kind in KINDS.into_iter().chain([WorldKind::Lab]) {
        let unsolvable: Vec<u64> = (0..SEEDS)
            .into_par_iter()
            .filter(|&seed| {
                let w = world(&cfg, kind, seed);
                geodesic::shortest_path(&w, cfg.robot.radius, reach).is_none()
            })
            .collect();
        assert!(unsolvable.is_empty(), "{kind:?}: unsolvable seeds {unsolvable:?}");
    }
}

#[test]
fn start_and_target_keep_their_clearances() {
    let cfg = Config::default();
    let wc = &cfg.world;
    for kind in KINDS.into_iter().chain([WorldKind::Lab]) {
        for seed in 0..500 {
            let w = world(&cfg, kind, seed);
            let start_wall = w.walls.iter().map(|r| r.distance(w.start.position)).fold(f32::MAX, f32::min);
            let target_wall = w.walls.iter().map(|r| r.distance(w.target)).fold(f32::MAX, f32::min);
            assert!(start_wall >= cfg.robot.radius + wc.start_margin - 1e-4, "{kind:?} seed {seed}: start {start_wall}");
            assert!(target_wall >= wc.target_wall_clearance - 1e-4, "{kind:?} seed {seed}: target {target_wall}");
            let reach = cfg.reach_distance();
            assert!(w.start.position.distance(w.target) > reach, "{kind:?} seed {seed}: starts at the target");
            assert!(w.free.iter().any(|r| r.contains(w.start.position)));
            assert!(w.free.iter().any(|r| r.contains(w.target)));
        }
    }
}

#[test]
fn mazes_have_the_configured_size() {
    let mut cfg = Config::default();
    for (cells, size) in [(8u32, 1.5f32), (5, 2.0)] {
        cfg.world.mazes.cells_x = cells;
        cfg.world.mazes.cells_y = cells;
        cfg.world.mazes.cell_size = size;
        for seed in 0..50 {
            let w = world(&cfg, WorldKind::Mazes, seed);
            let extent = cells as f32 * size + cfg.world.mazes.wall_thickness;
            assert!((w.bounds.size().x - extent).abs() < 1e-4 && (w.bounds.size().y - extent).abs() < 1e-4);
            for wall in &w.walls {
                let thin = wall.size().x.min(wall.size().y);
                assert!((thin - cfg.world.mazes.wall_thickness).abs() < 1e-5, "wall {wall:?}");
            }
        }
    }
}

#[test]
fn perfect_mazes_have_one_fewer_opening_than_cells_and_extra_openings_add_loops() {
    // A perfect maze on c cells is a spanning tree: c - 1 openings. Count interior wall
    // length instead of boxes, since collinear pieces are merged.
    let mut cfg = Config::default();
    let m = &cfg.world.mazes;
    let (cells, s) = ((m.cells_x * m.cells_y) as f32, m.cell_size);
    let interior_edges = (2 * m.cells_x * (m.cells_y - 1)) as f32;
    let wall_units = |cfg: &Config, seed| {
        let w = world(cfg, WorldKind::Mazes, seed);
        let t = cfg.world.mazes.wall_thickness;
        let total: f32 = w.walls.iter().map(|r| (r.size().x.max(r.size().y) - t) / s).sum();
        total - 4.0 * cfg.world.mazes.cells_x as f32 // the outer boundary
    };
    for seed in 0..20 {
        assert!((wall_units(&cfg, seed) - (interior_edges - (cells - 1.0))).abs() < 1e-2);
    }
    cfg.world.mazes.extra_openings = 5;
    for seed in 0..20 {
        assert!((wall_units(&cfg, seed) - (interior_edges - (cells - 1.0) - 5.0)).abs() < 1e-2);
    }
}

#[test]
fn rooms_chain_one_to_three_pieces_with_robot_sized_doorways() {
    let cfg = Config::default();
    let mut counts = [0usize; 4];
    for seed in 0..2000 {
        let w = world(&cfg, WorldKind::Rooms, seed);
        let pieces = w.free.len();
        assert!((1..=3).contains(&pieces), "seed {seed}: {pieces} pieces");
        counts[pieces] += 1;
        for r in &w.free {
            let narrow = r.size().x.min(r.size().y) + cfg.world.rooms.wall_thickness;
            assert!(narrow >= cfg.world.rooms.corridor_width_min.min(cfg.world.rooms.room_size_min) - 1e-4);
        }
    }
    assert!(counts[1] > 0 && counts[2] > 0 && counts[3] > 0, "piece counts {counts:?}");
}

#[test]
fn curriculum_bounds_the_geodesic_start_target_distance() {
    let cfg = Config { curriculum: CurriculumConfig { min_geodesic: Some(1.0), max_geodesic: Some(2.0) }, ..Config::default() };
    let reach = cfg.reach_distance();
    for kind in KINDS {
        let mut within = 0;
        for seed in 0..200 {
            let w = world(&cfg, kind, seed);
            let l = w.geodesic.expect("the curriculum computes the geodesic");
            // Measured again with the pole as an obstacle, as SPL does.
            let l_spl = geodesic::shortest_path(&w, cfg.robot.radius, reach).expect("solvable");
            assert!((l - l_spl).abs() < 0.3, "{kind:?} seed {seed}: {l} vs {l_spl}");
            if (1.0..=2.0).contains(&l) {
                within += 1;
            }
        }
        assert_eq!(within, 200, "{kind:?}: {within}/200 within bounds");
    }
}

#[test]
fn the_start_keeps_its_familys_least_distance_from_the_target() {
    let calibrated = Config::default();
    let uncalibrated = Config::load(Some(std::path::Path::new("configs/worlds-uncalibrated.toml"))).unwrap();
    for kind in KINDS {
        let least = calibrated.world.min_start_distance(kind);
        assert!(least >= 1.0, "{kind:?}: the calibrated worlds keep the start away ({least} m)");
        assert_eq!(uncalibrated.world.min_start_distance(kind), 0.0);
        let distance = |cfg: &Config, seed| {
            let w = world(cfg, kind, seed);
            w.start.position.distance(w.target)
        };
        let closest = (0..500).map(|seed| distance(&calibrated, seed)).fold(f32::MAX, f32::min);
        assert!(closest > least, "{kind:?}: a start {closest} m from the target");
        let closer = (0..500).filter(|&seed| distance(&uncalibrated, seed) <= least).count();
        assert!(closer > 25, "{kind:?}: without the bound, {closer}/500 starts within {least} m");
    }
}

#[test]
fn the_curriculum_starts_from_targets_closer_than_the_familys_least_distance() {
    // The schedule's first bound (configs/train.toml), below a least distance of 3.75 m.
    let mut cfg = Config { curriculum: CurriculumConfig { min_geodesic: None, max_geodesic: Some(2.0) }, ..Config::default() };
    cfg.world.rooms.min_start_distance = 3.75;
    cfg.world.mazes.min_start_distance = 3.75;
    for kind in KINDS {
        for seed in 0..100 {
            let w = world(&cfg, kind, seed);
            let l = w.geodesic.expect("the curriculum computes the geodesic");
            assert!(l <= 2.0, "{kind:?} seed {seed}: geodesic {l} m under a 2 m bound");
        }
    }
}

#[test]
fn a_seed_fixes_the_world() {
    let cfg = Config::default();
    for kind in KINDS {
        let (a, b, c) = (world(&cfg, kind, 7), world(&cfg, kind, 7), world(&cfg, kind, 8));
        assert_eq!(a.segments, b.segments);
        assert_eq!((a.start, a.target), (b.start, b.target));
        assert_ne!((a.start, a.target), (c.start, c.target));
    }
}

#[test]
fn the_lab_is_one_fixed_room_whose_obstacles_hold_neither_start_nor_target() {
    let cfg = Config::default();
    let lab = &cfg.world.lab;
    let first = world(&cfg, WorldKind::Lab, 0);
    assert_eq!(first.walls.len(), 4 + lab.obstacles.len(), "four outer walls and the obstacles");
    let size = first.bounds.size();
    assert!((size.x - lab.width - lab.wall_thickness).abs() < 1e-4 && (size.y - lab.depth - lab.wall_thickness).abs() < 1e-4);
    let mut starts = Vec::new();
    for seed in 0..300 {
        let w = world(&cfg, WorldKind::Lab, seed);
        assert_eq!(w.walls, first.walls, "seed {seed}: the same room every episode");
        for p in [w.start.position, w.target] {
            assert!(!w.walls.iter().any(|r| r.contains(p)), "seed {seed}: {p} inside a wall or an obstacle");
        }
        assert!(w.start.position.distance(w.target) > lab.min_start_distance, "seed {seed}");
        starts.push(w.start.position);
    }
    starts.dedup();
    assert!(starts.len() > 250, "the robot's start is drawn per episode");
}
