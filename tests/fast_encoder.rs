//! The frozen encoders' fast CPU path (`GridEncoder` on the flex device) gives Burn's latents
//! within 1e-4 on fresh grids, and a grid's latent is the same floats whatever the grids
//! encoded beside it and the number of threads.

use burn::tensor::{Device, Tensor, TensorData};
use hrlnav::config::{Config, WorldKind};
use hrlnav::sim::sensor::GRID_CHANNELS;
use hrlnav::vae::data::{CollectSettings, GridSet, collect};
use hrlnav::vae::{GridEncoder, GridKind, TrainedVae, VaeConfig};

/// Fresh grids from rooms and mazes, from seeds far from the training data's (0), the README's
/// evaluation (1,000,000) and tests/vae.rs's (2,000,000).
fn fresh(samples: usize) -> GridSet {
    collect(&Config::load(None).unwrap(), &[WorldKind::Rooms, WorldKind::Mazes], samples, 3_000_000, &CollectSettings::default(), |_| {}).unwrap()
}

/// Burn's own forward pass (flex conv and linear) over `grids`, 256 at a time.
fn burn_latents(trained: &TrainedVae, grids: &[f32], device: &Device) -> Vec<f32> {
    let s = trained.config.size;
    let floats = GRID_CHANNELS * s * s;
    grids
        .chunks(256 * floats)
        .flat_map(|chunk| {
            let x = Tensor::<4>::from_data(TensorData::new(chunk.to_vec(), [chunk.len() / floats, GRID_CHANNELS, s, s]), device);
            trained.vae.encode(x).into_data().try_into_vec::<f32>().unwrap()
        })
        .collect()
}

fn max_difference(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[test]
fn the_shipped_encoders_give_burns_latents_on_4000_fresh_grids() {
    let device = Device::flex();
    let set = fresh(4000);
    for kind in [GridKind::Far, GridKind::Near] {
        let x = set.batch(kind, &(0..set.len()).collect::<Vec<_>>());
        let reference = burn_latents(&TrainedVae::shipped(kind, &device).unwrap(), &x, &device);
        let fast = GridEncoder::shipped(kind, &device).unwrap().encode(&x);
        let worst = max_difference(&fast, &reference);
        let scale = reference.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        println!("{}: {} latents, max |fast - burn| = {worst:.3e} (largest |latent| {scale:.2})", kind.name(), fast.len());
        assert!(worst <= 1e-4, "{} encoder: a latent is {worst} from Burn's", kind.name());
    }
}

#[test]
fn other_shapes_give_burns_latents_too() {
    let device = Device::flex();
    let set = fresh(40);
    let mut cfg = VaeConfig { kernel: 2, channels: vec![4, 8, 8, 16], latent: 5, ..TrainedVae::shipped(GridKind::Near, &device).unwrap().config };
    for kernel in [2, 6] {
        cfg.kernel = kernel;
        let vae = cfg.init_seeded(&device, &mut rand_pcg::Pcg64Mcg::new(kernel as u128));
        let trained = TrainedVae { grid: GridKind::Near, config: cfg.clone(), vae };
        let x = set.batch(GridKind::Near, &(0..set.len()).collect::<Vec<_>>());
        let reference = burn_latents(&trained, &x, &device);
        let fast = GridEncoder::new(trained, &device).encode(&x);
        let worst = max_difference(&fast, &reference);
        assert!(worst <= 1e-4, "kernel {kernel}: a latent is {worst} from Burn's");
    }
}

#[test]
fn a_latent_depends_on_its_grid_alone() {
    let device = Device::flex();
    let set = fresh(37);
    for kind in [GridKind::Far, GridKind::Near] {
        let encoder = GridEncoder::shipped(kind, &device).unwrap();
        let (z, floats) = (encoder.latent(), GRID_CHANNELS * encoder.config.size.pow(2));
        let x = set.batch(kind, &(0..set.len()).collect::<Vec<_>>());
        let on = |threads: usize, grids: &[f32]| rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| encoder.encode(grids));
        let all = on(1, &x);
        assert!(on(2, &x) == all, "{}: one and two threads differ", kind.name());
        // Another batch split: the rows shift within the blocks the encoder works in.
        assert!(on(2, &x[3 * floats..]) == all[3 * z..], "{}: a latent moved with its neighbours", kind.name());
        for i in [0, 8, 36] {
            assert!(encoder.encode(&x[i * floats..(i + 1) * floats]) == all[i * z..(i + 1) * z], "{}: grid {i} alone differs", kind.name());
        }
        let t = Tensor::<4>::from_data(TensorData::new(x.clone(), [set.len(), GRID_CHANNELS, encoder.config.size, encoder.config.size]), &device);
        assert!(encoder.encode_tensor(t).into_data().try_into_vec::<f32>().unwrap() == all);
    }
}
