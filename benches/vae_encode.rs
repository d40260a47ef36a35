//! The frozen grid encoders the agents run on every step: the shipped far (2×64×64 → 32) and
//! near (2×32×32 → 8) VAE encoders on the flex CPU backend, host grids in, host latents out,
//! at 1024 grids (a full batch of envs) and 64. Throughput is in grids; compare with
//! `hrlnav bench --encoder far`, which runs the same encoder beside the simulator.

use std::time::Duration;

use burn::tensor::Device;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use hrlnav::config::{Config, WorldKind};
use hrlnav::vae::data::{CollectSettings, collect};
use hrlnav::vae::{GridEncoder, GridKind};

fn vae_encode(c: &mut Criterion) {
    hrlnav::rl::flush_subnormals();
    let device = Device::flex();
    let set = collect(&Config::load(None).unwrap(), &[WorldKind::Rooms, WorldKind::Mazes], 1024, 0, &CollectSettings::default(), |_| {}).unwrap();
    let mut group = c.benchmark_group("vae_encode_flex");
    group.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(4));
    for kind in [GridKind::Far, GridKind::Near] {
        let encoder = GridEncoder::shipped(kind, &device).unwrap();
        for n in [64, 1024] {
            let grids = set.batch(kind, &(0..n).collect::<Vec<_>>());
            group.throughput(Throughput::Elements(n as u64));
            group.bench_with_input(BenchmarkId::new(kind.name(), n), &grids, |b, g| b.iter(|| encoder.encode(g)));
        }
    }
    group.finish();
}

criterion_group!(benches, vae_encode);
criterion_main!(benches);
