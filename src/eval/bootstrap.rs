//! A 95 % interval for a figure measured over several training seeds, each on many trials:
//! the stratified bootstrap of rliable (Agarwal et al. 2021, "Deep RL at the edge of the
//! statistical precipice"). One resample draws the seeds with replacement, then within each
//! drawn seed its trials with replacement; its statistic is the mean over the drawn seeds of
//! each one's mean over its trials. So the interval widens both when seeds disagree and when
//! a seed's trials are few. With one seed it is the trial bootstrap alone.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

/// Resamples the report draws: enough that the interval's ends move by well under 0.005
/// between bootstrap seeds.
pub const RESAMPLES: usize = 2000;

/// The bootstrap RNG's seed: fixed, so that the same trials give the same table.
pub const BOOTSTRAP_SEED: u64 = 36;

/// A figure's point estimate with the ends of its 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// The mean over seeds of each seed's mean over its trials (not the bootstrap's mean).
    pub mean: f64,
    /// The 2.5 % quantile of the resampled statistic.
    pub low: f64,
    /// The 97.5 % quantile.
    pub high: f64,
}

/// The mean over seeds of the per-seed mean of `seeds[s]` (one value per trial: 1 or 0 for
/// success, SPL's term for SPL), with a 95 % percentile interval from `resamples` stratified
/// resamples drawn from an RNG seeded `rng_seed`. The same shapes and `rng_seed` draw the same
/// indices, so two figures of the same trials (success, SPL) are resampled alike.
///
/// # Panics
/// When there is no seed, a seed without trials, or `resamples` is 0: an empty cell has no
/// mean.
pub fn stratified_bootstrap(seeds: &[&[f64]], resamples: usize, rng_seed: u64) -> Interval {
    assert!(!seeds.is_empty() && seeds.iter().all(|t| !t.is_empty()), "the bootstrap needs at least one seed, each with trials");
    assert!(resamples > 0, "the bootstrap needs at least one resample");
    let mean_of = |t: &[f64]| t.iter().sum::<f64>() / t.len() as f64;
    let mean = seeds.iter().map(|t| mean_of(t)).sum::<f64>() / seeds.len() as f64;
    let mut rng = Pcg64Mcg::seed_from_u64(rng_seed);
    let mut stats: Vec<f64> = (0..resamples)
        .map(|_| {
            let drawn: f64 = (0..seeds.len())
                .map(|_| {
                    let trials = seeds[rng.random_range(0..seeds.len())];
                    (0..trials.len()).map(|_| trials[rng.random_range(0..trials.len())]).sum::<f64>() / trials.len() as f64
                })
                .sum();
            drawn / seeds.len() as f64
        })
        .collect();
    stats.sort_by(f64::total_cmp);
    Interval { mean, low: quantile(&stats, 0.025), high: quantile(&stats, 0.975) }
}

/// The `q` quantile of the sorted `xs`, interpolated linearly between the two nearest ranks.
pub fn quantile(xs: &[f64], q: f64) -> f64 {
    let at = q * (xs.len() - 1) as f64;
    let (lo, hi) = (at.floor() as usize, at.ceil() as usize);
    xs[lo] + (xs[hi] - xs[lo]) * (at - lo as f64)
}
