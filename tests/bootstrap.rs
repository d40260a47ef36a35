//! The stratified bootstrap behind the report's intervals (src/eval/bootstrap.rs): cases a
//! reader can check by hand.

use hrlnav::eval::bootstrap::{BOOTSTRAP_SEED, Interval, RESAMPLES, quantile, stratified_bootstrap};

/// `n` trials of which the first `k` succeed.
fn trials(k: usize, n: usize) -> Vec<f64> {
    (0..n).map(|i| if i < k { 1.0 } else { 0.0 }).collect()
}

#[test]
fn all_successes_give_the_interval_one_to_one() {
    let t = trials(50, 50);
    assert_eq!(stratified_bootstrap(&[&t, &t, &t], 500, 1), Interval { mean: 1.0, low: 1.0, high: 1.0 });
}

#[test]
fn one_seed_is_close_to_the_binomial_interval() {
    // 700 of 1000: the normal approximation to the binomial gives 0.7 ± 1.96·√(0.21/1000),
    // 0.7 ± 0.0284.
    let t = trials(700, 1000);
    let i = stratified_bootstrap(&[&t], RESAMPLES, BOOTSTRAP_SEED);
    let half = 1.96 * (0.7f64 * 0.3 / 1000.0).sqrt();
    assert!((i.mean - 0.7).abs() < 1e-12, "{i:?}");
    assert!((i.low - (0.7 - half)).abs() < 0.004 && (i.high - (0.7 + half)).abs() < 0.004, "{i:?} against ±{half:.4}");
}

#[test]
fn more_trials_narrow_the_interval() {
    let (few, many) = (trials(70, 100), trials(700, 1000));
    let width = |t: &[f64]| {
        let i = stratified_bootstrap(&[t, t, t], RESAMPLES, BOOTSTRAP_SEED);
        i.high - i.low
    };
    assert!(width(&many) < 0.5 * width(&few), "{} against {}", width(&many), width(&few));
}

#[test]
fn seeds_that_disagree_widen_the_interval() {
    // Three seeds of 1000 trials at 0.5, 0.7 and 0.9: mean 0.7, but a resample of the seeds
    // can draw 0.5 three times; the trials alone would give about ±0.017.
    let (a, b, c) = (trials(500, 1000), trials(700, 1000), trials(900, 1000));
    let i = stratified_bootstrap(&[&a, &b, &c], RESAMPLES, BOOTSTRAP_SEED);
    assert!((i.mean - 0.7).abs() < 1e-12, "{i:?}");
    assert!(i.low < 0.6 && i.high > 0.8 && i.low >= 0.48 && i.high <= 0.92, "{i:?}");
    let same = stratified_bootstrap(&[&b, &b, &b], RESAMPLES, BOOTSTRAP_SEED);
    assert!(same.high - same.low < 0.05, "{same:?}");
}

#[test]
fn the_mean_is_over_seeds_not_pooled_trials() {
    // 10 successes of 10 and 0 of 1000: pooled 0.0099, over seeds 0.5.
    let (a, b) = (trials(10, 10), trials(0, 1000));
    assert_eq!(stratified_bootstrap(&[&a, &b], 100, 1).mean, 0.5);
}

#[test]
fn a_fixed_rng_seed_gives_the_same_interval_and_another_a_close_one() {
    let (a, b) = (trials(600, 1000), trials(650, 1000));
    let first = stratified_bootstrap(&[&a, &b], RESAMPLES, BOOTSTRAP_SEED);
    assert_eq!(first, stratified_bootstrap(&[&a, &b], RESAMPLES, BOOTSTRAP_SEED));
    let other = stratified_bootstrap(&[&a, &b], RESAMPLES, BOOTSTRAP_SEED + 1);
    assert_ne!(first, other);
    assert!((first.low - other.low).abs() < 0.01 && (first.high - other.high).abs() < 0.01, "{first:?} {other:?}");
}

#[test]
fn the_quantile_interpolates_between_ranks() {
    let xs = [0.0, 1.0, 2.0, 3.0, 4.0];
    assert_eq!(quantile(&xs, 0.0), 0.0);
    assert_eq!(quantile(&xs, 0.5), 2.0);
    assert_eq!(quantile(&xs, 0.125), 0.5);
    assert_eq!(quantile(&xs, 1.0), 4.0);
}
