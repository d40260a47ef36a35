//! A reactive safety filter beyond the paper: before each control step, the forward velocity
//! is scaled down until the step's arc keeps the robot's disc `margin` clear of every wall
//! return of the current scan; the turn rate is kept while any forward motion is left. The
//! policy still learns where to go; the filter only refuses to drive into what the lidar sees.
//!
//! When the asked turn rate leaves no forward motion at all, the robot turns in place, away
//! from the nearest wall return ahead, at least half as fast as it can. Keeping the asked rate
//! there (the first version) let a deterministic policy that points into a wall sit still:
//! the same scan gave the same command until the episode timed out, which was most of the
//! flat agent's timeouts behind the filter. (Other turn rates with forward motion would
//! rarely help: over one 0.2 s step an arc is nearly straight, so where the asked rate is
//! blocked they mostly are too.)
//!
//! Why it is exact enough: walls do not move, the lidar sits at the robot's centre and a
//! disc can always turn in place, so a step that keeps its arc clear of the scan's returns
//! keeps it clear of the walls up to the gap between neighbouring beams (a few mm at the
//! distances that matter), which `margin` covers. Returns from the target pole are ignored:
//! reaching the target means driving up to it.

use anyhow::Result;
use glam::Vec2;

use super::Marker;
use super::Policy;
use crate::config::Config;
use crate::rl::ActionBounds;
use crate::sim::robot::RobotParams;
use crate::sim::sensor::{HitClass, LidarSpec, Observations};
use crate::sim::{Action, StepOutput};

/// Forward-velocity shares tried, largest first; 0 (turn in place) is always safe.
const SPEED_SHARES: [f32; 8] = [1.0, 0.85, 0.7, 0.55, 0.4, 0.25, 0.1, 0.0];
/// Smallest turn in place the filter gives a blocked robot, as a share of `omega_max`.
const BLOCKED_TURN_SHARE: f32 = 0.5;
/// Points along a step's arc where the clearance is checked (its chords are then at most
/// `v_max · dt / ARC_POINTS` long: 2 cm with the default robot, within the margin).
const ARC_POINTS: usize = 5;

/// The filter for one lidar and robot; see the module docs.
#[derive(Debug, Clone)]
pub struct Shield {
    /// Robot-frame unit direction of every beam.
    beam_dirs: Vec<Vec2>,
    radius: f32,
    margin: f32,
    dt: f32,
    omega_max: f32,
    /// Returns farther than this cannot be reached within one step, m.
    horizon: f32,
}

impl Shield {
    /// `margin`: clearance kept between the robot's disc and any wall return, m.
    pub fn new(lidar: &LidarSpec, robot: &RobotParams, margin: f32) -> Self {
        Self {
            beam_dirs: lidar.beam_directions(),
            radius: robot.radius,
            margin,
            dt: robot.dt,
            omega_max: robot.omega_max,
            horizon: robot.v_max.abs().max(robot.v_min.abs()) * robot.dt + robot.radius + margin,
        }
    }

    /// The filter an agent's `shield_margin` asks for, for `sim`'s lidar and robot; `None`
    /// without a margin.
    pub fn for_sim(sim: &Config, margin: Option<f32>) -> Result<Option<Self>> {
        let Some(m) = margin else { return Ok(None) };
        Ok(Some(Self::new(&LidarSpec::from_config(&sim.lidar)?, &RobotParams::from_config(sim), m)))
    }

    /// `cmd` with its forward velocity scaled down to the largest of [`SPEED_SHARES`] whose
    /// arc over one step keeps, at every checked point, the clearance to the nearest wall
    /// return (robot frame, from `ranges`/`hits` of one scan) at least `radius + margin`,
    /// or at least the current clearance when that is already smaller (so a robot that the
    /// beam gaps let too close can still move along or away). When that share is 0, a turn
    /// in place away from the nearest return (module docs).
    pub fn filter(&self, cmd: Action, ranges: &[f32], hits: &[u32]) -> Action {
        if cmd.v == 0.0 {
            return cmd;
        }
        let walls: Vec<Vec2> = ranges
            .iter()
            .zip(hits)
            .zip(&self.beam_dirs)
            .filter(|((r, h), _)| **h == HitClass::Wall as u32 && **r < self.horizon)
            .map(|((&r, _), &d)| d * r)
            .collect();
        if walls.is_empty() {
            return cmd;
        }
        let clearance = |p: Vec2| walls.iter().map(|w| w.distance(p)).fold(f32::INFINITY, f32::min);
        let needed = (self.radius + self.margin).min(clearance(Vec2::ZERO));
        let share = SPEED_SHARES
            .into_iter()
            .find(|&s| (1..=ARC_POINTS).all(|j| clearance(arc_point(s * cmd.v, cmd.omega, self.dt * j as f32 / ARC_POINTS as f32)) >= needed))
            .unwrap_or(0.0);
        if share > 0.0 {
            return Action { v: share * cmd.v, omega: cmd.omega };
        }
        // Away from the nearest return ahead (what blocks); dead ahead, to the asked side.
        let nearest_ahead = walls.iter().filter(|w| w.x > 0.0).min_by(|a, b| a.length_squared().total_cmp(&b.length_squared()));
        let side = match nearest_ahead {
            Some(w) if w.y.abs() > 1e-3 * w.x => -w.y.signum(),
            _ if cmd.omega < 0.0 => -1.0,
            _ => 1.0,
        };
        Action { v: 0.0, omega: side * cmd.omega.abs().max(BLOCKED_TURN_SHARE * self.omega_max) }
    }

    /// [`Self::filter`] over every env of `obs`, writing the filtered commands back into
    /// the learner's `normalized` actions `[N, 2]` (in `bounds`): a learner learns from the
    /// velocity the robot was given.
    pub fn filter_all(&self, obs: &Observations, bounds: &ActionBounds, actions: &mut [Action], normalized: &mut [f32]) {
        self.filter_rows(obs, actions);
        for (a, x) in actions.iter().zip(normalized.chunks_exact_mut(2)) {
            bounds.to_normalized(&[a.v, a.omega], x);
        }
    }

    /// [`Self::filter`] over every env of `obs`. The scans must be on the host
    /// ([`GridReadback::Host`](crate::sim::sensor::gpu::GridReadback::Host), as every trainer
    /// and evaluation opens the sensor): with `Device`, `obs` keeps old scans.
    pub fn filter_rows(&self, obs: &Observations, actions: &mut [Action]) {
        let b = obs.beams;
        for (i, a) in actions.iter_mut().enumerate() {
            *a = self.filter(*a, &obs.ranges[i * b..(i + 1) * b], &obs.hits[i * b..(i + 1) * b]);
        }
    }
}

/// Where the unicycle model puts the robot (robot frame at the start) after `t` seconds at
/// constant `(v, ω)`.
fn arc_point(v: f32, omega: f32, t: f32) -> Vec2 {
    let turn = omega * t;
    if turn.abs() < 1e-4 {
        return Vec2::new(v * t, 0.5 * v * t * turn);
    }
    Vec2::new(v / omega * turn.sin(), v / omega * (1.0 - turn.cos()))
}

/// Which safety filter an agent runs behind: the one decision behind every trainer, policy
/// loader, evaluation and report line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SafetyFilter {
    /// None: the paper's design.
    Off,
    /// The filter its run trained behind (`flat.shield_margin`, `hrl.shield_margin`), margin
    /// m: part of the agent, which acts and learns behind it.
    Trained(f32),
    /// A filter its run trained without, added for deployment (`--shield-margin`), margin m:
    /// wraps the trained policy ([`Shielded`]).
    Deployed(f32),
}

impl SafetyFilter {
    /// For an agent whose run trained with margin `trained` (if any), deployed asking for
    /// `deployed` (if any): the run's own filter wins, since the agent learned behind it;
    /// without one, the deployed margin.
    pub fn choose(trained: Option<f32>, deployed: Option<f32>) -> Self {
        match (trained, deployed) {
            (Some(m), _) => Self::Trained(m),
            (None, Some(m)) => Self::Deployed(m),
            (None, None) => Self::Off,
        }
    }

    /// The margin, m, whichever filter it is.
    pub fn margin(self) -> Option<f32> {
        match self {
            Self::Off => None,
            Self::Trained(m) | Self::Deployed(m) => Some(m),
        }
    }

    /// The filter the agent holds itself (the one it trained with), for `sim`'s lidar and robot.
    pub fn agent_shield(self, sim: &Config) -> Result<Option<Shield>> {
        Shield::for_sim(sim, if let Self::Trained(m) = self { Some(m) } else { None })
    }

    /// `policy`, behind the deployed filter if this is one.
    pub fn deploy(self, policy: Box<dyn Policy>, sim: &Config) -> Result<Box<dyn Policy>> {
        Ok(match self {
            Self::Deployed(m) => Box::new(Shielded::new(policy, Shield::for_sim(sim, Some(m))?.expect("a margin gives a filter"))),
            _ => policy,
        })
    }

    /// The report's words for it (`hrlnav report`'s column "beyond the paper").
    pub fn describe(self) -> Option<String> {
        match self {
            Self::Off => None,
            Self::Trained(m) => Some(format!("safety filter ({:.0} cm)", m * 100.0)),
            Self::Deployed(m) => Some(format!("safety filter at evaluation only ({:.0} cm)", m * 100.0)),
        }
    }
}

/// A trained policy deployed behind the filter (`hrlnav eval|render|report --shield-margin`):
/// how a policy trained without it does with it. Everything but the commands is the inner
/// policy's.
pub struct Shielded {
    inner: Box<dyn Policy>,
    shield: Shield,
}

impl Shielded {
    pub fn new(inner: Box<dyn Policy>, shield: Shield) -> Self {
        Self { inner, shield }
    }
}

impl Policy for Shielded {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn begin(&mut self, n: usize) {
        self.inner.begin(n)
    }
    fn act(&mut self, obs: &Observations, actions: &mut [Action]) {
        self.inner.act(obs, actions);
        self.shield.filter_rows(obs, actions);
    }
    fn observe(&mut self, out: &StepOutput) {
        self.inner.observe(out)
    }
    fn hold(&mut self, held: &[bool]) {
        self.inner.hold(held)
    }
    fn stopped_on_success(&self, env: usize) -> Option<bool> {
        self.inner.stopped_on_success(env)
    }
    fn stops(&self) -> Option<&[bool]> {
        self.inner.stops()
    }
    fn markers(&self, env: usize) -> Vec<Marker> {
        self.inner.markers(env)
    }
    fn markers_so_far(&self, env: usize) -> Vec<Marker> {
        self.inner.markers_so_far(env)
    }
    fn figures(&self) -> Vec<(&'static str, f64)> {
        self.inner.figures()
    }
}
