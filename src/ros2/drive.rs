//! `hrlnav ros2 drive`: a trained run as a ROS 2 controller.
//!
//! [`Driver`] is the whole controller without DDS: it turns `/scan` and `/odom` into the
//! one-env [`Observations`] the simulator would have made (the scan on the trained beams,
//! its grids by the CPU sensor's own [`CpuSensor::fill_grid`], odometry by the simulator's
//! definition) and steps the policy exactly as `hrlnav eval` does, through the same
//! [`RunFolder::policy`]: `observe` what the last command led to, then `act`. [`drive`] runs it
//! on a node.
//!
//! Decisions follow the sensor's clock: a scan stamped at least ¾ of a control period after
//! the last decided one is decided on (a 10 Hz lidar drives a 5 Hz policy with every other
//! scan; a lock-stepped simulator as fast as it answers), paired with the odometry of its
//! instant (the first `/odom` stamped no earlier, or the latest after [`ODOM_WAIT`]).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Result;
use glam::Vec2;
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use serde::Serialize;

use super::msg::{self, Header, LaserScan, MarkerArray, Odometry, Time, Twist};
use super::odom::{OdomSample, OdomTracker, read};
use super::scan::{ScanAdapter, ScanError};
use super::watchdog::{Input, Watchdog};
use super::{Topics, node, publisher, reliable_qos, sensor_qos, subscription, take_all};
use crate::agent::{Marker, Policy};
use crate::run::RunFolder;
use crate::sim::robot::RobotParams;
use crate::sim::sensor::cpu::CpuSensor;
use crate::sim::sensor::{GridTable, Observations, SensorSpec};
use crate::sim::{Action, Arrival, FinalObservations, RobotState, StepOutput};

/// Inputs older than this stop the robot.
pub const STALE_AFTER: Duration = Duration::from_millis(500);
/// How long a scan waits for the odometry of its instant.
pub const ODOM_WAIT: Duration = Duration::from_millis(30);

/// Whether `p3`'s decision stops the robot (`--stop`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DriveStop {
    /// When `p3` fires the robot stops, and stays stopped until `/hrlnav/reset`.
    P3,
    /// `p3`'s decision is published on `/hrlnav/arrived`; the robot drives on.
    None,
}

/// What `hrlnav ros2 drive` runs.
#[derive(Debug, Clone)]
pub struct DriveRequest {
    pub run: PathBuf,
    pub shield_margin: Option<f32>,
    /// `None`: `p3` where the policy has a stop signal (the hierarchy), else none.
    pub stop: Option<DriveStop>,
    pub target_intensity: f32,
    pub topics: Topics,
    /// Stop after this many decisions and report their latency (benchmarks, tests).
    pub decisions: Option<u64>,
}

/// Scan received → command published over a run's decisions, ms.
#[derive(Debug, Clone, Serialize)]
pub struct LatencyReport {
    pub decisions: usize,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

impl LatencyReport {
    pub fn of(mut ms: Vec<f64>) -> Self {
        ms.sort_by(f64::total_cmp);
        // Microseconds are the resolution that matters against a 200 ms control period.
        let q = |p: f64| ms.get(((ms.len() as f64 * p).ceil() as usize).saturating_sub(1)).map_or(f64::NAN, |x| (x * 1e3).round() / 1e3);
        Self { decisions: ms.len(), p50_ms: q(0.5), p99_ms: q(0.99), max_ms: q(1.0) }
    }
}

/// What to publish after a tick.
#[derive(Debug, Clone)]
pub struct Command {
    pub twist: Twist,
    /// A decision's: when its scan arrived, `p3`'s decision, the goals in the odom frame.
    pub decision: Option<Decision>,
}

#[derive(Debug, Clone)]
pub struct Decision {
    pub received: Instant,
    pub stamp: Time,
    pub arrived: Option<bool>,
    /// L3's goals (`goal`) and L2's subgoals in the odom frame, m.
    pub goals: Vec<Marker>,
}

/// A well-formed scan on the trained beams, waiting for its decision.
struct Pending {
    ranges: Vec<f32>,
    hits: Vec<u32>,
    stamp: Time,
    received: Instant,
}

/// The controller: inputs in, commands out, with the policy's episode state.
pub struct Driver {
    policy: Box<dyn Policy>,
    tables: [GridTable; 2],
    adapter: ScanAdapter,
    robot: RobotParams,
    stop_on_p3: bool,
    obs: Observations,
    final_obs: FinalObservations,
    tracker: OdomTracker,
    /// The odom pose of the search's first decision: the frame the policy's markers are in.
    start: Option<RobotState>,
    pub watchdog: Watchdog,
    odom: Option<OdomSample>,
    pending: Option<Pending>,
    last_seen: Option<Time>,
    last_decided: Option<Time>,
    fov_checked: bool,
    /// `p3` fired under `--stop p3`: stopped until a reset.
    arrived: bool,
    /// The first command was published: from then on, bad input means zero commands.
    armed: bool,
    next_zero: Instant,
    actions: Vec<Action>,
}

impl Driver {
    pub fn new(policy: Box<dyn Policy>, spec: &SensorSpec, robot: RobotParams, target_intensity: f32, stop_on_p3: bool) -> Self {
        let tables = [GridTable::new(&spec.far, &spec.lidar), GridTable::new(&spec.near, &spec.lidar)];
        Self {
            policy,
            tables,
            adapter: ScanAdapter::new(spec.lidar.clone(), target_intensity),
            robot,
            stop_on_p3,
            obs: Observations::new(1, spec),
            final_obs: FinalObservations { obs: Observations::new(0, spec), ..Default::default() },
            tracker: OdomTracker::default(),
            start: None,
            watchdog: Watchdog::new(STALE_AFTER),
            odom: None,
            pending: None,
            last_seen: None,
            last_decided: None,
            fov_checked: false,
            arrived: false,
            armed: false,
            next_zero: Instant::now(),
            actions: vec![Action::default(); 1],
        }
    }

    /// A new search: the policy's episode starts afresh at the next decision.
    pub fn reset(&mut self) {
        self.tracker.reset();
        self.start = None;
        self.pending = None;
        self.last_decided = None;
        self.arrived = false;
    }

    pub fn on_odom(&mut self, msg: Result<Odometry, String>, now: Instant) {
        match msg.and_then(|m| read(&m)) {
            Ok(sample) => {
                self.odom = Some(sample);
                self.watchdog.good(Input::Odom, now);
            }
            Err(e) => self.watchdog.bad(Input::Odom, e),
        }
    }

    /// A scan arrived at `now`. Errs only where the first scan's field of view cannot cover the
    /// trained one: no later scan of that lidar could be used.
    pub fn on_scan(&mut self, msg: Result<LaserScan, String>, now: Instant) -> Result<()> {
        let scan = match msg {
            Ok(s) => s,
            Err(e) => {
                self.watchdog.bad(Input::Scan, format!("malformed scan: {e}"));
                return Ok(());
            }
        };
        let stamp = scan.header.stamp;
        match self.last_seen {
            Some(last) if stamp == last => return Ok(()),
            Some(last) if stamp < last => {
                log(&format!("the scan's clock went back from {:.3} s to {:.3} s: a new search", last.as_secs_f64(), stamp.as_secs_f64()));
                self.reset();
            }
            _ => {}
        }
        let beams = self.adapter.beams();
        let (mut ranges, mut hits) = (vec![0.0; beams], vec![0; beams]);
        match self.adapter.adapt(&scan, &mut ranges, &mut hits) {
            Ok(()) => {}
            Err(e @ ScanError::FieldOfView { .. }) if !self.fov_checked => return Err(e.into()),
            Err(e) => {
                self.watchdog.bad(Input::Scan, e.to_string());
                return Ok(());
            }
        }
        self.fov_checked = true;
        self.last_seen = Some(stamp);
        self.watchdog.good(Input::Scan, now);
        let period = self.robot.dt as f64;
        if self.last_decided.is_none_or(|d| stamp.as_secs_f64() >= d.as_secs_f64() + 0.75 * period) {
            self.pending = Some(Pending { ranges, hits, stamp, received: now });
        }
        Ok(())
    }

    /// The command to publish at `now`, if any: a decision on a pending scan whose odometry is
    /// there, or a zero command at the control rate while the inputs are not good.
    pub fn tick(&mut self, now: Instant) -> Option<Command> {
        if let Some(line) = self.watchdog.transition(now) {
            log(&line);
        }
        let blocked = self.watchdog.reason(now).is_some();
        let ready = self.pending.as_ref().is_some_and(|p| self.odom.is_some_and(|o| o.stamp >= p.stamp) || now.duration_since(p.received) >= ODOM_WAIT);
        if ready
            && let Some(p) = self.pending.take()
            && !blocked
        {
            return Some(self.decide(p));
        }
        if blocked && self.armed && now >= self.next_zero {
            self.next_zero = now + Duration::from_secs_f32(self.robot.dt);
            return Some(Command { twist: Twist::default(), decision: None });
        }
        None
    }

    fn decide(&mut self, p: Pending) -> Command {
        let now = self.odom.expect("good odometry before a decision").state;
        let first = self.tracker.is_first();
        if first {
            self.policy.begin(1);
            self.start = Some(now);
        }
        self.obs.ranges.copy_from_slice(&p.ranges);
        self.obs.hits.copy_from_slice(&p.hits);
        CpuSensor::fill_grid(&self.tables[0], &p.ranges, &p.hits, &mut self.obs.far);
        CpuSensor::fill_grid(&self.tables[1], &p.ranges, &p.hits, &mut self.obs.near);
        self.obs.velocity.copy_from_slice(&[now.v, now.omega]);
        let motion = self.tracker.motion(now);
        self.obs.odometry.copy_from_slice(&motion);
        if !first {
            let out = StepOutput {
                obs: &self.obs,
                states: &[now],
                reward: &[0.0],
                terminated: &[false],
                truncated: &[false],
                collided: &[false],
                at_target: &[false],
                arrival: Arrival::Simulator,
                info: &[None],
                final_obs: &self.final_obs,
            };
            self.policy.observe(&out);
        }
        self.policy.act(&self.obs, &mut self.actions);
        let arrived = self.policy.stops().and_then(|s| s.first().copied());
        if self.stop_on_p3 && arrived == Some(true) && !self.arrived {
            log("p3: the target is reached; stopped until /hrlnav/reset");
            self.arrived = true;
        }
        self.last_decided = Some(p.stamp);
        self.armed = true;
        let twist = if self.arrived { Twist::default() } else { self.bounded(self.actions[0]) };
        Command { twist, decision: Some(Decision { received: p.received, stamp: p.stamp, arrived, goals: self.goals() }) }
    }

    /// `a` within the robot's limits; a non-finite command is a stop.
    fn bounded(&self, a: Action) -> Twist {
        let r = &self.robot;
        if !(a.v.is_finite() && a.omega.is_finite()) {
            log(&format!("the policy commanded ({}, {}): sending a stop instead", a.v, a.omega));
            return Twist::default();
        }
        Twist::planar(a.v.clamp(r.v_min, r.v_max) as f64, a.omega.clamp(-r.omega_max, r.omega_max) as f64)
    }

    /// The search's goals and subgoals so far, in the odom frame.
    fn goals(&self) -> Vec<Marker> {
        let Some(start) = self.start else { return Vec::new() };
        let rot = Vec2::from_angle(start.theta);
        self.policy.markers_so_far(0).into_iter().map(|m| Marker { position: start.position() + rot.rotate(m.position), ..m }).collect()
    }
}

fn log(line: &str) {
    eprintln!("hrlnav ros2 drive: {line}");
}

/// RViz spheres: goals green, subgoals blue, after a DELETEALL that clears the last set.
pub fn marker_array(goals: &[Marker], stamp: Time, frame: &str) -> MarkerArray {
    let clear = msg::Marker { header: Header::new(stamp, frame), action: msg::Marker::DELETEALL, ..Default::default() };
    let spheres = goals.iter().enumerate().map(|(k, g)| {
        let (ns, scale, color) = if g.goal {
            ("goals", 0.3, msg::ColorRgba { r: 0.1, g: 0.8, b: 0.2, a: 0.9 })
        } else {
            ("subgoals", 0.12, msg::ColorRgba { r: 0.2, g: 0.4, b: 1.0, a: 0.9 })
        };
        let position = msg::Point { x: g.position.x as f64, y: g.position.y as f64, z: 0.0 };
        msg::Marker {
            header: Header::new(stamp, frame),
            ns: ns.into(),
            id: k as i32,
            type_: msg::Marker::SPHERE,
            action: msg::Marker::ADD,
            pose: msg::Pose { position, ..Default::default() },
            scale: msg::Vector3 { x: scale, y: scale, z: scale },
            color,
            ..Default::default()
        }
    });
    MarkerArray { markers: std::iter::once(clear).chain(spheres).collect() }
}

/// Runs `req`'s driver until it has made `req.decisions` decisions (forever without), on
/// bad input stopping the robot and never exiting.
pub fn drive(req: &DriveRequest) -> Result<Option<LatencyReport>> {
    let folder = RunFolder::open(&req.run)?;
    let policy = folder.policy(folder.cfg.run.agent, &burn::tensor::Device::flex(), req.shield_margin)?;
    let has_stop = policy.stops().is_some();
    let stop = req.stop.unwrap_or(if has_stop { DriveStop::P3 } else { DriveStop::None });
    anyhow::ensure!(stop == DriveStop::None || has_stop, "--stop p3 needs a policy with a stop signal (a hierarchy's p3); pass --stop none");
    anyhow::ensure!(req.target_intensity.is_finite(), "--target-intensity must be finite");
    let spec = SensorSpec::from_config(&folder.cfg.sim)?;
    let mut driver = Driver::new(policy, &spec, RobotParams::from_config(&folder.cfg.sim), req.target_intensity, stop == DriveStop::P3);

    let (_context, mut node) = node("hrlnav_drive")?;
    let t = &req.topics;
    let mut scan_sub = subscription::<LaserScan>(&mut node, &t.scan, sensor_qos())?;
    let mut odom_sub = subscription::<Odometry>(&mut node, &t.odom, sensor_qos())?;
    let mut reset_sub = subscription::<msg::Empty>(&mut node, &t.reset, reliable_qos(10))?;
    let cmd_pub = publisher::<Twist>(&mut node, &t.cmd_vel, reliable_qos(10))?;
    let goals_pub = publisher::<MarkerArray>(&mut node, &t.goals, reliable_qos(1))?;
    let arrived_pub = publisher::<msg::Bool>(&mut node, &t.arrived, reliable_qos(10))?;
    let mut poll = Poll::new()?;
    poll.registry().register(&mut scan_sub, Token(0), Interest::READABLE)?;
    poll.registry().register(&mut odom_sub, Token(1), Interest::READABLE)?;
    poll.registry().register(&mut reset_sub, Token(2), Interest::READABLE)?;
    let mut events = Events::with_capacity(16);
    log(&format!("{} on {} and {}, commanding {} (stop: {stop:?})", req.run.display(), t.scan, t.odom, t.cmd_vel));

    let mut latencies = Vec::new();
    let mut goals_sent = usize::MAX;
    loop {
        poll.poll(&mut events, Some(Duration::from_millis(10)))?;
        // Resets first: a new episode's reset precedes its first scan on the wire.
        if !take_all(&reset_sub).is_empty() {
            log("reset: a new search");
            driver.reset();
            goals_sent = usize::MAX;
        }
        let now = Instant::now();
        take_all(&odom_sub).into_iter().for_each(|m| driver.on_odom(m, now));
        for m in take_all(&scan_sub) {
            driver.on_scan(m, now)?;
        }
        while let Some(cmd) = driver.tick(Instant::now()) {
            if let Err(e) = cmd_pub.publish(cmd.twist) {
                log(&format!("cannot publish {}: {e:?}", t.cmd_vel));
            }
            let Some(d) = cmd.decision else { continue };
            latencies.push(d.received.elapsed().as_secs_f64() * 1e3);
            // Secondary outputs: a failure to send them must not stop the robot's commands.
            if let Some(a) = d.arrived {
                let _ = arrived_pub.publish(msg::Bool { data: a });
            }
            if d.goals.len() != goals_sent {
                goals_sent = d.goals.len();
                let _ = goals_pub.publish(marker_array(&d.goals, d.stamp, "odom"));
            }
            if req.decisions.is_some_and(|n| latencies.len() as u64 >= n) {
                return Ok(Some(LatencyReport::of(latencies)));
            }
        }
    }
}
