//! Fig. 4's recurrent setup: a TD3 learner with a GRU reads the state from the end of its
//! observation rows, hands out the state after each row, learns its GRU from the critic's
//! loss, starts from its seed and survives a checkpoint; in the hierarchy L3's state is zero
//! at an episode's start and rides in its next observation; a recurrent run trains, resumes
//! and evaluates.

mod common;

use hrlnav::rl::replay::ReplayBuffer;
use hrlnav::rl::td3::{Td3, Td3Config};

/// The GRU's state after each of `obs`'s rows, as acting hands it out.
fn next_state(td3: &Td3, obs: &[f32]) -> Option<Vec<f32>> {
    td3.act_with_state(obs, &mut vec![0.0; obs.len() / td3.obs_dim() * td3.act_dim()])
}

fn learner(seed: u64) -> Td3 {
    let cfg = Td3Config { hidden: vec![8], batch_size: 4, ..Td3Config::default() };
    Td3::new(cfg, 5, 2, &burn::tensor::Device::flex(), seed).with_recurrent(3, seed + 1)
}

#[test]
fn a_recurrent_learner_reads_its_state_from_the_rows_end_and_learns_its_gru() {
    let mut td3 = learner(1);
    // Two rows with the same input and different states.
    let rows = [0.1, 0.2, 0.3, 0.0, 0.0, 0.1, 0.2, 0.3, 0.9, -0.9];
    let states = next_state(&td3, &rows).unwrap();
    assert_eq!(next_state(&learner(1), &rows).unwrap(), states, "a seed fixes the GRU");
    assert_ne!(next_state(&learner(2), &rows).unwrap(), states);
    assert_eq!(states.len(), 2 * 3);
    assert_ne!(states[..3], states[3..], "the state before changes the state after");
    let mut actions = [0.0; 4];
    td3.act(&rows, &mut actions);
    assert_ne!(actions[..2], actions[2..], "and what the actor does");
    let mut replay = ReplayBuffer::new(16, 5, 2);
    for k in 0..16 {
        let x = k as f32 / 16.0;
        replay.push(&[x, -x, 0.5, 0.0, 0.0], &[x, 0.0], &[x], &[-x, x, 0.5, 0.1, 0.2], &[false]);
    }
    td3.update(&replay);
    assert_ne!(next_state(&td3, &rows).unwrap(), states, "the critic's loss reaches the GRU");
    // The checkpoint's entries carry it: a learner of another seed loaded from them agrees.
    let entries = td3.entries("l3.").unwrap();
    assert!(entries.iter().any(|e| e.name == "l3.gru") && entries.iter().any(|e| e.name == "l3.gru_optim"));
    let packed = burn::store::burn_pack::Writer::new(entries).with_metadata("format", "t").into_bytes().unwrap();
    let reader = hrlnav::fsutil::read_burnpack(packed.to_vec(), "t").unwrap();
    let mut other = learner(5);
    other.restore(&reader, "l3.", 1, rand::SeedableRng::seed_from_u64(0)).unwrap();
    assert_eq!(next_state(&other, &rows), next_state(&td3, &rows));
    assert!(next_state(&Td3::new(Td3Config::default(), 5, 2, &burn::tensor::Device::flex(), 1), &rows).is_none());
}

const TINY_RECURRENT: &str = "agent = \"hrl\"\n[world]\nkind = \"rooms\"\n\
    [train]\nenvs = 8\nsteps = 2000\nseed = 3\ncheckpoint_every = 1000\nlog_every = 1000\n[td3]\nbatch_size = 32\n\
    [hrl]\nl3_recurrent = 4\n[hrl.l1]\nhidden = [16, 16]\nlearning_starts = 200\n[hrl.l2]\nhidden = [16, 16]\nlearning_starts = 100\n\
    [hrl.l3]\nhidden = [16, 16]\nlearning_starts = 20\n[hrl.p3]\nbatch_size = 16\n";

#[test]
fn a_recurrent_hierarchy_trains_resumes_and_evaluates() {
    common::hrl_trains_resumes_and_evaluates("recurrent", TINY_RECURRENT);
}

#[test]
fn l3s_state_is_zero_at_an_episodes_start_and_rides_in_its_next_observation() {
    use hrlnav::agent::hrl::{Deterministic, Hierarchy, HrlAgent, Layer};
    use hrlnav::config::WorldKind;
    use hrlnav::sim::{Action, VecEnv};
    use hrlnav::vae::{GridEncoder, GridKind};
    let cfg = hrlnav::train::RunConfig::from_toml_str(TINY_RECURRENT, "t").unwrap();
    let device = burn::tensor::Device::flex();
    let (far, near) = (GridEncoder::shipped(GridKind::Far, &device).unwrap(), GridEncoder::shipped(GridKind::Near, &device).unwrap());
    let agent = HrlAgent::new(cfg.run.hrl.clone(), &cfg.run.td3, far, near, hrlnav::sim::robot::RobotParams::from_config(&cfg.sim), &device, 7);
    let n = 2;
    let mut env = VecEnv::cpu(&cfg.sim, WorldKind::Rooms, n).unwrap();
    let obs = env.reset(1).unwrap().clone();
    let mut h = Hierarchy::new(n);
    let dim = agent.observations[Layer::L3].dim();
    let [_, _, first] = h.act(&agent, &obs, &mut Deterministic, &mut vec![Action::default(); n]);
    assert!(first.obs.chunks(dim).all(|row| row[dim - 4..] == [0.0; 4]), "zeros at the start");
    let after = next_state(&agent.td3[Layer::L3], &first.obs).unwrap();
    assert_eq!(h.memory[0].l3_state, after[..4], "the state after L3's goal is the env's");
    let again = agent.l3_obs(&obs, &h.layers, &mut h.memory, &[0, 1]);
    assert_eq!(again[dim - 4..dim], after[..4], "and its next observation carries it");
}
