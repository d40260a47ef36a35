//! Contract of the frontier explorer (src/agent/frontier.rs): with nothing but its lidar
//! and odometry it finds the hidden target in both world families, and the paths it plans
//! keep it out of the walls; L3's frontier cue (`hrl.l3.observation.frontier`) is the start of the same
//! path, in the robot's current frame.

mod common;

use std::f32::consts::FRAC_PI_2;

use glam::Vec2;
use hrlnav::agent::features::Frontier;
use hrlnav::agent::frontier::{FrontierExplorer, FrontierMapper};
use hrlnav::agent::hrl::EnvLayers;
use hrlnav::config::{Config, WorldKind};
use hrlnav::eval::{Summary, run_trials};
use hrlnav::sim::motion::Motion;
use hrlnav::sim::sensor::cpu::CpuSensor;
use hrlnav::sim::sensor::{HitClass, SensorSpec};
use hrlnav::sim::{RobotState, VecEnv};
use hrlnav::train::RunConfig;
use hrlnav::world::geometry::{Pose, Rect};

fn explore(kind: WorldKind, trials: usize) -> Summary {
    let cfg = Config::default();
    let mut explorer = FrontierExplorer::for_sim(&cfg).unwrap();
    let mut env = VecEnv::cpu(&cfg, kind, 8).unwrap();
    let episodes = run_trials(&mut env, &mut explorer, trials, 7, || {}).unwrap().episodes;
    Summary::new("frontier", kind.name(), 7, &episodes)
}

#[test]
fn the_frontier_explorer_finds_hidden_targets_without_collisions() {
    // The random walker reaches 0.8 % of mazes targets and 8 % of rooms ones (results/table.md).
    let mazes = explore(WorldKind::Mazes, 24);
    assert_eq!(mazes.collision, 0.0, "{mazes:?}");
    assert!(mazes.success >= 0.7 && mazes.spl >= 0.4, "{mazes:?}");
    let rooms = explore(WorldKind::Rooms, 24);
    assert_eq!(rooms.collision, 0.0, "{rooms:?}");
    assert!(rooms.success >= 0.9 && rooms.spl >= 0.6, "{rooms:?}");
}

/// One scan of `world` from `pose`: `(ranges, hits)`.
fn scan(cfg: &Config, world: &hrlnav::world::World, pose: Pose) -> (Vec<f32>, Vec<u32>) {
    let spec = SensorSpec::from_config(cfg).unwrap();
    let b = spec.lidar.beams as usize;
    let sensor = CpuSensor::new(spec);
    let (mut ranges, mut hits) = (vec![0.0; b], vec![0; b]);
    sensor.scan(world, &RobotState::at(pose), &mut ranges, &mut hits);
    (ranges, hits)
}

#[test]
fn l3s_frontier_cue_leads_to_a_seen_target_else_into_unseen_space_and_a_new_episode_forgets_the_map() {
    let cfg = RunConfig::from_toml_str("agent = \"hrl\"\n[hrl]\nl3_frontier = true\n", "t").unwrap();
    let mapper = FrontierMapper::for_sim(&cfg.sim).unwrap();
    let (frontier, mut map) = (Frontier { scale: 1.0 }, mapper.new_map());
    // A 6 × 3 m room; the robot at (1, 1.5) faces +x, the pole 3.5 m ahead in plain sight.
    let start = Pose { position: Vec2::new(1.0, 1.5), theta: 0.0 };
    let open = common::box_world(6.0, 3.0, &[], start.position, Vec2::new(4.5, 1.5));
    let (r, h) = scan(&cfg.sim, &open, start);
    let cue = frontier.cue(&mapper, &mut map, Motion::default(), &r, &h);
    assert!(cue[2] == 1.0 && (cue[0] - 1.0).abs() < 0.1 && cue[1].abs() < 0.1, "1 m straight towards the pole: {cue:?}");
    // The robot has turned 90° left on the spot: the pole, on the same map, is to its right,
    // though this scan's returns from it are withheld (only the map remembers it).
    let mut turned = EnvLayers { goals_issued: 1, ..EnvLayers::default() };
    turned.advance([0.0, 0.0, FRAC_PI_2], false, &cfg.run.hrl);
    let (r, mut h) = scan(&cfg.sim, &open, Pose { theta: FRAC_PI_2, ..start });
    assert!(h.contains(&(HitClass::Target as u32)));
    h.iter_mut().filter(|c| **c == HitClass::Target as u32).for_each(|c| *c = HitClass::None as u32);
    let cue = frontier.cue(&mapper, &mut map, turned.episode_motion, &r, &h);
    assert!(cue[2] == 1.0 && cue[0].abs() < 0.1 && (cue[1] + 1.0).abs() < 0.1, "{cue:?}");
    // A new episode in a room whose pole hides behind a wall (x = 3, open above y = 2.6):
    // the map starts empty, so no target, and the cue leads 1 m towards unseen space.
    let wall = Rect::new(Vec2::new(2.95, 0.0), Vec2::new(3.05, 2.6));
    let hidden = common::box_world(6.0, 4.0, &[wall], Vec2::new(1.0, 1.0), Vec2::new(4.5, 1.0));
    let (r, h) = scan(&cfg.sim, &hidden, hidden.start);
    assert!(h.iter().all(|&c| c != HitClass::Target as u32), "the wall hides the pole");
    map.reset();
    let cue = frontier.cue(&mapper, &mut map, Motion::default(), &r, &h);
    let reach = Vec2::new(cue[0], cue[1]).length();
    assert!(cue[2] == 0.0 && (0.95..1.15).contains(&reach), "{cue:?}");
}
