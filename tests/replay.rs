//! Replay buffer: N transitions inserted at once into a ring that overwrites the oldest,
//! rows laid out as documented, uniform sampling over the stored transitions only, and the
//! bootstrap mask: `terminated` stores 0, a truncated (non-terminated) step stores 1.

use hrlnav::rl::replay::ReplayBuffer;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

/// Pushes transitions `first..first + n` with obs `[k, k + 0.5]`, action `-k`, reward
/// `10k`, next_obs `[k + 1, k + 1.5]`, terminated for odd `k`.
fn push_range(buf: &mut ReplayBuffer, first: usize, n: usize) {
    let ks: Vec<f32> = (first..first + n).map(|k| k as f32).collect();
    let obs: Vec<f32> = ks.iter().flat_map(|&k| [k, k + 0.5]).collect();
    let next_obs: Vec<f32> = ks.iter().flat_map(|&k| [k + 1.0, k + 1.5]).collect();
    let action: Vec<f32> = ks.iter().map(|&k| -k).collect();
    let reward: Vec<f32> = ks.iter().map(|&k| 10.0 * k).collect();
    let terminated: Vec<bool> = (first..first + n).map(|k| k % 2 == 1).collect();
    buf.push(&obs, &action, &reward, &next_obs, &terminated);
}

fn row(buf: &ReplayBuffer, i: usize) -> Vec<f32> {
    let mut r = vec![0.0; buf.row_width()];
    buf.write_row(i, &mut r);
    r
}

#[test]
fn rows_hold_the_transition_and_the_bootstrap_mask() {
    let mut buf = ReplayBuffer::new(8, 2, 1);
    push_range(&mut buf, 0, 3);
    assert_eq!(buf.len(), 3);
    assert_eq!(buf.row_width(), 7);
    assert_eq!(row(&buf, 0), [0.0, 0.5, -0.0, 0.0, 1.0, 1.5, 1.0]);
    assert_eq!(row(&buf, 1), [1.0, 1.5, -1.0, 10.0, 2.0, 2.5, 0.0], "terminated: mask 0");
}

#[test]
fn the_ring_overwrites_the_oldest_transitions() {
    let mut buf = ReplayBuffer::new(5, 2, 1);
    push_range(&mut buf, 0, 4);
    push_range(&mut buf, 4, 3);
    assert_eq!(buf.len(), 5);
    let firsts: Vec<f32> = (0..5).map(|i| row(&buf, i)[0]).collect();
    assert_eq!(firsts, [5.0, 6.0, 2.0, 3.0, 4.0], "transitions 5 and 6 replaced 0 and 1");
}

#[test]
fn sampling_is_uniform_over_stored_transitions() {
    let mut buf = ReplayBuffer::new(100, 2, 1);
    push_range(&mut buf, 0, 10);
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    let mut counts = [0usize; 10];
    let draws = 100_000;
    for _ in 0..draws {
        counts[buf.sample_index(&mut rng)] += 1;
    }
    let expected = draws as f64 / 10.0;
    let chi2: f64 = counts.iter().map(|&c| (c as f64 - expected).powi(2) / expected).sum();
    assert!(chi2 < 30.0, "chi² {chi2} over 9 degrees of freedom: counts {counts:?}");
}
