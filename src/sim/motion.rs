//! The robot's motion since an instant, accumulated from the per-step odometry
//! ([`super::robot::odometry`]), and the frame changes it gives.
//!
//! Frames: a position issued in the robot's base frame at some instant (a goal, a subgoal) is
//! seen, after a [`Motion`], from the *current* base frame by [`in_current_frame`]; a position
//! in the current base frame is brought back to the frame where the motion started by
//! [`in_start_frame`].

use glam::Vec2;

use crate::world::geometry::Pose;

/// The robot's motion since an instant: translation and rotation expressed in the base frame
/// at that instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Motion {
    /// m.
    pub translation: Vec2,
    /// rad, counter-clockwise.
    pub rotation: f32,
}

impl Motion {
    /// The pose this motion leads to, in the base frame it started from.
    pub fn pose(self) -> Pose {
        Pose { position: self.translation, theta: self.rotation }
    }

    /// This motion followed by one step's odometry `(dx forward, dy left, dθ)`, given in the
    /// base frame before that step (as [`super::robot::odometry`] reports it).
    pub fn then(self, odometry: [f32; 3]) -> Motion {
        let step = Vec2::new(odometry[0], odometry[1]);
        Motion { translation: self.translation + Vec2::from_angle(self.rotation).rotate(step), rotation: self.rotation + odometry[2] }
    }
}

/// A position issued in the base frame at the motion's start, seen from the current base frame.
pub fn in_current_frame(issued: Vec2, motion: Motion) -> Vec2 {
    Vec2::from_angle(-motion.rotation).rotate(issued - motion.translation)
}

/// A position in the current base frame, seen from the base frame at the motion's start.
pub fn in_start_frame(p: Vec2, motion: Motion) -> Vec2 {
    motion.translation + Vec2::from_angle(motion.rotation).rotate(p)
}
