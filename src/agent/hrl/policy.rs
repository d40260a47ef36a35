//! [`HrlPolicy`]: the trained hierarchy as a deterministic [`Policy`], stepped through the
//! same [`Hierarchy`] as training, with `p3` watching every observation.

use super::Layer;
use super::agent::HrlAgent;
use super::hierarchy::{Deterministic, Hierarchy};
use super::p3::DetectorCounts;
use crate::agent::{Marker, Policy};
use crate::sim::motion::in_start_frame;
use crate::sim::sensor::{Observations, scatter};
use crate::sim::{Action, Arrival, StepOutput};

/// The trained hierarchy as a deterministic [`Policy`]. It also runs `p3` on every
/// observation: its firings are the policy's [`Policy::stops`], it counts its precision and
/// recall against the ground truth (the robot within the reach distance), and tells whether
/// it would have ended each episode in success (`p3` silent until the target is reached,
/// firing then) where the simulator ends episodes at the target.
pub struct HrlPolicy {
    pub agent: HrlAgent,
    hierarchy: Hierarchy,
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
    /// Envs the caller holds still ([`Policy::hold`]): `p3` no longer watches them.
    held: Vec<bool>,
    pub p3_counts: DetectorCounts,
}

impl HrlPolicy {
    pub fn new(agent: HrlAgent) -> Self {
        Self {
            agent,
            hierarchy: Hierarchy::new(0),
            markers: Vec::new(),
            last_markers: Vec::new(),
            fired: Vec::new(),
            at_target: Vec::new(),
            fired_early: Vec::new(),
            stop_success: Vec::new(),
            held: Vec::new(),
            p3_counts: DetectorCounts::default(),
        }
    }

    fn ensure_envs(&mut self, n: usize) {
        if self.hierarchy.len() != n {
            self.hierarchy = Hierarchy::new(n);
            self.markers = vec![Vec::new(); n];
            self.last_markers = vec![Vec::new(); n];
            self.fired = vec![false; n];
            self.at_target = vec![false; n];
            self.fired_early = vec![false; n];
            self.stop_success = vec![None; n];
            self.held = vec![false; n];
        }
    }

    /// `p3`'s decisions on every row of `obs` whose env is not `held` (false there).
    fn p3_fires(&self, obs: &Observations, held: &[bool]) -> Vec<bool> {
        let p3 = &self.agent.p3;
        let rows: Vec<usize> = (0..obs.n).filter(|&i| !held.get(i).copied().unwrap_or(false)).collect();
        // Every row goes through p3's net, as one batch of all of them, whatever is held: a
        // row's probability must not depend on the rows beside it.
        let all = scatter(&p3.encode_inputs(&self.agent.far, &self.agent.near, obs, &rows), p3.dim(), &rows, obs.n);
        let mut fired = p3.fires(&all);
        for (f, _) in fired.iter_mut().zip(held).filter(|(_, h)| **h) {
            *f = false;
        }
        fired
    }
}

impl Policy for HrlPolicy {
    fn name(&self) -> &str {
        "hrl"
    }

    fn begin(&mut self, n: usize) {
        self.hierarchy = Hierarchy::new(0);
        self.ensure_envs(n);
    }

    fn act(&mut self, obs: &Observations, actions: &mut [Action]) {
        self.ensure_envs(obs.n);
        self.fired = self.p3_fires(obs, &self.held);
        for i in (0..obs.n).filter(|&i| !self.held[i]) {
            self.p3_counts.add(self.fired[i], self.at_target[i]);
            self.fired_early[i] |= self.fired[i];
        }
        let issued = self.hierarchy.act(&self.agent, obs, &mut Deterministic, actions);
        for &i in &issued[Layer::L3].rows {
            let e = &self.hierarchy.layers[i];
            self.markers[i].push(Marker { goal: true, position: in_start_frame(e.goal, e.episode_motion) });
        }
        for &i in &issued[Layer::L2].rows {
            let e = &self.hierarchy.layers[i];
            self.markers[i].push(Marker { goal: false, position: in_start_frame(e.subgoal.position, e.episode_motion) });
        }
    }

    fn observe(&mut self, out: &StepOutput) {
        let declared = out.arrival == Arrival::Declared;
        let fin = out.final_obs;
        // The final observations no `act` will see; where p3 stopped the episode, it is the
        // one it fired on, already counted.
        let fired_final = self.p3_fires(&fin.obs, &[]);
        for (k, &i) in fin.env.iter().enumerate() {
            let success = out.info[i].expect("a final observation belongs to an ended episode").success;
            let stopped = declared && self.fired[i];
            if !stopped {
                self.p3_counts.add(fired_final[k], out.at_target[i]);
            }
            self.stop_success[i] = Some(if declared { success } else { success && fired_final[k] && !self.fired_early[i] });
            self.fired_early[i] = false;
        }
        self.hierarchy.end_of_step(&self.agent, out, &[]);
        for i in 0..self.hierarchy.len() {
            if out.info[i].is_some() {
                self.hierarchy.begin_episode(i);
                self.last_markers[i] = std::mem::take(&mut self.markers[i]);
                self.at_target[i] = false;
            } else {
                self.at_target[i] = out.at_target[i];
            }
        }
    }

    fn hold(&mut self, held: &[bool]) {
        self.held.clear();
        self.held.extend_from_slice(held);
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

    fn markers_so_far(&self, env: usize) -> Vec<Marker> {
        self.markers.get(env).cloned().unwrap_or_default()
    }

    fn figures(&self) -> Vec<(&'static str, f64)> {
        vec![("p3_precision", self.p3_counts.precision()), ("p3_recall", self.p3_counts.recall())]
    }
}
