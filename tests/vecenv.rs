//! VecEnv contract: `[N, …]` buffers, `r_env`, terminated vs truncated, and autoreset that
//! keeps the final observation and info while the row already holds the new episode; the
//! step's next observation is the final one where the episode ended, the row elsewhere; a held
//! env stays as it was while the others step exactly as they would without it held.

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
fn an_agents_cut_truncates_after_the_next_step_alone() {
    // The hierarchy's top-layer budget ends an episode through the step limit's path.
    let mut env = VecEnv::cpu(&Config::default(), WorldKind::Mazes, 3).unwrap();
    env.reset(1).unwrap();
    let stop = vec![Action::default(); 3];
    env.step(&stop).unwrap();
    env.truncate_after_next_step(1);
    let out = env.step(&stop).unwrap();
    assert_eq!(out.truncated, &[false, true, false]);
    assert!(out.terminated.iter().all(|&t| !t));
    let info = out.info[1].unwrap();
    assert!(info.timeout && !info.success && !info.collision && info.steps == 2, "{info:?}");
    assert_eq!(out.final_obs.env, vec![1]);
    // The cut was the ended episode's: the next one runs on.
    let out = env.step(&stop).unwrap();
    assert!(out.truncated.iter().all(|&t| !t) && out.info.iter().all(Option::is_none));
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

#[test]
fn next_obs_is_the_final_observation_where_the_episode_ended_and_obs_elsewhere() {
    let mut cfg = Config::default();
    cfg.episode.max_steps_mazes = 25;
    let n = 12;
    let mut env = VecEnv::cpu(&cfg, WorldKind::Mazes, n).unwrap();
    env.reset(5).unwrap();
    // Full speed ahead, some envs turning: collisions, time-outs and envs that go on mix.
    let actions: Vec<Action> = (0..n).map(|i| Action { v: 0.5, omega: if i % 3 == 0 { 1.0 } else { 0.0 } }).collect();
    let (mut with_ends, mut without) = (0, 0);
    for _ in 0..60 {
        let out = env.step(&actions).unwrap();
        let next = out.next_obs();
        let fin = out.final_obs;
        if fin.env.is_empty() {
            assert!(matches!(next, std::borrow::Cow::Borrowed(_)), "no copy when no episode ended");
            without += 1;
        } else {
            with_ends += 1;
        }
        assert_eq!(next.n, n);
        let rows: Vec<f32> = (0..n).map(|i| i as f32).collect();
        let finals: Vec<f32> = fin.env.iter().map(|&i| -(i as f32)).collect();
        let spliced = out.splice_final(&rows, &finals);
        assert_eq!(spliced.len(), n);
        for (i, &spliced_row) in spliced.iter().enumerate() {
            let ended = fin.env.iter().position(|&e| e == i);
            assert_eq!(ended.is_some(), out.info[i].is_some(), "env {i}");
            let (src, row) = match ended {
                Some(k) => (&fin.obs, k),
                None => (out.obs, i),
            };
            assert_eq!(next.row(i).ranges, src.row(row).ranges, "env {i}");
            assert_eq!(next.row(i).hits, src.row(row).hits, "env {i}");
            assert_eq!(next.row(i).far, src.row(row).far, "env {i}");
            assert_eq!(next.row(i).near, src.row(row).near, "env {i}");
            assert_eq!(next.row(i).velocity, src.row(row).velocity, "env {i}");
            assert_eq!(next.row(i).odometry, src.row(row).odometry, "env {i}");
            let (o, r) = out.next_row(i);
            assert_eq!(o.row(r).far, src.row(row).far, "env {i}");
            let state = match ended {
                Some(k) => fin.states[k],
                None => out.states[i],
            };
            assert_eq!(out.next_state(i), state, "env {i}");
            assert_eq!(spliced_row, if ended.is_some() { -(i as f32) } else { i as f32 });
            if ended.is_some() {
                // The env's row of `obs` is already the next episode's.
                assert_ne!(next.row(i).ranges, out.obs.row(i).ranges, "env {i}");
            }
        }
    }
    assert!(with_ends > 0 && without > 0, "both kinds of step ({with_ends} with ends, {without} without)");
}

/// An env held still keeps its observation (it is not sensed again: its pose did not change),
/// ends nothing and counts no step, while every other env steps bit for bit as it does with
/// nothing held; an evaluation holds the envs that have played their trials.
#[test]
fn a_held_env_keeps_its_observation_and_the_others_step_as_without_it() {
    let cfg = Config::default();
    let n = 4;
    let (mut free, mut holding) = (VecEnv::cpu(&cfg, WorldKind::Rooms, n).unwrap(), VecEnv::cpu(&cfg, WorldKind::Rooms, n).unwrap());
    free.reset(21).unwrap();
    holding.reset(21).unwrap();
    let actions = vec![Action { v: 0.4, omega: 0.6 }; n];
    let held = [false, true, false, false];
    let b = holding.obs().beams;
    let before = holding.obs().clone();
    for step in 0..30 {
        let a = free.step(&actions).unwrap();
        let (ranges, far, infos) = (a.obs.ranges.clone(), a.obs.far.clone(), a.info.to_vec());
        let h = holding.step_with(&actions, &[], &held).unwrap();
        for i in [0, 2, 3] {
            assert_eq!(h.obs.ranges[i * b..(i + 1) * b], ranges[i * b..(i + 1) * b], "step {step} env {i}");
            assert_eq!(h.obs.far[i * h.obs.far_floats..(i + 1) * h.obs.far_floats], far[i * h.obs.far_floats..(i + 1) * h.obs.far_floats]);
            assert_eq!(h.info[i], infos[i]);
        }
        let f = h.obs.far_floats;
        assert_eq!(h.obs.ranges[b..2 * b], before.ranges[b..2 * b]);
        assert_eq!(h.obs.far[f..2 * f], before.far[f..2 * f]);
        assert!(h.info[1].is_none() && h.reward[1] == 0.0 && h.obs.odometry[3..6] == [0.0; 3]);
    }
}
