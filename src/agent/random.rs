//! The paper's random walker: every step a velocity command drawn uniformly from the
//! robot's limits.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::Policy;
use crate::sim::Action;
use crate::sim::robot::RobotParams;
use crate::sim::sensor::Observations;

pub struct RandomWalker {
    rng: Pcg64Mcg,
    v: (f32, f32),
    omega_max: f32,
}

impl RandomWalker {
    pub fn new(robot: &RobotParams, seed: u64) -> Self {
        Self { rng: Pcg64Mcg::seed_from_u64(seed), v: (robot.v_min, robot.v_max), omega_max: robot.omega_max }
    }
}

impl Policy for RandomWalker {
    fn name(&self) -> &str {
        "random"
    }

    fn act(&mut self, _obs: &Observations, actions: &mut [Action]) {
        for a in actions {
            a.v = self.rng.random_range(self.v.0..=self.v.1);
            a.omega = self.rng.random_range(-self.omega_max..=self.omega_max);
        }
    }
}
