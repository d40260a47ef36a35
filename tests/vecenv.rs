//! VecEnv contract: `[N, …]` buffers, `r_env`, terminated vs truncated, and autoreset that
//! keeps the final observation and info while the row already holds the new episode.

use hrlnav::config::{Config, WorldKind};
use hrlnav::sim::{Action, VecEnv};

#[test]
fn buffers_are_shaped_n_by_features() {
    let cfg = Config::default();
    let mut env = VecEnv::cpu(&cfg, WorldKind::Mazes, 5).unwrap();
    let o = env.reset(0).unwrap();
    assert_eq!(o.ranges.len(), 5 * 360);
    assert_eq!(o.hits.len(), 5 * 360);
    assert_eq!(o.far.len(), 5 * 2 * 64 * 64);
    assert_eq!(o.near.len(), 5 * 2 * 32 * 32);
    assert_eq!((o.velocity.len(), o.odometry.len()), (10, 15));
    assert!(o.ranges.iter().all(|r| (0.05..=10.0).contains(r)));
}

#[test]
fn standing_still_truncates_at_the_step_limit_and_bootstraps() {
    let mut cfg = Config::default();
    cfg.episode.max_steps_mazes = 7;
    let mut env = VecEnv::cpu(&cfg, WorldKind::Mazes, 3).unwrap();
    env.reset(1).unwrap();
    let stop = vec![Action::default(); 3];
    for step in 1..=7 {
        let out = env.step(&stop).unwrap();
        let last = step == 7;
        assert!(out.truncated.iter().all(|&t| t == last), "step {step}");
        assert!(out.terminated.iter().all(|&t| !t));
        assert!(out.reward.iter().all(|&r| r == 0.0));
        assert_eq!(out.final_obs.env.len(), if last { 3 } else { 0 });
        if last {
            let info = out.info[0].unwrap();
            assert!(info.timeout && !info.success && !info.collision);
            assert_eq!(info.steps, 7);
        }
    }
}

#[test]
fn collisions_terminate_with_the_collision_reward_and_autoreset() {
    let cfg = Config::default();
    let n = 16;
    let mut env = VecEnv::cpu(&cfg, WorldKind::Mazes, n).unwrap();
    env.reset(2).unwrap();
    let starts: Vec<_> = env.worlds().iter().map(|w| w.start).collect();
    // Full speed ahead: every robot meets a wall within a few metres.
    let ahead = vec![Action { v: 0.5, omega: 0.0 }; n];
    let mut ended = vec![false; n];
    for _ in 0..200 {
        let before = env.states().to_vec();
        let out = env.step(&ahead).unwrap();
        for (k, &i) in out.final_obs.env.iter().enumerate() {
            assert!(out.terminated[i] && !out.truncated[i]);
            let info = out.info[i].unwrap();
            assert!(info.collision || info.success);
            assert_eq!(out.reward[i], if info.success { cfg.reward.reach } else { cfg.reward.collision });
            if !ended[i] {
                // The final state is the first episode's, the row's state a new start.
                assert!(out.final_obs.states[k].position().distance(before[i].position()) <= 0.1 + 1e-5);
                assert_ne!(out.states[i].position(), starts[i].position);
                // The final observation differs from the new episode's first one.
                let (a, b) = (&out.final_obs.obs.ranges[k * 360..(k + 1) * 360], &out.obs.ranges[i * 360..(i + 1) * 360]);
                assert_ne!(a, b);
                ended[i] = true;
            }
        }
        if ended.iter().all(|&e| e) {
            break;
        }
    }
    assert!(ended.iter().all(|&e| e), "every robot driving straight must collide");
}

#[test]
fn collisions_that_do_not_end_episodes_cost_the_collision_reward_and_stop_the_robot() {
    let mut cfg = Config::default();
    cfg.episode.max_steps_mazes = 60;
    let n = 8;
    let mut env = VecEnv::cpu(&cfg, WorldKind::Mazes, n).unwrap();
    env.set_collisions_end_episodes(false);
    env.reset(2).unwrap();
    let ahead = vec![Action { v: 0.5, omega: 0.0 }; n];
    let mut collisions = vec![0u32; n];
    // Envs whose robot drove into the pole: their new episode is not checked.
    let mut reached_pole = vec![false; n];
    for step in 1..=60 {
        let before = env.states().to_vec();
        let out = env.step(&ahead).unwrap();
        for i in 0..n {
            let reached = out.info[i].is_some_and(|info| info.success);
            assert_eq!(out.terminated[i], reached, "step {step}, env {i}: only the target ends an episode");
            reached_pole[i] |= reached;
            if out.collided[i] {
                collisions[i] += 1;
                assert_eq!(out.reward[i], cfg.reward.collision);
                if collisions[i] > 1 && out.info[i].is_none() {
                    // Pressed against the wall, it stays where the first collision left it
                    // (states after an episode's end are the next episode's start).
                    assert!(out.states[i].position().distance(before[i].position()) < 1e-3, "step {step}, env {i}");
                }
            }
            if step == 60 && !reached_pole[i] {
                let info = out.info[i].expect("truncated");
                assert!(info.timeout && info.collision && !info.success, "env {i}: {info:?}");
                assert_eq!(info.return_env, collisions[i] as f32 * cfg.reward.collision);
            }
        }
    }
    assert!((0..n).all(|i| reached_pole[i] || collisions[i] > 1), "every robot driving straight must hit a wall and stay there: {collisions:?}");
    assert!(reached_pole.iter().filter(|&&r| r).count() < n / 2, "most robots must meet a wall: {reached_pole:?}");
}

#[test]
fn reaching_the_target_pays_the_reach_reward() {
    // Targets within 1.5 m geodesic, and a controller that turns to the target, then drives.
    let mut cfg = Config::default();
    cfg.curriculum.max_geodesic = Some(1.5);
    let n = 8;
    let mut env = VecEnv::cpu(&cfg, WorldKind::Rooms, n).unwrap();
    env.reset(3).unwrap();
    let (mut reached, mut ended) = (0, 0);
    for _ in 0..300 {
        let actions: Vec<Action> = env
            .states()
            .iter()
            .zip(env.worlds())
            .map(|(s, w)| {
                let d = w.target - s.position();
                let err = hrlnav::world::geometry::wrap_angle(d.y.atan2(d.x) - s.theta);
                Action { v: if err.abs() < 0.05 { 0.5 } else { 0.0 }, omega: (err * 5.0).clamp(-1.5, 1.5) }
            })
            .collect();
        let out = env.step(&actions).unwrap();
        for i in 0..n {
            if let Some(info) = out.info[i] {
                ended += 1;
                assert_eq!(info.shortest_path.is_some(), info.success, "without asking, only successes get a geodesic");
                if info.success {
                    let l = info.shortest_path.unwrap();
                    assert_eq!(out.reward[i], cfg.reward.reach);
                    assert!(out.terminated[i]);
                    assert!(l <= info.path_length + 0.2, "l {l} vs path {}", info.path_length);
                    reached += 1;
                }
            }
        }
    }
    assert!(reached as f64 >= 0.8 * ended as f64 && reached > 20, "reached {reached} of {ended}");
}
