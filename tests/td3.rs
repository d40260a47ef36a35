//! TD3 learns Pendulum far above a random policy, bootstraps through truncated but not
//! through terminated transitions, is deterministic for a seed, and acts for N envs in one
//! forward pass exactly as it does for each alone.

use burn::tensor::Device;
use hrlnav::rl::replay::ReplayBuffer;
use hrlnav::rl::td3::{Td3, Td3Config};
use hrlnav::rl::train::{TaskConfig, Trainer};

/// The zoo's Pendulum settings, shortened: 64-64 nets, learning from 1,000 steps on.
fn short_pendulum() -> TaskConfig {
    let mut cfg = TaskConfig::load_pendulum(None).unwrap();
    cfg.td3.hidden = vec![64, 64];
    cfg.collect.learning_starts = 1000;
    cfg
}

#[test]
fn learns_pendulum_far_above_a_random_policy() {
    let mut trainer = Trainer::new(short_pendulum(), 0, &Device::flex()).unwrap();
    let untrained = trainer.evaluate(10).mean_return;
    trainer.train(7000);
    let trained = trainer.evaluate(10).mean_return;
    // A random or untrained policy scores about −1200; swinging up and holding, above −200.
    assert!(untrained < -900.0, "untrained policy already scores {untrained}");
    assert!(trained > -500.0, "after 6,000 updates the return is {trained} (untrained {untrained})");
}

/// One state, reward 1 whatever the action (actions spread over `[-1, 1]`), `next_obs ==
/// obs`, γ = 0.5: the fixed point of the TD target is Q = 1 everywhere when every transition
/// terminated, and 1 / (1 − γ) = 2 when none did (as after a truncation).
#[test]
fn terminated_stops_bootstrapping_and_truncated_does_not() {
    let cfg = Td3Config { hidden: vec![32, 32], gamma: 0.5, learning_rate: 3e-3, batch_size: 64, tau: 0.05, ..Td3Config::default() };
    let obs = [0.3f32, -0.2, 0.5];
    let actions: Vec<f32> = (0..64).map(|k| -1.0 + 2.0 * k as f32 / 63.0).collect();
    for (terminated, expected) in [(true, 1.0f32), (false, 2.0)] {
        let mut replay = ReplayBuffer::new(64, 3, 1);
        for a in &actions {
            replay.push(&obs, &[*a], &[1.0], &obs, &[terminated]);
        }
        let mut agent = Td3::new(cfg.clone(), 3, 1, &Device::flex(), 1);
        for _ in 0..1500 {
            agent.update(&replay);
        }
        let probe = [-0.8f32, 0.0, 0.6];
        for q in agent.critic_values(&obs.repeat(3), &probe) {
            assert!((q - expected).abs() < 0.1, "terminated = {terminated}: Q = {q}, expected {expected}");
        }
    }
}

#[test]
fn a_seed_fixes_the_whole_run() {
    let mut cfg = short_pendulum();
    cfg.collect.learning_starts = 100;
    cfg.train.envs = 3;
    let run = |seed| {
        let mut t = Trainer::new(cfg.clone(), seed, &Device::flex()).unwrap();
        t.train(400);
        (t.agent().parameters(), t.replay().clone())
    };
    let (a, b, c) = (run(5), run(5), run(6));
    assert!(a == b, "same seed, same parameters and replay");
    assert_ne!(a.0, c.0, "another seed, other parameters");
}

#[test]
fn n_envs_act_in_one_pass_as_each_would_alone() {
    let agent = Td3::new(Td3Config { hidden: vec![64, 64], ..Td3Config::default() }, 3, 1, &Device::flex(), 2);
    let obs: Vec<f32> = (0..15).map(|k| (k as f32 * 0.37).sin()).collect();
    let mut batched = vec![0.0; 5];
    agent.act(&obs, &mut batched);
    for (i, &a) in batched.iter().enumerate() {
        let mut alone = [0.0];
        agent.act(&obs[3 * i..3 * i + 3], &mut alone);
        assert!((a - alone[0]).abs() < 1e-6 && (-1.0..=1.0).contains(&a), "env {i}: {a} batched, {} alone", alone[0]);
    }
}

/// A learner whose replay is mirrored on its device (as on the GPU) draws the same minibatches:
/// pushes that wrap the ring between updates, and a buffer loaded whole, reach the mirror.
#[test]
fn a_replay_mirrored_on_the_device_gives_the_same_updates() {
    let cfg = Td3Config { hidden: vec![16], batch_size: 32, ..Td3Config::default() };
    let mut replay = ReplayBuffer::new(50, 3, 2);
    let (mut host, mut mirrored) = (Td3::new(cfg.clone(), 3, 2, &Device::flex(), 4), Td3::new(cfg, 3, 2, &Device::flex(), 4));
    mirrored.keep_replay_on_device();
    let mut k = 0.0f32;
    for round in 0..12 {
        // 7 transitions per round: the 50-slot ring wraps in round 7 and again after.
        for _ in 0..7 {
            k += 1.0;
            let o = [k.sin(), k.cos(), 0.01 * k];
            replay.push(&o, &[(0.3 * k).sin(), (0.7 * k).cos()], &[k.sin()], &[o[1], o[2], o[0]], &[(k as u32).is_multiple_of(5)]);
        }
        let (h, m) = (host.update(&replay).read(), mirrored.update(&replay).read());
        assert_eq!(h, m, "round {round}");
    }
    assert_eq!(host.parameters(), mirrored.parameters());
}
