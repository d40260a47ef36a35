//! Pendulum: the dynamics, reward, limits and 200-step truncation of Gymnasium's
//! `Pendulum-v1`, batched with env `i` seeded `seed + i` and same-step autoreset.

use std::f64::consts::PI;

use hrlnav::rl::pendulum::{MAX_EPISODE_STEPS, Pendulum, angle_normalize};

/// Golden values from Gymnasium 1.4.0: `env.unwrapped.state = [θ, θ̇]`, then
/// `env.step(np.array([u], dtype=np.float32))` for each torque; per step `(obs, reward)`.
/// Printed by Python at f64 precision and kept as printed, so they can be compared with its
/// output; the f32 observations round them.
#[allow(clippy::type_complexity, clippy::excessive_precision)]
const GYMNASIUM: &[(f64, f64, &[(f32, [f32; 3], f64)])] = &[
    (
        3.0,
        -0.5,
        &[
            (0.7, [-0.9878487586975098, 0.15541806817054749, -0.28916001319885254], -9.025490000005812),
            (-3.5, [-0.9839008450508118, 0.17871519923210144, -0.4725964367389679], -8.92582238482128),
            (2.5, [-0.983554482460022, 0.18061183393001556, -0.03856004402041435], -8.79925848926348),
            (1.0, [-0.9857090711593628, 0.16845645010471344, 0.2468988299369812], -8.762655007887178),
        ],
    ),
    (
        -2.9,
        7.9,
        &[
            (2.0, [-0.8011435866355896, -0.5984721183776855, 8.0], -14.65500000018999),
            (2.0, [-0.5112566947937012, -0.8594280481338501, 7.8511457443237305], -12.65400000018999),
            (-0.3, [-0.17762017250061035, -0.9840990900993347, 7.161574840545654], -10.605453938193165),
        ],
    ),
    (0.1, 0.0, &[(0.0, [0.9946234226226807, 0.1035577580332756, 0.07487506419420242], -0.010000000000000018)]),
];

#[test]
fn steps_match_gymnasium_including_torque_and_speed_clipping() {
    for &(theta, theta_dot, steps) in GYMNASIUM {
        let mut env = Pendulum::new(1, 0);
        env.set_state(0, theta, theta_dot);
        for &(u, obs, reward) in steps {
            let out = env.step(&[u]);
            for (got, want) in out.next_obs.iter().zip(obs) {
                assert!((got - want).abs() <= 1e-6, "obs {got} vs Gymnasium {want} (state {theta}, {theta_dot}, torque {u})");
            }
            assert!((out.reward[0] as f64 - reward).abs() <= 1e-5 * reward.abs().max(1.0), "reward {} vs {reward}", out.reward[0]);
            assert!(!out.terminated[0] && !out.truncated[0]);
        }
    }
}

#[test]
fn angle_normalize_is_pythons_floored_modulo() {
    for (x, want) in [(0.0, 0.0), (PI, -PI), (-PI, -PI), (3.0 * PI / 2.0, -PI / 2.0), (-7.0, -7.0 + 2.0 * PI), (13.0, 13.0 - 4.0 * PI)] {
        assert!((angle_normalize(x) - want).abs() < 1e-12, "angle_normalize({x}) = {} not {want}", angle_normalize(x));
    }
}

#[test]
fn episodes_truncate_after_200_steps_and_restart_in_the_same_step() {
    let mut env = Pendulum::new(3, 7);
    let mut total = [0.0f64; 3];
    for step in 1..=MAX_EPISODE_STEPS {
        let before: Vec<f32> = env.obs().to_vec();
        let out = env.step(&[2.0, -2.0, 0.5]);
        total.iter_mut().zip(out.reward).for_each(|(t, r)| *t += *r as f64);
        assert!(out.terminated.iter().all(|t| !t), "Pendulum never terminates");
        let last = step == MAX_EPISODE_STEPS;
        assert!(out.truncated.iter().all(|&t| t == last), "truncated exactly at step 200 (step {step})");
        assert_eq!(out.obs == out.next_obs, !last, "after truncation obs is the new episode's, next_obs the old one's");
        if last {
            for (ret, t) in out.episode_return.iter().zip(total) {
                assert!((ret.expect("episode return at truncation") - t).abs() < 1e-2 * t.abs().max(1.0));
            }
        } else {
            assert!(out.episode_return.iter().all(Option::is_none));
            assert_ne!(before, out.obs);
        }
    }
}

#[test]
fn env_i_is_seeded_seed_plus_i_with_initial_states_in_gymnasiums_ranges() {
    let batch = Pendulum::new(4, 10);
    for i in 0..4 {
        assert_eq!(batch.state(i), Pendulum::new(1, 10 + i as u64).state(0));
    }
    let many = Pendulum::new(2000, 0);
    let states: Vec<(f64, f64)> = (0..2000).map(|i| many.state(i)).collect();
    assert!(states.iter().all(|&(th, thd)| (-PI..PI).contains(&th) && (-1.0..1.0).contains(&thd)));
    let spread = |f: fn(&(f64, f64)) -> f64| states.iter().map(f).fold(f64::MIN, f64::max) - states.iter().map(f).fold(f64::MAX, f64::min);
    assert!(spread(|s| s.0) > 6.0 && spread(|s| s.1) > 1.9, "initial states cover their ranges");
}
