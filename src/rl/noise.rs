//! Exploration noise: [`EnvNoise`], the noise std of each of N envs (one std for all, as
//! Fujimoto et al., or FastTD3's many-env scheme: each env draws its own std uniformly in
//! `[low, high]` when its episode starts, so that one vectorised step explores at many scales
//! at once), and [`explore`], what every trainer does to an action with it.

use rand::Rng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;

#[derive(Debug, Clone, PartialEq)]
pub struct EnvNoise {
    range: Option<[f32; 2]>,
    /// `[N]`, fractions of each action dimension's half-range.
    std: Vec<f32>,
}

impl EnvNoise {
    /// `n` envs at `fixed`, or drawing from `range` once [`Self::draw`] is called for them.
    pub fn new(n: usize, fixed: f32, range: Option<[f32; 2]>) -> Self {
        Self { range, std: vec![fixed; n] }
    }

    /// Checks a configured range; `field` is its name in the config, for the error.
    pub fn validate_range(range: Option<[f32; 2]>, field: &str) -> anyhow::Result<()> {
        match range {
            Some([low, high]) if !(low >= 0.0 && low <= high && high.is_finite()) => {
                anyhow::bail!("field `{field}` must be [low, high] with 0 <= low <= high, got [{low}, {high}]")
            }
            _ => Ok(()),
        }
    }

    /// A new episode in env `env`: a fresh std from the range (nothing drawn without one, so
    /// runs with one std keep their random streams).
    pub fn draw(&mut self, env: usize, rng: &mut Pcg64Mcg) {
        if let Some([low, high]) = self.range {
            self.std[env] = if low < high { rng.random_range(low..high) } else { low };
        }
    }

    /// New episodes in every env.
    pub fn draw_all(&mut self, rng: &mut Pcg64Mcg) {
        (0..self.std.len()).for_each(|i| self.draw(i, rng));
    }

    pub fn std(&self, env: usize) -> f32 {
        self.std[env]
    }
}

/// Exploration of one action row in `[-1, 1]`: uniform during a warm-up or, where
/// `uniform_probability` is given, with that chance (drawn first, outside a warm-up); else the
/// action plus Gaussian noise of std `std`, clamped to `[-1, 1]`. One draw per dimension
/// follows, in order.
pub fn explore(rng: &mut Pcg64Mcg, action: &mut [f32], warm_up: bool, uniform_probability: Option<f32>, std: f32) {
    if warm_up || uniform_probability.is_some_and(|p| rng.random::<f32>() < p) {
        action.iter_mut().for_each(|x| *x = rng.random_range(-1.0..1.0));
    } else {
        let noise = Normal::new(0.0, std).expect("validated noise std");
        action.iter_mut().for_each(|x| *x = (*x + noise.sample(rng)).clamp(-1.0, 1.0));
    }
}
