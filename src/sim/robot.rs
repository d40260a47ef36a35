//! Differential-drive kinematics and collision for one robot, world frame.
//!
//! A control step of `dt = 1 / control_hz` seconds integrates the unicycle model exactly
//! along its arc, in sub-steps whose chord is at most `max_substep_length`; the disc is
//! checked against walls and pole after every sub-step. A straight chord's distance to a
//! straight wall is linear, so it is smallest at an endpoint: only a wall's convex corner
//! can be grazed unseen, by at most `h² / (8 r)` (0.25 mm for 2 cm chords and r = 0.2 m).
//! On a collision the robot stays at the last collision-free sub-step, so it never ends a
//! step inside a wall.

use bytemuck::{Pod, Zeroable};
use glam::Vec2;

use crate::config::Config;
use crate::world::World;
use crate::world::geometry::{Pose, wrap_angle};

/// Robot state, world frame: position (m), heading (rad), velocities (m/s, rad/s).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct RobotState {
    pub x: f32,
    pub y: f32,
    pub theta: f32,
    pub v: f32,
    pub omega: f32,
}

impl RobotState {
    pub fn at(pose: Pose) -> Self {
        Self { x: pose.position.x, y: pose.position.y, theta: pose.theta, v: 0.0, omega: 0.0 }
    }

    pub fn position(&self) -> Vec2 {
        Vec2::new(self.x, self.y)
    }

    pub fn pose(&self) -> Pose {
        Pose { position: self.position(), theta: self.theta }
    }
}

/// A velocity command `(v, ω)` in m/s and rad/s; clipped to the robot's limits.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct Action {
    pub v: f32,
    pub omega: f32,
}

/// Robot limits and integration settings, from `[robot]` and `[episode]`.
#[derive(Debug, Clone)]
pub struct RobotParams {
    pub radius: f32,
    pub v_min: f32,
    pub v_max: f32,
    pub omega_max: f32,
    /// Per-step velocity change limits (0 = unlimited), m/s² and rad/s².
    pub lin_acc_max: f32,
    pub ang_acc_max: f32,
    /// Control period, s.
    pub dt: f32,
    pub max_substep_length: f32,
    /// Robot centre to pole centre distance that counts as reached, m.
    pub reach_distance: f32,
    /// Whether reaching the target ends the step's motion there (the simulator ends the
    /// episode); off where the robot must say itself that it has arrived ([`crate::sim::Arrival`]).
    pub stop_on_reach: bool,
}

impl RobotParams {
    pub fn from_config(cfg: &Config) -> Self {
        let r = &cfg.robot;
        Self {
            radius: r.radius,
            v_min: r.v_min,
            v_max: r.v_max,
            omega_max: r.omega_max,
            lin_acc_max: r.lin_acc_max,
            ang_acc_max: r.ang_acc_max,
            dt: 1.0 / r.control_hz,
            max_substep_length: r.max_substep_length,
            reach_distance: cfg.reach_distance(),
            stop_on_reach: true,
        }
    }
}

/// What happened during one control step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepEvents {
    pub collided: bool,
    pub reached: bool,
    /// Length of the path driven during the step, m.
    pub distance: f32,
}

/// Whether a robot disc of `radius` at `p` overlaps a wall or the pole.
#[inline]
pub fn collides(world: &World, p: Vec2, radius: f32) -> bool {
    p.distance_squared(world.target) < (radius + world.target_radius).powi(2) || world.wall_distance_within(p, radius) < radius
}

/// The velocities actually applied for `cmd`: clipped to the limits, then rate-limited.
pub fn applied_velocity(state: &RobotState, cmd: Action, p: &RobotParams) -> (f32, f32) {
    let mut v = cmd.v.clamp(p.v_min, p.v_max);
    let mut w = cmd.omega.clamp(-p.omega_max, p.omega_max);
    if p.lin_acc_max > 0.0 {
        let dv = p.lin_acc_max * p.dt;
        v = v.clamp(state.v - dv, state.v + dv);
    }
    if p.ang_acc_max > 0.0 {
        let dw = p.ang_acc_max * p.dt;
        w = w.clamp(state.omega - dw, state.omega + dw);
    }
    // NaN commands become a stop rather than poisoning the state.
    (if v.is_finite() { v } else { 0.0 }, if w.is_finite() { w } else { 0.0 })
}

/// Advances `state` by one control step under `cmd`.
pub fn step(state: &mut RobotState, cmd: Action, world: &World, p: &RobotParams) -> StepEvents {
    let (v, w) = applied_velocity(state, cmd, p);
    state.v = v;
    state.omega = w;
    let substeps = ((v.abs() * p.dt / p.max_substep_length).ceil() as u32).max(1);
    let h = p.dt / substeps as f32;
    let mut events = StepEvents::default();
    for _ in 0..substeps {
        let (x0, y0, th0) = (state.x, state.y, state.theta);
        let th1 = th0 + w * h;
        // The arc's chord: length v·h·sinc(ωh/2) along the mean heading. This form stays
        // exact as ω → 0, where v/ω · (sin θ1 − sin θ0) cancels to nothing in f32.
        let half = 0.5 * w * h;
        let sinc = if half.abs() < 1e-4 { 1.0 - half * half / 6.0 } else { half.sin() / half };
        let chord = v * h * sinc;
        let (dx, dy) = (chord * (th0 + half).cos(), chord * (th0 + half).sin());
        let next = Vec2::new(x0 + dx, y0 + dy);
        if collides(world, next, p.radius) {
            state.v = 0.0;
            state.omega = 0.0;
            events.collided = true;
            return events;
        }
        state.x = next.x;
        state.y = next.y;
        state.theta = wrap_angle(th1);
        events.distance += Vec2::new(dx, dy).length();
        if next.distance_squared(world.target) <= p.reach_distance * p.reach_distance {
            events.reached = true;
            if p.stop_on_reach {
                return events;
            }
        }
    }
    events
}

/// The pose change from `before` to `after`, expressed in `before`'s robot frame:
/// `(dx forward, dy left, dθ)`.
pub fn odometry(before: &RobotState, after: &RobotState) -> [f32; 3] {
    let d = after.position() - before.position();
    let (s, c) = before.theta.sin_cos();
    [c * d.x + s * d.y, -s * d.x + c * d.y, wrap_angle(after.theta - before.theta)]
}
