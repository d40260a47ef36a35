//! The frozen grid encoders the agents run on every step: the shipped far (2×64×64 → 64) and
//! near (2×32×32 → 16) VAE encoders on the flex device (`GridEncoder`'s fast CPU path), host
//! grids in, host latents out, at 1024 grids (a full batch of envs) and 64; `far-burn` and
//! `near-burn` run Burn's own conv on the same grids, the reference the fast path replaces.
//! Throughput is in grids; compare with `hrlnav bench --encoder far`, which runs the same
//! encoder beside the simulator.

use std::time::Duration;

use burn::tensor::{Device, Tensor, TensorData};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use hrlnav::config::{Config, WorldKind};
use hrlnav::sim::sensor::GRID_CHANNELS;
use hrlnav::vae::data::{CollectSettings, collect};
use hrlnav::vae::{GridEncoder, GridKind, TrainedVae};

fn vae_encode(c: &mut Criterion) {
    hrlnav::rl::flush_subnormals();
    let device = Device::flex();
    let set = collect(&Config::load(None).unwrap(), &[WorldKind::Rooms, WorldKind::Mazes], 1024, 0, &CollectSettings::default(), |_| {}).unwrap();
    let mut group = c.benchmark_group("vae_encode_flex");
    group.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(4));
    for kind in [GridKind::Far, GridKind::Near] {
        let encoder = GridEncoder::shipped(kind, &device).unwrap();
        let burn = TrainedVae::shipped(kind, &device).unwrap();
        let s = burn.config.size;
        for n in [64, 1024] {
            let grids = set.batch(kind, &(0..n).collect::<Vec<_>>());
            group.throughput(Throughput::Elements(n as u64));
            group.bench_with_input(BenchmarkId::new(kind.name(), n), &grids, |b, g| b.iter(|| encoder.encode(g)));
            let burn_encode = |g: &[f32]| {
                let x = Tensor::<4>::from_data(TensorData::new(g.to_vec(), [n, GRID_CHANNELS, s, s]), &device);
                burn.vae.encode(x).into_data().try_into_vec::<f32>().unwrap()
            };
            group.bench_with_input(BenchmarkId::new(format!("{}-burn", kind.name()), n), &grids, |b, g| b.iter(|| burn_encode(g)));
        }
    }
    group.finish();
}

criterion_group!(benches, vae_encode);
criterion_main!(benches);
