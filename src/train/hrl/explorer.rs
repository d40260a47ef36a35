//! The hierarchy's exploration while training: uniform during a layer's warm-up, then
//! Gaussian noise or a share of uniform actions; tests only once a layer learns.

use rand::Rng;
use rand_pcg::Pcg64Mcg;

use crate::agent::hrl::{Explore, HrlSettings, Layer};
use crate::rl::noise::{EnvNoise, explore};

/// The layers' exploration over one vec step.
pub struct Explorer<'a> {
    pub rng: &'a mut Pcg64Mcg,
    pub settings: &'a HrlSettings,
    /// Per layer: still acting uniformly at random.
    pub warm_up: [bool; 3],
    /// Layers that do not learn (`hrl.frozen_lower`) act as trained.
    pub frozen: [bool; 3],
    /// Each layer's noise std per env.
    pub noise: &'a [EnvNoise; 3],
}

impl Explore for Explorer<'_> {
    fn test(&mut self, layer: Layer) -> bool {
        !self.frozen[layer] && !self.warm_up[layer] && self.rng.random::<f32>() < self.settings.test_probability
    }

    fn perturb(&mut self, layer: Layer, env: usize, action: &mut [f32]) {
        if self.frozen[layer] {
            return;
        }
        let uniform = self.settings.learners()[layer].random_action_probability;
        explore(self.rng, action, self.warm_up[layer], Some(uniform), self.noise[layer].std(env));
    }
}
