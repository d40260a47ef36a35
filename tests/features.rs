//! Each observation feature (src/agent/features.rs) on hand-made scans and states: its size,
//! the floats it writes (computed by hand), what a new episode forgets, and its config error
//! naming the field; a layer's observation is its features in order, as wide as their sum.

mod common;

use glam::Vec2;
use hrlnav::agent::features::{EnvMemory, Feature, Frontier, ObsLayout, Row, Sectors, Trail, Visits, flat_layout, prog1, prog2};
use hrlnav::agent::frontier::FrontierMapper;
use hrlnav::sim::RobotState;
use hrlnav::sim::motion::Motion;
use hrlnav::sim::robot::RobotParams;
use hrlnav::sim::sensor::cpu::CpuSensor;
use hrlnav::sim::sensor::{HitClass, SensorSpec};
use hrlnav::train::RunConfig;
use hrlnav::world::geometry::Pose;

/// 8 beams: 4 sectors of 2.
const RANGES: [f32; 8] = [3.0, 1.0, 0.5, 0.4, 10.0, 10.0, 1.5, 2.5];
/// Beams 1 and 6 hit the pole.
const HITS: [u32; 8] = [1, 2, 1, 1, 0, 0, 2, 1];

fn layout(features: Vec<Feature>) -> ObsLayout {
    ObsLayout { features }
}

/// The floats `layout` writes for `row`.
fn write(layout: &ObsLayout, row: &mut Row) -> Vec<f32> {
    let mut out = Vec::new();
    layout.write(row, &mut out);
    assert_eq!(out.len(), layout.sensing_dim());
    out
}

fn error(f: &Feature) -> String {
    format!("{:#}", f.validate().unwrap_err())
}

fn sectors(sectors: usize, range: f32) -> Sectors {
    Sectors { sectors, range, field: "hrl.l3_lidar_sectors", range_field: "hrl.l3_lidar_range", count_field: None, joins_previous: false }
}

#[test]
fn latents_are_the_rows_of_the_batched_encoding() {
    let (far, near) = (Feature::FarLatent { z: 3 }, Feature::NearLatent { z: 2 });
    assert_eq!((far.size(), near.size()), (3, 2));
    assert_eq!(write(&layout(vec![far.clone()]), &mut Row { latent: &[0.5, -1.0, 2.0], ..Row::default() }), [0.5, -1.0, 2.0]);
    assert!(far.validate().is_ok() && far.describe("L3 sees").is_none(), "the paper's own input");
}

#[test]
fn velocities_are_measured_then_commanded_over_the_robots_limits() {
    let robot = RobotParams {
        radius: 0.1,
        v_min: 0.0,
        v_max: 0.5,
        omega_max: 2.0,
        lin_acc_max: 0.0,
        ang_acc_max: 0.0,
        dt: 0.25,
        max_substep_length: 0.05,
        reach_distance: 0.3,
        stop_on_reach: true,
    };
    let f = Feature::Velocities;
    assert_eq!(f.size(), 4);
    // 0.0625 m forward and 0.25 rad in 0.25 s: 0.25 m/s of 0.5, 1 rad/s of 2; commanded (0.25, −1).
    let mut row = Row { odometry: &[0.0625, 0.01, 0.25], velocity: &[0.25, -1.0], robot: Some(&robot), ..Row::default() };
    assert_eq!(write(&layout(vec![f]), &mut row), [0.5, 0.5, 0.5, -0.5]);
}

#[test]
fn lidar_sectors_are_the_nearest_return_per_sector_over_the_range() {
    let f = Feature::LidarSectors(sectors(4, 2.0));
    assert_eq!(f.size(), 4);
    let mut row = Row { ranges: &RANGES, hits: &HITS, ..Row::default() };
    assert_eq!(write(&layout(vec![f.clone()]), &mut row), [0.5, 0.2, 1.0, 0.75]);
    assert!(error(&Feature::LidarSectors(sectors(4, 0.0))).contains("hrl.l3_lidar_range"));
    assert!(f.validate_sensor(4).is_ok());
    let err = format!("{:#}", f.validate_sensor(3).unwrap_err());
    assert!(err.contains("hrl.l3_lidar_sectors") && err.contains("3 beams"), "{err}");
    assert_eq!(layout(vec![f]).describe("L3 sees"), ["L3 sees 4 lidar sectors"]);
}

#[test]
fn target_sectors_see_only_the_poles_returns() {
    let f = Feature::TargetSectors(Sectors { field: "hrl.l3_target_sectors", range_field: "hrl.l3_target_range", ..sectors(4, 2.0) });
    assert_eq!(f.size(), 4);
    let mut row = Row { ranges: &RANGES, hits: &HITS, ..Row::default() };
    assert_eq!(write(&layout(vec![f.clone()]), &mut row), [0.5, 1.0, 1.0, 0.75]);
    assert_eq!(layout(vec![f]).describe("L3 sees"), ["L3 sees the target's returns in 4 sectors"]);
    // L2's share L2's lidar sectors: their words continue those, and they need some.
    let s = RunConfig::from_toml_str("agent = \"hrl\"\n[hrl]\nl2_lidar_sectors = 4\nl2_target_sectors = true\n", "t").unwrap().run.hrl;
    let [_, l2, _] = s.layouts(5, 0, 0);
    assert_eq!(l2.describe("L2 sees"), ["L2 sees 4 lidar sectors and the target's returns per sector"]);
    let Feature::TargetSectors(t) = &l2.features[2] else { panic!("{l2:?}") };
    let err = error(&Feature::TargetSectors(Sectors { sectors: 0, ..t.clone() }));
    assert!(err.contains("hrl.l2_target_sectors") && err.contains("hrl.l2_lidar_sectors"), "{err}");
    let err = format!("{:#}", l2.validate_sensor(3).unwrap_err());
    assert!(err.contains("hrl.l2_lidar_sectors"), "{err}");
}

#[test]
fn the_trail_is_the_last_goal_origins_from_where_the_robot_stands() {
    let f = Feature::Trail(Trail { len: 2, scale: 2.0 });
    assert_eq!(f.size(), 4);
    let (l, mut memory) = (layout(vec![f.clone()]), EnvMemory::default());
    let at = |x: f32| Motion { translation: Vec2::new(x, 0.0), rotation: 0.0 };
    // Before any goal, every place is the start, where the robot stands.
    let mut row = Row { memory: Some(&mut memory), ..Row::default() };
    assert_eq!(write(&l, &mut row), [0.0; 4]);
    // A goal issued 1 m ahead of the start; the robot now 2 m ahead: 1 m and 2 m behind, over 2 m.
    memory.remember_goal(at(1.0));
    let mut row = Row { memory: Some(&mut memory), episode_motion: at(2.0), ..Row::default() };
    assert_eq!(write(&l, &mut row), [-0.5, 0.0, -1.0, 0.0]);
    assert_eq!(memory.origins(), [Vec2::new(1.0, 0.0)]);
    // A new episode forgets it.
    memory.reset();
    let mut row = Row { memory: Some(&mut memory), episode_motion: at(2.0), ..Row::default() };
    assert_eq!(write(&l, &mut row), [-1.0, 0.0, -1.0, 0.0]);
    assert!(error(&Feature::Trail(Trail { len: 17, scale: 1.0 })).contains("hrl.l3.observation.trail"));
    assert_eq!(l.describe("L3 sees"), ["L3 sees where it issued its last 2 goals"]);
}

#[test]
fn the_map_of_visits_counts_goal_origins_around_the_robot() {
    let f = Feature::Visits(Visits { side: 3, cell: 1.0 });
    assert_eq!(f.size(), 9);
    let (l, mut memory) = (layout(vec![f]), EnvMemory::default());
    let at = |x: f32| Motion { translation: Vec2::new(x, 0.0), rotation: 0.0 };
    // The start's fillers of goals not issued are not visits.
    assert_eq!(write(&l, &mut Row { memory: Some(&mut memory), ..Row::default() }), [0.0; 9]);
    // Goals from the start (twice) and 1 m ahead, the robot at the start: centre twice (1),
    // row 2 (x = +1 m), column 1 (y = 0) once (0.5).
    for x in [0.0, 0.0, 1.0] {
        memory.remember_goal(at(x));
    }
    assert_eq!(write(&l, &mut Row { memory: Some(&mut memory), ..Row::default() }), [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.5, 0.0]);
    // 2 m ahead of the start: the origins are 1 m (row 0) and 2 m behind (off the map).
    assert_eq!(write(&l, &mut Row { memory: Some(&mut memory), episode_motion: at(2.0), ..Row::default() }), [0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    memory.reset();
    assert_eq!(write(&l, &mut Row { memory: Some(&mut memory), ..Row::default() }), [0.0; 9]);
    assert!(error(&Feature::Visits(Visits { side: 4, cell: 1.0 })).contains("hrl.l3.observation.visits"));
    assert!(error(&Feature::Visits(Visits { side: 17, cell: 1.0 })).contains("hrl.l3.observation.visits"));
    assert!(error(&Feature::Visits(Visits { side: 3, cell: 0.0 })).contains("hrl.l3.observation.visit_cell"));
    assert_eq!(l.describe("L3 sees"), ["L3 sees a 3 × 3 map of where it issued goals (1 m cells)"]);
}

#[test]
fn the_frontier_cue_leads_to_the_pole_its_map_remembers_until_a_new_episode() {
    let cfg = RunConfig::from_toml_str("agent = \"hrl\"\n[hrl]\nl3_frontier = true\n", "t").unwrap();
    let mapper = FrontierMapper::for_sim(&cfg.sim).unwrap();
    let f = Feature::Frontier(Frontier { scale: 1.0 });
    assert_eq!(f.size(), 3);
    // A 6 × 3 m room, the pole 3.5 m ahead of the robot in plain sight.
    let start = Pose { position: Vec2::new(1.0, 1.5), theta: 0.0 };
    let world = common::box_world(6.0, 3.0, &[], start.position, Vec2::new(4.5, 1.5));
    let spec = SensorSpec::from_config(&cfg.sim).unwrap();
    let b = spec.lidar.beams as usize;
    let (mut ranges, mut hits) = (vec![0.0; b], vec![0; b]);
    CpuSensor::new(spec).scan(&world, &RobotState::at(start), &mut ranges, &mut hits);
    let (l, mut memory) = (layout(vec![f]), EnvMemory::default());
    let cue =
        |memory: &mut EnvMemory, hits: &[u32]| write(&l, &mut Row { ranges: &ranges, hits, memory: Some(memory), mapper: Some(&mapper), ..Row::default() });
    let seen = cue(&mut memory, &hits);
    assert!(seen[2] == 1.0 && (seen[0] - 1.0).abs() < 0.1 && seen[1].abs() < 0.1, "1 m straight towards the pole: {seen:?}");
    // The same scan with the pole's returns withheld: the map still knows the pole ...
    let blind: Vec<u32> = hits.iter().map(|&h| if h == HitClass::Target as u32 { HitClass::None as u32 } else { h }).collect();
    assert_eq!(cue(&mut memory, &blind)[2], 1.0);
    // ... until a new episode empties it.
    memory.reset();
    assert_eq!(cue(&mut memory, &blind)[2], 0.0);
    assert!(l.describe("L3 sees")[0].starts_with("L3 sees the first goal range of its path to the nearest frontier"));
}

#[test]
fn progress_is_the_goal_over_its_range_written_by_the_caller() {
    assert_eq!((Feature::Prog2.size(), Feature::Prog1.size()), (2, 3));
    assert_eq!(prog2(Vec2::new(0.5, -0.25), 2.0), [0.25, -0.125]);
    assert_eq!(prog1([0.3, 0.15, 0.25], 0.3, 0.5), [1.0, 0.5, 0.5]);
    // The layout leaves it to the caller: it follows the (sub)goal's motion after a step.
    let l = layout(vec![Feature::NearLatent { z: 2 }, Feature::Prog2]);
    assert_eq!((l.dim(), l.sensing_dim()), (4, 2));
    assert_eq!(write(&l, &mut Row { latent: &[1.0, 2.0], ..Row::default() }), [1.0, 2.0]);
}

#[test]
fn a_layers_observation_is_its_features_in_config_order() {
    let text = "agent = \"hrl\"\n[hrl]\nl2_lidar_sectors = 12\nl2_target_sectors = true\nl3_lidar_sectors = 6\nl3_target_sectors = 8\nl3_trail = 3\n\
                l3_visits = 5\nl3_frontier = true\n";
    let s = RunConfig::from_toml_str(text, "t").unwrap().run.hrl;
    let [l1, l2, l3] = s.layouts(32, 16, 64);
    assert_eq!(l1.features, [Feature::Prog1]);
    assert_eq!((l2.dim(), l2.sensing_dim()), (16 + 2 * 12 + 2, 16 + 2 * 12));
    assert_eq!(l3.dim(), 32 + 6 + 8 + 2 * 3 + 25 + 3);
    let kinds: Vec<&str> = l3
        .features
        .iter()
        .map(|f| match f {
            Feature::FarLatent { .. } => "far",
            Feature::LidarSectors(_) => "lidar",
            Feature::TargetSectors(_) => "target",
            Feature::Trail(_) => "trail",
            Feature::Visits(_) => "visits",
            Feature::Frontier(_) => "frontier",
            _ => "other",
        })
        .collect();
    assert_eq!(kinds, ["far", "lidar", "target", "trail", "visits", "frontier"]);
    // The paper's design: latents and progress alone.
    let paper = RunConfig::from_toml_str("agent = \"hrl\"\n", "t").unwrap().run.hrl;
    assert_eq!(paper.layouts(32, 16, 64).map(|l| l.dim()), [3, 16 + 2, 32]);
    assert_eq!(flat_layout(32, 0, 2.0).dim(), 32 + 4);
    assert_eq!(flat_layout(32, 16, 2.0).describe("sees"), ["sees 16 lidar sectors"]);
}
