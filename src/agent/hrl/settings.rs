//! `[hrl]`: the hierarchy's settings (defaults in `configs/train.toml`, PAPER.md's), grouped
//! by what they set: the whole hierarchy's ranges and budgets, then one [`LayerSettings`]
//! per layer; L3's own settings are one [`TopSettings`], which a run training L3 alone
//! (`frozen_lower`) may change while everything else must be its lower layers'.
//!
//! Runs written before L3's settings were grouped spell them flat (`hrl.l3_trail`,
//! `hrl.l3.hidden`, …); [`accept_flat_l3_spelling`] moves those into place before parsing.

use serde::{Deserialize, Serialize};

use super::p3::P3Settings;
use crate::agent::default_lidar_range;
use crate::agent::features::{Feature, Frontier, ObsLayout, Sectors, Trail, Visits};
use crate::config::move_into;
use crate::rl::td3::Td3Config;

/// `[hrl]`.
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
    /// The paper's "additional interactions": while a layer collects hindsight transitions,
    /// its issued action is stored beside the hindsight one on every span
    /// ([`Hindsight::Beside`](crate::train::hac::Hindsight)); false (HAC's choice, and runs
    /// from before this field) stores it only where the span ended in a collision.
    #[serde(default)]
    pub issued_beside_hindsight: bool,
    /// Weight of L1's speed term ([`r_speed`](crate::train::hac::r_speed)): how much L1 is paid
    /// to travel at L2's target velocity, per step, beside `r_prog`; 0 (runs from before this
    /// field) for position alone, where L2's velocity does nothing.
    #[serde(default)]
    pub l1_speed_weight: f32,
    /// The paper's "maximal number of steps for the top layer", in training: an episode ends,
    /// truncated, one control step after its this-many-th goal ended (the next goal's first
    /// step: the simulator truncates after a step), the `[episode]` limit holding too. An
    /// evaluation keeps the `[episode]` limit alone, as every column of the table does. Leave
    /// out (runs from before this field) for that limit alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_goals: Option<u32>,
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
    /// Beyond the paper: L1's velocity commands pass [`Shield`](crate::agent::shield::Shield),
    /// which keeps the robot this far (m) from every wall return of the scan; leave out (the
    /// paper's design, and runs from before this field) for none.
    #[serde(default)]
    pub shield_margin: Option<f32>,
    pub l1: LayerSettings,
    pub l2: LayerSettings,
    pub l3: TopSettings,
    pub p3: P3Settings,
    /// Train L3 alone (the paper's §4.1, Fig. 4): L1, L2 and both encoders come from this
    /// hierarchy's run folder and stay frozen (no exploration, no tests, no learning); every
    /// `[hrl]` field but L3's own (`l3`, `p3`) must be that run's. Leave out (the default) to
    /// train all three layers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frozen_lower: Option<std::path::PathBuf>,
}

/// `[hrl.l3]`: everything that is L3's own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopSettings {
    pub learner: LayerSettings,
    #[serde(default)]
    pub observation: L3Observation,
    /// Fig. 4's recurrent setup: a GRU of this many units between L3's observation and its
    /// actor and critic, its state carried in the observation (`Feature::Recurrent`) and
    /// zeroed at each episode's start; 0 (the paper's choice, and the default) for none.
    #[serde(default)]
    pub recurrent: usize,
    /// Fig. 4's concurrent setup: L3 sees the far grid itself, and its learner keeps training
    /// a copy of the far encoder from its critic's loss (the actor sees the encoding as a
    /// given); false (the paper's choice, and the default) for the frozen encoder's latent.
    #[serde(default)]
    pub train_encoder: bool,
}

/// `[hrl.l3.observation]`: what L3 sees beyond the far latent, each 0 (false) for nothing, the
/// paper's design and the default, so that runs from before a field load unchanged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct L3Observation {
    /// The nearest return of the scan in each of this many sectors, cut to `lidar_range` m,
    /// between the far latent and the target's sectors.
    pub lidar_sectors: usize,
    pub lidar_range: f32,
    /// The nearest return from the target pole in each of this many sectors, cut to
    /// `target_range` m (the far grid's 10 m extent by default).
    pub target_sectors: usize,
    pub target_range: f32,
    /// Where L3 issued its last this many goals (at most [`MAX_L3_TRAIL`](crate::agent::features::MAX_L3_TRAIL)), in the current
    /// base frame over `goal_range`.
    pub trail: usize,
    /// A map of where L3 issued goals this episode, `visits` × `visits` cells (odd, at most
    /// [`MAX_L3_VISITS`](crate::agent::features::MAX_L3_VISITS)) of `visit_cell` m centred on the robot in its current base frame.
    pub visits: usize,
    pub visit_cell: f32,
    /// Where the first `goal_range` of the shortest path to the nearest frontier of a map
    /// built from L3's own scans leads (or to the target, once a beam returned from it),
    /// [`Frontier::SIZE`] floats.
    pub frontier: bool,
}

impl Default for L3Observation {
    fn default() -> Self {
        // A goal's reach (`goal_range`'s default) per visit cell: one cell per goal a straight
        // path issues.
        Self {
            lidar_sectors: 0,
            lidar_range: default_lidar_range(),
            target_sectors: 0,
            target_range: 10.0,
            trail: 0,
            visits: 0,
            visit_cell: 1.0,
            frontier: false,
        }
    }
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
    /// The layer's TD3 config: the run's `[td3]` with this layer's widths, and its batch size
    /// and discount where it sets them.
    pub fn td3(&self, common: &Td3Config) -> Td3Config {
        Td3Config {
            hidden: self.hidden.clone(),
            batch_size: self.batch_size.unwrap_or(common.batch_size),
            gamma: self.gamma.unwrap_or(common.gamma),
            ..common.clone()
        }
    }

    fn validate(&self, name: &str) -> anyhow::Result<()> {
        let ensure = |ok: bool, what: &str| if ok { Ok(()) } else { Err(anyhow::anyhow!("field `hrl.{name}.{what}")) };
        ensure(!self.hidden.is_empty() && self.hidden.iter().all(|&h| h > 0), "hidden` must list at least one positive width")?;
        ensure(self.updates_per_transition >= 0.0, "updates_per_transition` must be >= 0")?;
        ensure(self.updates_per_vec_step >= 0.0, "updates_per_vec_step` must be >= 0")?;
        ensure(self.batch_size.is_none_or(|b| b > 0), "batch_size` must be >= 1")?;
        ensure(self.buffer_size > 0, "buffer_size` must be >= 1")?;
        ensure(self.exploration_noise >= 0.0, "exploration_noise` must be >= 0")?;
        crate::rl::noise::EnvNoise::validate_range(self.exploration_noise_range, &format!("hrl.{name}.exploration_noise_range"))?;
        ensure((0.0..=1.0).contains(&self.random_action_probability), "random_action_probability` must be in [0, 1]")?;
        ensure(self.gamma.is_none_or(|g| (0.0..=1.0).contains(&g)), "gamma` must be in [0, 1]")
    }
}

impl HrlSettings {
    /// Each layer's learner settings, bottom up.
    pub fn learners(&self) -> [&LayerSettings; 3] {
        [&self.l1, &self.l2, &self.l3.learner]
    }

    /// `self` with L3's own settings (`l3`, `p3`, `frozen_lower`) and L1's and L2's training
    /// settings (all but `hidden`) taken from `other`: what must equal `other` for `other` to
    /// train L3 alone over `self`'s lower layers.
    pub fn with_top_of(&self, other: &HrlSettings) -> HrlSettings {
        HrlSettings {
            l1: LayerSettings { hidden: self.l1.hidden.clone(), ..other.l1.clone() },
            l2: LayerSettings { hidden: self.l2.hidden.clone(), ..other.l2.clone() },
            l3: other.l3.clone(),
            p3: other.p3.clone(),
            frozen_lower: other.frozen_lower.clone(),
            ..self.clone()
        }
    }

    pub fn validate(&self) -> anyhow::Result<()> {
        let ensure = |ok: bool, msg: &str| if ok { Ok(()) } else { Err(anyhow::anyhow!("{msg}")) };
        ensure(self.goal_range > 0.0, "field `hrl.goal_range` must be > 0")?;
        ensure(self.subgoal_range > 0.0, "field `hrl.subgoal_range` must be > 0")?;
        ensure(self.goal_threshold > 0.0, "field `hrl.goal_threshold` must be > 0")?;
        ensure(self.subgoal_threshold > 0.0, "field `hrl.subgoal_threshold` must be > 0")?;
        ensure(self.subgoals_per_goal > 0, "field `hrl.subgoals_per_goal` must be >= 1")?;
        ensure(self.steps_per_subgoal > 0, "field `hrl.steps_per_subgoal` must be >= 1")?;
        ensure((0.0..=1.0).contains(&self.test_probability), "field `hrl.test_probability` must be in [0, 1]")?;
        ensure(self.l1_speed_weight >= 0.0, "field `hrl.l1_speed_weight` must be >= 0")?;
        ensure(self.max_goals.is_none_or(|m| m > 0), "field `hrl.max_goals` must be >= 1")?;
        // The observation features' own fields (a latent's size does not matter here).
        self.layouts(0, 0, 0).iter().try_for_each(ObsLayout::validate)?;
        ensure(self.l3.recurrent == 0 || !self.l3.train_encoder, "fields `hrl.l3.recurrent` and `hrl.l3.train_encoder` cannot be used together")?;
        ensure(self.shield_margin.is_none_or(|m| m >= 0.0), "field `hrl.shield_margin` must be >= 0")?;
        for (name, l) in ["l1", "l2", "l3.learner"].into_iter().zip(self.learners()) {
            l.validate(name)?;
        }
        self.p3.validate()
    }

    /// The layers' observations `[L1, L2, L3]`, over far and near latents of `far_z` and
    /// `near_z` floats:
    ///
    /// - L1: `prog1`;
    /// - L2: near latent, `l2_lidar_sectors` (then, with `l2_target_sectors`, the target's as
    ///   many), `prog2`;
    /// - L3: far latent (the far grid itself `[2, far_side, far_side]` with
    ///   `l3.train_encoder`), then `l3.observation`'s lidar sectors, target sectors, trail,
    ///   visits and frontier cue, then the GRU state with `l3.recurrent`.
    ///
    /// A knob left at 0 (false) adds nothing. This is the one place where the config's fields
    /// become lists.
    pub fn layouts(&self, far_z: usize, near_z: usize, far_side: usize) -> [ObsLayout; 3] {
        let mut l2 = vec![Feature::NearLatent { z: near_z }];
        if self.l2_lidar_sectors > 0 {
            l2.push(Feature::LidarSectors(Sectors::new(self.l2_lidar_sectors, self.l2_lidar_range, "hrl.l2_lidar_sectors", "hrl.l2_lidar_range")));
        }
        if self.l2_target_sectors {
            l2.push(Feature::TargetSectors(Sectors {
                count_field: Some("hrl.l2_lidar_sectors"),
                joins_previous: true,
                ..Sectors::new(self.l2_lidar_sectors, self.l2_lidar_range, "hrl.l2_target_sectors", "hrl.l2_lidar_range")
            }));
        }
        l2.push(Feature::Prog2);
        let (top, o) = (&self.l3, &self.l3.observation);
        let mut l3 = vec![if top.train_encoder { Feature::FarGrid { side: far_side } } else { Feature::FarLatent { z: far_z } }];
        if o.lidar_sectors > 0 {
            l3.push(Feature::LidarSectors(Sectors::new(o.lidar_sectors, o.lidar_range, "hrl.l3.observation.lidar_sectors", "hrl.l3.observation.lidar_range")));
        }
        if o.target_sectors > 0 {
            let fields = ("hrl.l3.observation.target_sectors", "hrl.l3.observation.target_range");
            l3.push(Feature::TargetSectors(Sectors::new(o.target_sectors, o.target_range, fields.0, fields.1)));
        }
        if o.trail > 0 {
            l3.push(Feature::Trail(Trail { len: o.trail, scale: self.goal_range }));
        }
        if o.visits > 0 {
            l3.push(Feature::Visits(Visits { side: o.visits, cell: o.visit_cell }));
        }
        if o.frontier {
            l3.push(Feature::Frontier(Frontier { scale: self.goal_range }));
        }
        if top.recurrent > 0 {
            l3.push(Feature::Recurrent { hidden: top.recurrent });
        }
        [ObsLayout { features: vec![Feature::Prog1] }, ObsLayout { features: l2 }, ObsLayout { features: l3 }]
    }
}

/// L3's settings as runs from before their grouping spell them, moved into `[hrl.l3]`:
/// `hrl.l3_recurrent` and `hrl.l3_train_encoder` to `hrl.l3.recurrent` and
/// `hrl.l3.train_encoder`, the other `hrl.l3_*` fields to `hrl.l3.observation.*`, and the
/// learner's fields written directly under `[hrl.l3]` to `[hrl.l3.learner]`. `run` is a run
/// config's own sections, as read from its file (before the defaults).
pub fn accept_flat_l3_spelling(run: &mut toml::Table) {
    let Some(toml::Value::Table(hrl)) = run.get_mut("hrl") else { return };
    let mut l3 = match hrl.remove("l3") {
        Some(toml::Value::Table(t)) => t,
        Some(other) => {
            // Not a table: left for the parser to refuse.
            hrl.insert("l3".into(), other);
            return;
        }
        None => toml::Table::new(),
    };
    let grouped = ["learner", "observation", "recurrent", "train_encoder"];
    let learners_fields: Vec<String> = l3.keys().filter(|k| !grouped.contains(&k.as_str())).cloned().collect();
    let learner: toml::Table = learners_fields.iter().filter_map(|k| l3.remove_entry(k)).collect();
    if !learner.is_empty() {
        move_into(&mut l3, "learner", learner);
    }
    let flat: Vec<String> = hrl.keys().filter(|k| k.starts_with("l3_")).cloned().collect();
    for key in flat {
        let value = hrl.remove(&key).expect("a listed key");
        match &key["l3_".len()..] {
            field @ ("recurrent" | "train_encoder") => {
                l3.entry(field).or_insert(value);
            }
            field => move_into(&mut l3, "observation", toml::Table::from_iter([(field.to_string(), value)])),
        }
    }
    if !l3.is_empty() {
        hrl.insert("l3".into(), toml::Value::Table(l3));
    }
}
