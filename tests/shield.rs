//! The safety filter's contract: it slows the robot by as little as its speed shares
//! allow, turns a blocked robot away from the wall, ignores the target pole, and no
//! command it lets through ends in a wall.

use hrlnav::agent::shield::Shield;
use hrlnav::config::{Config, WorldKind};
use hrlnav::sim::robot::RobotParams;
use hrlnav::sim::sensor::{HitClass, LidarSpec};
use hrlnav::sim::{Action, VecEnv};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

const MARGIN: f32 = 0.03;

fn shield(cfg: &Config) -> (Shield, LidarSpec) {
    let lidar = LidarSpec::from_config(&cfg.lidar).unwrap();
    (Shield::new(&lidar, &RobotParams::from_config(cfg), MARGIN), lidar)
}

/// A scan of a straight wall whose nearest point is `distance` m away at robot-frame bearing
/// `bearing` (rad), its returns labelled `class`; nothing elsewhere.
fn wall_at(lidar: &LidarSpec, distance: f32, bearing: f32, class: HitClass) -> (Vec<f32>, Vec<u32>) {
    (0..lidar.beams)
        .map(|k| {
            let c = (lidar.beam_angle(k) - bearing).cos();
            if c > 0.05 && distance / c < lidar.range_max { (distance / c, class as u32) } else { (lidar.range_max, HitClass::None as u32) }
        })
        .unzip()
}

/// [`wall_at`] straight ahead.
fn wall_ahead(lidar: &LidarSpec, distance: f32, class: HitClass) -> (Vec<f32>, Vec<u32>) {
    wall_at(lidar, distance, 0.0, class)
}

#[test]
fn commands_with_nothing_in_reach_pass_unchanged() {
    let cfg = Config::default();
    let (shield, lidar) = shield(&cfg);
    let (ranges, hits) = wall_ahead(&lidar, 2.0, HitClass::Wall);
    let cmd = Action { v: 0.5, omega: -0.7 };
    assert_eq!(shield.filter(cmd, &ranges, &hits), cmd);
}

#[test]
fn a_wall_ahead_slows_the_robot_to_the_largest_share_that_keeps_the_margin() {
    let cfg = Config::default();
    let (shield, lidar) = shield(&cfg);
    // 0.5 m/s for 0.2 s drives 0.1 m; a wall 0.305 m ahead leaves 0.075 m before the disc
    // (0.2 m) is within the margin, so share 0.7 (0.07 m) is the largest that fits.
    let (ranges, hits) = wall_ahead(&lidar, 0.305, HitClass::Wall);
    let out = shield.filter(Action { v: 0.5, omega: 0.0 }, &ranges, &hits);
    assert!((out.v - 0.35).abs() < 1e-5 && out.omega == 0.0, "{out:?}");
    // Touching the margin already: only turning in place is left, at the asked rate.
    let (ranges, hits) = wall_ahead(&lidar, 0.2 + MARGIN, HitClass::Wall);
    assert_eq!(shield.filter(Action { v: 0.5, omega: 1.0 }, &ranges, &hits), Action { v: 0.0, omega: 1.0 });
}

#[test]
fn regression_a_robot_blocked_by_a_wall_turns_away_instead_of_sitting_still() {
    // The first filter kept the asked turn rate when no forward motion was left, so a policy
    // asking to go straight into a wall got (0, 0) from then on and timed out where it stood.
    let cfg = Config::default();
    let (shield, lidar) = shield(&cfg);
    let half = 0.5 * RobotParams::from_config(&cfg).omega_max;
    let touching = 0.2 + MARGIN;
    let (ranges, hits) = wall_ahead(&lidar, touching, HitClass::Wall);
    assert_eq!(shield.filter(Action { v: 0.5, omega: 0.0 }, &ranges, &hits), Action { v: 0.0, omega: half }, "dead ahead: to the left");
    assert_eq!(shield.filter(Action { v: 0.5, omega: -0.1 }, &ranges, &hits), Action { v: 0.0, omega: -half }, "dead ahead: to the asked side");
    // The wall's nearest point 0.3 rad to the left: turn right, whatever side was asked, at
    // the asked rate when that is faster.
    let (ranges, hits) = wall_at(&lidar, touching, 0.3, HitClass::Wall);
    assert_eq!(shield.filter(Action { v: 0.5, omega: 0.0 }, &ranges, &hits), Action { v: 0.0, omega: -half });
    assert_eq!(shield.filter(Action { v: 0.5, omega: 1.2 }, &ranges, &hits), Action { v: 0.0, omega: -1.2 });
    let (ranges, hits) = wall_at(&lidar, touching, -0.3, HitClass::Wall);
    assert_eq!(shield.filter(Action { v: 0.5, omega: 0.0 }, &ranges, &hits), Action { v: 0.0, omega: half });
    // A wall behind does not block going ahead.
    let (ranges, hits) = wall_at(&lidar, touching, std::f32::consts::PI, HitClass::Wall);
    assert_eq!(shield.filter(Action { v: 0.5, omega: 0.0 }, &ranges, &hits), Action { v: 0.5, omega: 0.0 });
}

#[test]
fn a_policy_that_always_drives_straight_keeps_moving_behind_the_shield() {
    // What the regression above looks like in a maze: with the first filter every robot
    // stopped for good at its first wall.
    let cfg = Config::default();
    let (shield, _) = shield(&cfg);
    let n = 16;
    let mut env = VecEnv::cpu(&cfg, WorldKind::Mazes, n).unwrap();
    env.reset(5).unwrap();
    let mut actions = vec![Action::default(); n];
    let mut moved = vec![0.0f32; n];
    for step in 0..300 {
        let before: Vec<(f32, f32)> = env.states().iter().map(|s| (s.x, s.y)).collect();
        let obs = env.obs();
        let b = obs.beams;
        for (i, a) in actions.iter_mut().enumerate() {
            *a = shield.filter(Action { v: 0.5, omega: 0.0 }, &obs.ranges[i * b..(i + 1) * b], &obs.hits[i * b..(i + 1) * b]);
        }
        let out = env.step(&actions).unwrap();
        assert!(out.info.iter().flatten().all(|i| !i.collision), "a collision at step {step}");
        let done: Vec<bool> = out.info.iter().map(|i| i.is_some()).collect();
        for (i, s) in env.states().iter().enumerate() {
            if step >= 200 && !done[i] {
                moved[i] += (s.x - before[i].0).hypot(s.y - before[i].1);
            }
        }
    }
    assert!(moved.iter().all(|&m| m > 1.0), "metres driven in the last 100 steps: {moved:?}");
}

#[test]
fn returns_from_the_target_pole_do_not_stop_the_robot() {
    let cfg = Config::default();
    let (shield, lidar) = shield(&cfg);
    let (ranges, hits) = wall_ahead(&lidar, 0.25, HitClass::Target);
    let cmd = Action { v: 0.5, omega: 0.0 };
    assert_eq!(shield.filter(cmd, &ranges, &hits), cmd);
}

/// Drives `n` mazes envs for `steps` steps with random commands, through `shield` when
/// given; returns (collisions, targets reached).
fn random_drive(cfg: &Config, shield: Option<&Shield>, n: usize, steps: usize) -> (usize, usize) {
    let mut env = VecEnv::cpu(cfg, WorldKind::Mazes, n).unwrap();
    env.reset(7).unwrap();
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    let mut actions = vec![Action::default(); n];
    let (mut collisions, mut reached) = (0, 0);
    for _ in 0..steps {
        let obs = env.obs();
        let b = obs.beams;
        for (i, a) in actions.iter_mut().enumerate() {
            // Mostly ahead, so that walls are met often.
            let cmd = Action { v: rng.random_range(0.2..=0.5), omega: rng.random_range(-1.5..=1.5) * rng.random_range(0.0f32..=1.0).powi(3) };
            *a = match shield {
                Some(s) => s.filter(cmd, &obs.ranges[i * b..(i + 1) * b], &obs.hits[i * b..(i + 1) * b]),
                None => cmd,
            };
        }
        let out = env.step(&actions).unwrap();
        collisions += out.info.iter().flatten().filter(|i| i.collision).count();
        reached += out.info.iter().flatten().filter(|i| i.success).count();
    }
    (collisions, reached)
}

#[test]
fn random_driving_through_the_shield_never_ends_in_a_wall() {
    let cfg = Config::default();
    let (shield, _) = shield(&cfg);
    let (unshielded, _) = random_drive(&cfg, None, 16, 400);
    assert!(unshielded > 50, "the same drive without the shield must meet walls often ({unshielded} collisions)");
    let (collisions, _) = random_drive(&cfg, Some(&shield), 16, 400);
    assert_eq!(collisions, 0);
}

#[test]
fn a_policy_deployed_behind_the_shield_keeps_everything_but_its_collisions() {
    use hrlnav::agent::random::RandomWalker;
    use hrlnav::agent::shield::Shielded;
    use hrlnav::eval::{Summary, run_trials};
    let cfg = Config::default();
    let trials = |policy: &mut dyn hrlnav::agent::Policy| {
        let mut env = VecEnv::cpu(&cfg, WorldKind::Rooms, 8).unwrap();
        let episodes = run_trials(&mut env, policy, 40, 11, || {}).unwrap().episodes;
        Summary::new(policy.name(), "rooms", 11, &episodes)
    };
    let robot = RobotParams::from_config(&cfg);
    let bare = trials(&mut RandomWalker::new(&robot, 5));
    let mut deployed = Shielded::new(Box::new(RandomWalker::new(&robot, 5)), shield(&cfg).0);
    let shielded = trials(&mut deployed);
    assert!(bare.collision > 0.5, "the random walker alone mostly ends in walls: {bare:?}");
    assert_eq!((shielded.agent.as_str(), shielded.collision), ("random", 0.0), "{shielded:?}");
}
