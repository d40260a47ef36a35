//! Lidar exactness: on random worlds and poses every beam's range is within 1e-4 m of a
//! brute-force f64 oracle (every beam against every wall side and the pole, both windings),
//! and its hit class is the same. The oracle casts the sensor's own f32 beam direction:
//! at grazing incidence a 1e-7 rad change of direction alone moves a 7 m hit by 1e-4 m.

mod common;

use common::{KINDS, random_pose, rng, world};
use glam::DVec2;
use hrlnav::config::{Config, LidarConfig};
use hrlnav::sim::RobotState;
use hrlnav::sim::sensor::cpu::CpuSensor;
use hrlnav::sim::sensor::{HitClass, LidarSpec, SensorSpec};
use hrlnav::world::World;

/// The oracle: nearest intersection over all primitives, in f64, no acceleration structure.
fn oracle(world: &World, origin: DVec2, dir: DVec2, range_max: f64) -> (f64, HitClass) {
    let mut best = (range_max, HitClass::None);
    for s in &world.segments {
        let (a, b) = (s.a.as_dvec2(), s.b.as_dvec2());
        let e = b - a;
        let denom = dir.perp_dot(e);
        if denom.abs() < 1e-12 {
            continue;
        }
        let ao = a - origin;
        let t = ao.perp_dot(e) / denom;
        let u = ao.perp_dot(dir) / denom;
        if t >= 0.0 && (0.0..=1.0).contains(&u) && t < best.0 {
            best = (t, HitClass::Wall);
        }
    }
    let oc = origin - world.target.as_dvec2();
    let r = world.target_radius as f64;
    let bq = oc.dot(dir);
    let disc = bq * bq - (oc.length_squared() - r * r);
    if disc >= 0.0 {
        let t = -bq - disc.sqrt();
        if t >= 0.0 && t < best.0 {
            best = (t, HitClass::Target);
        }
    }
    best
}

fn check_against_oracle(cfg: &Config, poses_per_world: usize, worlds: u64) -> (usize, usize) {
    let spec = SensorSpec::from_config(cfg).unwrap();
    let lidar = spec.lidar.clone();
    let sensor = CpuSensor::new(spec);
    let b = lidar.beams as usize;
    let (mut ranges, mut hits) = (vec![0.0; b], vec![0u32; b]);
    let mut rng = rng(99);
    let mut max_err = 0.0f64;
    let (mut target_hits, mut beams) = (0, 0);
    for kind in KINDS {
        for seed in 0..worlds {
            let w = world(cfg, kind, seed);
            for _ in 0..poses_per_world {
                let s = random_pose(&w, cfg, &mut rng);
                sensor.scan(&w, &s, &mut ranges, &mut hits);
                for k in 0..b {
                    let dir = sensor.beam_direction(s.theta, k).as_dvec2().normalize();
                    let (t, class) = oracle(&w, DVec2::new(s.x as f64, s.y as f64), dir, lidar.range_max as f64);
                    let t = t.max(lidar.range_min as f64);
                    let err = (ranges[k] as f64 - t).abs();
                    assert!(err <= 1e-4, "{kind:?} seed {seed} beam {k} from {s:?} along {dir:?}: {} ({}) vs oracle {t} ({class:?})", ranges[k], hits[k]);
                    assert_eq!(hits[k], class as u32, "{kind:?} seed {seed} beam {k} at {t}");
                    max_err = max_err.max(err);
                    target_hits += (class == HitClass::Target) as usize;
                    beams += 1;
                }
            }
        }
    }
    eprintln!("{beams} beams, max error {max_err:.2e} m, {target_hits} on the target");
    (beams, target_hits)
}

#[test]
fn ranges_and_hit_classes_match_the_brute_force_oracle() {
    let (beams, target_hits) = check_against_oracle(&Config::default(), 10, 100);
    assert_eq!(beams, 2 * 100 * 10 * 360);
    assert!(target_hits > 1000, "the pole must be seen often enough to test its class");
}

#[test]
fn a_partial_scan_configured_by_increment_matches_the_oracle() {
    let lidar = LidarConfig { angle_min: -2.0, angle_max: 2.0, beams: None, angle_increment: Some(0.01), range_min: 0.1, range_max: 4.0 };
    let cfg = Config { lidar, ..Config::default() };
    let spec = LidarSpec::from_config(&cfg.lidar).unwrap();
    assert_eq!(spec.beams, 401, "ROS counts both ends of a partial scan");
    check_against_oracle(&cfg, 5, 30);
}

#[test]
fn a_full_circle_has_no_duplicate_beam() {
    let spec = LidarSpec::from_config(&Config::default().lidar).unwrap();
    assert_eq!(spec.beams, 360);
    let step = std::f32::consts::TAU / 360.0;
    assert!((spec.angle_increment - step).abs() < 1e-7);
    assert!((spec.beam_angle(359) + step - std::f32::consts::PI).abs() < 1e-5);
}

#[test]
fn nothing_within_range_reports_range_max_and_class_none() {
    let mut cfg = Config::default();
    cfg.lidar.range_max = 0.3;
    let spec = SensorSpec::from_config(&cfg).unwrap();
    let sensor = CpuSensor::new(spec);
    let w = world(&cfg, hrlnav::config::WorldKind::Mazes, 0);
    let s = RobotState::at(w.start);
    let (mut ranges, mut hits) = (vec![0.0; 360], vec![0u32; 360]);
    sensor.scan(&w, &s, &mut ranges, &mut hits);
    // The start keeps 0.3 m from walls, so a 0.3 m lidar sees nothing (the pole is far).
    assert!(ranges.iter().all(|&r| r == 0.3), "{ranges:?}");
    assert!(hits.iter().all(|&h| h == HitClass::None as u32));
}
