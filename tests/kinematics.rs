//! Kinematics and collision: commands are clipped to the limits, motion follows the
//! unicycle model, odometry is the pose change in the previous robot frame, and over 10^6
//! random steps at up to full speed the robot never ends a step inside a wall.

mod common;

use common::{KINDS, box_world, rng, world};
use glam::Vec2;
use hrlnav::config::Config;
use hrlnav::sim::robot::{self, Action, RobotParams, RobotState};
use hrlnav::world::World;
use rand::Rng;

/// Brute force: smallest distance from `p` to any wall box, in f64.
fn wall_distance(w: &World, p: Vec2) -> f64 {
    let p = p.as_dvec2();
    w.walls.iter().map(|r| (r.min.as_dvec2() - p).max(p - r.max.as_dvec2()).max(glam::DVec2::ZERO).length()).fold(f64::MAX, f64::min)
}

#[test]
fn a_million_random_steps_never_end_inside_a_wall() {
    let cfg = Config::default();
    let p = RobotParams::from_config(&cfg);
    let mut rng = rng(3);
    let (mut steps, mut collisions) = (0u64, 0u64);
    let mut seed = 0;
    while steps < 1_000_000 {
        let kind = KINDS[(seed % 2) as usize];
        let w = world(&cfg, kind, seed);
        seed += 1;
        let mut s = RobotState::at(w.start);
        for _ in 0..400 {
            // Mostly full speed, the worst case for tunnelling.
            let v = if rng.random::<f32>() < 0.7 { p.v_max } else { rng.random_range(-1.0..1.0) };
            let a = Action { v, omega: rng.random_range(-2.0..2.0) };
            let ev = robot::step(&mut s, a, &w, &p);
            steps += 1;
            let d = wall_distance(&w, s.position());
            assert!(d >= p.radius as f64 - 1e-5, "{kind:?} world {seed}: disc overlaps a wall by {}", p.radius as f64 - d);
            assert!(!w.walls.iter().any(|r| r.contains(s.position())));
            assert!(s.position().distance(w.target) >= p.radius + w.target_radius - 1e-5);
            if ev.collided || ev.reached {
                collisions += ev.collided as u64;
                break;
            }
        }
    }
    assert!(collisions > 1000, "the walk must actually hit walls ({collisions} collisions)");
}

#[test]
fn commands_are_clipped_to_the_limits() {
    let cfg = Config::default();
    let p = RobotParams::from_config(&cfg);
    let s = RobotState::default();
    assert_eq!(robot::applied_velocity(&s, Action { v: 3.0, omega: -9.0 }, &p), (p.v_max, -p.omega_max));
    assert_eq!(robot::applied_velocity(&s, Action { v: -1.0, omega: 9.0 }, &p), (p.v_min, p.omega_max));
    assert_eq!(robot::applied_velocity(&s, Action { v: f32::NAN, omega: 0.1 }, &p), (0.0, 0.1));
    let mut limited = p.clone();
    limited.lin_acc_max = 0.5;
    limited.ang_acc_max = 1.0;
    // 0.2 s at 0.5 m/s² and 1 rad/s²: at most 0.1 m/s and 0.2 rad/s change per step.
    let (v, w) = robot::applied_velocity(&s, Action { v: 0.5, omega: 1.5 }, &limited);
    assert!((v - 0.1).abs() < 1e-6 && (w - 0.2).abs() < 1e-6, "{v} {w}");
}

/// An open 40 m box with the pole far away, to drive freely.
fn open_world() -> World {
    box_world(40.0, 40.0, &[], Vec2::new(20.0, 20.0), Vec2::new(38.0, 38.0))
}

#[test]
fn motion_follows_the_unicycle_model_and_odometry_is_in_the_previous_frame() {
    let cfg = Config::default();
    let p = RobotParams::from_config(&cfg);
    let w = open_world();
    // Straight: 0.5 m/s for 0.2 s along heading 0.3 rad.
    let mut s = RobotState { x: 20.0, y: 20.0, theta: 0.3, v: 0.0, omega: 0.0 };
    let before = s;
    let ev = robot::step(&mut s, Action { v: 0.5, omega: 0.0 }, &w, &p);
    assert!(!ev.collided && (ev.distance - 0.1).abs() < 1e-5);
    assert!((s.position() - before.position() - Vec2::from_angle(0.3) * 0.1).length() < 1e-5);
    let odo = robot::odometry(&before, &s);
    assert!((odo[0] - 0.1).abs() < 1e-5 && odo[1].abs() < 1e-5 && odo[2].abs() < 1e-6);
    // Ten steps at (0.5, 1.0) trace a circle of radius 0.5 m: after 2 s, 2 rad of arc.
    let mut s = RobotState { x: 20.0, y: 20.0, theta: 0.0, v: 0.0, omega: 0.0 };
    for _ in 0..10 {
        robot::step(&mut s, Action { v: 0.5, omega: 1.0 }, &w, &p);
    }
    let expected = Vec2::new(20.0 + 0.5 * 2.0f32.sin(), 20.0 + 0.5 * (1.0 - 2.0f32.cos()));
    assert!((s.position() - expected).length() < 1e-4, "{:?} vs {expected:?}", s.position());
    assert!((s.theta - 2.0).abs() < 1e-5);
    // Odometry of a left turn: forward and to the left, in the old frame.
    let before = s;
    robot::step(&mut s, Action { v: 0.5, omega: 1.5 }, &w, &p);
    let odo = robot::odometry(&before, &s);
    assert!(odo[0] > 0.09 && odo[1] > 0.0 && (odo[2] - 0.3).abs() < 1e-5, "{odo:?}");
}

#[test]
fn a_collision_stops_the_robot_at_its_last_free_substep() {
    let cfg = Config::default();
    let p = RobotParams::from_config(&cfg);
    let w = open_world();
    // Drive at the wall x = 40 from 0.5 m away.
    let mut s = RobotState { x: 40.0 - 0.2 - 0.5, y: 20.0, theta: 0.0, v: 0.0, omega: 0.0 };
    let mut collided = false;
    for _ in 0..10 {
        let ev = robot::step(&mut s, Action { v: 0.5, omega: 0.0 }, &w, &p);
        if ev.collided {
            collided = true;
            break;
        }
    }
    assert!(collided);
    let gap = wall_distance(&w, s.position()) - p.radius as f64;
    assert!((0.0..=p.max_substep_length as f64).contains(&gap), "gap {gap}");
    assert_eq!((s.v, s.omega), (0.0, 0.0));
}

#[test]
fn a_tiny_angular_velocity_still_moves_the_robot() {
    // Regression: with ω = 1e-6 rad/s the arc formula v/ω · (sin θ1 − sin θ0) rounded to 0
    // in f32 and the robot stood still while reporting v = 0.5.
    let cfg = Config::default();
    let p = RobotParams::from_config(&cfg);
    let w = open_world();
    for omega in [1.2e-6f32, -2.4e-6, 1e-4, 1e-3] {
        let mut s = RobotState { x: 20.0, y: 20.0, theta: 1.0, v: 0.0, omega: 0.0 };
        let ev = robot::step(&mut s, Action { v: 0.5, omega }, &w, &p);
        assert!((ev.distance - 0.1).abs() < 1e-5, "omega {omega}: drove {}", ev.distance);
        assert!((s.position() - Vec2::new(20.0, 20.0) - Vec2::from_angle(1.0) * 0.1).length() < 1e-4);
    }
}
