//! The transitions the hierarchy's layers learn from (Levy et al. 2019, HAC, as §3 of the
//! paper uses it), as pure functions of plain data, so that each kind can be checked by hand.
//!
//! Layer `i` acts, the layers below carry its action out over a *span* (L1: one step; L2: a
//! subgoal's steps; L3: a goal's subgoals), and at the span's end layer `i` stores:
//! - **issued**: `(s, a, r_{t,i}, s', done)`, the action as it was issued;
//! - **hindsight action**: the same with `a` replaced by what the layer below achieved, while the
//!   layer still collects hindsight transitions: in HAC's reading ([`Hindsight::Replace`]) it
//!   stands in for the issued one, in the paper's ("these *additional* interactions",
//!   [`Hindsight::Beside`]) the issued one is stored too;
//! - **collision copy** (beyond HAC, under [`Hindsight::Replace`]): where the span ended in a
//!   collision, the issued action too, carrying the collision: the hindsight action stops at
//!   the wall, and without the issued one the critic never learns that (sub)goals inside
//!   walls end episodes (measured in mazes: 220 of 270 evaluation collisions happened under a
//!   subgoal within the robot's radius of a wall);
//! - **test penalty**: a tested (sub)goal the layer below missed costs `test_penalty`, terminal.
//!
//! The layer below, when it missed the (sub)goal, stores its span's transitions again with
//! the position it actually reached as their (sub)goal (**hindsight goals**), `r_prog`
//! recomputed.

use glam::Vec2;

use crate::agent::hrl::{L2_ACT, L3_ACT, Layer, f2, reached};
use crate::sim::motion::Motion;
use crate::sim::robot::RobotParams;

/// One transition as a replay buffer stores it.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    pub obs: Vec<f32>,
    pub action: Vec<f32>,
    pub reward: f32,
    pub next: Vec<f32>,
    pub terminal: bool,
}

/// `r_{t,i}`, §3: L1 learns from its progress alone (`intrinsic = r_prog`), L2 from the
/// environment and its progress (`r_env + r_prog`), L3 from the environment and acting at all
/// (`r_env + r_act`). `r_env` is summed over the steps the action spanned.
pub fn reward(layer: Layer, r_env: f32, intrinsic: f32) -> f32 {
    match layer {
        Layer::L1 => intrinsic,
        Layer::L2 | Layer::L3 => r_env + intrinsic,
    }
}

/// `r_prog`: the distance change towards the (sub)goal over one step, normalised by the
/// distance when it was issued, plus `bonus` when it is reached.
pub fn r_prog(before: Vec2, after: Vec2, initial_distance: f32, reached: bool, bonus: f32) -> f32 {
    (before.length() - after.length()) / initial_distance.max(1e-6) + if reached { bonus } else { 0.0 }
}

/// L1's speed term beside `r_prog` (the paper's L2 "provides a target velocity … in order to
/// learn to slow down in narrow passages", which L1 follows only if its reward asks it to):
/// `-weight · |speed - velocity| / (v_max - v_min)`, speeds in m/s; 0 with `weight` 0.
pub fn r_speed(speed: f32, velocity: f32, weight: f32, robot: &RobotParams) -> f32 {
    -weight * (speed - velocity).abs() / (robot.v_max - robot.v_min).max(1e-6)
}

/// `r_act`: L3's small reward for acting at all, growing with the goal's length.
pub fn r_act(goal: Vec2, scale: f32) -> f32 {
    scale * goal.length()
}

/// A higher layer's action at the end of its span: what it saw and did, and how it ended.
#[derive(Debug, Clone, Copy)]
pub struct SpanEnd<'a> {
    /// The layer's observation where it acted, and where the span ended.
    pub obs: &'a [f32],
    pub next: &'a [f32],
    /// The action as issued, and the hindsight action (what the layer below achieved).
    pub issued: &'a [f32],
    pub achieved: &'a [f32],
    /// `r_{t,i}` of the span ([`reward`]).
    pub reward: f32,
    /// The layer's own end that is terminal besides the episode's (L2: its goal reached, `d2`;
    /// L3: none).
    pub done: bool,
    /// The episode terminated (target or collision).
    pub terminated: bool,
    /// The span ended in a collision (which terminates only where collisions end episodes).
    pub collided: bool,
    /// The action was tested (the layers below acted without noise), and the layer below
    /// reached it (L2's subgoal: `d1`; L3's goal: `d2`).
    pub tested: bool,
    pub reached: bool,
}

/// How a layer's hindsight action joins its issued one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hindsight {
    /// No hindsight action (L1, whose span is one step, or after the switch-off): the issued
    /// action alone.
    Off,
    /// HAC's: the hindsight action stands in for the issued one, which is stored too only
    /// where the span ended in a collision (the collision copy).
    Replace,
    /// The paper's "additional interactions": both, on every span.
    Beside,
}

/// The layer's transitions for one span, in the order they are stored: the hindsight action
/// (or the issued one under [`Hindsight::Off`]), the issued one beside it (every span under
/// [`Hindsight::Beside`], the collision copy under [`Hindsight::Replace`]), the test penalty.
pub fn span_transitions(end: &SpanEnd, hindsight: Hindsight, test_penalty: f32) -> Vec<Transition> {
    let stored =
        |action: &[f32], reward: f32, terminal: bool| Transition { obs: end.obs.to_vec(), action: action.to_vec(), reward, next: end.next.to_vec(), terminal };
    let first = if hindsight == Hindsight::Off { end.issued } else { end.achieved };
    let mut out = vec![stored(first, end.reward, end.terminated || end.done)];
    let issued_too = match hindsight {
        Hindsight::Off => false,
        Hindsight::Replace => end.collided,
        Hindsight::Beside => true,
    };
    if issued_too {
        // The collision copy carries the collision, not the layer's own end; beside a span
        // that ended otherwise the issued action ends as the span did.
        let terminal = if end.collided { end.terminated } else { end.terminated || end.done };
        out.push(stored(end.issued, end.reward, terminal));
    }
    if end.tested && !end.reached && !end.terminated {
        out.push(stored(end.issued, test_penalty, true));
    }
    out
}

/// L3's hindsight action: the displacement the layers below achieved (in the goal's issue
/// frame, m), normalised by `goal_range`.
pub fn hindsight_goal_action(achieved: Vec2, goal_range: f32) -> [f32; L3_ACT] {
    let a = (achieved / goal_range).clamp(Vec2::splat(-1.0), Vec2::splat(1.0));
    [a.x, a.y]
}

/// L2's hindsight action: the displacement L1 achieved over the subgoal's `steps` (in its
/// issue frame) over `subgoal_range`, and its mean speed on the velocity scale of the action.
pub fn hindsight_subgoal_action(achieved: Motion, steps: u32, subgoal_range: f32, robot: &RobotParams) -> [f32; L2_ACT] {
    let a = (achieved.translation / subgoal_range).clamp(Vec2::splat(-1.0), Vec2::splat(1.0));
    let speed = achieved.translation.length() / (steps.max(1) as f32 * robot.dt);
    let v = (2.0 * (speed - robot.v_min) / (robot.v_max - robot.v_min) - 1.0).clamp(-1.0, 1.0);
    [a.x, a.y, v]
}

/// One transition the layer below stored during a (sub)goal's span, remembered for hindsight
/// goals.
#[derive(Debug, Clone, PartialEq)]
pub struct SpanStep {
    /// The robot's motion since the (sub)goal was issued, before and after the transition.
    pub before: Motion,
    pub after: Motion,
    pub action: Vec<f32>,
    /// `r_env` over the transition (L2's reward has it; L1's does not).
    pub r_env: f32,
    /// L1's [`r_speed`] over the transition (0 for L2): a hindsight goal keeps the subgoal's
    /// velocity, so the term stays as it was.
    pub r_speed: f32,
    pub terminated: bool,
    /// The layer's observation besides its progress, before and after (L2: its sensing; L1:
    /// nothing).
    pub sensing_before: Vec<f32>,
    pub sensing_after: Vec<f32>,
}

/// The (sub)goal a layer was given: its reach and its progress reward's bonus.
#[derive(Debug, Clone, Copy)]
pub struct GoalRule {
    /// `d`: reached within this distance, m.
    pub threshold: f32,
    /// `r_prog`'s bonus on reaching.
    pub bonus: f32,
}

/// Hindsight goals of `layer` (L1 for a missed subgoal, L2 for a missed goal): its `steps`
/// stored again with `achieved` (where the robot ended, in the (sub)goal's issue frame, m) as
/// the (sub)goal. `progress_obs(motion)` is the layer's progress part of its observation
/// after `motion` towards `achieved`. None where the layer no longer collects hindsight, the
/// (sub)goal was reached, or the robot ended within reach of where it started (no goal to
/// learn).
pub fn hindsight_goals(
    layer: Layer,
    steps: &[SpanStep],
    achieved: Vec2,
    rule: GoalRule,
    hindsight: bool,
    missed: bool,
    progress_obs: impl Fn(Motion) -> Vec<f32>,
) -> Vec<Transition> {
    if !hindsight || !missed || achieved.length() < rule.threshold {
        return Vec::new();
    }
    steps
        .iter()
        .map(|step| {
            let (before, after) = (f2(achieved, step.before), f2(achieved, step.after));
            let done = reached(after, rule.threshold);
            Transition {
                obs: [&step.sensing_before[..], &progress_obs(step.before)[..]].concat(),
                action: step.action.clone(),
                reward: reward(layer, step.r_env, r_prog(before, after, achieved.length(), done, rule.bonus) + step.r_speed),
                next: [&step.sensing_after[..], &progress_obs(step.after)[..]].concat(),
                terminal: done || step.terminated,
            }
        })
        .collect()
}
