//! The three-layer agent (paper §3), cut along its seams:
//!
//! - [`settings`]: `[hrl]`, the layers' settings, and how a layer's normalised action becomes
//!   a goal or subgoal;
//! - [`state`]: one env's layer state ([`EnvLayers`]): its goal and subgoal, the motion since
//!   each was issued, the budgets used, and `f_1`, `f_2`, `d_1`, `d_2`;
//! - [`agent`]: the networks ([`HrlAgent`]: three TD3 learners, two frozen encoders, `p3`) and
//!   the layers' observations;
//! - [`hierarchy`]: one batch of episodes stepped through the layers ([`Hierarchy`]: observe,
//!   act, end of step), the one path the trainer, `eval`, `render`, Python and any driver
//!   share (Levy et al.'s shared train and test path);
//! - [`p3`]: the target detector;
//! - [`policy`]: the trained hierarchy as a deterministic [`Policy`](super::Policy).
//!
//! Frames: a (sub)goal is issued as a position in the robot's base frame *at issue time*. The
//! robot then moves; [`Motion`](crate::sim::motion::Motion) accumulates its odometry since the
//! issue, and `f_i` re-expresses the (sub)goal in the *current* base frame: that is the progress
//! `prog_i` the layer below sees, and `d_i` says whether it has been reached.
//!
//! Layers and their observations (normalised; each input one
//! [`Feature`](super::features::Feature), the list [`HrlSettings::layouts`] builds), actions in
//! `[-1, 1]`:
//!
//! - L3 acts at the episode's start, on `d2` and when L2's budget of subgoals is used. It sees
//!   the far latent (the paper's input) and, beyond the paper, lidar sectors, the target's
//!   sectors, a trail of its last goals, a map of its visits, a frontier cue and a GRU state
//!   (`[hrl.l3.observation]`), and issues the goal `(x, y) · goal_range`.
//! - L2 acts on a new goal, on `d1` and when L1's budget of steps is used. It sees the near
//!   latent, beyond the paper lidar sectors (any return, then the target's), and
//!   `prog2 / goal_range`, and issues the subgoal `(x, y) · subgoal_range` with a preferred `v`.
//! - L1 acts every step (5 Hz). It sees `prog1`: `(x, y) / subgoal_range`, `v / v_max` `[3]`,
//!   and commands `(v, ω)`, which may pass the safety filter
//!   [`Shield`](super::shield::Shield) beyond the paper.
//!
//! `d3 = p3(far latent)`, a classifier trained on the env's ground truth, says "target
//! reached"; the simulator's own termination ends training episodes, and evaluation reports
//! how well `p3` would have stopped them. Why each input beyond the paper is there, with the
//! measurements, is in `docs/experiments.md`.

pub mod agent;
pub mod hierarchy;
pub mod p3;
pub mod policy;
pub mod settings;
pub mod state;

use std::ops::{Index, IndexMut};

pub use agent::HrlAgent;
pub use hierarchy::{Deterministic, Explore, Hierarchy, Issued};
pub use p3::{DetectorCounts, P3, P3Settings};
pub use policy::HrlPolicy;
pub use settings::{HrlSettings, LayerSettings, TopSettings};
pub use state::{Advance, EnvLayers, Subgoal, f1, f2, reached};

/// The three layers, bottom up; an array of one value per layer (`[T; 3]`) is indexed by them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layer {
    L1,
    L2,
    L3,
}

impl Layer {
    /// Bottom up, in the order of arrays indexed by layer.
    pub const ALL: [Layer; 3] = [Layer::L1, Layer::L2, Layer::L3];

    /// Its place in an array indexed by layer.
    pub const fn index(self) -> usize {
        self as usize
    }
}

impl<T> Index<Layer> for [T; 3] {
    type Output = T;
    fn index(&self, layer: Layer) -> &T {
        &self[layer.index()]
    }
}

impl<T> IndexMut<Layer> for [T; 3] {
    fn index_mut(&mut self, layer: Layer) -> &mut T {
        &mut self[layer.index()]
    }
}

/// L1's action: `(v, ω)` normalised.
pub use super::flat::ACT_DIM as L1_ACT;
/// L1's observation `prog1`, floats.
pub const L1_OBS: usize = super::features::Feature::Prog1.size();
/// L2's action: subgoal `(x, y)` and preferred velocity.
pub const L2_ACT: usize = 3;
/// L3's action: goal `(x, y)`.
pub const L3_ACT: usize = 2;
/// Each layer's action width, bottom up.
pub const ACT: [usize; 3] = [L1_ACT, L2_ACT, L3_ACT];
/// L2's observation after its sensing: `prog2 / goal_range`.
pub const L2_EXTRA: usize = super::features::Feature::Prog2.size();
