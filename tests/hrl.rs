//! The hierarchy: `f_1`, `f_2` follow a goal through the robot's own odometry exactly as
//! the world frame says it moved; `d_i`, `r_prog` and `r_act` are what the paper defines;
//! the layers act on their own time scales, batched over only the envs that need them;
//! `p3` learns; a run killed with SIGKILL resumes, and `eval` / `render` read it.

mod common;

use glam::Vec2;
use hrlnav::agent::hrl::{Advance, DetectorCounts, EnvLayers, Hierarchy, HrlAgent, HrlPolicy, Layer, P3, Subgoal, f1, f2, reached};
use hrlnav::agent::{lidar_sectors, target_sectors};
use hrlnav::config::{Config, WorldKind};
use hrlnav::sim::motion::Motion;
use hrlnav::sim::robot::RobotParams;
use hrlnav::sim::sensor::gather;
use hrlnav::sim::{Action, VecEnv};
use hrlnav::train::RunConfig;
use hrlnav::train::hac::{r_act, r_prog};
use hrlnav::vae::{GridEncoder, GridKind};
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

#[test]
fn lidar_sectors_are_the_nearest_return_per_sector_cut_to_range() {
    // 8 beams in 4 sectors of 2: the nearer of each pair, cut to 2 m, over 2 m.
    let ranges = [3.0, 1.0, 0.5, 0.4, 10.0, 10.0, 1.5, 2.5];
    assert_eq!(lidar_sectors(&ranges, 4, 2.0), vec![0.5, 0.2, 1.0, 0.75]);
    // Sectors that do not divide the beams still cover each beam exactly once.
    assert_eq!(lidar_sectors(&ranges, 3, 2.0), vec![0.25, 0.2, 0.75]);
    assert!(lidar_sectors(&ranges, 0, 2.0).is_empty());
    // The target's sectors see only the beams that hit the pole (class 2); 1 elsewhere.
    let hits = [1, 2, 1, 1, 0, 0, 2, 1];
    assert_eq!(target_sectors(&ranges, &hits, 4, 2.0), vec![0.5, 1.0, 1.0, 0.75]);
}

fn untrained_agent(cfg: &RunConfig) -> HrlAgent {
    let device = burn::tensor::Device::flex();
    let far = GridEncoder::shipped(GridKind::Far, &device).unwrap();
    let near = GridEncoder::shipped(GridKind::Near, &device).unwrap();
    let shield = hrlnav::agent::shield::Shield::for_sim(&cfg.sim, cfg.run.hrl.shield_margin).unwrap();
    let frontier = cfg.run.hrl.l3.observation.frontier.then(|| hrlnav::agent::frontier::FrontierMapper::for_sim(&cfg.sim).unwrap());
    HrlAgent::new(cfg.run.hrl.clone(), &cfg.run.td3, far, near, RobotParams::from_config(&cfg.sim), &device, 7).with_shield(shield).with_frontier(frontier)
}

#[test]
fn a_shielded_hierarchy_stores_the_velocity_the_robot_was_given() {
    let cfg = RunConfig::from_toml_str("agent = \"hrl\"\n[world]\nkind = \"rooms\"\n[hrl]\nshield_margin = 0.03\n", "t").unwrap();
    let agent = untrained_agent(&cfg);
    let mut env = VecEnv::cpu(&cfg.sim, WorldKind::Rooms, 4).unwrap();
    let mut obs = env.reset(5).unwrap().clone();
    // Env 1 has walls all around, just at the margin: it may only turn in place.
    let b = obs.beams;
    obs.ranges[b..2 * b].fill(0.2 + 0.03);
    obs.hits[b..2 * b].fill(hrlnav::sim::sensor::HitClass::Wall as u32);
    let mut actions = vec![Action::default(); 4];
    let issued = Hierarchy::new(4).act(&agent, &obs, &mut hrlnav::agent::hrl::Deterministic, &mut actions);
    assert_eq!(actions[1].v, 0.0);
    // The same networks (same seed) without the filter drive env 1 forward.
    let mut free = cfg.clone();
    free.run.hrl.shield_margin = None;
    let mut unfiltered = vec![Action::default(); 4];
    Hierarchy::new(4).act(&untrained_agent(&free), &obs, &mut hrlnav::agent::hrl::Deterministic, &mut unfiltered);
    assert!(unfiltered[1].v > 0.0, "{unfiltered:?}");
    // L1's stored actions are, denormalised, exactly the commands the envs got.
    let robot = RobotParams::from_config(&cfg.sim);
    let mut driven = vec![0.0; 8];
    hrlnav::agent::flat::action_bounds(&robot).to_env(&issued[Layer::L1].action, &mut driven);
    for (a, d) in actions.iter().zip(driven.chunks_exact(2)) {
        assert!((a.v - d[0]).abs() < 1e-5 && (a.omega - d[1]).abs() < 1e-5, "{a:?} vs {d:?}");
    }
}

#[test]
fn the_layers_act_on_their_own_time_scales() {
    let cfg = RunConfig::from_toml_str("agent = \"hrl\"\n[hrl]\nsubgoals_per_goal = 3\nsteps_per_subgoal = 4\n", "t").unwrap();
    let s = &cfg.run.hrl;
    let still = [0.0; 3];
    // A goal 0.9 m and a subgoal 0.3 m ahead, both being followed.
    let following = || EnvLayers {
        goal: Vec2::new(0.9, 0.0),
        subgoal: Subgoal { position: Vec2::new(0.3, 0.0), velocity: 0.5 },
        need_goal: false,
        need_sub: false,
        ..EnvLayers::default()
    };
    let mut e = following();
    // The robot stands still: every 4th step L1's budget ends the subgoal, the 3rd such end the goal.
    let mut ends = Vec::new();
    for step in 1..=12 {
        let a = e.advance(still, false, s);
        assert!(!a.d1 && !a.d2);
        if a.sub_end {
            ends.push((step, a.goal_end));
            e.steps_used = 0; // what L2's new subgoal does
        }
        assert_eq!((e.need_sub, e.need_goal), (a.sub_end, a.goal_end));
    }
    assert_eq!(ends, vec![(4, false), (8, false), (12, true)]);
    // Driving 0.25 m straight ahead reaches the subgoal (d1 within 0.1 m), not the goal.
    let mut e = following();
    let a = e.advance([0.25, 0.0, 0.0], false, s);
    assert!(a.d1 && a.sub_end && !a.d2 && !a.goal_end, "{a:?}");
    assert!((a.prog1_after - Vec2::new(0.05, 0.0)).length() < 1e-6 && (a.prog2 - Vec2::new(0.65, 0.0)).length() < 1e-6);
    // Driving to the goal ends both; so does the end of the episode.
    let a = e.advance([0.6, 0.0, 0.0], false, s);
    assert!(a.d2 && a.sub_end && a.goal_end, "{a:?}");
    let mut e = EnvLayers { need_goal: false, need_sub: false, goal: Vec2::new(1.0, 0.0), ..EnvLayers::default() };
    e.subgoal.position = Vec2::new(0.3, 0.0);
    let a = e.advance(still, true, s);
    assert!(a.sub_end && a.goal_end);
}

#[test]
fn actions_map_to_goals_and_subgoals_within_range() {
    let cfg = RunConfig::from_toml_str("agent = \"hrl\"\n", "t").unwrap();
    let (s, robot) = (&cfg.run.hrl, RobotParams::from_config(&cfg.sim));
    assert!((s.goal(&[1.0, 1.0]).length() - 1.0).abs() < 1e-6, "goals stay within 1 m");
    assert_eq!(s.goal(&[0.5, -0.25]), Vec2::new(0.5, -0.25));
    let sub = s.subgoal(&[0.0, -1.0, 1.0], &robot);
    assert!((sub.position - Vec2::new(0.0, -0.3)).length() < 1e-6 && (sub.velocity - robot.v_max).abs() < 1e-6);
    assert_eq!(s.subgoal(&[0.0, 0.0, -1.0], &robot).velocity, robot.v_min);
}

#[test]
fn batched_acting_runs_each_layer_over_only_the_envs_that_need_it() {
    let cfg = RunConfig::from_toml_str(
        "agent = \"hrl\"\n[world]\nkind = \"rooms\"\n[hrl]\nl2_lidar_sectors = 12\nl2_target_sectors = true\nl3_lidar_sectors = 6\nl3_target_sectors = 8\n",
        "t",
    )
    .unwrap();
    let agent = untrained_agent(&cfg);
    let mut env = VecEnv::cpu(&cfg.sim, WorldKind::Rooms, 5).unwrap();
    let obs = env.reset(3).unwrap().clone();
    let mut h = Hierarchy::new(5);
    // Env 0, 2 need a goal (and so a subgoal), env 3 a subgoal only, envs 1, 4 nothing.
    for i in [1, 3, 4] {
        h.layers[i] = EnvLayers {
            goal: Vec2::new(0.5, 0.5),
            need_goal: false,
            need_sub: i == 3,
            subgoal: Subgoal { position: Vec2::new(0.2, 0.0), velocity: 0.3 },
            ..EnvLayers::default()
        };
    }
    let before = h.layers.clone();
    let mut actions = vec![Action::default(); 5];
    let issued = h.act(&agent, &obs, &mut hrlnav::agent::hrl::Deterministic, &mut actions);
    let layers = &h.layers;
    let [l1, l2, l3] = &issued;
    assert_eq!(l3.rows, vec![0, 2]);
    assert_eq!(l2.rows, vec![0, 2, 3]);
    assert!(layers.iter().all(|e| !e.need_goal && !e.need_sub));
    // L3 saw exactly those rows' far latents, encoded alone, then their lidar sectors, then
    // their target sectors.
    let (zf, d3) = (agent.far.latent(), agent.far.latent() + 6 + 8);
    assert_eq!(l3.obs.len(), 2 * d3);
    let far = agent.far.encode(&gather(&obs.far, obs.far_floats, &[0, 2]));
    for (k, i) in [0, 2].into_iter().enumerate() {
        let row = &l3.obs[k * d3..(k + 1) * d3];
        assert_eq!(&row[..zf], &far[k * zf..(k + 1) * zf]);
        let scan = i * obs.beams..(i + 1) * obs.beams;
        assert_eq!(row[zf..zf + 6], lidar_sectors(&obs.ranges[scan.clone()], 6, 2.0)[..]);
        assert_eq!(row[zf + 6..], target_sectors(&obs.ranges[scan.clone()], &obs.hits[scan], 8, 10.0)[..]);
    }
    assert_eq!(l3.action.len(), 2 * 2);
    // L2 saw those rows' near latents, then their lidar sectors (walls, target), then prog2.
    let (zn, d2) = (agent.near.latent(), agent.near.latent() + 2 * 12 + 2);
    assert_eq!(l2.obs.len(), 3 * d2);
    let near = agent.near.encode(&gather(&obs.near, obs.near_floats, &[0, 2, 3]));
    for (k, i) in [0, 2, 3].into_iter().enumerate() {
        let row = &l2.obs[k * d2..(k + 1) * d2];
        assert_eq!(&row[..zn], &near[k * zn..(k + 1) * zn]);
        let scan = i * obs.beams..(i + 1) * obs.beams;
        assert_eq!(row[zn..zn + 12], lidar_sectors(&obs.ranges[scan.clone()], 12, 2.0)[..]);
        assert_eq!(row[zn + 12..zn + 24], target_sectors(&obs.ranges[scan.clone()], &obs.hits[scan], 12, 2.0)[..]);
    }
    // Untouched envs keep their goal and subgoal; L1 acts for all within the robot's limits.
    for i in [1, 4] {
        assert_eq!(layers[i], before[i]);
    }
    assert_eq!(layers[3].goal, before[3].goal);
    assert_ne!(layers[3].subgoal, before[3].subgoal);
    assert!(layers[0].goal.length() <= 1.0 + 1e-6 && layers[3].subgoal.position.length() <= 0.3 + 1e-6);
    let robot = RobotParams::from_config(&cfg.sim);
    assert!(actions.iter().all(|a| (robot.v_min..=robot.v_max).contains(&a.v) && a.omega.abs() <= robot.omega_max));
    assert_eq!(l1.obs.len(), 5 * 3);
}

/// One rooms env, an untrained hierarchy with `hrl` added to its `[hrl]` section, and L3
/// made to issue a goal after each odometry step the robot is said to have taken.
struct GoalsInOneEnv {
    cfg: RunConfig,
    agent: HrlAgent,
    obs: hrlnav::sim::sensor::Observations,
    hierarchy: Hierarchy,
    actions: Vec<Action>,
}

impl GoalsInOneEnv {
    fn new(hrl: &str) -> Self {
        let cfg = RunConfig::from_toml_str(&format!("agent = \"hrl\"\n[world]\nkind = \"rooms\"\n[hrl]\n{hrl}"), "t").unwrap();
        let agent = untrained_agent(&cfg);
        let obs = VecEnv::cpu(&cfg.sim, WorldKind::Rooms, 1).unwrap().reset(3).unwrap().clone();
        Self { cfg, agent, obs, hierarchy: Hierarchy::new(1), actions: vec![Action::default()] }
    }

    /// L3's observation `[1, obs_dim]` for the goal it issues after the robot followed
    /// `odometry` (none: the episode's first goal).
    fn l3_obs_after(&mut self, odometry: Option<[f32; 3]>) -> Vec<f32> {
        if let Some(odometry) = odometry {
            self.hierarchy.layers[0].advance(odometry, false, &self.cfg.run.hrl);
            self.hierarchy.layers[0].need_goal = true;
        }
        let [_, _, l3] = self.hierarchy.act(&self.agent, &self.obs, &mut hrlnav::agent::hrl::Deterministic, &mut self.actions);
        l3.obs
    }
}

#[test]
fn l3_sees_where_it_issued_its_last_goals_from_where_the_robot_now_stands() {
    let mut env = GoalsInOneEnv::new("l3_trail = 3\ngoal_range = 2.0\n");
    let (zf, d3) = (env.agent.far.latent(), env.agent.far.latent() + 2 * 3);
    // The first goal of an episode: every place is the start, where the robot stands.
    let first = env.l3_obs_after(None);
    assert_eq!(first.len(), d3);
    assert_eq!(first[zf..d3], [0.0; 6]);
    // The robot drives 1 m ahead and turns left by 90°, then L3 acts again: the place of the
    // first goal lies 1 m away on its left (+y), over goal_range 2 m.
    let seen = env.l3_obs_after(Some([1.0, 0.0, std::f32::consts::FRAC_PI_2]))[zf..d3].to_vec();
    assert!(seen[0].abs() < 1e-6 && (seen[1] - 0.5).abs() < 1e-6, "{seen:?}");
    assert_eq!(seen[0..2], seen[2..4]);
    assert_eq!(seen[2..4], seen[4..6]);
    // One more metre ahead: the newest place is 1 m behind, the older ones 1.4 m away.
    let seen = env.l3_obs_after(Some([1.0, 0.0, 0.0]))[zf..d3].to_vec();
    let places: Vec<f32> = seen.chunks(2).map(|p| Vec2::new(p[0], p[1]).length() * 2.0).collect();
    assert!((places[0] - 1.0).abs() < 1e-5 && (places[1] - 2f32.sqrt()).abs() < 1e-5 && (places[2] - 2f32.sqrt()).abs() < 1e-5, "{places:?}");
    // A new episode forgets the trail, though the env's memory still holds the old one.
    env.hierarchy.begin_episode(0);
    assert_eq!(env.l3_obs_after(None)[zf..d3], [0.0; 6]);
}

#[test]
fn l3_maps_where_it_issued_goals_this_episode_around_where_the_robot_now_stands() {
    let mut env = GoalsInOneEnv::new("l3_visits = 3\nl3_visit_cell = 1.0\n");
    let zf = env.agent.far.latent();
    let mut visits_after = |odometry: Option<[f32; 3]>| {
        let l3_obs = env.l3_obs_after(odometry);
        assert_eq!(l3_obs.len(), zf + 9);
        l3_obs[zf..].to_vec()
    };
    // L3 sees the places of the goals issued before this one: none at the episode's start.
    assert_eq!(visits_after(None), [0.0; 9]);
    // 1 m ahead and a 90° turn left: the first origin is now 1 m on the left (row 1, column 2).
    assert_eq!(visits_after(Some([1.0, 0.0, std::f32::consts::FRAC_PI_2])), [0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0]);
    // Goals from where the robot stands: the centre cell passed once, then twice.
    assert_eq!(visits_after(Some([0.0, 0.0, 0.0])), [0.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.0, 0.0, 0.0]);
    assert_eq!(visits_after(Some([0.0, 0.0, 0.0])), [0.0, 0.0, 0.0, 0.0, 1.0, 0.5, 0.0, 0.0, 0.0]);
    // 3 m further ahead every origin lies 3 m behind, off the map.
    assert_eq!(visits_after(Some([3.0, 0.0, 0.0])), [0.0; 9]);
    // A new episode forgets them.
    env.hierarchy.begin_episode(0);
    assert_eq!(env.l3_obs_after(None)[zf..], [0.0; 9]);
}

#[test]
fn a_layers_own_gamma_replaces_td3_gamma_for_that_layer_only() {
    let cfg = RunConfig::from_toml_str("agent = \"hrl\"\n[hrl.l3]\ngamma = 0.98\n", "t").unwrap();
    let agent = untrained_agent(&cfg);
    assert_eq!(agent.td3[Layer::L3].config().gamma, 0.98);
    assert_eq!((agent.td3[Layer::L1].config().gamma, agent.td3[Layer::L2].config().gamma), (0.95, 0.95));
}

#[test]
fn p3_learns_to_tell_reached_from_not_reached() {
    let cfg = RunConfig::from_toml_str("agent = \"hrl\"\n", "t").unwrap();
    let mut p3 = P3::new(cfg.run.hrl.p3.clone(), 8, 4, &burn::tensor::Device::flex(), 1);
    let mut rng = common::rng(5);
    // "Reached" latents have a positive first coordinate, the others a negative one.
    let mut sample = |n: usize| {
        let mut x = Vec::new();
        let mut y = Vec::new();
        for k in 0..n {
            let reached = k % 2 == 0;
            x.push(if reached { rng.random_range(0.5..2.0) } else { rng.random_range(-2.0..-0.5) });
            x.extend((0..7).map(|_| rng.random_range(-1.0f32..1.0)));
            y.push(reached as u8 as f32);
        }
        (x, y)
    };
    let accuracy = |p3: &P3, x: &[f32], y: &[f32]| p3.fires(x).iter().zip(y).filter(|(f, y)| **f == (**y > 0.5)).count() as f64 / y.len() as f64;
    let (test_x, test_y) = sample(400);
    let first_loss = {
        let (x, y) = sample(64);
        p3.update(&x, &y)
    };
    let mut loss = first_loss;
    for _ in 0..150 {
        let (x, y) = sample(64);
        loss = p3.update(&x, &y);
    }
    assert!(loss < 0.5 * first_loss, "loss {first_loss} -> {loss}");
    assert!(accuracy(&p3, &test_x, &test_y) > 0.95, "accuracy {}", accuracy(&p3, &test_x, &test_y));
    let mut counts = DetectorCounts::default();
    for (f, t) in [(true, true), (true, false), (false, true), (true, true)] {
        counts.add(f, t);
    }
    assert_eq!((counts.precision(), counts.recall()), (2.0 / 3.0, 2.0 / 3.0));
}

#[test]
fn evaluation_follows_the_hierarchy_through_episodes_with_markers_and_p3_figures() {
    let cfg = RunConfig::from_toml_str("agent = \"hrl\"\n[world]\nkind = \"rooms\"\n", "t").unwrap();
    let mut env = VecEnv::cpu(&cfg.sim, WorldKind::Rooms, 3).unwrap();
    let mut policy = HrlPolicy::new(untrained_agent(&cfg));
    let trials = hrlnav::eval::run_trials(&mut env, &mut policy, 6, 11, || {}).unwrap();
    assert_eq!(trials.episodes.len(), 6);
    assert!(trials.stops.iter().all(|s| s.is_some()), "every trial has a p3 verdict");
    let first = &trials.first;
    let goals: Vec<_> = first.markers.iter().filter(|m| m.goal).collect();
    assert!(!goals.is_empty() && first.markers.len() > goals.len(), "goals and subgoals are recorded");
    // The first goal is issued at the start pose, within the goal range of it.
    assert!(goals[0].position.distance(first.world.start.position) <= 1.0 + 1e-4);
    // A subgoal is issued within 0.3 m of the robot: the first one of the start pose.
    let sub = first.markers.iter().find(|m| !m.goal).unwrap();
    assert!(sub.position.distance(first.world.start.position) <= 0.3 + 1e-4);
    let summary = hrlnav::eval::Summary::new("hrl", "rooms", 11, &trials.episodes).with_policy(&policy, &trials);
    let json = serde_json::to_value(&summary).unwrap();
    for key in ["p3_precision", "p3_recall", "success_p3_stop"] {
        assert!(json.get(key).is_some(), "{key} missing in {json}");
    }
    let stop = json["success_p3_stop"].as_f64().unwrap();
    assert!(stop <= summary.success, "p3 cannot stop more episodes in success than succeeded");
}

const TINY: &str = "agent = \"hrl\"\n\
    [world]\nkind = \"rooms\"\n\
    [td3]\nbatch_size = 32\n\
    [hrl]\nl2_lidar_sectors = 4\nl2_target_sectors = true\nl3_lidar_sectors = 4\nl3_target_sectors = 4\nshield_margin = 0.03\n\
    [hrl.l1]\nhidden = [16, 16]\nlearning_starts = 100\n\
    [hrl.l2]\nhidden = [16, 16]\nlearning_starts = 100\n\
    [hrl.l3]\nhidden = [16, 16]\nlearning_starts = 40\ngamma = 0.98\n\
    [hrl.p3]\nupdate_every = 1\n\
    [train]\nenvs = 4\nsteps = 3200\ncheckpoint_every = 800\nlog_every = 400\n";

#[test]
fn hrl_configs_name_bad_fields() {
    for (text, field) in [
        ("agent = \"hrl\"\n[hrl]\nsubgoal_range = 0.0\n", "hrl.subgoal_range"),
        ("[hrl.l2]\nhiden = [4]\n", "hiden"),
        ("[hrl.p3]\nthreshold = 2.0\n", "hrl.p3.threshold"),
        ("agent = \"hrl\"\n[hrl]\nshield_margin = -0.1\n", "hrl.shield_margin"),
        ("agent = \"hrl\"\n[hrl]\nl2_target_sectors = true\n", "hrl.l2_target_sectors"),
        ("agent = \"hrl\"\n[hrl]\nl3_target_sectors = 4\nl3_target_range = 0.0\n", "hrl.l3.observation.target_range"),
        ("agent = \"hrl\"\n[hrl]\nl3_lidar_sectors = 4\nl3_lidar_range = 0.0\n", "hrl.l3.observation.lidar_range"),
        ("agent = \"hrl\"\n[hrl.l3]\ngamma = 1.5\n", "hrl.l3.learner.gamma"),
        ("agent = \"hrl\"\n[hrl]\nl3_trail = 17\n", "hrl.l3.observation.trail"),
        ("agent = \"hrl\"\n[hrl]\nl3_visits = 4\n", "hrl.l3.observation.visits"),
        ("agent = \"hrl\"\n[hrl]\nl3_visits = 3\nl3_visit_cell = 0.0\n", "hrl.l3.observation.visit_cell"),
    ] {
        let err = format!("{:#}", RunConfig::from_toml_str(text, "bad.toml").unwrap_err());
        assert!(err.contains("bad.toml") && err.contains(field), "{text:?}: {err}");
    }
    for name in ["rooms-hrl", "mazes-hrl"] {
        let cfg = RunConfig::load(std::path::Path::new(&format!("configs/{name}.toml"))).unwrap();
        assert_eq!((cfg.sim.world.kind.name(), cfg.run.agent), (&name[..5], hrlnav::train::AgentKind::Hrl));
    }
}

#[test]
fn a_hierarchy_trained_with_collisions_that_do_not_end_episodes_ends_them_only_on_target_or_time() {
    let dir = common::scratch("hrl", "bump");
    let config = TINY
        .replace("kind = \"rooms\"", "kind = \"mazes\"")
        .replace("[train]\n", "[train]\ncollisions_end_episodes = false\n")
        .replace("shield_margin = 0.03\n", "")
        + "[episode]\nmax_steps_mazes = 100\n";
    std::fs::write(dir.join("bump.toml"), config).unwrap();
    let run = dir.join("run");
    let out =
        common::hrlnav(&["train", "--config", dir.join("bump.toml").to_str().unwrap(), "--out", run.to_str().unwrap(), "--steps", "1600", "--threads", "1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let [success, timeout, collision] = ["success_rate", "timeout_rate", "collision_rate"].map(|c| common::metric_column(&run, c));
    assert_eq!(success.len(), 4);
    for (row, (s, t)) in success.iter().zip(&timeout).enumerate() {
        // Every env ends an episode of 100 steps in each row of 400.
        assert!((s + t - 1.0).abs() < 1e-3, "row {row}: success {s}, timeout {t}");
    }
    assert!(collision.iter().any(|&c| c > 0.0), "untrained layers in mazes must hit walls: {collision:?}");
}

#[test]
fn a_hierarchy_with_the_frontier_cue_trains_and_is_evaluated() {
    let dir = common::scratch("hrl", "frontier");
    let config = TINY.replace("kind = \"rooms\"", "kind = \"mazes\"").replace("[hrl]\n", "[hrl]\nl3_frontier = true\n");
    std::fs::write(dir.join("frontier.toml"), config).unwrap();
    let run = dir.join("run");
    let out = common::hrlnav(&[
        "train",
        "--config",
        dir.join("frontier.toml").to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--steps",
        "1600",
        "--threads",
        "1",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(common::metric_column(&run, "l3_transitions").last().is_some_and(|&t| t > 0.0), "L3 learned from transitions with the cue");
    assert!(std::fs::read_to_string(run.join("config.toml")).unwrap().contains("frontier = true"));
    let out = common::hrlnav(&["eval", "--agent", "hrl", "--run", run.to_str().unwrap(), "--trials", "4", "--envs", "2", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((v["agent"].as_str(), v["env"].as_str(), v["trials"].as_u64()), (Some("hrl"), Some("mazes"), Some(4)), "{v}");
}

#[test]
fn a_hierarchy_run_killed_with_sigkill_resumes_and_is_evaluated() {
    let dir = common::scratch("hrl", "kill");
    let run = common::kill_and_resume(&dir, TINY, 3200, &["checkpoint.bpk", "policy.bpk", "encoder.bpk", "encoder-near.bpk", "curves.png"]);
    let header = std::fs::read_to_string(run.join("metrics.csv")).unwrap().lines().next().unwrap().to_string();
    for col in ["l1_critic_loss", "l2_updates_per_sec", "l3_mean_reward", "p3_precision", "learn_s"] {
        assert!(header.split(',').any(|c| c == col), "{col} missing in {header}");
    }
    let out = common::hrlnav(&["eval", "--agent", "hrl", "--run", run.to_str().unwrap(), "--trials", "6", "--envs", "3", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((v["agent"].as_str(), v["trials"].as_u64()), (Some("hrl"), Some(6)));
    assert!(v["success_p3_stop"].as_f64().is_some() && v.get("p3_precision").is_some() && v.get("p3_recall").is_some(), "{v}");
    let png = dir.join("ep.png");
    let out = common::hrlnav(&["render", "--agent", "hrl", "--run", run.to_str().unwrap(), "--out", png.to_str().unwrap()]);
    assert!(out.status.success() && png.is_file(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = common::hrlnav(&["eval", "--agent", "hrl", "--run", dir.join("nothing").to_str().unwrap()]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("not a run folder"));
}

#[test]
fn updates_per_vec_step_do_not_depend_on_the_number_of_envs() {
    use hrlnav::train::RunTrainer;
    use hrlnav::train::hrl::HrlTrainer;
    let updates = |envs: usize| {
        let cfg = RunConfig::from_toml_str(
            &format!(
                "agent = \"hrl\"\n[train]\nenvs = {envs}\n\
                 [hrl.l1]\nupdates_per_transition = 0.0\nupdates_per_vec_step = 1.5\nlearning_starts = 0\nbatch_size = 4\nhidden = [8]\n"
            ),
            "t",
        )
        .unwrap();
        let weights = |kind| hrlnav::vae::shipped_weights(kind).to_vec();
        let mut t = HrlTrainer::new(cfg, weights(GridKind::Far), weights(GridKind::Near), &hrlnav::train::device::TrainDevice::cpu()).unwrap();
        for _ in 0..10 {
            t.step().unwrap();
        }
        t.updates()[0]
    };
    // 1.5 updates owed per vec step, from the first (the replay holds a batch of 4 at once).
    assert_eq!(updates(4), 15);
    assert_eq!(updates(16), 15);
}

/// The trainer asks the hierarchy for the L2 sensing and L3 observations of the (sub)goals
/// that ended (`observe_span_ends`): acting on them issues exactly what computing them afresh
/// issues, and leaves the frontier maps as they were.
#[test]
fn rows_reused_from_the_last_step_act_as_rows_computed_afresh() {
    let text = "agent = \"hrl\"\n[world]\nkind = \"mazes\"\n[hrl]\nl2_lidar_sectors = 16\nl2_target_sectors = true\nl3_trail = 4\nl3_frontier = true\n";
    let cfg = RunConfig::from_toml_str(text, "t").unwrap();
    let agent = untrained_agent(&cfg);
    let n = 6;
    let mut env = VecEnv::cpu(&cfg.sim, WorldKind::Mazes, n).unwrap();
    let obs = env.reset(9).unwrap().clone();
    // Every env mid-episode (a goal issued before), needing a goal and a subgoal.
    let fresh_layers = vec![EnvLayers { goals_issued: 1, need_goal: true, need_sub: true, ..EnvLayers::default() }; n];
    let fresh = || {
        let mut h = Hierarchy::new(n);
        h.layers = fresh_layers.clone();
        h
    };
    // What the trainer computed in the step before for the rows whose spans ended, encoded
    // among themselves alone.
    let ended_rows = [1, 3, 4];
    let ends = |i: usize| ended_rows.contains(&i);
    let adv: Vec<Advance> = (0..n)
        .map(|i| Advance { prog1_before: Vec2::ZERO, prog1_after: Vec2::ZERO, prog2: Vec2::ZERO, d1: false, d2: false, sub_end: ends(i), goal_end: ends(i) })
        .collect();
    let mut reused = fresh();
    reused.observe_span_ends(&agent, &obs, &adv, &[false; 6]);
    // The same maps as after the trainer's step, built again (the computation is deterministic).
    let mut afresh = fresh();
    agent.l3_obs(&obs, &fresh_layers, &mut afresh.memory, &ended_rows);
    let act = |h: &mut Hierarchy| {
        let mut actions = vec![Action::default(); n];
        let issued = h.act(&agent, &obs, &mut hrlnav::agent::hrl::Deterministic, &mut actions);
        let [_, l2, l3] = issued;
        (l3.obs, l2.obs, l3.action, actions.iter().map(|a| (a.v, a.omega)).collect::<Vec<_>>())
    };
    let (a, b) = (act(&mut reused), act(&mut afresh));
    assert_eq!(a.0, b.0, "L3's observations");
    assert_eq!(a.1, b.1, "L2's observations");
    assert_eq!((&a.2, &a.3), (&b.2, &b.3), "the goals and commands");
    // Both memories now give the same observations: the maps and trails agree.
    let rows: Vec<usize> = (0..n).collect();
    assert_eq!(agent.l3_obs(&obs, &reused.layers, &mut reused.memory, &rows), agent.l3_obs(&obs, &afresh.layers, &mut afresh.memory, &rows));
}

/// `hrl.frozen_lower` (Fig. 4's top layer trained alone): L1 and L2 come from the named run
/// and learn nothing while L3 learns; a config whose lower layers differ from that run's is
/// refused, naming the field.
#[test]
fn a_top_layer_trained_alone_leaves_the_frozen_runs_lower_layers_as_they_were() {
    use hrlnav::train::RunTrainer;
    use hrlnav::train::hrl::HrlTrainer;
    let source = hrlnav::run::RunFolder::open(std::path::Path::new("results/ablations/hrl-paper-before-text/rooms")).unwrap();
    let frozen = source.hrl_policy(&burn::tensor::Device::flex()).unwrap().agent;
    let text = "agent = \"hrl\"\n[train]\nenvs = 4\n[hrl]\nfrozen_lower = \"results/ablations/hrl-paper-before-text/rooms\"\n\
                [hrl.l3]\nupdates_per_transition = 0.0\nupdates_per_vec_step = 1.0\nlearning_starts = 0\nbatch_size = 2\nhidden = [8]\n";
    let cfg = RunConfig::from_toml_str(text, "t").unwrap();
    let weights = |kind| hrlnav::vae::shipped_weights(kind).to_vec();
    let mut t = HrlTrainer::new(cfg, weights(GridKind::Far), weights(GridKind::Near), &hrlnav::train::device::TrainDevice::cpu()).unwrap();
    for _ in 0..60 {
        t.step().unwrap();
    }
    let [u1, u2, u3] = t.updates();
    assert_eq!((u1, u2), (0, 0), "the lower layers learn nothing");
    assert!(u3 > 0, "L3 learns");
    assert_eq!(t.agent.td3[Layer::L1].parameters(), frozen.td3[Layer::L1].parameters(), "L1 is the frozen run's");
    assert_eq!(t.agent.td3[Layer::L2].parameters(), frozen.td3[Layer::L2].parameters(), "L2 is the frozen run's");
    let other = text.replace("[hrl]\n", "[hrl]\nl2_lidar_sectors = 16\n");
    let cfg = RunConfig::from_toml_str(&other, "t").unwrap();
    let err = HrlTrainer::new(cfg, weights(GridKind::Far), weights(GridKind::Near), &hrlnav::train::device::TrainDevice::cpu()).err().expect("refused");
    assert!(format!("{err:#}").contains("hrl.frozen_lower"), "{err:#}");
}
