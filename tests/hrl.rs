//! The hierarchy's progress functions: `f_1`, `f_2` follow a goal through the robot's own
//! odometry exactly as the world frame says it moved; `d_i`, `r_prog` and `r_act` are what
//! the paper defines.

use glam::Vec2;
use hrlnav::agent::hrl::{Motion, Subgoal, f1, f2, r_act, r_prog, reached};
use hrlnav::config::{Config, WorldKind};
use hrlnav::sim::{Action, VecEnv};
use rand::{Rng, SeedableRng};

#[test]
fn progress_follows_the_goal_through_the_simulators_odometry() {
    let cfg = Config::default();
    let mut env = VecEnv::cpu(&cfg, WorldKind::Rooms, 1).unwrap();
    env.reset(4).unwrap();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let goal = Vec2::new(0.8, -0.4);
    let start = env.states()[0];
    let goal_world = start.position() + Vec2::from_angle(start.theta).rotate(goal);
    let mut motion = Motion::default();
    let mut checked = 0;
    for _ in 0..40 {
        let a = Action { v: rng.random_range(0.0..0.5), omega: rng.random_range(-1.5..1.5) };
        let out = env.step(&[a]).unwrap();
        if out.info[0].is_some() {
            break; // a new episode: the goal belonged to the old one
        }
        motion = motion.then(out.obs.odometry[..3].try_into().unwrap());
        let now = out.states[0];
        let expected = Vec2::from_angle(-now.theta).rotate(goal_world - now.position());
        let prog = f2(goal, motion);
        assert!((prog - expected).length() < 1e-4, "step {checked}: f2 {prog} vs world {expected}");
        let p1 = f1(Subgoal { position: goal, velocity: 0.3 }, motion);
        assert_eq!(p1, [prog.x, prog.y, 0.3]);
        checked += 1;
    }
    assert!(checked >= 5, "the robot collided after {checked} steps; pick another seed");
}

#[test]
fn reaching_and_the_intrinsic_rewards() {
    assert!(reached(Vec2::new(0.05, 0.0), 0.1) && !reached(Vec2::new(0.1, 0.05), 0.1));
    // Halfway from 1 m to 0.5 m: half of the initial distance; reaching adds the bonus.
    let r = r_prog(Vec2::new(1.0, 0.0), Vec2::new(0.5, 0.0), 1.0, false, 1.0);
    assert!((r - 0.5).abs() < 1e-6);
    let r = r_prog(Vec2::new(0.0, 0.2), Vec2::new(0.0, 0.05), 0.4, true, 1.0);
    assert!((r - (0.15 / 0.4 + 1.0)).abs() < 1e-6);
    assert!(r_prog(Vec2::new(0.3, 0.0), Vec2::new(0.4, 0.0), 0.3, false, 1.0) < 0.0, "moving away is penalised");
    assert!((r_act(Vec2::new(0.6, 0.8), 0.01) - 0.01).abs() < 1e-7);
}
