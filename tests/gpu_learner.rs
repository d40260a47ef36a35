//! Learners on the simulator's GPU (`hrlnav train --device gpu`): a TD3 update on Burn's wgpu
//! backend agrees with the same update on `flex`; the grids the GPU sensor keeps on the
//! device encode, through the env's autoreset, to the latents the CPU reference reads back;
//! and a tiny run on the GPU checkpoints, resumes and is evaluated. On lavapipe Burn is
//! ~19× slower than `flex`, so every run here is tiny.

mod common;

use burn::tensor::Device;
use common::{gpu_or_skip, hrlnav, scratch};
use hrlnav::config::{Config, WorldKind};
use hrlnav::rl::replay::ReplayBuffer;
use hrlnav::rl::td3::{Td3, Td3Config};
use hrlnav::sim::sensor::SensorSpec;
use hrlnav::sim::sensor::gpu::{GpuSensor, GridReadback};
use hrlnav::sim::{Action, VecEnv};
use hrlnav::vae::{GridEncoder, GridKind};
use rand::{Rng, SeedableRng};

/// Largest absolute difference, and the largest magnitude, of two parameter vectors.
fn max_diff(a: &[f32], b: &[f32]) -> (f32, f32) {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).fold((0.0f32, 0.0f32), |(d, m), (x, y)| (d.max((x - y).abs()), m.max(x.abs())))
}

/// Same seed (so the same initial weights, minibatch indices and smoothing noise), same
/// replay (on the GPU gathered from its device copy): after 4 updates (2 of them stepping the actor and the targets) every parameter
/// agrees within 1e-4 and the critic losses within 1e-3 relative (f32 summation order
/// differs between the backends' kernels).
#[test]
fn gpu_td3_update_agrees_with_flex() {
    let Some(ctx) = gpu_or_skip("gpu_td3_update_agrees_with_flex") else { return };
    let cfg = Td3Config { hidden: vec![32, 32], batch_size: 64, ..Td3Config::default() };
    let (obs_dim, act_dim) = (6, 2);
    let mut replay = ReplayBuffer::new(256, obs_dim, act_dim);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    for _ in 0..256 {
        let mut v = |k: usize| (0..k).map(|_| rng.random_range(-1.0f32..1.0)).collect::<Vec<_>>();
        let (o, a, n, r) = (v(obs_dim), v(act_dim), v(obs_dim), v(1));
        replay.push(&o, &a, &r, &n, &[r[0] > 0.8]);
    }
    let gpu = ctx.burn_device().unwrap();
    let mut on_flex = Td3::new(cfg.clone(), obs_dim, act_dim, &Device::flex(), 11);
    let mut on_gpu = Td3::new(cfg, obs_dim, act_dim, &gpu, 11);
    // As in training on the GPU: minibatches gathered from a copy of the replay on the device.
    on_gpu.keep_replay_on_device();
    assert_eq!(on_flex.parameters(), on_gpu.parameters(), "the same initial weights");
    for k in 0..4 {
        let (lf, lg) = (on_flex.update(&replay).read(), on_gpu.update(&replay).read());
        assert!((lf.critic - lg.critic).abs() <= 1e-3 * lf.critic.abs().max(1e-3), "update {k}: critic loss {} vs {}", lf.critic, lg.critic);
        assert_eq!(lf.actor.is_some(), lg.actor.is_some());
    }
    let (diff, scale) = max_diff(&on_flex.parameters(), &on_gpu.parameters());
    assert!(diff < 1e-4, "parameters differ by {diff} (largest {scale})");
    let initial = Td3::new(on_flex.config().clone(), obs_dim, act_dim, &Device::flex(), 11);
    assert!(max_diff(&on_flex.parameters(), &initial.parameters()).0 > 10.0 * diff, "the updates moved the weights more than the backends differ");
}

/// 6 rooms envs on the GPU sensor with grids left on the device, beside the CPU reference:
/// the far and near latents of the current observation and of the observations the steps
/// led to (final ones spliced in where an episode ended) agree with the host grids'.
#[test]
fn gpu_device_grids_encode_like_the_host_grids_through_autoreset() {
    let Some(ctx) = gpu_or_skip("gpu_device_grids_encode_like_the_host_grids_through_autoreset") else { return };
    let mut cfg = Config::default();
    cfg.episode.max_steps_rooms = 6; // episodes end (time out) within the test
    let n = 6;
    let sensor = GpuSensor::new(SensorSpec::from_config(&cfg).unwrap(), ctx.clone(), GridReadback::Scans).unwrap();
    let mut on_gpu = VecEnv::new(&cfg, WorldKind::Rooms, n, Box::new(sensor)).unwrap();
    let mut on_cpu = VecEnv::cpu(&cfg, WorldKind::Rooms, n).unwrap();
    on_gpu.reset(21).unwrap();
    on_cpu.reset(21).unwrap();
    let burn = ctx.burn_device().unwrap();
    let encoders = |device: &Device| [GridKind::Far, GridKind::Near].map(|k| GridEncoder::shipped(k, device).unwrap());
    let (gpu_enc, cpu_enc) = (encoders(&burn), encoders(&Device::flex()));
    let close = |a: &[f32], b: &[f32], what: &str| {
        let (d, _) = max_diff(a, b);
        assert!(d < 1e-3, "{what}: latents differ by {d}");
    };
    let rows = [1, 4, 5];
    let mut ended = 0;
    for step in 0..8 {
        let actions: Vec<Action> = (0..n).map(|i| Action { v: 0.1 + 0.05 * i as f32, omega: 0.3 * (step as f32 - 3.0) }).collect();
        let (g, c) = (on_gpu.step(&actions).unwrap(), on_cpu.step(&actions).unwrap());
        assert!(g.obs.device.is_some(), "grids stay on the device");
        let (d, _) = max_diff(&g.obs.ranges, &c.obs.ranges);
        assert!(d < 1e-4, "step {step}: the scans read back differ from the CPU's by {d} m");
        ended += c.final_obs.env.len();
        let (gn, cn) = (g.next_obs(), c.next_obs());
        for k in 0..2 {
            close(&gpu_enc[k].encode_rows(g.obs, &rows), &cpu_enc[k].encode_rows(c.obs, &rows), &format!("step {step}, grid {k}, current"));
            close(&gpu_enc[k].encode_rows(&gn, &rows), &cpu_enc[k].encode_rows(&cn, &rows), &format!("step {step}, grid {k}, next"));
            close(&gpu_enc[k].encode_all(&g.final_obs.obs), &cpu_enc[k].encode_all(&c.final_obs.obs), &format!("step {step}, grid {k}, final"));
        }
    }
    assert!(ended >= n, "every episode ended at least once ({ended} ends)");
}

/// `hrlnav train --device gpu` on 4 envs with tiny nets: the hierarchy's run records its
/// device, checkpoints, resumes (on the GPU again) to a later end, and `eval` reads it; the
/// flat agent trains there too.
#[test]
fn gpu_training_run_checkpoints_resumes_and_is_evaluated() {
    if gpu_or_skip("gpu_training_run_checkpoints_resumes_and_is_evaluated").is_none() {
        return;
    }
    let dir = scratch("gpu_learner", "run");
    let cfg = dir.join("tiny.toml");
    let layer = |hidden: usize, starts: usize, batch: usize| format!("hidden = [{hidden}]\nlearning_starts = {starts}\nbatch_size = {batch}\n");
    let text = format!(
        "agent = \"hrl\"\n[world]\nkind = \"rooms\"\n[train]\nenvs = 4\nsteps = 200\nseed = 1\ncheckpoint_every = 100\nlog_every = 100\n\
         [hrl]\nl2_lidar_sectors = 8\nl2_target_sectors = true\nl3_target_sectors = 8\nshield_margin = 0.03\n[hrl.p3]\nbatch_size = 16\n\
         [hrl.l1]\n{}[hrl.l2]\n{}[hrl.l3]\n{}",
        layer(16, 40, 16),
        layer(16, 12, 8),
        layer(16, 4, 4)
    );
    std::fs::write(&cfg, text).unwrap();
    let run = dir.join("run");
    let out = hrlnav(&["train", "--config", cfg.to_str().unwrap(), "--out", run.to_str().unwrap(), "--device", "gpu"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let recorded = hrlnav::train::RunConfig::load(&run.join("config.toml")).unwrap();
    assert_eq!(recorded.run.train.device, hrlnav::train::device::DeviceKind::Gpu);
    let updates = common::metric_column(&run, "l1_updates_per_sec");
    assert!(updates.iter().any(|&u| u > 0.0), "L1 learnt on the GPU: {updates:?}");
    let out = hrlnav(&["train", "--resume", run.to_str().unwrap(), "--steps", "300"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(common::metric_steps(&run), vec![100, 200, 300]);
    let out = hrlnav(&["eval", "--agent", "hrl", "--run", run.to_str().unwrap(), "--trials", "2", "--seed", "2000000", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["trials"], 2);
    assert!(report["success"].as_f64().is_some_and(|s| (0.0..=1.0).contains(&s)), "{report}");

    // The flat agent runs the same way.
    let flat_cfg = dir.join("flat.toml");
    let text = "agent = \"flat\"\n[world]\nkind = \"rooms\"\n[train]\nenvs = 4\nsteps = 200\ncheckpoint_every = 100\nlog_every = 100\n\
                [td3]\nhidden = [16]\nlearning_starts = 50\nbatch_size = 16\n[flat]\nlidar_sectors = 8\n";
    std::fs::write(&flat_cfg, text).unwrap();
    let flat = dir.join("flat");
    let out = hrlnav(&["train", "--config", flat_cfg.to_str().unwrap(), "--out", flat.to_str().unwrap(), "--device", "gpu"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(common::metric_column(&flat, "updates_per_sec").iter().any(|&u| u > 0.0), "the flat agent learnt on the GPU");
    let out = hrlnav(&["eval", "--agent", "flat", "--run", flat.to_str().unwrap(), "--trials", "2", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}
