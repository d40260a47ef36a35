//! Occupancy grids: built per cell by gather from the scan, they equal an independent
//! oracle (nearest beam by brute force, the free / occupied / unknown rule), sit in the
//! robot frame with heading = +x, and mark the pole in the target channel.

mod common;

use common::{KINDS, box_world, world};
use glam::Vec2;
use hrlnav::config::Config;
use hrlnav::sim::RobotState;
use hrlnav::sim::sensor::cpu::CpuSensor;
use hrlnav::sim::sensor::{FREE, GridSpec, GridTable, HitClass, LidarSpec, OCCUPIED, SensorSpec, UNKNOWN};

/// Independent per-cell oracle for one `[2, H, W]` grid.
fn oracle_grid(grid: &GridSpec, lidar: &LidarSpec, ranges: &[f32], hits: &[u32]) -> Vec<f32> {
    let n = grid.size as usize;
    let cell = 2.0 * grid.extent / n as f32;
    let mut out = vec![0.0; 2 * n * n];
    for row in 0..n {
        for col in 0..n {
            let x = -grid.extent + (col as f32 + 0.5) * cell;
            let y = grid.extent - (row as f32 + 0.5) * cell;
            let phi = y.atan2(x) as f64;
            let r = (x * x + y * y).sqrt();
            let ang_dist = |k: usize| {
                let d = (phi - lidar.beam_angle(k as u32) as f64).rem_euclid(std::f64::consts::TAU);
                d.min(std::f64::consts::TAU - d)
            };
            let k = (0..lidar.beams as usize).min_by(|&a, &b| ang_dist(a).total_cmp(&ang_dist(b))).unwrap();
            let inside = lidar.full_circle || ang_dist(k) <= lidar.angle_increment as f64 / 2.0 + 1e-6;
            let (occ, tgt) = if !inside {
                (UNKNOWN, 0.0)
            } else if r < ranges[k] - cell / 2.0 {
                (FREE, 0.0)
            } else if hits[k] != HitClass::None as u32 && r <= ranges[k] + cell / 2.0 {
                (OCCUPIED, (hits[k] == HitClass::Target as u32) as u8 as f32)
            } else {
                (UNKNOWN, 0.0)
            };
            out[row * n + col] = occ;
            out[n * n + row * n + col] = tgt;
        }
    }
    out
}

fn grids_match(cfg: &Config) {
    let spec = SensorSpec::from_config(cfg).unwrap();
    let sensor = CpuSensor::new(spec.clone());
    let b = spec.lidar.beams as usize;
    let (mut ranges, mut hits) = (vec![0.0; b], vec![0u32; b]);
    let far_table = GridTable::new(&spec.far, &spec.lidar);
    let near_table = GridTable::new(&spec.near, &spec.lidar);
    let (mut far, mut near) = (vec![0.0; spec.far.floats_per_env()], vec![0.0; spec.near.floats_per_env()]);
    let (mut cells, mut differ) = (0usize, 0usize);
    for kind in KINDS {
        for seed in 0..40 {
            let w = world(cfg, kind, seed);
            let s = RobotState::at(w.start);
            sensor.scan(&w, &s, &mut ranges, &mut hits);
            CpuSensor::fill_grid(&far_table, &ranges, &hits, &mut far);
            CpuSensor::fill_grid(&near_table, &ranges, &hits, &mut near);
            for (got, grid) in [(&far, &spec.far), (&near, &spec.near)] {
                let want = oracle_grid(grid, &spec.lidar, &ranges, &hits);
                cells += want.len();
                differ += got.iter().zip(&want).filter(|(a, b)| a != b).count();
            }
        }
    }
    // A cell centre exactly halfway between two beams may round either way.
    assert!((differ as f64) < 1e-4 * cells as f64, "{differ} of {cells} grid values differ from the oracle");
}

#[test]
fn grids_equal_the_per_cell_oracle() {
    grids_match(&Config::default());
}

#[test]
fn grids_equal_the_oracle_for_a_partial_scan_and_other_sizes() {
    let mut cfg = Config::default();
    cfg.lidar.angle_min = -1.9;
    cfg.lidar.angle_max = 1.9;
    cfg.lidar.beams = Some(271);
    cfg.grids.far.size = 48;
    cfg.grids.near.size = 20;
    cfg.grids.near.extent = 3.0;
    grids_match(&cfg);
}

#[test]
fn the_grid_is_in_the_robot_frame_with_heading_along_columns() {
    // A robot facing a wall 1.03 m ahead: the wall appears right of centre on the middle rows;
    // turned by 90° to the left, the same wall appears on the right side (bottom rows).
    let cfg = Config::default();
    let spec = SensorSpec::from_config(&cfg).unwrap();
    let sensor = CpuSensor::new(spec.clone());
    let w = box_world(6.0, 6.0, &[], Vec2::new(3.0, 3.0), Vec2::new(0.5, 0.5));
    let x_wall = 6.0; // the inner face of the east wall
    let n = spec.near.size as usize;
    let cell = spec.near.cell_size();
    let mut near = vec![0.0; spec.near.floats_per_env()];
    let (mut ranges, mut hits) = (vec![0.0; 360], vec![0u32; 360]);
    let table = GridTable::new(&spec.near, &spec.lidar);
    let row_col = |p: Vec2| (((spec.near.extent - p.y) / cell) as usize, ((p.x + spec.near.extent) / cell) as usize);
    for (theta, wall_local) in [(0.0f32, Vec2::new(1.0, 0.0)), (std::f32::consts::FRAC_PI_2, Vec2::new(0.0, -1.0))] {
        let pose = Vec2::new(x_wall - 1.03, 3.0);
        let s = RobotState { x: pose.x, y: pose.y, theta, v: 0.0, omega: 0.0 };
        sensor.scan(&w, &s, &mut ranges, &mut hits);
        CpuSensor::fill_grid(&table, &ranges, &hits, &mut near);
        let (r, c) = row_col(wall_local);
        assert_eq!(near[r * n + c], OCCUPIED, "theta {theta}: wall cell ({r}, {c})");
        let (r, c) = row_col(wall_local * 0.5);
        assert_eq!(near[r * n + c], FREE, "theta {theta}: cell between robot and wall");
        let (r, c) = row_col(wall_local * 1.5);
        assert_eq!(near[r * n + c], UNKNOWN, "theta {theta}: cell behind the wall");
    }
}

#[test]
fn the_target_channel_marks_the_pole_and_nothing_else() {
    let cfg = Config::default();
    let spec = SensorSpec::from_config(&cfg).unwrap();
    let sensor = CpuSensor::new(spec.clone());
    let table = GridTable::new(&spec.near, &spec.lidar);
    let n = spec.near.size as usize;
    let mut seen = 0;
    for seed in 0..200 {
        let w = world(&cfg, hrlnav::config::WorldKind::Rooms, seed);
        // Stand 1 m from the pole, facing it, if that spot is free.
        let s = w.start.position;
        let p = w.target + (s - w.target).normalize() * 1.0;
        if w.wall_distance_within(p, 0.3) < 0.3 {
            continue;
        }
        let dir = w.target - p;
        let state = RobotState { x: p.x, y: p.y, theta: dir.y.atan2(dir.x), v: 0.0, omega: 0.0 };
        let (mut ranges, mut hits) = (vec![0.0; 360], vec![0u32; 360]);
        sensor.scan(&w, &state, &mut ranges, &mut hits);
        let mut near = vec![0.0; spec.near.floats_per_env()];
        CpuSensor::fill_grid(&table, &ranges, &hits, &mut near);
        let (occ, tgt) = near.split_at(n * n);
        for (i, &t) in tgt.iter().enumerate() {
            if t > 0.0 {
                assert_eq!(occ[i], OCCUPIED);
                // Target cells lie within a cell's diagonal of the pole's surface, 1 m ahead.
                let c = spec.near.cell_center((i / n) as u32, (i % n) as u32);
                assert!((c - Vec2::new(1.0, 0.0)).length() < 0.1 + spec.near.cell_size() * 1.5, "cell {c:?}");
            }
        }
        if tgt.iter().any(|&t| t > 0.0) {
            seen += 1;
        }
    }
    assert!(seen > 50, "the pole was in the target channel in only {seen} worlds");
}
