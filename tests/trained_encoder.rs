//! Fig. 4's concurrent setup: L3's observation carries the far grid packed exactly, its
//! learner starts from the frozen encoder's latent and trains its copy from the critic's
//! loss, the copy survives a checkpoint, and a run trains, resumes and evaluates.

mod common;

use burn::tensor::{Device, Tensor, TensorData};
use hrlnav::rl::replay::ReplayBuffer;
use hrlnav::rl::td3::{Td3, Td3Config};
use hrlnav::sim::sensor::{OCCUPIED, UNKNOWN};
use hrlnav::vae::packed::{CELLS_PER_FLOAT, pack_grid, unpack_grids};
use hrlnav::vae::{GridEncoder, GridKind};
use rand::{Rng, SeedableRng};

/// A grid `[2, side, side]` of random cell states, as the sensor writes them.
fn random_grid(side: usize, rng: &mut impl Rng) -> Vec<f32> {
    let cells = side * side;
    let mut grid = vec![0.0; 2 * cells];
    for c in 0..cells {
        match rng.random_range(0..4) {
            0 => {}
            1 => grid[c] = UNKNOWN,
            2 => grid[c] = OCCUPIED,
            _ => (grid[c], grid[cells + c]) = (OCCUPIED, 1.0),
        }
    }
    grid
}

#[test]
fn a_packed_grid_unpacks_to_the_same_grid() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    let side = 64;
    let grids: Vec<f32> = (0..3).flat_map(|_| random_grid(side, &mut rng)).collect();
    let mut packed = Vec::new();
    grids.chunks(2 * side * side).for_each(|g| pack_grid(g, side, &mut packed));
    assert_eq!(packed.len(), 3 * side * side / CELLS_PER_FLOAT);
    let t = Tensor::<2>::from_data(TensorData::new(packed, [3, side * side / CELLS_PER_FLOAT]), &Device::flex());
    let back = unpack_grids(t, side).into_data().try_into_vec::<f32>().unwrap();
    assert_eq!(back, grids);
}

fn learner(encoder: &GridEncoder, rest: usize) -> Td3 {
    let device = Device::flex();
    let packed = 64 * 64 / CELLS_PER_FLOAT;
    let cfg = Td3Config { hidden: vec![8], batch_size: 4, ..Td3Config::default() };
    let net = encoder.trainable(&device.clone().autodiff()).unwrap();
    Td3::seeing(cfg, packed + rest, encoder.latent() + rest, 2, &device, 1).with_trained_encoder(net, packed)
}

#[test]
fn a_trained_encoder_starts_from_the_frozen_latent_and_learns_from_the_critics_loss() {
    let device = Device::flex();
    let frozen = GridEncoder::shipped(GridKind::Far, &device).unwrap();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
    let grids: Vec<f32> = (0..2).flat_map(|_| random_grid(64, &mut rng)).collect();
    let mut rows = Vec::new();
    for g in grids.chunks(2 * 64 * 64) {
        pack_grid(g, 64, &mut rows);
        rows.push(0.25);
    }
    let mut td3 = learner(&frozen, 1);
    // What its networks see: the frozen encoder's latent, then the rest of the row.
    let z = frozen.latent();
    let latents = frozen.encode(&grids);
    let mut expected = Vec::new();
    for l in latents.chunks(z) {
        expected.extend_from_slice(l);
        expected.push(0.25);
    }
    let seeing = Td3::new(Td3Config { hidden: vec![8], batch_size: 4, ..Td3Config::default() }, z + 1, 2, &device, 1);
    // Random grids saturate the actor's tanh; the critics' values show what the nets see.
    let actions = [0.5, -0.5, 0.1, 0.2];
    let (q, q_seeing) = (td3.critic_values(&rows, &actions), seeing.critic_values(&expected, &actions));
    assert!(q.iter().zip(&q_seeing).all(|(x, y)| (x - y).abs() < 1e-4 * (1.0 + y.abs())), "{q:?} vs {q_seeing:?}");
    // One update moves the encoder.
    let width = rows.len() / 2;
    let mut replay = ReplayBuffer::new(8, width, 2);
    for k in 0..8 {
        let r = &rows[(k % 2) * width..(k % 2 + 1) * width];
        replay.push(r, &[0.5, -0.5], &[k as f32], r, &[false]);
    }
    let encoder_entry = |td3: &Td3| {
        let packed = burn::store::burn_pack::Writer::new(td3.entries("l3.").unwrap()).into_bytes().unwrap();
        hrlnav::rl::checkpoint::entry(&burn::store::burn_pack::Reader::from_bytes(packed).unwrap(), "l3.encoder").unwrap()
    };
    let fresh = encoder_entry(&td3);
    td3.update(&replay);
    assert_ne!(encoder_entry(&td3), fresh, "the critic's loss reaches the encoder");
    // The checkpoint's entries carry it: a fresh learner loaded from them agrees.
    let entries = td3.entries("l3.").unwrap();
    assert!(entries.iter().any(|e| e.name == "l3.encoder_optim"));
    let packed = burn::store::burn_pack::Writer::new(entries).with_metadata("format", "t").into_bytes().unwrap();
    let reader = hrlnav::fsutil::read_burnpack(packed.to_vec(), "t").unwrap();
    let mut other = learner(&frozen, 1);
    assert_ne!(other.critic_values(&rows, &actions), td3.critic_values(&rows, &actions));
    other.restore(&reader, "l3.", 1, rand::SeedableRng::seed_from_u64(0)).unwrap();
    assert_eq!(other.critic_values(&rows, &actions), td3.critic_values(&rows, &actions));
}

#[test]
fn l3_sees_the_far_grid_packed_and_p3_the_frozen_latent() {
    use hrlnav::agent::features::{EnvMemory, Feature};
    use hrlnav::agent::hrl::{EnvLayers, HrlAgent};
    use hrlnav::config::WorldKind;
    use hrlnav::sim::VecEnv;
    let cfg = hrlnav::train::RunConfig::from_toml_str(TINY, "t").unwrap();
    let device = Device::flex();
    let (far, near) = (GridEncoder::shipped(GridKind::Far, &device).unwrap(), GridEncoder::shipped(GridKind::Near, &device).unwrap());
    let agent = HrlAgent::new(cfg.run.hrl.clone(), &cfg.run.td3, far, near, hrlnav::sim::robot::RobotParams::from_config(&cfg.sim), &device, 7);
    assert_eq!(agent.observations[2].features[0], Feature::FarGrid { side: 64 });
    let mut env = VecEnv::cpu(&cfg.sim, WorldKind::Rooms, 2).unwrap();
    let obs = env.reset(1).unwrap().clone();
    let (layers, mut memory) = (vec![EnvLayers::default(); 2], EnvMemory::many(2));
    let rows = agent.l3_obs(&obs, &layers, &mut memory, &[1]);
    let mut expected = Vec::new();
    pack_grid(&obs.far_rows(&[1]), 64, &mut expected);
    assert_eq!(rows[..expected.len()], expected[..]);
    let p3 = agent.p3.l3_inputs(&agent.far, &agent.near, &obs, 1, &rows, &agent.observations[2]);
    assert_eq!(p3, agent.p3.encode_inputs(&agent.far, &agent.near, &obs, &[1]));
}

const TINY: &str = "agent = \"hrl\"\n[world]\nkind = \"rooms\"\n\
    [train]\nenvs = 8\nsteps = 2000\nseed = 3\ncheckpoint_every = 1000\nlog_every = 1000\n[td3]\nbatch_size = 8\n\
    [hrl]\nl3_train_encoder = true\n[hrl.l1]\nhidden = [16, 16]\nlearning_starts = 200\n[hrl.l2]\nhidden = [16, 16]\nlearning_starts = 100\n\
    [hrl.l3]\nhidden = [16, 16]\nlearning_starts = 20\n[hrl.p3]\nbatch_size = 16\n";

#[test]
fn a_hierarchy_training_its_encoder_trains_resumes_and_evaluates() {
    common::hrl_trains_resumes_and_evaluates("trained_encoder", TINY);
}
