//! Policies that drive a [`VecEnv`](crate::sim::VecEnv).

pub mod features;
pub mod flat;
pub mod frontier;
pub mod hrl;
pub mod random;
pub mod shield;

use crate::sim::sensor::{HitClass, Observations};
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
    /// The envs the caller holds still from now on (`held[i]`: env `i` takes no more steps and
    /// its episodes count no more, as [`VecEnv::step_with`](crate::sim::VecEnv::step_with)
    /// holds it): the policy may skip its work for them, and leave them out of its figures.
    fn hold(&mut self, _held: &[bool]) {}
    /// For the episode of `env` that just ended: whether the policy's own stop signal would
    /// have ended it in success (the hierarchy's `p3`), or did where the robot declares its
    /// arrival ([`crate::sim::Arrival::Declared`]); `None` without one.
    fn stopped_on_success(&self, _env: usize) -> Option<bool> {
        None
    }
    /// Where its own stop signal says that the robot has arrived, one per env, on the
    /// observations of the last `act` (the hierarchy's `p3`); `None` without one.
    fn stops(&self) -> Option<&[bool]> {
        None
    }
    /// The goals and subgoals the policy issued in `env`'s episode that just ended.
    fn markers(&self, _env: usize) -> Vec<Marker> {
        Vec::new()
    }
    /// The goals and subgoals issued so far in `env`'s current episode (a robot's live view).
    fn markers_so_far(&self, _env: usize) -> Vec<Marker> {
        Vec::new()
    }
    /// Figures of its own over everything it has seen (named JSON fields of `eval`).
    fn figures(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
}

/// A goal or subgoal as drawn in pictures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker {
    pub goal: bool,
    /// In the frame of the episode's start pose, m.
    pub position: glam::Vec2,
}

/// Range the lidar sectors are cut to unless a config says otherwise, m: the paper's 2 m line
/// of sight for L2.
pub fn default_lidar_range() -> f32 {
    2.0
}

/// Beyond the paper, the lidar as L2 (beside the near grid) and the flat agent (beside the
/// far grid) may see it: the nearest return in each of `sectors` equal sectors of one scan
/// (`ranges [B]`, in beam order), cut to `range` and divided by it, `[sectors]` in `[0, 1]`.
pub fn lidar_sectors(ranges: &[f32], sectors: usize, range: f32) -> Vec<f32> {
    nearest_per_sector(ranges.iter().copied().enumerate(), ranges.len(), sectors, range)
}

/// As [`lidar_sectors`], but of the returns from the target pole alone (`hits [B]`, the
/// scan's [`HitClass`] per beam); 1 where a sector has none within `range`.
pub fn target_sectors(ranges: &[f32], hits: &[u32], sectors: usize, range: f32) -> Vec<f32> {
    let target = ranges.iter().copied().enumerate().filter(|&(b, _)| hits[b] == HitClass::Target as u32);
    nearest_per_sector(target, ranges.len(), sectors, range)
}

/// The nearest of `returns` (beam index, range) in each of `sectors` equal sectors of a
/// `beams`-beam scan, cut to `range` and divided by it.
fn nearest_per_sector(returns: impl Iterator<Item = (usize, f32)>, beams: usize, sectors: usize, range: f32) -> Vec<f32> {
    let mut nearest = vec![range; sectors];
    if sectors == 0 {
        return nearest;
    }
    for (b, r) in returns {
        let k = b * sectors / beams;
        nearest[k] = nearest[k].min(r);
    }
    nearest.iter().map(|r| r / range).collect()
}
