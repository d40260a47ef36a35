//! One full simulator step (kinematics, 360-beam lidar, far and near grids, autoreset) at
//! 1, 64, 1024 and 4096 envs in mazes, on the CPU backend. Throughput is in env steps.

use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use hrlnav::agent::Policy;
use hrlnav::agent::random::RandomWalker;
use hrlnav::config::{Config, WorldKind};
use hrlnav::sim::{Action, VecEnv};

fn env_step(c: &mut Criterion) {
    let cfg = Config::default();
    let mut group = c.benchmark_group("env_step_mazes_cpu");
    group.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(3));
    for n in [1usize, 64, 1024, 4096] {
        let mut env = VecEnv::cpu(&cfg, WorldKind::Mazes, n).unwrap();
        let mut policy = RandomWalker::new(env.robot(), 0);
        let mut actions = vec![Action::default(); n];
        env.reset(0).unwrap();
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                policy.act(env.obs(), &mut actions);
                env.step(&actions).unwrap().final_obs.env.len()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, env_step);
criterion_main!(benches);
