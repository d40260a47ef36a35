//! Policies that drive a [`VecEnv`](crate::sim::VecEnv).

pub mod flat;
pub mod hrl;
pub mod random;

use crate::sim::Action;
use crate::sim::sensor::Observations;

/// Maps a batch of observations to one action per env.
pub trait Policy {
    fn name(&self) -> &str;
    /// Writes `obs.n` actions into `actions`.
    fn act(&mut self, obs: &Observations, actions: &mut [Action]);
}
