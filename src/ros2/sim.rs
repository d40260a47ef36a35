//! `hrlnav ros2 sim`: the simulator as a ROS 2 robot. One [`VecEnv`] env (the simulator
//! `eval` steps) publishes its lidar as `/scan` (`intensities` 1.0 on the target's returns,
//! 0.0 elsewhere, `+inf` where a beam returns nothing), its pose and velocity as `/odom` with
//! the `odom → base_link` transform on `/tf`, and steps on the latest `/cmd_vel` at the control
//! rate. Episode `i` starts on seed `seed + i`, as env `i` of `eval --seed seed` does, and is
//! announced on `/hrlnav/reset` before its first scan.
//!
//! With `lockstep`, it steps only when a command arrives, once per command, so a closed loop
//! over DDS is as deterministic as `eval`. Stamps are simulated time, `step · dt`, over all
//! episodes; while waiting it sends the same observation again each control period (a late
//! driver's first scan), which a driver tells apart by its stamp.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Result;
use ros2_client::Publisher;
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use serde::Serialize;

use super::msg::{self, Header, LaserScan, Odometry, Quaternion, TfMessage, Time, Twist};
use super::{Topics, node, publisher, reliable_qos, sensor_qos, subscription, take_all};
use crate::config::{Config, WorldKind};
use crate::run::RunConfig;
use crate::sim::sensor::HitClass;
use crate::sim::sensor::gpu::GridReadback;
use crate::sim::{Action, EpisodeInfo, VecEnv};

/// What `hrlnav ros2 sim` runs.
#[derive(Debug, Clone)]
pub struct SimRequest {
    pub env: WorldKind,
    pub seed: u64,
    pub lockstep: bool,
    /// A simulator config over the embedded defaults, or a run folder's `config.toml` (its
    /// simulator, as `eval --run` uses it).
    pub config: Option<PathBuf>,
    /// Stop after this many episodes (forever without).
    pub episodes: Option<u64>,
    pub topics: Topics,
}

/// One finished episode, as printed.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeLine {
    pub episode: u64,
    pub seed: u64,
    pub success: bool,
    pub collision: bool,
    pub timeout: bool,
    pub steps: u32,
    pub path_length: f32,
    pub shortest_path: Option<f32>,
    pub spl: f64,
}

impl EpisodeLine {
    fn new(episode: u64, seed: u64, info: &EpisodeInfo) -> Self {
        Self {
            episode,
            seed,
            success: info.success,
            collision: info.collision,
            timeout: info.timeout,
            steps: info.steps,
            path_length: info.path_length,
            shortest_path: info.shortest_path,
            spl: crate::eval::spl_term(info.success, info.shortest_path, info.path_length),
        }
    }
}

/// The simulator config at `path`: a run's `config.toml` gives its simulator sections.
pub fn sim_config(path: Option<&Path>) -> Result<Config> {
    let Some(path) = path else { return Config::load(None) };
    let table = crate::config::read_config_table(path)?;
    if table.contains_key("agent") { Ok(RunConfig::load(path)?.sim) } else { Config::load(Some(path)) }
}

struct Outputs {
    scan: Publisher<LaserScan>,
    odom: Publisher<Odometry>,
    tf: Publisher<TfMessage>,
    reset: Publisher<msg::Empty>,
}

impl Outputs {
    /// The env's current observation, stamped `stamp`.
    fn observation(&self, env: &VecEnv, stamp: Time) {
        let spec = &env.spec().lidar;
        let obs = env.obs();
        let ranges = obs.ranges.iter().zip(&obs.hits).map(|(&r, &h)| if h == HitClass::None as u32 { f32::INFINITY } else { r }).collect();
        let intensities = obs.hits.iter().map(|&h| if h == HitClass::Target as u32 { 1.0 } else { 0.0 }).collect();
        let scan = LaserScan {
            header: Header::new(stamp, "base_link"),
            angle_min: spec.angle_min,
            angle_max: spec.beam_angle(spec.beams - 1),
            angle_increment: spec.angle_increment,
            time_increment: 0.0,
            scan_time: env.robot().dt,
            range_min: spec.range_min,
            range_max: spec.range_max,
            ranges,
            intensities,
        };
        let s = env.states()[0];
        let pose = msg::Pose { position: msg::Point { x: s.x as f64, y: s.y as f64, z: 0.0 }, orientation: Quaternion::from_yaw(s.theta as f64) };
        let odom = Odometry {
            header: Header::new(stamp, "odom"),
            child_frame_id: "base_link".into(),
            pose: msg::PoseWithCovariance { pose, covariance: [0.0; 36] },
            twist: msg::TwistWithCovariance { twist: Twist::planar(s.v as f64, s.omega as f64), covariance: [0.0; 36] },
        };
        let translation = msg::Vector3 { x: pose.position.x, y: pose.position.y, z: 0.0 };
        let transform = msg::TransformStamped {
            header: Header::new(stamp, "odom"),
            child_frame_id: "base_link".into(),
            transform: msg::Transform { translation, rotation: pose.orientation },
        };
        // Odometry before the scan: a driver pairs each scan with the odometry of its instant.
        let sent = [self.odom.publish(odom).is_ok(), self.tf.publish(TfMessage { transforms: vec![transform] }).is_ok(), self.scan.publish(scan).is_ok()];
        if sent.contains(&false) {
            eprintln!("hrlnav ros2 sim: cannot publish an observation");
        }
    }
}

/// Runs `req`'s simulator, calling `on_episode` after each episode, until `req.episodes` ended.
pub fn sim(req: &SimRequest, mut on_episode: impl FnMut(&EpisodeLine)) -> Result<()> {
    let mut cfg = sim_config(req.config.as_deref())?;
    cfg.curriculum = Default::default();
    let mut env = VecEnv::open(&cfg, req.env, 1, GridReadback::Host)?;
    env.set_geodesic_for_failures(true);
    let dt = env.robot().dt;

    let (_context, mut node) = node("hrlnav_sim")?;
    let t = &req.topics;
    let out = Outputs {
        scan: publisher(&mut node, &t.scan, sensor_qos())?,
        odom: publisher(&mut node, &t.odom, reliable_qos(10))?,
        tf: publisher(&mut node, &t.tf, reliable_qos(100))?,
        reset: publisher(&mut node, &t.reset, reliable_qos(10))?,
    };
    let mut cmd_sub = subscription::<Twist>(&mut node, &t.cmd_vel, reliable_qos(10))?;
    let mut poll = Poll::new()?;
    poll.registry().register(&mut cmd_sub, Token(0), Interest::READABLE)?;
    let mut events = Events::with_capacity(8);
    let period = Duration::from_secs_f32(dt);
    eprintln!("hrlnav ros2 sim: {} from seed {}{}", req.env.name(), req.seed, if req.lockstep { ", lock-step" } else { "" });

    let mut latest = Action::default();
    let mut steps = 0u64;
    let mut next_tick = Instant::now();
    for episode in 0..req.episodes.unwrap_or(u64::MAX) {
        let seed = req.seed.wrapping_add(episode);
        env.reset(seed)?;
        let _ = out.reset.publish(msg::Empty::default());
        loop {
            let stamp = Time::from_secs_f64(steps as f64 * dt as f64);
            if req.lockstep {
                // A command sent before this observation answers none of it.
                take_all(&cmd_sub);
            }
            out.observation(&env, stamp);
            let action = if req.lockstep {
                wait_command(&cmd_sub, &mut poll, &mut events, period, || out.observation(&env, stamp))?
            } else {
                next_tick += period;
                while let Some(left) = next_tick.checked_duration_since(Instant::now()) {
                    poll.poll(&mut events, Some(left))?;
                }
                if let Some(a) = take_all(&cmd_sub).into_iter().filter_map(Result::ok).next_back() {
                    latest = action_of(&a);
                }
                latest
            };
            let info = env.step(&[action])?.info[0];
            steps += 1;
            if let Some(info) = info {
                on_episode(&EpisodeLine::new(episode, seed, &info));
                break;
            }
        }
    }
    Ok(())
}

fn action_of(t: &Twist) -> Action {
    Action { v: t.linear.x as f32, omega: t.angular.z as f32 }
}

/// The last command to arrive once one has; `again` each `period` until then.
fn wait_command(sub: &ros2_client::Subscription<Twist>, poll: &mut Poll, events: &mut Events, period: Duration, again: impl Fn()) -> Result<Action> {
    let mut next = Instant::now() + period;
    loop {
        if let Some(a) = take_all(sub).into_iter().filter_map(Result::ok).next_back() {
            return Ok(action_of(&a));
        }
        let now = Instant::now();
        if now >= next {
            again();
            next = now + period;
        }
        poll.poll(events, Some((next - now).min(Duration::from_millis(10))))?;
    }
}
