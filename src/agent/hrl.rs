//! The three-layer agent (paper §3): each piece named after the paper's symbol, the batched
//! bookkeeping that decides, at every low-level step, which envs' layers act, and the
//! trained hierarchy as a [`Policy`] for evaluation and pictures.
//!
//! Frames: a (sub)goal is issued as a position in the robot's base frame *at issue time*.
//! The robot then moves; [`Motion`] accumulates its odometry since the issue, and `f_i`
//! re-expresses the (sub)goal in the *current* base frame: that is the progress `prog_i`
//! the layer below sees, and `d_i` says whether it has been reached.
//!
//! Layers and their observations (normalised; each input one [`Feature`], the list
//! [`hrl_layouts`] builds from `[hrl]`'s fields), actions in `[-1, 1]`:
//!
//! - L3 acts at the episode's start, on `d2` and when L2's budget of subgoals is used. It sees
//!   the far latent, lidar sectors, the target's sectors, the trail, the visits and the
//!   frontier cue `[z_far (+ L3) (+ K3) (+ 2T) (+ V²) (+ 3)]`, and issues the goal
//!   `(x, y) · goal_range`.
//! - L2 acts on a new goal, on `d1` and when L1's budget of steps is used. It sees the near
//!   latent, lidar sectors (any return, then the target's) and `prog2 / goal_range`
//!   `[z_near + K (+ K) + 2]`, and issues the subgoal `(x, y) · subgoal_range` with a
//!   preferred `v`.
//! - L1 acts every step (5 Hz). It sees `prog1`: `(x, y) / subgoal_range`, `v / v_max` `[3]`,
//!   and commands `(v, ω)`.
//!
//! L2's lidar sectors (`K = l2_lidar_sectors`, 0 in the paper's design) are the nearest
//! return per sector of the scan, cut to `l2_lidar_range`: the near latent alone draws walls
//! too vaguely (occupied IoU 0.28) for subgoals 0.3 m away from a 0.2 m robot. With
//! `l2_target_sectors`, K more follow: the nearest return from the target pole per sector
//! ([`super::target_sectors`]), since the near latent draws the target as an arc along the walls
//! (target precision 0.023) and L2 then misses targets it could drive straight to.
//! `l3_target_sectors = K3` does the same for L3 over `l3_target_range` (the far grid's
//! 10 m by default), after the far latent: that latent draws the target as a blob (target
//! precision 0.044), and in mazes 17 % of the targets within 5 m of the start were missed.
//! `l3_lidar_sectors = L3` gives L3 the scan's nearest return per sector (over
//! `l3_lidar_range`) before those: in mazes the flat agent, which sees lidar sectors beside
//! the far latent, wins 0.47 of targets 20 m away or more where L3 on the latent alone wins
//! 0.37, choosing goals in corridors it sees vaguely (far-grid occupied IoU about 0.25).
//!
//! `l3_trail = T` gives L3, last, a memory the paper's agent lacks: where it issued its
//! last `T` goals, seen from the current base frame (the episode's start standing in for
//! goals not yet issued). Without one, L3 maps a junction to the same goal each time it
//! comes back to it, and in mazes its timeouts drove 86 m for a 20 m shortest path; with
//! `T = 8`, mazes success rose from 0.530 to 0.587 and 0.548 (two seeds, 1000 trials),
//! targets 20 m away or more from 0.366 to 0.410 and 0.386. `l3_visits = V` gives it, after
//! that, the whole episode's goal origins as counts in a `V × V` map around the robot, for
//! branches explored longer ago than the trail reaches; in mazes, `V = 9` beside `T = 8`
//! scored 0.462 / 0.289 against the trail alone's 0.587 / 0.354 (one seed, 1000 trials).
//!
//! `l3_frontier` gives L3, last, a cue from a memory of another kind: a map of everything
//! its scans have shown it this episode ([`FrontierMapper`], built where L3 acts, in the
//! episode's start frame by odometry), and where the first `goal_range` of the shortest path
//! to the nearest frontier of that map leads, or to the target once a beam has returned
//! from it. The frontier explorer that follows that path (`hrlnav eval --agent frontier`)
//! scores 0.886 / 0.644 in mazes (1000 trials), where L3 with the trail explored its way to
//! 0.587 / 0.354 and L3 with the cue beside the trail reached 0.899 / 0.558 and 0.868 /
//! 0.535 (seeds 0 and 1, 1.5 M steps each).
//!
//! Beyond the paper too, L1's velocity commands may pass the safety filter
//! [`Shield`](super::shield::Shield) (`shield_margin`; none in the paper's design), and L1
//! then learns from the command the robot was given.
//!
//! `d3 = p3(far latent)`, a classifier trained on the env's ground truth, says "target
//! reached"; the simulator's own termination ends training episodes, and evaluation reports
//! how well `p3` would have stopped them.

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor, TensorData, activation};
use glam::Vec2;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use super::features::{EnvMemory, Feature, ObsLayout, Row, hrl_layouts, p3_layout, prog1};
use super::flat::{ACT_DIM as L1_ACT, action_bounds, to_actions};
use super::frontier::FrontierMapper;
use super::shield::Shield;
use super::{Policy, default_lidar_range};
use rayon::prelude::*;

use crate::rl::ActionBounds;
use crate::rl::mlp::MlpStack;
use crate::rl::td3::{Td3, Td3Config};
use crate::sim::robot::RobotParams;
use crate::sim::sensor::Observations;
use crate::sim::{Action, Arrival, StepOutput};
use crate::vae::GridEncoder;
use crate::world::geometry::Pose;

/// The robot's motion since an action was issued: translation and rotation expressed in the
/// base frame at issue time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Motion {
    pub translation: Vec2,
    pub rotation: f32,
}

impl Motion {
    /// The pose this motion leads to, in the base frame it started from.
    pub fn pose(self) -> Pose {
        Pose { position: self.translation, theta: self.rotation }
    }

    /// This motion followed by one step's odometry `(dx forward, dy left, dθ)`, given in the
    /// base frame before that step (as [`crate::sim::robot::odometry`] reports it).
    pub fn then(self, odometry: [f32; 3]) -> Motion {
        let step = Vec2::new(odometry[0], odometry[1]);
        Motion { translation: self.translation + Vec2::from_angle(self.rotation).rotate(step), rotation: self.rotation + odometry[2] }
    }
}

/// A position issued in the base frame at issue time, seen from the current base frame.
pub(crate) fn in_current_frame(issued: Vec2, motion: Motion) -> Vec2 {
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

/// The robot's motion `then` a position given in the frame where the motion started: a
/// position in the current base frame, seen from the frame at the motion's start.
fn in_start_frame(p: Vec2, motion: Motion) -> Vec2 {
    motion.translation + Vec2::from_angle(motion.rotation).rotate(p)
}

/// The three layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layer {
    L1,
    L2,
    L3,
}

/// L1's observation `prog1`, floats.
pub const L1_OBS: usize = Feature::Prog1.size();
/// L2's action: subgoal `(x, y)` and preferred velocity.
pub const L2_ACT: usize = 3;
/// L3's action: goal `(x, y)`.
pub const L3_ACT: usize = 2;
/// L2's observation after its sensing: `prog2 / goal_range`.
pub const L2_EXTRA: usize = Feature::Prog2.size();
pub use super::features::{MAX_GOAL_ORIGINS, MAX_L3_TRAIL, MAX_L3_VISITS};

/// `[hrl]`: the hierarchy's settings; defaults in `configs/train.toml` (PAPER.md's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HrlSettings {
    /// L3's goal is at most this far from the robot, m (the paper's 1 m).
    pub goal_range: f32,
    /// L2's subgoal is at most this far, m (the paper's 0.3 m).
    pub subgoal_range: f32,
    /// `d2`: a goal counts as reached within this distance, m.
    pub goal_threshold: f32,
    /// `d1`: a subgoal counts as reached within this distance, m.
    pub subgoal_threshold: f32,
    /// L2's budget: subgoals per goal before L3 acts again.
    pub subgoals_per_goal: u32,
    /// L1's budget: steps per subgoal before L2 acts again.
    pub steps_per_subgoal: u32,
    /// `r_prog`'s bonus when the (sub)goal is reached.
    pub prog_bonus: f32,
    /// `r_act = act_reward · ‖goal‖` (goal in m), L3's reward for acting at all.
    pub act_reward: f32,
    /// Probability that a goal or subgoal is tested (Levy et al.): the layers below act
    /// without noise until it ends, and missing it costs `test_penalty`, terminal.
    pub test_probability: f32,
    pub test_penalty: f32,
    /// Sectors of the lidar scan whose nearest return L2 sees beside the near latent; 0 (the
    /// paper's design, and runs from before this field) for none.
    #[serde(default)]
    pub l2_lidar_sectors: usize,
    /// Those returns are cut to this range, m (the paper's 2 m line of sight for L2).
    #[serde(default = "default_lidar_range")]
    pub l2_lidar_range: f32,
    /// Beyond the paper: L2 also sees the nearest return from the target pole in each of the
    /// `l2_lidar_sectors` sectors; false (the paper's design, and runs from before this
    /// field) for not.
    #[serde(default)]
    pub l2_target_sectors: bool,
    /// Beyond the paper: L3 also sees the nearest return from the target pole in each of
    /// this many sectors, cut to `l3_target_range`; 0 (the paper's design, and runs from
    /// before this field) for none.
    #[serde(default)]
    pub l3_target_sectors: usize,
    /// m; the far grid's extent by default.
    #[serde(default = "default_l3_target_range")]
    pub l3_target_range: f32,
    /// Beyond the paper: L3 also sees the nearest return of the scan in each of this many
    /// sectors, cut to `l3_lidar_range`, between the far latent and the target's sectors; 0
    /// (the paper's design, and runs from before this field) for none.
    #[serde(default)]
    pub l3_lidar_sectors: usize,
    /// m.
    #[serde(default = "default_lidar_range")]
    pub l3_lidar_range: f32,
    /// Beyond the paper: L3 also sees, last, where it issued its last this many goals (at
    /// most [`MAX_L3_TRAIL`]), in the current base frame over `goal_range`; 0 (the paper's
    /// design, and runs from before this field) for none.
    #[serde(default)]
    pub l3_trail: usize,
    /// Beyond the paper: L3 also sees, last, a map of where it has issued goals this episode,
    /// `l3_visits` × `l3_visits` cells (odd, at most [`MAX_L3_VISITS`]) of `l3_visit_cell` m
    /// centred on the robot in its current base frame; 0 (the paper's design, and runs from
    /// before this field) for none.
    #[serde(default)]
    pub l3_visits: usize,
    /// m.
    #[serde(default = "default_l3_visit_cell")]
    pub l3_visit_cell: f32,
    /// Beyond the paper: L3 also sees, last, where the first `goal_range` of the shortest
    /// path to the nearest frontier of a map built from its own scans leads (or to the
    /// target, once a beam has returned from it), [`Frontier::SIZE`](super::features::Frontier::SIZE) floats; false (the paper's
    /// design, and runs from before this field) for not.
    #[serde(default)]
    pub l3_frontier: bool,
    /// Fig. 4's recurrent setup: a GRU of this many units between L3's observation and its
    /// actor and critic, its state carried in the observation (`Feature::Recurrent`) and
    /// zeroed at each episode's start; 0 (the paper's choice, and the default) for none.
    #[serde(default)]
    pub l3_recurrent: usize,
    /// Fig. 4's concurrent setup: L3 sees the far grid itself, and its learner keeps training
    /// a copy of the far encoder from its critic's loss (the actor sees the encoding as a
    /// given); false (the paper's choice, and the default) for the frozen encoder's latent.
    #[serde(default)]
    pub l3_train_encoder: bool,
    /// Beyond the paper: L1's velocity commands pass [`Shield`], which keeps the robot this
    /// far (m) from every wall return of the scan; leave out (the paper's design, and runs
    /// from before this field) for none.
    #[serde(default)]
    pub shield_margin: Option<f32>,
    pub l1: LayerSettings,
    pub l2: LayerSettings,
    pub l3: LayerSettings,
    pub p3: P3Settings,
    /// Train L3 alone (the paper's §4.1, Fig. 4): L1, L2 and both encoders come from this
    /// hierarchy's run folder and stay frozen (no exploration, no tests, no learning); every
    /// `[hrl]` field but L3's own (`l3`, `l3_*`, `p3`) must be that run's. Leave out (the
    /// default) to train all three layers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frozen_lower: Option<std::path::PathBuf>,
}

impl HrlSettings {
    /// `self` with L3's own fields (`l3`, `l3_*`, `p3`, `frozen_lower`) and L1's and L2's
    /// training settings (all but `hidden`) taken from `other`: what must equal `other` for
    /// `other` to train L3 alone over `self`'s lower layers.
    pub fn with_top_of(&self, other: &HrlSettings) -> HrlSettings {
        HrlSettings {
            l1: LayerSettings { hidden: self.l1.hidden.clone(), ..other.l1.clone() },
            l2: LayerSettings { hidden: self.l2.hidden.clone(), ..other.l2.clone() },
            l3: other.l3.clone(),
            l3_target_sectors: other.l3_target_sectors,
            l3_target_range: other.l3_target_range,
            l3_lidar_sectors: other.l3_lidar_sectors,
            l3_lidar_range: other.l3_lidar_range,
            l3_trail: other.l3_trail,
            l3_visits: other.l3_visits,
            l3_visit_cell: other.l3_visit_cell,
            l3_frontier: other.l3_frontier,
            l3_recurrent: other.l3_recurrent,
            l3_train_encoder: other.l3_train_encoder,
            p3: other.p3.clone(),
            frozen_lower: other.frozen_lower.clone(),
            ..self.clone()
        }
    }
}

/// The far grid's extent in `configs/default.toml`, m: L3 sees the target as far as its grid.
fn default_l3_target_range() -> f32 {
    10.0
}

/// A goal's reach (`goal_range`'s default), m: one cell per goal a straight path issues.
fn default_l3_visit_cell() -> f32 {
    1.0
}

/// One layer's learner and exploration, over the run's `[td3]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerSettings {
    /// Hidden widths of the layer's actor and critics.
    pub hidden: Vec<usize>,
    /// Gradient updates per transition this layer collects (fractions accumulate).
    pub updates_per_transition: f32,
    /// Gradient updates per vectorised step on top, whatever the number of envs (FastTD3's
    /// recipe for many envs); 0 (the committed runs) for none.
    #[serde(default)]
    pub updates_per_vec_step: f32,
    /// This layer's batch size, when not the run's `td3.batch_size`.
    #[serde(default)]
    pub batch_size: Option<usize>,
    /// The layer acts uniformly at random until its replay holds this many transitions.
    pub learning_starts: usize,
    /// Replay capacity, transitions.
    pub buffer_size: usize,
    /// Std of the Gaussian exploration noise, fraction of the half-range.
    pub exploration_noise: f32,
    /// Beyond the paper (FastTD3's many-env exploration): each env draws its own noise std
    /// uniformly in `[low, high]` (fractions of the half-range) at the start of each episode,
    /// instead of `exploration_noise` for all; leave out (the committed runs) for one std.
    #[serde(default)]
    pub exploration_noise_range: Option<[f32; 2]>,
    /// Share of actions drawn uniformly at random instead.
    pub random_action_probability: f32,
    /// Hindsight transitions stop once the running mean reward per transition of this layer
    /// passes this level (the paper's stabiliser); leave out to keep them for the whole run.
    pub hindsight_until: Option<f32>,
    /// This layer's discount per action of its own, when not the run's `td3.gamma`: L3 acts
    /// about every 12 low steps, so 0.95 discounts a target 20 goals (roughly 15 m of maze)
    /// away by 0.36; leave out (the paper's design, and runs from before this field) for
    /// `td3.gamma`.
    #[serde(default)]
    pub gamma: Option<f32>,
}

impl LayerSettings {
    /// The layer's TD3 config: the run's `[td3]` with this layer's widths, warm-up, buffer
    /// and exploration noise.
    pub fn td3(&self, common: &Td3Config) -> Td3Config {
        Td3Config {
            hidden: self.hidden.clone(),
            learning_starts: self.learning_starts,
            batch_size: self.batch_size.unwrap_or(common.batch_size),
            buffer_size: self.buffer_size,
            exploration_noise: self.exploration_noise,
            gamma: self.gamma.unwrap_or(common.gamma),
            ..common.clone()
        }
    }
}

/// `[hrl.p3]`: the target detector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct P3Settings {
    /// Width of its one hidden layer.
    pub hidden: usize,
    pub learning_rate: f64,
    /// Samples per update, half of them positive.
    pub batch_size: usize,
    /// `p3` fires at this probability or above.
    pub threshold: f32,
    /// Vec steps between updates.
    pub update_every: u64,
    /// Capacity of each of its two sample rings (reached / not reached).
    pub buffer_size: usize,
    /// Running envs per vec step whose current observation joins the "not reached" samples,
    /// so that they follow the states' own distribution (near-target states included).
    pub negatives_per_step: usize,
    /// Beyond the paper: the target pole's nearest return in this many equal sectors of the
    /// scan joins the far latent ([`crate::agent::features::p3_layout`]); 0, the paper's
    /// `p3`, sees the far latent alone.
    #[serde(default)]
    pub target_sectors: usize,
    /// Whether it sees the far latent (the paper's input).
    #[serde(default = "default_true")]
    pub far_latent: bool,
    /// Range those returns are cut to, m: reaching is decided within a metre.
    #[serde(default = "default_p3_target_range")]
    pub target_range: f32,
}

fn default_p3_target_range() -> f32 {
    1.0
}

fn default_true() -> bool {
    true
}

impl P3Settings {
    pub fn validate(&self) -> anyhow::Result<()> {
        anyhow::ensure!(
            self.hidden > 0 && self.batch_size >= 2 && self.update_every > 0 && self.buffer_size > 0,
            "fields `hrl.p3.hidden`, `batch_size` (>= 2), `update_every` and `buffer_size` must be positive"
        );
        anyhow::ensure!((0.0..=1.0).contains(&self.threshold), "field `hrl.p3.threshold` must be in [0, 1]");
        anyhow::ensure!(self.far_latent || self.target_sectors > 0, "fields `hrl.p3.far_latent` and `target_sectors` leave p3 no input");
        p3_layout(self, 0).validate()
    }
}

impl HrlSettings {
    pub fn validate(&self) -> anyhow::Result<()> {
        let ensure = |ok: bool, msg: &str| if ok { Ok(()) } else { Err(anyhow::anyhow!("{msg}")) };
        ensure(self.goal_range > 0.0, "field `hrl.goal_range` must be > 0")?;
        ensure(self.subgoal_range > 0.0, "field `hrl.subgoal_range` must be > 0")?;
        ensure(self.goal_threshold > 0.0, "field `hrl.goal_threshold` must be > 0")?;
        ensure(self.subgoal_threshold > 0.0, "field `hrl.subgoal_threshold` must be > 0")?;
        ensure(self.subgoals_per_goal > 0, "field `hrl.subgoals_per_goal` must be >= 1")?;
        ensure(self.steps_per_subgoal > 0, "field `hrl.steps_per_subgoal` must be >= 1")?;
        ensure((0.0..=1.0).contains(&self.test_probability), "field `hrl.test_probability` must be in [0, 1]")?;
        // The observation features' own fields (a latent's size does not matter here).
        hrl_layouts(self, 0, 0, 0).iter().try_for_each(ObsLayout::validate)?;
        ensure(self.l3_recurrent == 0 || !self.l3_train_encoder, "fields `hrl.l3_recurrent` and `hrl.l3_train_encoder` cannot be used together")?;
        ensure(self.shield_margin.is_none_or(|m| m >= 0.0), "field `hrl.shield_margin` must be >= 0")?;
        for (name, l) in [("l1", &self.l1), ("l2", &self.l2), ("l3", &self.l3)] {
            ensure(!l.hidden.is_empty() && l.hidden.iter().all(|&h| h > 0), &format!("field `hrl.{name}.hidden` must list at least one positive width"))?;
            ensure(l.updates_per_transition >= 0.0, &format!("field `hrl.{name}.updates_per_transition` must be >= 0"))?;
            ensure(l.updates_per_vec_step >= 0.0, &format!("field `hrl.{name}.updates_per_vec_step` must be >= 0"))?;
            ensure(l.batch_size.is_none_or(|b| b > 0), &format!("field `hrl.{name}.batch_size` must be >= 1"))?;
            ensure(l.buffer_size > 0, &format!("field `hrl.{name}.buffer_size` must be >= 1"))?;
            ensure(l.exploration_noise >= 0.0, &format!("field `hrl.{name}.exploration_noise` must be >= 0"))?;
            crate::rl::noise::EnvNoise::validate_range(l.exploration_noise_range, &format!("hrl.{name}.exploration_noise_range"))?;
            ensure((0.0..=1.0).contains(&l.random_action_probability), &format!("field `hrl.{name}.random_action_probability` must be in [0, 1]"))?;
            ensure(l.gamma.is_none_or(|g| (0.0..=1.0).contains(&g)), &format!("field `hrl.{name}.gamma` must be in [0, 1]"))?;
        }
        self.p3.validate()
    }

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

    /// L1's observation of `subgoal` after `motion` ([`Feature::Prog1`]).
    pub fn l1_obs(&self, subgoal: Subgoal, motion: Motion, robot: &RobotParams) -> [f32; L1_OBS] {
        prog1(f1(subgoal, motion), self.subgoal_range, robot.v_max)
    }

    /// L2's observation after its sensing: `prog2` normalised ([`Feature::Prog2`]).
    pub fn l2_extra(&self, prog2: Vec2) -> [f32; L2_EXTRA] {
        super::features::prog2(prog2, self.goal_range)
    }
}

/// One env's layer state: its goal and subgoal, the motion since each was issued, the
/// budgets used, and which layers must act before the next step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvLayers {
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
    /// so the env's [`EnvMemory`] starts afresh there, whoever owns it.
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
    /// Follows one step's `odometry`; `ended`: the episode is over.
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
}

/// `p3`: the probability that an observation shows the target reached, one hidden layer
/// over its inputs ([`p3_layout`]: the paper's far latent, and beyond it the target's
/// returns), trained with class-balanced batches (reaching is rare).
pub struct P3 {
    cfg: P3Settings,
    /// What it sees.
    pub layout: ObsLayout,
    /// On the autodiff device.
    pub(crate) net: MlpStack,
    pub(crate) optim: ModuleOptimizer,
    device: Device,
}

impl P3 {
    /// A fresh `p3` over far latents of `far_z` floats.
    pub fn new(cfg: P3Settings, far_z: usize, device: &Device, seed: u64) -> Self {
        let device = device.clone().inner();
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let layout = p3_layout(&cfg, far_z);
        let net = MlpStack::new(1, &[layout.dim(), cfg.hidden, 1], &mut rng, &device.clone().autodiff());
        Self { optim: AdamConfig::new().init(), net, layout, cfg, device }
    }

    pub fn settings(&self) -> &P3Settings {
        &self.cfg
    }

    /// It fires at `threshold` or above from now on.
    pub fn set_threshold(&mut self, threshold: f32) {
        self.cfg.threshold = threshold;
    }

    /// Floats per input row.
    pub fn dim(&self) -> usize {
        self.layout.dim()
    }

    /// Its input rows `[R, dim]` for rows `rows` of `obs`, encoding their far grids with `far`
    /// only where it sees the far latent.
    pub fn encode_inputs(&self, far: &GridEncoder, obs: &Observations, rows: &[usize]) -> Vec<f32> {
        let sees_latent = self.layout.features.iter().any(|f| matches!(f, Feature::FarLatent { .. }));
        let latents = if sees_latent { far.encode_rows(obs, rows) } else { Vec::new() };
        self.inputs(obs, rows, &latents)
    }

    /// Its input row for row `i` of `obs`, where L3 observed `l3_row` there: the far latent is
    /// taken from L3's row where L3 sees it, encoded with `far` otherwise.
    pub fn l3_inputs(&self, far: &GridEncoder, obs: &Observations, i: usize, l3_row: &[f32], l3: &ObsLayout) -> Vec<f32> {
        match l3.features[0] {
            Feature::FarLatent { z } => self.inputs(obs, &[i], &l3_row[..z]),
            _ => self.encode_inputs(far, obs, &[i]),
        }
    }

    /// Its input rows `[R, dim]` for rows `rows` of `obs`, whose far latents are `latents`
    /// `[R, z]` (empty where it does not see them).
    pub fn inputs(&self, obs: &Observations, rows: &[usize], latents: &[f32]) -> Vec<f32> {
        let mut out = Vec::with_capacity(rows.len() * self.dim());
        let (b, z) = (obs.beams, latents.len() / rows.len().max(1));
        for (k, &i) in rows.iter().enumerate() {
            let mut row =
                Row { latent: &latents[k * z..(k + 1) * z], ranges: &obs.ranges[i * b..(i + 1) * b], hits: &obs.hits[i * b..(i + 1) * b], ..Row::default() };
            self.layout.write(&mut row, &mut out);
        }
        out
    }

    fn logits(net: &MlpStack, x: &[f32], device: &Device) -> Tensor<3> {
        let d = net.layers[0].weight.dims()[1];
        let n = x.len() / d;
        net.forward(Tensor::<2>::from_data(TensorData::new(x.to_vec(), [n, d]), device).unsqueeze())
    }

    /// `[N, dim]` inputs → `[N]` probabilities.
    pub fn probability(&self, x: &[f32]) -> Vec<f32> {
        if x.is_empty() {
            return Vec::new();
        }
        let p = activation::sigmoid(Self::logits(&self.net.valid(), x, &self.device));
        p.into_data().try_to_vec::<f32>().expect("f32 probabilities")
    }

    /// `d3` for each input row.
    pub fn fires(&self, x: &[f32]) -> Vec<bool> {
        self.probability(x).into_iter().map(|p| p >= self.cfg.threshold).collect()
    }

    /// One Adam step on binary cross-entropy: inputs `[B, dim]`, `labels` `[B]` in {0, 1};
    /// returns the loss.
    pub fn update(&mut self, x: &[f32], labels: &[f32]) -> f32 {
        let ad = self.device.clone().autodiff();
        let l = Self::logits(&self.net, x, &ad).reshape([labels.len()]);
        let y = Tensor::<1>::from_data(TensorData::new(labels.to_vec(), [labels.len()]), &ad);
        // log(1 + e^l) − y·l, written stably.
        let loss = (l.clone().clamp_min(0.0) + l.clone().abs().neg().exp().log1p() - l * y).mean();
        let value = loss.clone().into_scalar::<f32>();
        let grads = GradientsParams::from_grads(loss.backward(), &self.net);
        self.net = self.optim.step(self.cfg.learning_rate, self.net.clone(), grads);
        value
    }
}

/// Exploration of the layers while training; evaluation uses [`Deterministic`].
pub trait Explore {
    /// Whether the action `layer` is about to issue is tested.
    fn test(&mut self, layer: Layer) -> bool;
    /// Perturbs env `env`'s normalised action of `layer` (not called while a layer above is
    /// testing).
    fn perturb(&mut self, layer: Layer, env: usize, action: &mut [f32]);
}

/// No exploration and no tests: the trained hierarchy as it is.
pub struct Deterministic;

impl Explore for Deterministic {
    fn test(&mut self, _: Layer) -> bool {
        false
    }
    fn perturb(&mut self, _: Layer, _: usize, _: &mut [f32]) {}
}

/// What [`HrlAgent::act`] issued in one low-level step, rows in env order.
#[derive(Debug, Clone, Default)]
pub struct Issued {
    /// Envs that got a new goal, their L3 observations `[G, observations[2].dim()]` and actions `[G, 2]`.
    pub goal_rows: Vec<usize>,
    pub l3_obs: Vec<f32>,
    pub l3_action: Vec<f32>,
    /// Envs that got a new subgoal, their L2 observations `[S, observations[1].dim()]` and actions `[S, 3]`.
    pub sub_rows: Vec<usize>,
    pub l2_obs: Vec<f32>,
    pub l2_action: Vec<f32>,
    /// Every env's L1 observation `[N, 3]` and action `[N, 2]`.
    pub l1_obs: Vec<f32>,
    pub l1_action: Vec<f32>,
}

/// Per row of `rows`: its grid of `grids [N, grid_floats]` through `encoder` (the rows
/// encoded together), then what `write` appends for env `i` given its latent. The layers'
/// observations are built this way.
fn latents_then(encoder: &GridEncoder, obs: &Observations, rows: &[usize], mut write: impl FnMut(usize, &[f32], &mut Vec<f32>)) -> Vec<f32> {
    let z = encoder.latent();
    let latents = encoder.encode_rows(obs, rows);
    let mut out = Vec::with_capacity(latents.len());
    for (k, &i) in rows.iter().enumerate() {
        write(i, &latents[k * z..(k + 1) * z], &mut out);
    }
    out
}

/// What a trainer already computed from the observation [`HrlAgent::act_known`] acts on,
/// `[N]`: L2's sensing and L3's observation of the envs whose subgoal or goal ended in the step
/// that led there while their episode goes on (the row is the same, and computing it again
/// gives the same floats: [`GridEncoder::encode_tensor`] makes a latent independent of the
/// rows encoded beside it, and a scan joins the frontier map once however often it is
/// inserted). Reusing them encodes each grid, and plans each frontier path, once. Empty
/// vectors: nothing known.
#[derive(Debug, Clone, Default)]
pub struct Known {
    pub l2: Vec<Option<Vec<f32>>>,
    pub l3: Vec<Option<Vec<f32>>>,
}

impl Known {
    pub fn new(n: usize) -> Self {
        Self { l2: vec![None; n], l3: vec![None; n] }
    }

    pub fn clear(&mut self) {
        self.l2.fill(None);
        self.l3.fill(None);
    }
}

/// Rows `rows` (`[R, width]`), each from `known[i]` where it is there, the others from one
/// call of `compute` over only those.
fn reuse(rows: &[usize], known: &[Option<Vec<f32>>], width: usize, compute: impl FnOnce(&[usize]) -> Vec<f32>) -> Vec<f32> {
    let cached = |i: usize| known.get(i).and_then(|k| k.as_deref());
    let missing: Vec<usize> = rows.iter().copied().filter(|&i| cached(i).is_none()).collect();
    let fresh = if missing.is_empty() { Vec::new() } else { compute(&missing) };
    let mut fresh = fresh.chunks_exact(width);
    rows.iter().flat_map(|&i| cached(i).unwrap_or_else(|| fresh.next().expect("one fresh row per missing one"))).copied().collect()
}

/// The three TD3 learners, the two frozen encoders and `p3`.
pub struct HrlAgent {
    pub settings: HrlSettings,
    /// The layers' observations `[L1, L2, L3]` ([`hrl_layouts`]): the learners' input widths.
    pub observations: [ObsLayout; 3],
    pub far: GridEncoder,
    pub near: GridEncoder,
    pub l1: Td3,
    pub l2: Td3,
    pub l3: Td3,
    pub p3: P3,
    pub robot: RobotParams,
    /// L1's safety filter, when `settings.shield_margin` asks for one ([`Self::with_shield`]).
    pub shield: Option<Shield>,
    /// The mapper of L3's frontier cue, when `settings.l3_frontier` asks for one
    /// ([`Self::with_frontier`]); each env's map is in its [`EnvMemory`].
    frontier: Option<FrontierMapper>,
    bounds: ActionBounds,
}

/// Rows `rows` of `[N, width]` `data`, gathered.
pub fn gather(data: &[f32], width: usize, rows: &[usize]) -> Vec<f32> {
    rows.iter().flat_map(|&i| &data[i * width..(i + 1) * width]).copied().collect()
}

impl HrlAgent {
    /// Fresh learners on `device`, seeded from `seed` (one stream per layer).
    pub fn new(settings: HrlSettings, td3: &Td3Config, far: GridEncoder, near: GridEncoder, robot: RobotParams, device: &Device, seed: u64) -> Self {
        let observations = hrl_layouts(&settings, far.latent(), near.latent(), far.config.size);
        let layer_seed = |k: u64| seed.wrapping_add(k << 32);
        let l3_dim = observations[2].dim();
        let l3 = match (settings.l3_recurrent, settings.l3_train_encoder) {
            (0, false) => Td3::new(settings.l3.td3(td3), l3_dim, L3_ACT, device, layer_seed(3)),
            (h, false) => Td3::new(settings.l3.td3(td3), l3_dim, L3_ACT, device, layer_seed(3)).with_recurrent(h, layer_seed(5)),
            (_, true) => {
                let packed = observations[2].features[0].size();
                let net = far.trainable(&device.clone().inner().autodiff()).expect("a loaded VAE packs and loads again");
                Td3::seeing(settings.l3.td3(td3), l3_dim, l3_dim - packed + far.latent(), L3_ACT, device, layer_seed(3)).with_trained_encoder(net, packed)
            }
        };
        Self {
            l1: Td3::new(settings.l1.td3(td3), observations[0].dim(), L1_ACT, device, layer_seed(1)),
            l2: Td3::new(settings.l2.td3(td3), observations[1].dim(), L2_ACT, device, layer_seed(2)),
            l3,
            p3: P3::new(settings.p3.clone(), far.latent(), device, layer_seed(4)),
            bounds: action_bounds(&robot),
            observations,
            settings,
            far,
            near,
            robot,
            shield: None,
            frontier: None,
        }
    }

    /// This agent with the mapper that L3's frontier cue needs (`settings.l3_frontier`).
    pub fn with_frontier(mut self, mapper: Option<FrontierMapper>) -> Self {
        self.frontier = mapper;
        self
    }

    /// This agent with the safety filter its settings ask for ([`Shield::for_sim`]).
    pub fn with_shield(mut self, shield: Option<Shield>) -> Self {
        self.shield = shield;
        self
    }

    /// Its layers' observations against a lidar of `beams` beams (a sector needs a beam).
    pub fn validate_sensor(&self, beams: usize) -> anyhow::Result<()> {
        self.observations.iter().chain([&self.p3.layout]).try_for_each(|o| o.validate_sensor(beams))
    }

    /// Floats of L2's sensing: its observation without `prog2`.
    pub fn l2_sensing_dim(&self) -> usize {
        self.observations[1].sensing_dim()
    }

    /// L2's sensing `[R, l2_sensing_dim]` of rows `rows` of `obs`.
    pub fn l2_sensing(&self, obs: &Observations, rows: &[usize]) -> Vec<f32> {
        latents_then(&self.near, obs, rows, |i, latent, out| {
            let scan = i * obs.beams..(i + 1) * obs.beams;
            self.observations[1].write(&mut Row { latent, ranges: &obs.ranges[scan.clone()], hits: &obs.hits[scan], ..Row::default() }, out);
        })
    }

    /// L3's observation `[R, observations[2].dim()]` of rows `rows` of `obs`, `layers [N]` and
    /// `memory [N]`; its first `z_far` floats are the far latent, which `p3` sees. A row whose
    /// episode has issued no goal yet starts its memory afresh; with `l3_frontier`, each row's
    /// scan joins its map.
    pub fn l3_obs(&self, obs: &Observations, layers: &[EnvLayers], memory: &mut [EnvMemory], rows: &[usize]) -> Vec<f32> {
        let z = self.far.latent();
        let sees_grid = matches!(self.observations[2].features[0], Feature::FarGrid { .. });
        let (latents, grids) = match sees_grid {
            false => (self.far.encode_rows(obs, rows), Vec::new()),
            true => (vec![0.0; rows.len() * z], obs.far_rows(rows)),
        };
        let g = grids.len() / rows.len().max(1);
        let (layout, mapper) = (&self.observations[2], self.frontier.as_ref());
        // Each row's memory is its own, so the rows are built side by side (the frontier
        // path is the costly part); the floats are those of one row at a time.
        let mut slots: Vec<Option<&mut EnvMemory>> = memory.iter_mut().map(Some).collect();
        let mut own: Vec<(usize, &mut EnvMemory)> = rows.iter().map(|&i| (i, slots[i].take().expect("distinct rows"))).collect();
        let parts: Vec<Vec<f32>> = own
            .par_iter_mut()
            .enumerate()
            .map(|(k, (i, memory))| {
                let i = *i;
                if layers[i].goals_issued == 0 {
                    memory.reset();
                }
                let scan = i * obs.beams..(i + 1) * obs.beams;
                let mut row = Row {
                    latent: &latents[k * z..(k + 1) * z],
                    grid: &grids[k * g..(k + 1) * g],
                    ranges: &obs.ranges[scan.clone()],
                    hits: &obs.hits[scan],
                    episode_motion: layers[i].episode_motion,
                    memory: Some(memory),
                    mapper,
                    ..Row::default()
                };
                let mut out = Vec::with_capacity(layout.dim());
                layout.write(&mut row, &mut out);
                out
            })
            .collect();
        parts.concat()
    }

    /// Issues goals and subgoals where `layers` need them (one forward pass per layer over
    /// only those rows; the encoders see only those rows' grids), then L1's actions for
    /// every env into `actions`. `memory [N]` is what L3's features keep over an episode.
    pub fn act(&self, layers: &mut [EnvLayers], memory: &mut [EnvMemory], obs: &Observations, explore: &mut dyn Explore, actions: &mut [Action]) -> Issued {
        self.act_known(layers, memory, obs, explore, actions, &Known::default())
    }

    /// [`Self::act`], taking L2's sensing and L3's observation of a row from `known` where a
    /// trainer already computed them from `obs`.
    pub fn act_known(
        &self,
        layers: &mut [EnvLayers],
        memory: &mut [EnvMemory],
        obs: &Observations,
        explore: &mut dyn Explore,
        actions: &mut [Action],
        known: &Known,
    ) -> Issued {
        let s = &self.settings;
        let mut out = Issued { goal_rows: (0..layers.len()).filter(|&i| layers[i].need_goal).collect(), ..Default::default() };
        if !out.goal_rows.is_empty() {
            out.l3_obs = reuse(&out.goal_rows, &known.l3, self.observations[2].dim(), |rows| self.l3_obs(obs, layers, memory, rows));
            out.l3_action = vec![0.0; out.goal_rows.len() * L3_ACT];
            if let Some(states) = self.l3.act_with_state(&out.l3_obs, &mut out.l3_action) {
                let h = states.len() / out.goal_rows.len();
                for (k, &i) in out.goal_rows.iter().enumerate() {
                    memory[i].l3_state = states[k * h..(k + 1) * h].to_vec();
                }
            }
            for (k, &i) in out.goal_rows.iter().enumerate() {
                let a = &mut out.l3_action[k * L3_ACT..(k + 1) * L3_ACT];
                explore.perturb(Layer::L3, i, a);
                let e = &mut layers[i];
                memory[i].remember_goal(e.episode_motion);
                // A new goal: fresh budgets, and L2 acts next.
                *e = EnvLayers {
                    goal: s.goal(a),
                    goal_testing: explore.test(Layer::L3),
                    episode_motion: e.episode_motion,
                    goals_issued: e.goals_issued + 1,
                    need_goal: false,
                    ..EnvLayers::default()
                };
            }
        }
        out.sub_rows = (0..layers.len()).filter(|&i| layers[i].need_sub).collect();
        if !out.sub_rows.is_empty() {
            let sensing = reuse(&out.sub_rows, &known.l2, self.l2_sensing_dim(), |rows| self.l2_sensing(obs, rows));
            let zs = self.l2_sensing_dim();
            for (k, &i) in out.sub_rows.iter().enumerate() {
                out.l2_obs.extend_from_slice(&sensing[k * zs..(k + 1) * zs]);
                out.l2_obs.extend_from_slice(&s.l2_extra(f2(layers[i].goal, layers[i].goal_motion)));
            }
            out.l2_action = vec![0.0; out.sub_rows.len() * L2_ACT];
            self.l2.act(&out.l2_obs, &mut out.l2_action);
            for (k, &i) in out.sub_rows.iter().enumerate() {
                let a = &mut out.l2_action[k * L2_ACT..(k + 1) * L2_ACT];
                let e = &mut layers[i];
                if !e.goal_testing {
                    explore.perturb(Layer::L2, i, a);
                }
                e.subgoal = s.subgoal(a, &self.robot);
                e.sub_motion = Motion::default();
                e.steps_used = 0;
                e.prog2_at_subgoal = f2(e.goal, e.goal_motion);
                e.sub_testing = e.goal_testing || explore.test(Layer::L2);
                e.need_sub = false;
            }
        }
        out.l1_obs = layers.iter().flat_map(|e| s.l1_obs(e.subgoal, e.sub_motion, &self.robot)).collect();
        out.l1_action = vec![0.0; layers.len() * L1_ACT];
        self.l1.act(&out.l1_obs, &mut out.l1_action);
        for (i, (e, a)) in layers.iter().zip(out.l1_action.chunks_exact_mut(L1_ACT)).enumerate() {
            if !e.sub_testing {
                explore.perturb(Layer::L1, i, a);
            }
        }
        to_actions(&out.l1_action, &self.bounds, actions);
        if let Some(shield) = &self.shield {
            shield.filter_all(obs, &self.bounds, actions, &mut out.l1_action);
        }
        out
    }
}

/// The odometry of env `i`'s last step, from the observation the step led to (the final one
/// when the episode ended: its row of `out.obs` already belongs to the next episode).
pub fn last_odometry(out: &StepOutput, i: usize) -> [f32; 3] {
    let (obs, k) = out.next_row(i);
    obs.odometry[3 * k..3 * k + 3].try_into().expect("3 floats")
}

/// A goal or subgoal as drawn in pictures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker {
    pub goal: bool,
    /// In the frame of the episode's start pose, m.
    pub position: Vec2,
}

/// Counts of `p3`'s decisions against the ground truth.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DetectorCounts {
    pub true_pos: u64,
    pub false_pos: u64,
    pub false_neg: u64,
}

impl DetectorCounts {
    pub fn add(&mut self, fired: bool, truth: bool) {
        self.true_pos += (fired && truth) as u64;
        self.false_pos += (fired && !truth) as u64;
        self.false_neg += (!fired && truth) as u64;
    }

    pub fn precision(&self) -> f64 {
        let n = self.true_pos + self.false_pos;
        if n == 0 { f64::NAN } else { self.true_pos as f64 / n as f64 }
    }

    pub fn recall(&self) -> f64 {
        let n = self.true_pos + self.false_neg;
        if n == 0 { f64::NAN } else { self.true_pos as f64 / n as f64 }
    }
}

/// The trained hierarchy as a deterministic [`Policy`]. It also runs `p3` on every
/// observation: its firings are the policy's [`Policy::stops`], it counts its precision and
/// recall against the ground truth (the robot within the reach distance), and tells whether
/// it would have ended each episode in success (`p3` silent until the target is reached,
/// firing then) where the simulator ends episodes at the target.
pub struct HrlPolicy {
    pub agent: HrlAgent,
    layers: Vec<EnvLayers>,
    memory: Vec<EnvMemory>,
    markers: Vec<Vec<Marker>>,
    last_markers: Vec<Vec<Marker>>,
    /// `p3` fired on the observation of the last `act`.
    fired: Vec<bool>,
    /// Whether the robot was within the reach distance at the observation the next `act`
    /// sees (false at an episode's start).
    at_target: Vec<bool>,
    /// `p3` fired earlier in the episode.
    fired_early: Vec<bool>,
    stop_success: Vec<Option<bool>>,
    pub p3_counts: DetectorCounts,
}

impl HrlPolicy {
    pub fn new(agent: HrlAgent) -> Self {
        Self {
            agent,
            layers: Vec::new(),
            memory: Vec::new(),
            markers: Vec::new(),
            last_markers: Vec::new(),
            fired: Vec::new(),
            at_target: Vec::new(),
            fired_early: Vec::new(),
            stop_success: Vec::new(),
            p3_counts: DetectorCounts::default(),
        }
    }

    fn ensure_envs(&mut self, n: usize) {
        if self.layers.len() != n {
            self.layers = vec![EnvLayers::default(); n];
            self.memory = EnvMemory::many(n);
            self.markers = vec![Vec::new(); n];
            self.last_markers = vec![Vec::new(); n];
            self.fired = vec![false; n];
            self.at_target = vec![false; n];
            self.fired_early = vec![false; n];
            self.stop_success = vec![None; n];
        }
    }

    /// `p3`'s decisions on every row of `obs`.
    fn p3_fires(&self, obs: &Observations) -> Vec<bool> {
        let rows: Vec<usize> = (0..obs.n).collect();
        let p3 = &self.agent.p3;
        p3.fires(&p3.encode_inputs(&self.agent.far, obs, &rows))
    }
}

impl Policy for HrlPolicy {
    fn name(&self) -> &str {
        "hrl"
    }

    fn begin(&mut self, n: usize) {
        self.layers.clear();
        self.ensure_envs(n);
    }

    fn act(&mut self, obs: &Observations, actions: &mut [Action]) {
        self.ensure_envs(obs.n);
        self.fired = self.p3_fires(obs);
        for i in 0..obs.n {
            self.p3_counts.add(self.fired[i], self.at_target[i]);
            self.fired_early[i] |= self.fired[i];
        }
        let issued = self.agent.act(&mut self.layers, &mut self.memory, obs, &mut Deterministic, actions);
        for &i in &issued.goal_rows {
            let e = &self.layers[i];
            self.markers[i].push(Marker { goal: true, position: in_start_frame(e.goal, e.episode_motion) });
        }
        for &i in &issued.sub_rows {
            let e = &self.layers[i];
            self.markers[i].push(Marker { goal: false, position: in_start_frame(e.subgoal.position, e.episode_motion) });
        }
    }

    fn observe(&mut self, out: &StepOutput) {
        let s = &self.agent.settings;
        let declared = out.arrival == Arrival::Declared;
        let fin = out.final_obs;
        // The final observations no `act` will see; where p3 stopped the episode, it is the
        // one it fired on, already counted.
        let fired_final = self.p3_fires(&fin.obs);
        for (k, &i) in fin.env.iter().enumerate() {
            let success = out.info[i].expect("a final observation belongs to an ended episode").success;
            let stopped = declared && self.fired[i];
            if !stopped {
                self.p3_counts.add(fired_final[k], out.at_target[i]);
            }
            self.stop_success[i] = Some(if declared { success } else { success && fired_final[k] && !self.fired_early[i] });
            self.fired_early[i] = false;
        }
        for i in 0..self.layers.len() {
            if out.info[i].is_some() {
                self.layers[i] = EnvLayers::default();
                self.last_markers[i] = std::mem::take(&mut self.markers[i]);
                self.at_target[i] = false;
            } else {
                self.layers[i].advance(last_odometry(out, i), false, s);
                self.at_target[i] = out.at_target[i];
            }
        }
    }

    fn stopped_on_success(&self, env: usize) -> Option<bool> {
        self.stop_success.get(env).copied().flatten()
    }

    fn stops(&self) -> Option<&[bool]> {
        Some(&self.fired)
    }

    fn markers(&self, env: usize) -> Vec<Marker> {
        self.last_markers.get(env).cloned().unwrap_or_default()
    }

    fn figures(&self) -> Vec<(&'static str, f64)> {
        vec![("p3_precision", self.p3_counts.precision()), ("p3_recall", self.p3_counts.recall())]
    }
}
