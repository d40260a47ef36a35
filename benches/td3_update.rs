//! One TD3 gradient update (twin-critic step, and the delayed actor step and target averaging
//! every second update) at batch 256 on Pendulum-sized inputs (3 → 1), for hidden layers
//! 64-64, 256-256 and 400-300, on the flex CPU backend. Throughput is in updates.
//! Stable-Baselines3's TD3 (PyTorch, 400-300) does about 110 updates/s on this 2-core machine.

use std::time::Duration;

use burn::tensor::Device;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use hrlnav::rl::replay::ReplayBuffer;
use hrlnav::rl::td3::{Td3, Td3Config};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

fn filled_replay(n: usize) -> ReplayBuffer {
    let mut rng = Pcg64Mcg::seed_from_u64(0);
    let mut replay = ReplayBuffer::new(n, 3, 1);
    let mut draw = |len: usize| (0..len).map(|_| rng.random_range(-1.0f32..1.0)).collect::<Vec<_>>();
    let (obs, action, reward, next_obs) = (draw(3 * n), draw(n), draw(n), draw(3 * n));
    replay.push(&obs, &action, &reward, &next_obs, &vec![false; n]);
    replay
}

fn td3_update(c: &mut Criterion) {
    let replay = filled_replay(10_000);
    let mut group = c.benchmark_group("td3_update_batch256_flex");
    group.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(3));
    group.throughput(Throughput::Elements(1));
    for hidden in [[64, 64], [256, 256], [400, 300]] {
        let cfg = Td3Config { hidden: hidden.to_vec(), ..Td3Config::default() };
        let mut agent = Td3::new(cfg, 3, 1, &Device::flex(), 0);
        let name = format!("{}-{}", hidden[0], hidden[1]);
        group.bench_with_input(BenchmarkId::from_parameter(name), &hidden, |b, _| b.iter(|| agent.update(&replay)));
    }
    group.finish();
}

criterion_group!(benches, td3_update);
criterion_main!(benches);
