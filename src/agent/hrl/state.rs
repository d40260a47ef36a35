//! One env's layer state ([`EnvLayers`]): what L3 and L2 issued, the robot's motion since,
//! the budgets used and which layers act next; and the paper's functions of it: `f_1`, `f_2`
//! (a (sub)goal in the current base frame) and `d_1`, `d_2` (reached).

use glam::Vec2;

use super::settings::HrlSettings;
use super::{L1_OBS, L2_EXTRA};
use crate::agent::features::{prog1, prog2};
use crate::sim::motion::{Motion, in_current_frame};
use crate::sim::robot::RobotParams;

/// `f_2`: the progress `prog_2` of L3's goal, the goal in the current base frame.
pub fn f2(goal: Vec2, motion: Motion) -> Vec2 {
    in_current_frame(goal, motion)
}

/// L2's action: a relative position and a preferred translational velocity.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Subgoal {
    /// m, in the base frame at issue time.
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

impl HrlSettings {
    /// L3's normalised action → the goal, m, clipped to the disc of `goal_range`.
    pub fn goal(&self, a: &[f32]) -> Vec2 {
        (Vec2::new(a[0], a[1]) * self.goal_range).clamp_length_max(self.goal_range)
    }

    /// L2's normalised action → the subgoal, clipped to the disc of `subgoal_range`, with
    /// its preferred velocity in `[v_min, v_max]`.
    pub fn subgoal(&self, a: &[f32], robot: &RobotParams) -> Subgoal {
        Subgoal {
            position: (Vec2::new(a[0], a[1]) * self.subgoal_range).clamp_length_max(self.subgoal_range),
            velocity: robot.v_min + (a[2].clamp(-1.0, 1.0) + 1.0) * 0.5 * (robot.v_max - robot.v_min),
        }
    }

    /// L1's observation of `subgoal` after `motion` ([`Feature::Prog1`](crate::agent::features::Feature::Prog1)).
    pub fn l1_obs(&self, subgoal: Subgoal, motion: Motion, robot: &RobotParams) -> [f32; L1_OBS] {
        prog1(f1(subgoal, motion), self.subgoal_range, robot.v_max)
    }

    /// L2's observation after its sensing: `prog2` normalised ([`Feature::Prog2`](crate::agent::features::Feature::Prog2)).
    pub fn l2_extra(&self, progress: Vec2) -> [f32; L2_EXTRA] {
        prog2(progress, self.goal_range)
    }
}

/// One env's layer state: its goal and subgoal, the motion since each was issued, the
/// budgets used, and which layers must act before the next step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvLayers {
    /// m, in the base frame when it was issued.
    pub goal: Vec2,
    pub goal_motion: Motion,
    pub subgoals_used: u32,
    pub subgoal: Subgoal,
    pub sub_motion: Motion,
    pub steps_used: u32,
    /// `prog2` when the subgoal was issued (the start of L2's `r_prog`).
    pub prog2_at_subgoal: Vec2,
    /// Motion since the episode started, for pictures and L3's trail.
    pub episode_motion: Motion,
    /// Goals L3 has issued this episode; 0 tells L3's observation that a new episode began,
    /// so the env's [`EnvMemory`](crate::agent::features::EnvMemory) starts afresh there.
    pub goals_issued: u32,
    pub goal_testing: bool,
    pub sub_testing: bool,
    pub need_goal: bool,
    pub need_sub: bool,
}

impl Default for EnvLayers {
    /// A new episode: both L3 and L2 must act.
    fn default() -> Self {
        Self {
            goal: Vec2::ZERO,
            goal_motion: Motion::default(),
            subgoals_used: 0,
            subgoal: Subgoal::default(),
            sub_motion: Motion::default(),
            steps_used: 0,
            prog2_at_subgoal: Vec2::ZERO,
            episode_motion: Motion::default(),
            goals_issued: 0,
            goal_testing: false,
            sub_testing: false,
            need_goal: true,
            need_sub: true,
        }
    }
}

/// What one low-level step did to an env's layers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Advance {
    /// `prog1` (position) before and after the step.
    pub prog1_before: Vec2,
    pub prog1_after: Vec2,
    /// `prog2` after the step.
    pub prog2: Vec2,
    pub d1: bool,
    pub d2: bool,
    /// The subgoal ended (reached, L1's budget used, goal ended or episode over): L2 acts.
    pub sub_end: bool,
    /// The goal ended (reached, L2's budget used or episode over): L3 acts.
    pub goal_end: bool,
}

impl EnvLayers {
    /// Follows one step's `odometry`; `ended`: the episode is over (or, where collisions do not
    /// end episodes, the robot hit a wall: that ends the (sub)goal under it all the same).
    pub fn advance(&mut self, odometry: [f32; 3], ended: bool, s: &HrlSettings) -> Advance {
        let prog1_before = in_current_frame(self.subgoal.position, self.sub_motion);
        self.sub_motion = self.sub_motion.then(odometry);
        self.goal_motion = self.goal_motion.then(odometry);
        self.episode_motion = self.episode_motion.then(odometry);
        self.steps_used += 1;
        let prog1_after = in_current_frame(self.subgoal.position, self.sub_motion);
        let prog2 = f2(self.goal, self.goal_motion);
        let d1 = reached(prog1_after, s.subgoal_threshold);
        let d2 = reached(prog2, s.goal_threshold);
        let sub_end = d1 || d2 || ended || self.steps_used >= s.steps_per_subgoal;
        self.subgoals_used += sub_end as u32;
        let goal_end = d2 || ended || (sub_end && self.subgoals_used >= s.subgoals_per_goal);
        self.need_sub = sub_end;
        self.need_goal = goal_end;
        Advance { prog1_before, prog1_after, prog2, d1, d2, sub_end, goal_end }
    }

    /// A new goal `goal` issued where the robot stands, tested or not: fresh budgets, and L2
    /// acts next; the episode's motion and goal count go on.
    pub fn issue_goal(&mut self, goal: Vec2, testing: bool) {
        *self = EnvLayers {
            goal,
            goal_testing: testing,
            episode_motion: self.episode_motion,
            goals_issued: self.goals_issued + 1,
            need_goal: false,
            ..EnvLayers::default()
        };
    }

    /// A new subgoal issued where the robot stands, under the current goal.
    pub fn issue_subgoal(&mut self, subgoal: Subgoal, testing: bool) {
        self.subgoal = subgoal;
        self.sub_motion = Motion::default();
        self.steps_used = 0;
        self.prog2_at_subgoal = f2(self.goal, self.goal_motion);
        self.sub_testing = testing;
        self.need_sub = false;
    }
}
