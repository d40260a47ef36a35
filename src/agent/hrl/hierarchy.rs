//! [`Hierarchy`]: a batch of episodes stepped through the three layers, the one path that
//! training, evaluation, pictures, Python and any robot driver share (Levy et al. run training
//! and testing through one recursion; batched, it is a state machine over N envs):
//!
//! 1. [`Hierarchy::act`]: L3 issues goals where they are needed (the episode's start, `d2`,
//!    L2's budget used), L2 subgoals where they are needed (a new goal, `d1`, L1's budget
//!    used), one forward pass per layer over only those rows, then L1 acts for every env;
//!    [`Explore`] perturbs and tests the actions while training ([`Deterministic`] otherwise).
//! 2. The caller steps the simulator.
//! 3. [`Hierarchy::end_of_step`] follows each env's odometry and says which subgoals and goals
//!    ended ([`Advance`]); a trainer asks [`Hierarchy::observe_span_ends`] for the layers'
//!    observations where their spans ended, which the next `act` then reuses.
//! 4. [`Hierarchy::begin_episode`] for the envs whose episode ended.

use super::agent::HrlAgent;
use super::state::{Advance, EnvLayers, f2};
use super::{ACT, L1_ACT, Layer};
use crate::agent::features::EnvMemory;
use crate::agent::flat::to_actions;
use crate::sim::sensor::Observations;
use crate::sim::{Action, StepOutput};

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

/// What one layer issued in one low-level step: the envs it acted for, in env order, their
/// observations `[R, observations[layer].dim()]` and normalised actions `[R, ACT[layer]]`.
#[derive(Debug, Clone, Default)]
pub struct LayerActs {
    pub rows: Vec<usize>,
    pub obs: Vec<f32>,
    pub action: Vec<f32>,
}

/// What [`Hierarchy::act`] issued in one low-level step, indexed by [`Layer`]: L3's new goals,
/// L2's new subgoals, and L1's command for every env (after the safety filter, where there is
/// one).
pub type Issued = [LayerActs; 3];

/// The layers' observations where their spans ended, of the observation the step led to:
/// L2's sensing of the envs whose subgoal ended, L3's observation of those whose goal ended.
#[derive(Debug, Clone, Default)]
pub struct SpanEnds {
    pub sub_rows: Vec<usize>,
    /// `[S, l2_sensing_dim]`.
    pub l2_sensing: Vec<f32>,
    pub goal_rows: Vec<usize>,
    /// `[G, observations[L3].dim()]`.
    pub l3_obs: Vec<f32>,
}

/// A batch of episodes' layer state.
pub struct Hierarchy {
    /// Each env's goal, subgoal, budgets and which layers act next.
    pub layers: Vec<EnvLayers>,
    /// What L3's observation features keep over each env's episode.
    pub memory: Vec<EnvMemory>,
    /// L2's sensing and L3's observation of the current observation, per env, where
    /// [`Self::observe_span_ends`] computed them while the episode goes on: the next `act`
    /// takes them instead of computing the same floats again ([`GridEncoder::encode_tensor`]
    /// makes a latent independent of the rows encoded beside it, and a scan joins the frontier
    /// map once however often it is inserted), so each grid is encoded, and each frontier path
    /// planned, once.
    ///
    /// [`GridEncoder::encode_tensor`]: crate::vae::GridEncoder::encode_tensor
    known: [Vec<Option<Vec<f32>>>; 2],
}

impl Hierarchy {
    /// `n` envs at the start of new episodes.
    pub fn new(n: usize) -> Self {
        Self { layers: vec![EnvLayers::default(); n], memory: EnvMemory::many(n), known: [vec![None; n], vec![None; n]] }
    }

    pub fn len(&self) -> usize {
        self.layers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.layers.is_empty()
    }

    /// A new episode in env `i`: L3 and L2 act next; L3's memory starts afresh at its first goal.
    pub fn begin_episode(&mut self, i: usize) {
        self.layers[i] = EnvLayers::default();
        self.known.iter_mut().for_each(|k| k[i] = None);
    }

    /// New episodes in every env.
    pub fn begin_all(&mut self) {
        (0..self.len()).for_each(|i| self.begin_episode(i));
    }

    /// Issues goals and subgoals where they are needed and L1's command for every env into
    /// `actions` (`[N]`), acting on `obs`.
    pub fn act(&mut self, agent: &HrlAgent, obs: &Observations, explore: &mut dyn Explore, actions: &mut [Action]) -> Issued {
        let goals = self.issue_goals(agent, obs, explore);
        let subgoals = self.issue_subgoals(agent, obs, explore);
        self.known.iter_mut().for_each(|k| k.fill(None));
        let commands = self.command(agent, obs, explore, actions);
        [commands, subgoals, goals]
    }

    /// L3 acts for the envs that need a goal.
    fn issue_goals(&mut self, agent: &HrlAgent, obs: &Observations, explore: &mut dyn Explore) -> LayerActs {
        let s = &agent.settings;
        let rows: Vec<usize> = (0..self.len()).filter(|&i| self.layers[i].need_goal).collect();
        if rows.is_empty() {
            return LayerActs::default();
        }
        let width = agent.observations[Layer::L3].dim();
        let (layers, memory) = (&self.layers, &mut self.memory);
        let obs_rows = reuse(&rows, &self.known[1], width, |missing| agent.l3_obs(obs, layers, memory, missing));
        let a3 = ACT[Layer::L3.index()];
        let mut action = vec![0.0; rows.len() * a3];
        if let Some(states) = agent.td3[Layer::L3].act_with_state(&obs_rows, &mut action) {
            let h = states.len() / rows.len();
            for (k, &i) in rows.iter().enumerate() {
                self.memory[i].l3_state = states[k * h..(k + 1) * h].to_vec();
            }
        }
        for (k, &i) in rows.iter().enumerate() {
            let a = &mut action[k * a3..(k + 1) * a3];
            explore.perturb(Layer::L3, i, a);
            self.memory[i].remember_goal(self.layers[i].episode_motion);
            self.layers[i].issue_goal(s.goal(a), explore.test(Layer::L3));
        }
        LayerActs { rows, obs: obs_rows, action }
    }

    /// L2 acts for the envs that need a subgoal (those with a new goal among them).
    fn issue_subgoals(&mut self, agent: &HrlAgent, obs: &Observations, explore: &mut dyn Explore) -> LayerActs {
        let s = &agent.settings;
        let rows: Vec<usize> = (0..self.len()).filter(|&i| self.layers[i].need_sub).collect();
        if rows.is_empty() {
            return LayerActs::default();
        }
        let zs = agent.l2_sensing_dim();
        let sensing = reuse(&rows, &self.known[0], zs, |missing| agent.l2_sensing(obs, missing));
        let mut obs_rows = Vec::with_capacity(rows.len() * agent.observations[Layer::L2].dim());
        for (k, &i) in rows.iter().enumerate() {
            obs_rows.extend_from_slice(&sensing[k * zs..(k + 1) * zs]);
            obs_rows.extend_from_slice(&s.l2_extra(f2(self.layers[i].goal, self.layers[i].goal_motion)));
        }
        let a2 = ACT[Layer::L2.index()];
        let mut action = vec![0.0; rows.len() * a2];
        agent.td3[Layer::L2].act(&obs_rows, &mut action);
        for (k, &i) in rows.iter().enumerate() {
            let a = &mut action[k * a2..(k + 1) * a2];
            let e = &mut self.layers[i];
            if !e.goal_testing {
                explore.perturb(Layer::L2, i, a);
            }
            let subgoal = s.subgoal(a, &agent.robot);
            let testing = e.goal_testing || explore.test(Layer::L2);
            e.issue_subgoal(subgoal, testing);
        }
        LayerActs { rows, obs: obs_rows, action }
    }

    /// L1's command for every env, through the safety filter where there is one.
    fn command(&self, agent: &HrlAgent, obs: &Observations, explore: &mut dyn Explore, actions: &mut [Action]) -> LayerActs {
        let s = &agent.settings;
        let obs_rows: Vec<f32> = self.layers.iter().flat_map(|e| s.l1_obs(e.subgoal, e.sub_motion, &agent.robot)).collect();
        let mut action = vec![0.0; self.len() * L1_ACT];
        agent.td3[Layer::L1].act(&obs_rows, &mut action);
        for (i, (e, a)) in self.layers.iter().zip(action.chunks_exact_mut(L1_ACT)).enumerate() {
            if !e.sub_testing {
                explore.perturb(Layer::L1, i, a);
            }
        }
        to_actions(&action, &agent.bounds, actions);
        if let Some(shield) = &agent.shield {
            shield.filter_all(obs, &agent.bounds, actions, &mut action);
        }
        LayerActs { rows: (0..self.len()).collect(), obs: obs_rows, action }
    }

    /// Follows every env's odometry over the step that gave `out`, and says which subgoals and
    /// goals ended: at `d1`, `d2`, a budget used, the episode's end, or where `interrupted`
    /// (`[N]`, or empty for none: a collision where collisions do not end episodes).
    pub fn end_of_step(&mut self, agent: &HrlAgent, out: &StepOutput, interrupted: &[bool]) -> Vec<Advance> {
        (0..self.len())
            .map(|i| {
                let (obs, k) = out.next_row(i);
                let odometry = obs.odometry[3 * k..3 * k + 3].try_into().expect("3 floats");
                let ended = out.info[i].is_some() || interrupted.get(i).copied().unwrap_or(false);
                self.layers[i].advance(odometry, ended, &agent.settings)
            })
            .collect()
    }

    /// The layers' observations of `next` (the observation the step led to, final ones where an
    /// episode ended) where `adv` says their spans ended; rows whose episode goes on (`ended[i]`
    /// false) keep them for the next [`Self::act`].
    pub fn observe_span_ends(&mut self, agent: &HrlAgent, next: &Observations, adv: &[Advance], ended: &[bool]) -> SpanEnds {
        let sub_rows: Vec<usize> = (0..self.len()).filter(|&i| adv[i].sub_end).collect();
        let l2_sensing = agent.l2_sensing(next, &sub_rows);
        let goal_rows: Vec<usize> = (0..self.len()).filter(|&i| adv[i].goal_end).collect();
        let l3_obs = agent.l3_obs(next, &self.layers, &mut self.memory, &goal_rows);
        for (known, rows, data) in [(0, &sub_rows, &l2_sensing), (1, &goal_rows, &l3_obs)] {
            let width = data.len() / rows.len().max(1);
            for (k, &i) in rows.iter().enumerate().filter(|&(_, &i)| !ended[i]) {
                self.known[known][i] = Some(data[k * width..(k + 1) * width].to_vec());
            }
        }
        SpanEnds { sub_rows, l2_sensing, goal_rows, l3_obs }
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
