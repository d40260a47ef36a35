//! Pieces of the three-layer agent (paper §3), each named after the paper's symbol, and the
//! batched bookkeeping that decides, at every low-level step, which envs' layers act.
//!
//! Frames: a (sub)goal is issued as a position in the robot's base frame *at issue time*.
//! The robot then moves; [`Motion`] accumulates its odometry since the issue, and `f_i`
//! re-expresses the (sub)goal in the *current* base frame: that is the progress `prog_i`
//! the layer below sees, and `d_i` says whether it has been reached.

use glam::Vec2;

/// The robot's motion since an action was issued: translation and rotation expressed in the
/// base frame at issue time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Motion {
    pub translation: Vec2,
    pub rotation: f32,
}

impl Motion {
    /// This motion followed by one step's odometry `(dx forward, dy left, dθ)`, given in the
    /// base frame before that step (as [`crate::sim::robot::odometry`] reports it).
    pub fn then(self, odometry: [f32; 3]) -> Motion {
        let step = Vec2::new(odometry[0], odometry[1]);
        Motion { translation: self.translation + Vec2::from_angle(self.rotation).rotate(step), rotation: self.rotation + odometry[2] }
    }
}

/// A position issued in the base frame at issue time, seen from the current base frame.
fn in_current_frame(issued: Vec2, motion: Motion) -> Vec2 {
    Vec2::from_angle(-motion.rotation).rotate(issued - motion.translation)
}

/// `f_2`: the progress `prog_2` of L3's goal, the goal in the current base frame.
pub fn f2(goal: Vec2, motion: Motion) -> Vec2 {
    in_current_frame(goal, motion)
}

/// L2's action: a relative position and a preferred translational velocity.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Subgoal {
    pub position: Vec2,
    /// m/s.
    pub velocity: f32,
}

/// `f_1`: the progress `prog_1` of L2's subgoal: its position in the current base frame and
/// its preferred velocity, `[x, y, v]`.
pub fn f1(subgoal: Subgoal, motion: Motion) -> [f32; 3] {
    let p = in_current_frame(subgoal.position, motion);
    [p.x, p.y, subgoal.velocity]
}

/// `d_1`, `d_2`: whether the (sub)goal whose progress is `prog` has been reached.
pub fn reached(prog: Vec2, threshold: f32) -> bool {
    prog.length() < threshold
}

/// `r_prog`: the distance change towards the (sub)goal over one step, normalised by the
/// distance when it was issued, plus `bonus` when it is reached.
pub fn r_prog(before: Vec2, after: Vec2, initial_distance: f32, reached: bool, bonus: f32) -> f32 {
    (before.length() - after.length()) / initial_distance.max(1e-6) + if reached { bonus } else { 0.0 }
}

/// `r_act`: L3's small reward for acting at all, growing with the goal's length.
pub fn r_act(goal: Vec2, scale: f32) -> f32 {
    scale * goal.length()
}
