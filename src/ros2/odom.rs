//! `nav_msgs/Odometry` as the simulator's robot state, and the odometry the policy sees:
//! the pose change between two decisions in the earlier one's base frame
//! ([`crate::sim::robot::odometry`], the simulator's own definition).

use super::msg::{Odometry, Quaternion, Time};
use crate::sim::RobotState;
use crate::sim::robot::odometry;

/// One odometry message: its stamp, and the base's pose in the odom frame with its velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomSample {
    pub stamp: Time,
    /// `x`, `y`, `theta` in the odom frame; `v`, `omega` in the base frame (REP 105: the twist
    /// is in `child_frame_id`).
    pub state: RobotState,
}

/// `msg` as a robot state, or why it is malformed (anything non-finite, a zero quaternion).
pub fn read(msg: &Odometry) -> Result<OdomSample, String> {
    let p = &msg.pose.pose;
    let q = p.orientation;
    let t = &msg.twist.twist;
    let values = [p.position.x, p.position.y, q.x, q.y, q.z, q.w, t.linear.x, t.angular.z];
    if values.iter().any(|v| !v.is_finite()) {
        return Err("malformed odometry: non-finite pose or twist".into());
    }
    let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    if norm < 1e-6 {
        return Err("malformed odometry: zero orientation quaternion".into());
    }
    let unit = Quaternion { x: q.x / norm, y: q.y / norm, z: q.z / norm, w: q.w / norm };
    let state = RobotState { x: p.position.x as f32, y: p.position.y as f32, theta: unit.yaw() as f32, v: t.linear.x as f32, omega: t.angular.z as f32 };
    Ok(OdomSample { stamp: msg.header.stamp, state })
}

/// The pose of the last decision, to express the next one's motion in its frame.
#[derive(Debug, Clone, Default)]
pub struct OdomTracker {
    last: Option<RobotState>,
}

impl OdomTracker {
    /// `(dx, dy, dθ)` from the last decision's pose to `now`'s, zero at a search's first
    /// decision (as the simulator's first observation of an episode); `now` becomes the last.
    pub fn motion(&mut self, now: RobotState) -> [f32; 3] {
        let m = self.last.map_or([0.0; 3], |before| odometry(&before, &now));
        self.last = Some(now);
        m
    }

    /// A new search: the next decision is its first.
    pub fn reset(&mut self) {
        self.last = None;
    }

    pub fn is_first(&self) -> bool {
        self.last.is_none()
    }
}
