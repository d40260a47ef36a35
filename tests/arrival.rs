//! Who ends an episode at the target: under `Arrival::Declared` passing the target ends
//! nothing, a stop within the reach distance is a success and a stop anywhere else a failure;
//! a stop signal that always fires scores nothing; stops are refused where the simulator
//! decides arrival.

use glam::Vec2;
use hrlnav::agent::Policy;
use hrlnav::config::{Config, WorldKind};
use hrlnav::eval::{Summary, run_trials};
use hrlnav::sim::sensor::Observations;
use hrlnav::sim::{Action, Arrival, RobotState, VecEnv};

/// `n` CPU envs of `kind` where the robot declares its arrival, reset from `seed`.
fn declared(kind: WorldKind, n: usize, seed: u64) -> VecEnv {
    let mut env = VecEnv::cpu(&Config::default(), kind, n).unwrap();
    env.set_arrival(Arrival::Declared);
    env.reset(seed).unwrap();
    env
}

/// Turns towards `target` and drives there, slowly enough to stay within reach for a step.
fn pursue(s: &RobotState, target: Vec2) -> Action {
    let to = target - s.position();
    let err = hrlnav::world::geometry::wrap_angle(to.y.atan2(to.x) - s.theta);
    Action { v: if err.abs() < 0.4 { 0.3 } else { 0.0 }, omega: (2.0 * err).clamp(-1.5, 1.5) }
}

#[test]
fn declared_arrival_ends_an_episode_only_where_the_robot_stops_and_in_success_only_within_reach() {
    let cfg = Config::default();
    let n = 16;
    let mut env = declared(WorldKind::Lab, n, 3);
    // Each robot drives to its target, stays on past the first step within reach, and stops
    // on the second.
    let mut steps_within = vec![0u32; n];
    let mut successes = 0;
    for _ in 0..400 {
        let targets: Vec<Vec2> = env.worlds().iter().map(|w| w.target).collect();
        let actions: Vec<Action> = env.states().iter().zip(&targets).map(|(s, &t)| pursue(s, t)).collect();
        let stops: Vec<bool> = steps_within.iter().map(|&k| k >= 2).collect();
        let out = env.step_with_stops(&actions, &stops).unwrap();
        assert_eq!(out.arrival, Arrival::Declared);
        for i in 0..n {
            match out.info[i] {
                Some(info) if stops[i] => {
                    assert!(info.success && out.terminated[i], "env {i}: a stop within reach is a success");
                    assert_eq!(out.reward[i], cfg.reward.reach);
                    successes += 1;
                }
                Some(info) => assert!(info.collision || info.timeout, "env {i}: only a stop ends an episode at the target"),
                None => assert!(!out.terminated[i], "env {i}"),
            }
            steps_within[i] = if out.info[i].is_some() || !out.at_target[i] { 0 } else { steps_within[i] + 1 };
        }
        if successes >= n {
            break;
        }
    }
    assert!(successes >= n, "{successes} stops at the target");
}

#[test]
fn a_stop_away_from_the_target_is_a_failure_where_the_robot_stands() {
    let n = 8;
    let mut env = declared(WorldKind::Rooms, n, 4);
    let before = env.states().to_vec();
    let out = env.step_with_stops(&vec![Action { v: 0.5, omega: 0.0 }; n], &vec![true; n]).unwrap();
    for (i, b) in before.iter().enumerate() {
        let info = out.info[i].expect("a stop ends the episode");
        assert!(!info.success && !info.collision && !info.timeout && out.terminated[i]);
        assert_eq!((info.steps, info.path_length, out.reward[i]), (1, 0.0, 0.0));
        assert_eq!(out.final_obs.states[i].position(), b.position(), "the robot stopped");
    }
}

#[test]
fn stops_are_refused_where_the_simulator_decides_arrival() {
    let cfg = Config::default();
    let mut env = VecEnv::cpu(&cfg, WorldKind::Rooms, 2).unwrap();
    env.reset(5).unwrap();
    let err = env.step_with_stops(&[Action::default(); 2], &[true, false]).err().expect("refused");
    assert!(err.to_string().contains("declares its arrival"), "{err}");
    assert!(env.step_with_stops(&[Action::default(); 2], &[false, false]).is_ok());
}

/// A stop signal that fires on every observation.
struct AlwaysArrives {
    fired: Vec<bool>,
}

impl Policy for AlwaysArrives {
    fn name(&self) -> &str {
        "always-arrives"
    }
    fn act(&mut self, obs: &Observations, actions: &mut [Action]) {
        self.fired = vec![true; obs.n];
        actions.fill(Action { v: 0.5, omega: 0.0 });
    }
    fn stops(&self) -> Option<&[bool]> {
        Some(&self.fired)
    }
}

#[test]
fn a_stop_signal_that_always_fires_scores_zero() {
    let cfg = Config::default();
    for kind in [WorldKind::Rooms, WorldKind::Mazes, WorldKind::Lab] {
        let mut env = VecEnv::cpu(&cfg, kind, 8).unwrap();
        env.set_arrival(Arrival::Declared);
        let trials = run_trials(&mut env, &mut AlwaysArrives { fired: Vec::new() }, 40, 1_000_000, || {}).unwrap();
        let summary = Summary::new("always-arrives", kind.name(), 1_000_000, &trials.episodes);
        assert_eq!((summary.success, summary.spl, summary.mean_steps), (0.0, 0.0, 1.0), "{kind:?}");
    }
}

#[test]
fn a_policy_without_a_stop_signal_cannot_declare_arrival() {
    let cfg = Config::default();
    let mut env = VecEnv::cpu(&cfg, WorldKind::Rooms, 2).unwrap();
    env.set_arrival(Arrival::Declared);
    let mut walker = hrlnav::agent::random::RandomWalker::new(env.robot(), 0);
    let err = run_trials(&mut env, &mut walker, 4, 0, || {}).err().expect("refused");
    assert!(err.to_string().contains("no stop signal"), "{err}");
}
