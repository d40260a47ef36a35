//! Policies that drive a [`VecEnv`](crate::sim::VecEnv).

pub mod flat;
pub mod hrl;
pub mod random;
pub mod shield;

use crate::sim::sensor::Observations;
use crate::sim::{Action, StepOutput};

/// Maps a batch of observations to one action per env. Policies with state of their own
/// (the hierarchy's goals) follow the episodes through the hooks; the others ignore them.
pub trait Policy {
    fn name(&self) -> &str;
    /// New episodes in all `n` envs (after [`VecEnv::reset`](crate::sim::VecEnv::reset)).
    fn begin(&mut self, _n: usize) {}
    /// Writes `obs.n` actions into `actions`.
    fn act(&mut self, obs: &Observations, actions: &mut [Action]);
    /// What the step after the last `act` returned.
    fn observe(&mut self, _out: &StepOutput) {}
    /// For the episode of `env` that just ended: whether the policy's own stop signal would
    /// have ended it in success (the hierarchy's `p3`); `None` without one.
    fn stopped_on_success(&self, _env: usize) -> Option<bool> {
        None
    }
    /// The goals and subgoals the policy issued in `env`'s episode that just ended.
    fn markers(&self, _env: usize) -> Vec<hrl::Marker> {
        Vec::new()
    }
    /// Figures of its own over everything it has seen (named JSON fields of `eval`).
    fn figures(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
}

/// Beyond the paper, the lidar as L2 (beside the near grid) and the flat agent (beside the
/// far grid) may see it: the nearest return in each of `sectors` equal sectors of one scan
/// (`ranges [B]`, in beam order), cut to `range` and divided by it, `[sectors]` in `[0, 1]`.
pub fn lidar_sectors(ranges: &[f32], sectors: usize, range: f32) -> Vec<f32> {
    let mut nearest = vec![range; sectors];
    if sectors == 0 {
        return nearest;
    }
    for (b, &r) in ranges.iter().enumerate() {
        let k = b * sectors / ranges.len();
        nearest[k] = nearest[k].min(r);
    }
    nearest.iter().map(|r| r / range).collect()
}
