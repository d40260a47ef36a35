//! What `hrlnav render` draws: a figure at least 800 px wide (PNG, or SVG with the legend's
//! labels and the caption line as text), a cross where a collision ended the episode, a GIF of
//! several frames with the scan, episodes of the outcome asked for (each seed played as if
//! alone: a policy held at the end of one run is not held in the next), and scans recorded
//! only where a figure asks for them.

mod common;

use std::path::PathBuf;

use common::box_world;
use glam::Vec2;
use hrlnav::agent::random::RandomWalker;
use hrlnav::agent::{Marker, Policy};
use hrlnav::config::{BackendKind, Config, WorldKind};
use hrlnav::eval::render::{Outcome, RenderRequest, caption, figure, render};
use hrlnav::eval::{Agent, RecordedEpisode, Recording, SimChoice, run_trials_with};
use hrlnav::render::animation::{frame_positions, gif_bytes};
use hrlnav::render::figure::{self, Figure};
use hrlnav::sim::sensor::{LidarSpec, Observations};
use hrlnav::sim::{Action, EpisodeInfo, VecEnv};
use hrlnav::world::geodesic;
use image::{Rgb, RgbImage};
use plotters::style::RGBColor;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hrlnav-render-figure-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The random walker's first episode in rooms from `seed`, recorded as `recording` asks.
fn walk(seed: u64, recording: Recording) -> (RecordedEpisode, VecEnv) {
    let cfg = Config::default();
    let mut env = VecEnv::cpu(&cfg, WorldKind::Rooms, 1).unwrap();
    let mut walker = RandomWalker::new(env.robot(), seed);
    let first = run_trials_with(&mut env, &mut walker, 1, seed, recording, |_, _| {}).unwrap().first;
    (first, env)
}

/// A robot driven straight from (1, 1.5) into the right wall of a 6 × 3 m box, where it
/// collides, with one L3 goal and two L2 subgoals on the way.
fn crash(collided: bool) -> RecordedEpisode {
    let world = box_world(6.0, 3.0, &[], Vec2::new(1.0, 1.5), Vec2::new(2.0, 2.6));
    let trajectory: Vec<Vec2> = (0..=23).map(|k| Vec2::new(1.0 + 0.2 * k as f32, 1.5)).collect();
    let steps = trajectory.len() as u32 - 1;
    let info = EpisodeInfo {
        success: false,
        collision: collided,
        timeout: !collided,
        steps,
        return_env: -1.0,
        path_length: 0.2 * steps as f32,
        shortest_path: Some(1.2),
    };
    let markers = vec![
        Marker { goal: true, position: Vec2::new(5.0, 2.0) },
        Marker { goal: false, position: Vec2::new(2.0, 1.5) },
        Marker { goal: false, position: Vec2::new(3.0, 1.5) },
    ];
    RecordedEpisode {
        world,
        headings: vec![0.0; trajectory.len()],
        collisions: if collided { vec![trajectory.len() - 1] } else { Vec::new() },
        trajectory,
        info,
        final_obs: Observations::default(),
        markers,
        saw_target: false,
        scans: Vec::new(),
    }
}

fn crash_figure<'a>(episode: &'a RecordedEpisode, lidar: &'a LidarSpec) -> Figure<'a> {
    let cfg = Config::default();
    let (robot_radius, reach_distance) = (cfg.robot.radius, cfg.reach_distance());
    Figure {
        episode,
        lidar,
        robot_radius,
        reach_distance,
        geodesic: geodesic::shortest_path_points(&episode.world, robot_radius, reach_distance),
        caption: caption("hrl/rooms", "rooms", 7, &episode.info),
        scan_at: Vec::new(),
    }
}

fn lidar() -> LidarSpec {
    LidarSpec::from_config(&Config::default().lidar).unwrap()
}

/// Pixels of exactly `color` within `r` px of `at`.
fn count_near(img: &RgbImage, at: (i32, i32), r: i32, color: RGBColor) -> usize {
    let want = Rgb([color.0, color.1, color.2]);
    let mut n = 0;
    for y in at.1 - r..=at.1 + r {
        for x in at.0 - r..=at.0 + r {
            if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() && *img.get_pixel(x as u32, y as u32) == want {
                n += 1;
            }
        }
    }
    n
}

#[test]
fn the_png_is_at_least_800_px_wide_with_the_target_where_it_is() {
    let (episode, env) = walk(3, Recording::FirstWithScans);
    let fig = figure(&episode, &env, caption("random", "rooms", 3, &episode.info), 3);
    assert_eq!(fig.scan_at, vec![0, (episode.trajectory.len() - 1) / 2, episode.trajectory.len() - 1]);
    let img = fig.draw_rgb().unwrap();
    assert!(img.width() >= 800, "{} px wide", img.width());
    let target = fig.pixel(episode.world.target);
    assert!(count_near(&img, target, 3, figure::TARGET) >= 9, "the target's disc at {target:?}");
    let start = fig.pixel(episode.world.start.position);
    assert!(count_near(&img, start, 30, figure::START) >= 20, "the start's outline at {start:?}");
    let dir = scratch("png");
    fig.save(&dir.join("a.png")).unwrap();
    let read = image::open(dir.join("a.png")).unwrap().to_rgb8();
    assert_eq!(read, img, "the PNG holds the pixels drawn");
}

#[test]
fn the_svg_carries_the_legend_labels_and_the_caption() {
    let lidar = lidar();
    let episode = crash(true);
    let fig = crash_figure(&episode, &lidar);
    let svg = fig.svg().unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{}", &svg[..80.min(svg.len())]);
    let opened = svg.matches("<text").count();
    assert_eq!(opened, svg.matches("</text>").count(), "every text element closed");
    for label in ["start", "target, reach radius", "path driven", "geodesic shortest path", "L3 goals", "L2 subgoals", "collision", "1 m"] {
        assert!(svg.contains(&format!(">\n{label}\n</text>")), "no text element {label:?}");
    }
    assert!(!svg.contains("lidar scan"), "no scan was recorded, so none is in the legend");
    let line = caption("hrl/rooms", "rooms", 7, &episode.info);
    assert_eq!(line, "hrl/rooms · rooms · seed 7 · collision · 23 steps · path 4.60 m / geodesic 1.20 m · SPL 0.00");
    assert!(svg.contains(&line), "the caption line");
    let dir = scratch("svg");
    fig.save(&dir.join("a.svg")).unwrap();
    assert_eq!(std::fs::read_to_string(dir.join("a.svg")).unwrap(), svg, "an .svg path gets the SVG");
}

#[test]
fn a_collision_gets_a_cross_where_it_happened() {
    let lidar = lidar();
    let (hit, clean) = (crash(true), crash(false));
    let (fig, control) = (crash_figure(&hit, &lidar), crash_figure(&clean, &lidar));
    let at = fig.pixel(*hit.trajectory.last().unwrap());
    let (img, control_img) = (fig.draw_rgb().unwrap(), control.draw_rgb().unwrap());
    let black = count_near(&img, at, 10, figure::COLLISION);
    assert!(black >= 30, "{black} px of the cross's colour around {at:?}");
    assert!(count_near(&img, (at.0 - 8, at.1 - 8), 2, figure::COLLISION) > 0, "an arm towards the top left");
    assert!(count_near(&img, (at.0 + 8, at.1 - 8), 2, figure::COLLISION) > 0, "an arm towards the top right");
    assert_eq!(count_near(&control_img, at, 10, figure::COLLISION), 0, "no cross without a collision");
    let long = Figure { caption: format!("{} · and a run folder with a long name", fig.caption).repeat(2), ..crash_figure(&hit, &lidar) };
    let wide = long.draw_rgb().unwrap();
    let inked = |img: &RgbImage| (0..img.width()).rev().find(|&x| (0..40).any(|y| img.get_pixel(x, y).0.iter().all(|&c| c < 128))).unwrap();
    assert!(inked(&wide) > 800 && inked(&wide) < wide.width() - 10, "the caption, to x = {}, fits the {} px", inked(&wide), wide.width());
    let goal = fig.pixel(hit.markers[0].position);
    assert!(count_near(&img, goal, 3, figure::GOAL) >= 9, "L3's goal drawn at {goal:?}");
    let subgoal = fig.pixel(hit.markers[2].position);
    assert!(count_near(&img, subgoal, 3, figure::SUBGOAL) >= 9, "L2's subgoal drawn at {subgoal:?}");
}

/// The frames of a GIF composited as a viewer shows them (each drawn over the last).
fn composited(bytes: &[u8]) -> Vec<RgbImage> {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(bytes).unwrap();
    let (w, h) = (decoder.width() as u32, decoder.height() as u32);
    let mut canvas = RgbImage::new(w, h);
    let mut frames = Vec::new();
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        for (k, px) in frame.buffer.chunks_exact(4).enumerate() {
            let (x, y) = (frame.left as u32 + k as u32 % frame.width as u32, frame.top as u32 + k as u32 / frame.width as u32);
            if px[3] != 0 {
                canvas.put_pixel(x, y, Rgb([px[0], px[1], px[2]]));
            }
        }
        frames.push(canvas.clone());
    }
    frames
}

#[test]
fn the_gif_animates_the_episode_with_its_scan() {
    let (episode, env) = walk(3, Recording::FirstWithScans);
    let fig = figure(&episode, &env, caption("random", "rooms", 3, &episode.info), 3);
    let bytes = gif_bytes(&fig, Some(10)).unwrap();
    assert!(bytes.len() < 2_000_000, "{} bytes", bytes.len());
    let frames = composited(&bytes);
    let last = episode.trajectory.len() - 1;
    assert_eq!(frames.len(), frame_positions(last, Some(10)).len());
    assert!(frames.len() > 1, "{} steps, {} frames", last, frames.len());
    assert!(frames.windows(2).any(|f| f[0] != f[1]), "the frames differ");
    // The scan of each frame: its returns as dots in the scan's colour.
    let scan = Rgb([figure::SCAN_POSE.0, figure::SCAN_POSE.1, figure::SCAN_POSE.2]);
    assert!(frames.iter().all(|f| f.pixels().filter(|&&p| p == scan).count() > 50), "every frame shows a scan");
}

#[test]
fn scans_are_recorded_only_where_a_figure_asks() {
    let (plain, _) = walk(5, Recording::First);
    let (with, env) = walk(5, Recording::FirstWithScans);
    assert_eq!(plain.trajectory, with.trajectory, "recording does not change the episode");
    assert!(plain.scans.is_empty(), "evaluation copies no scans");
    assert_eq!(with.headings.len(), with.trajectory.len());
    assert_eq!(with.scans.len(), with.trajectory.len(), "a scan per position");
    let beams = env.spec().lidar.beams as usize;
    assert!(with.scans.iter().all(|s| s.ranges.len() == beams && s.hits.len() == beams));
    assert!(with.scans.iter().any(|s| s.ranges != with.scans[0].ranges), "scans change as the robot moves");
    assert_eq!(with.collisions.is_empty(), !with.info.collision, "a collision's step is recorded");
}

#[test]
fn render_draws_the_first_episodes_of_the_outcome_asked_for() {
    let dir = scratch("outcome");
    let req = RenderRequest {
        agent: Agent::Random,
        sim: SimChoice { env: Some(WorldKind::Rooms), backend: Some(BackendKind::Cpu), ..SimChoice::default() },
        run: None,
        seed: 0,
        episodes: 2,
        out: dir.join("fig.png"),
        svg: true,
        grids: false,
        shield_margin: None,
        outcome: Outcome::Collision,
        scans: 2,
        gif: None,
        gif_every: None,
    };
    let drawn = render(&req).unwrap();
    assert_eq!(drawn.len(), 2);
    assert!(drawn.iter().all(|d| d.info.collision && !d.info.success), "{drawn:?}");
    assert!(drawn[0].seed < drawn[1].seed);
    assert_eq!(drawn[0].path, dir.join("fig-0.png"));
    assert!(image::open(&drawn[0].path).unwrap().width() >= 800);
    assert!(std::fs::read_to_string(dir.join("fig-1.svg")).unwrap().contains(&format!("seed {}", drawn[1].seed)), "the SVG beside the PNG");
    // Every seed skipped ended otherwise.
    for seed in (0..drawn[1].seed).filter(|s| drawn.iter().all(|d| d.seed != *s)) {
        assert!(!walk(seed, Recording::First).0.info.collision, "seed {seed} collided but was skipped");
    }
}

/// Drives straight on and notes, at each `act`, whether it was told that an env is held.
#[derive(Default)]
struct Straight {
    held: Vec<bool>,
    acted_while_held: usize,
}

impl Policy for Straight {
    fn name(&self) -> &str {
        "straight"
    }
    fn act(&mut self, _obs: &Observations, actions: &mut [Action]) {
        self.acted_while_held += self.held.contains(&true) as usize;
        actions.fill(Action { v: 0.3, omega: 0.1 });
    }
    fn hold(&mut self, held: &[bool]) {
        self.held = held.to_vec();
    }
}

#[test]
fn a_policy_held_at_the_end_of_one_run_is_not_held_in_the_next() {
    let mut env = VecEnv::cpu(&Config::default(), WorldKind::Rooms, 1).unwrap();
    let mut policy = Straight::default();
    run_trials_with(&mut env, &mut policy, 1, 0, Recording::First, |_, _| {}).unwrap();
    assert_eq!(policy.held, vec![true], "the run holds its env once its trial is played");
    run_trials_with(&mut env, &mut policy, 1, 1, Recording::First, |_, _| {}).unwrap();
    assert_eq!(policy.acted_while_held, 0, "every act of both runs had its env in play");
}
