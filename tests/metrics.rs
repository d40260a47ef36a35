//! Metrics: SPL (Anderson et al. 2018) and the rates on hand-made episodes.

use hrlnav::eval::{DISTANCE_BANDS, Summary, spl, spl_term};
use hrlnav::sim::EpisodeInfo;

fn ep(success: bool, l: Option<f32>, p: f32) -> EpisodeInfo {
    EpisodeInfo { success, collision: !success, timeout: false, steps: 10, return_env: 0.0, path_length: p, shortest_path: l }
}

#[test]
fn spl_of_hand_made_cases() {
    // Optimal success: 1. Twice the shortest path: 0.5. Failure: 0 whatever the path.
    assert_eq!(spl_term(true, Some(4.0), 4.0), 1.0);
    assert_eq!(spl_term(true, Some(4.0), 8.0), 0.5);
    assert_eq!(spl_term(false, Some(4.0), 4.0), 0.0);
    // A driven path shorter than the raster's geodesic counts as optimal, not above 1.
    assert_eq!(spl_term(true, Some(4.0), 3.9), 1.0);
    // A success without a known shortest path never inflates SPL.
    assert_eq!(spl_term(true, None, 3.0), 0.0);
    let eps = [ep(true, Some(2.0), 2.0), ep(true, Some(3.0), 6.0), ep(false, Some(5.0), 1.0), ep(false, None, 0.5)];
    assert!((spl(&eps) - (1.0 + 0.5) / 4.0).abs() < 1e-12);
    assert_eq!(spl(&[]), 0.0);
}

#[test]
fn summary_rates_and_means() {
    let mut eps = vec![ep(true, Some(2.0), 2.0), ep(false, None, 1.0), ep(false, None, 3.0), ep(true, Some(1.0), 2.0)];
    eps[2].collision = false;
    eps[2].timeout = true;
    let s = Summary::new("random", "rooms", 0, &eps);
    assert_eq!(s.trials, 4);
    assert_eq!((s.success, s.collision, s.timeout), (0.5, 0.25, 0.25));
    assert!((s.spl - 1.5 / 4.0).abs() < 1e-12);
    assert!((s.mean_path_length - 2.0).abs() < 1e-12);
}

#[test]
fn bands_of_geodesic_distance_split_the_trials_by_how_far_the_target_was() {
    // 2 m: a success at twice the shortest path and a failure; 12 m: an optimal success;
    // 30 m: a failure in the open band; no geodesic: in no band.
    let eps = [ep(true, Some(2.0), 4.0), ep(false, Some(2.0), 1.0), ep(true, Some(12.0), 12.0), ep(false, Some(30.0), 9.0), ep(false, None, 1.0)];
    let s = Summary::new("hrl", "mazes", 0, &eps);
    assert_eq!(s.by_distance.len(), DISTANCE_BANDS.len());
    let band = |from: f32| s.by_distance.iter().find(|b| b.from_m == from).unwrap();
    assert_eq!((band(0.0).trials, band(0.0).success, band(0.0).spl), (2, 0.5, 0.25));
    assert_eq!((band(5.0).trials, band(10.0).trials, band(10.0).success, band(10.0).spl), (0, 1, 1.0, 1.0));
    assert_eq!((band(20.0).trials, band(20.0).success, band(20.0).to_m), (1, 0.0, None));
    assert_eq!(s.by_distance.iter().map(|b| b.trials).sum::<usize>(), 4);
    assert_eq!((band(5.0).label(), band(20.0).label()), ("5-10 m".to_string(), "20+ m".to_string()));
    assert!(s.table().contains("10-15 m  trials    1  success 1.000"), "{}", s.table());
}
