//! Failures explained: a failed trial is sorted by the layer whose action was impossible
//! (collisions: L3's goal in a wall, L2's subgoal at a wall, or L1 with a reachable subgoal)
//! or by how its time ran out (stuck, looping, never saw the target, saw it); `eval
//! --failures` counts every failed trial once and draws one of each kind.

use glam::Vec2;
use hrlnav::agent::Marker;
use hrlnav::config::{Config, WorldKind};
use hrlnav::eval::RecordedEpisode;
use hrlnav::eval::failures::{FailureKind, STUCK_STEPS, classify};
use hrlnav::sim::{EpisodeInfo, VecEnv};

/// A world's point at a wall (within 1 cm of one) and one in the open (inside its free area,
/// 0.6 m from every wall).
fn wall_and_open(env: &VecEnv) -> (Vec2, Vec2) {
    let world = &env.worlds()[0];
    let b = world.bounds;
    let inside = |p: Vec2| world.free.iter().any(|r| p.cmpge(r.min).all() && p.cmple(r.max).all());
    let points: Vec<Vec2> = (0..200).flat_map(|i| (0..200).map(move |j| Vec2::new(i as f32, j as f32) / 200.0)).map(|u| b.min + u * (b.max - b.min)).collect();
    let wall = points.iter().copied().find(|&p| world.wall_distance_within(p, 1.0) < 0.01).expect("a wall");
    let open = points.iter().copied().find(|&p| inside(p) && world.wall_distance_within(p, 1.0) >= 0.6).expect("open ground");
    (wall, open)
}

fn episode(env: &VecEnv, info: EpisodeInfo, trajectory: Vec<Vec2>, markers: Vec<Marker>, saw_target: bool) -> RecordedEpisode {
    let headings = vec![0.0; trajectory.len()];
    RecordedEpisode {
        world: env.worlds()[0].clone(),
        trajectory,
        headings,
        collisions: Vec::new(),
        info,
        final_obs: env.obs().row(0),
        markers,
        saw_target,
        scans: Vec::new(),
    }
}

fn info(success: bool, collision: bool, path_length: f32) -> EpisodeInfo {
    EpisodeInfo { success, collision, timeout: !success && !collision, steps: 10, return_env: 0.0, path_length, shortest_path: None }
}

#[test]
fn each_failure_is_laid_at_the_layer_or_the_way_its_time_ran_out() {
    let cfg = Config::default();
    let mut env = VecEnv::cpu(&cfg, WorldKind::Rooms, 1).unwrap();
    env.reset(4).unwrap();
    let r = env.robot().radius;
    let (wall, open) = wall_and_open(&env);
    let (goal, sub) = (|p| Marker { goal: true, position: p }, |p| Marker { goal: false, position: p });
    let kind = |ep: RecordedEpisode| classify(&ep, r);
    let crash = |markers| episode(&env, info(false, true, 3.0), vec![open; 5], markers, true);
    assert_eq!(kind(episode(&env, info(true, false, 3.0), vec![open], vec![], true)), None);
    // The current (last issued) goal and subgoal decide, not older ones.
    assert_eq!(kind(crash(vec![goal(open), goal(wall), sub(open)])), Some(FailureKind::CollisionGoalInWall));
    assert_eq!(kind(crash(vec![goal(wall), goal(open), sub(open), sub(wall)])), Some(FailureKind::CollisionSubgoalAtWall));
    assert_eq!(kind(crash(vec![goal(open), sub(wall), sub(open)])), Some(FailureKind::CollisionClearSubgoal));
    assert_eq!(kind(crash(vec![])), Some(FailureKind::CollisionNoGoals));
    // Time-outs: standing still at the end; driving back and forth over two cells; a long
    // straight drive with and without the target ever in sight.
    let still: Vec<Vec2> = (0..STUCK_STEPS + 50).map(|k| open + Vec2::new(0.1 * k.min(30) as f32, 0.0)).collect();
    assert_eq!(kind(episode(&env, info(false, false, 3.0), still, vec![], true)), Some(FailureKind::TimeoutStuck));
    let shuttle: Vec<Vec2> = (0..400).map(|k| open + Vec2::new(if k % 20 < 10 { 0.0 } else { 0.6 }, 0.0)).collect();
    assert_eq!(kind(episode(&env, info(false, false, 40.0), shuttle, vec![], true)), Some(FailureKind::TimeoutLooping));
    let straight: Vec<Vec2> = (0..400).map(|k| open + Vec2::new(0.05 * k as f32, 0.0)).collect();
    assert_eq!(kind(episode(&env, info(false, false, 20.0), straight.clone(), vec![], false)), Some(FailureKind::TimeoutNeverSawTarget));
    assert_eq!(kind(episode(&env, info(false, false, 20.0), straight, vec![], true)), Some(FailureKind::TimeoutSawTarget));
}

#[test]
fn eval_sorts_every_failed_trial_once_and_draws_one_of_each_kind() {
    let dir = std::env::temp_dir().join(format!("hrlnav-failures-{}", std::process::id()));
    let req = hrlnav::eval::EvalRequest {
        agent: hrlnav::eval::Agent::Random,
        sim: hrlnav::eval::SimChoice { env: Some(WorldKind::Rooms), ..Default::default() },
        run: None,
        trials: Some(12),
        seed: Some(2_000_000),
        envs: Some(4),
        png: None,
        trials_csv: None,
        failures: Some(dir.clone()),
        shield_margin: None,
        stop: hrlnav::eval::StopRule::Simulator,
        quiet: true,
    };
    let summary = hrlnav::eval::evaluate(&req).unwrap();
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("failures.json")).unwrap()).unwrap();
    let failed = ((1.0 - summary.success) * 12.0).round() as u64;
    assert_eq!(json["failed"].as_u64(), Some(failed));
    let counts = json["counts"].as_object().unwrap();
    assert_eq!(counts.values().map(|v| v.as_u64().unwrap()).sum::<u64>(), failed);
    let pictures = std::fs::read_dir(&dir).unwrap().filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "png")).count();
    assert_eq!(pictures, counts.len(), "one picture per kind");
    std::fs::remove_dir_all(dir).unwrap();
}
