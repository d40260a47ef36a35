//! The honest env-steps-per-second benchmark behind `hrlnav bench`: random actions, full
//! steps (kinematics, lidar, far and near grids, autoreset), after a short warm-up.

use std::time::{Duration, Instant};

use anyhow::Result;
use serde::Serialize;

use crate::agent::Policy;
use crate::agent::random::RandomWalker;
use crate::eval::SimChoice;
use crate::gpu::AdapterReport;
use crate::sim::sensor::gpu::GridReadback;
use crate::sim::{Action, VecEnv};
use crate::vae::{GridEncoder, GridKind, TrainedVae};

/// Untimed steps before measuring (first-touch allocations, caches, thread pool).
const WARMUP_STEPS: usize = 5;

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub backend: String,
    pub env: String,
    pub envs: usize,
    pub beams: usize,
    pub far_grid: u32,
    pub near_grid: u32,
    pub steps: usize,
    pub threads: usize,
    pub wall_s: f64,
    pub env_steps_per_sec: f64,
    pub rays_per_sec: f64,
    pub episodes: usize,
    /// Wall seconds per phase; they add up to about `wall_s`.
    pub kinematics_s: f64,
    pub raycast_s: f64,
    pub grids_s: f64,
    /// Device results copied into host observations (GPU backend).
    pub readback_s: f64,
    pub reset_s: f64,
    /// The GPU adapter, for the GPU backend.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adapter: Option<AdapterReport>,
    /// Whether scans and grids were copied to host memory every step.
    pub host_observations: bool,
    /// With an encoder: its grid, seconds spent encoding every env's grid after every step
    /// (included in `wall_s`), and its rate next to the simulator's alone.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub encoder: Option<EncoderTiming>,
}

#[derive(Debug, Clone, Serialize)]
pub struct EncoderTiming {
    pub grid: &'static str,
    pub latent: usize,
    pub encode_s: f64,
    pub encoded_grids_per_sec: f64,
    /// Env steps per second of the simulator alone (`wall_s − encode_s`).
    pub sim_env_steps_per_sec: f64,
}

/// What `hrlnav bench` measures.
#[derive(Debug, Clone, Default)]
pub struct BenchRequest {
    pub sim: SimChoice,
    /// Envs, steps and seed; default to the config's `[bench]`.
    pub envs: Option<u32>,
    pub steps: Option<u32>,
    pub seed: Option<u64>,
    /// GPU backend: leave scans and grids in device memory, as for a learner on the same
    /// device, instead of copying them into host observations.
    pub device_grids: bool,
    /// Also encode every env's grid after every step with this grid's VAE encoder (on the
    /// CPU): the shipped one, or the `vae.bpk` in `encoder_weights`.
    pub encoder: Option<GridKind>,
    pub encoder_weights: Option<std::path::PathBuf>,
}

/// `hrlnav bench`: [`run`] on the simulator and encoder `req` names.
pub fn bench(req: &BenchRequest) -> Result<BenchReport> {
    let (cfg, kind) = req.sim.load()?;
    anyhow::ensure!(!(req.device_grids && req.encoder.is_some()), "--encoder reads host grids; leave out --device-grids");
    let device = burn::tensor::Device::flex();
    let encoder = match (req.encoder, &req.encoder_weights) {
        (Some(g), Some(path)) => {
            let trained = TrainedVae::load(path, &device)?;
            anyhow::ensure!(trained.grid == g, "{} holds the {} VAE, not the {} one", path.display(), trained.grid.name(), g.name());
            Some(GridEncoder::new(trained, &device))
        }
        (Some(g), None) => Some(GridEncoder::shipped(g, &device)?),
        (None, _) => None,
    };
    let readback = if req.device_grids { GridReadback::Device } else { GridReadback::Host };
    let mut env = VecEnv::open(&cfg, kind, req.envs.unwrap_or(cfg.bench.envs) as usize, readback)?;
    let steps = req.steps.unwrap_or(cfg.bench.steps) as usize;
    run(&mut env, kind.name(), steps, req.seed.unwrap_or(cfg.bench.seed), !req.device_grids, encoder.as_ref())
}

/// Steps `env` `steps` times with a seeded random walker and reports the rate; with
/// `encoder`, also encodes every env's grid after every step, as the agents do.
pub fn run(env: &mut VecEnv, env_name: &str, steps: usize, seed: u64, host_observations: bool, encoder: Option<&GridEncoder>) -> Result<BenchReport> {
    let n = env.len();
    let mut policy = RandomWalker::new(env.robot(), seed);
    let mut actions = vec![Action::default(); n];
    env.reset(seed)?;
    for _ in 0..WARMUP_STEPS {
        policy.act(env.obs(), &mut actions);
        env.step(&actions)?;
    }
    env.take_timing();
    let mut episodes = 0;
    let mut encode = Duration::ZERO;
    let t0 = Instant::now();
    for _ in 0..steps {
        policy.act(env.obs(), &mut actions);
        episodes += env.step(&actions)?.final_obs.env.len();
        if let Some(e) = encoder {
            let t = Instant::now();
            std::hint::black_box(e.encode_all(env.obs()));
            encode += t.elapsed();
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let t = env.take_timing();
    let spec = env.spec();
    let env_steps = (n * steps) as f64;
    Ok(BenchReport {
        backend: env.backend_name(),
        env: env_name.to_string(),
        envs: n,
        beams: spec.lidar.beams as usize,
        far_grid: spec.far.size,
        near_grid: spec.near.size,
        steps,
        threads: rayon::current_num_threads(),
        wall_s: wall,
        env_steps_per_sec: env_steps / wall,
        rays_per_sec: env_steps * spec.lidar.beams as f64 / wall,
        episodes,
        kinematics_s: t.kinematics.as_secs_f64(),
        raycast_s: t.raycast.as_secs_f64(),
        grids_s: t.grids.as_secs_f64(),
        readback_s: t.readback.as_secs_f64(),
        reset_s: t.reset.as_secs_f64(),
        adapter: env.adapter(),
        host_observations,
        encoder: encoder.map(|e| EncoderTiming {
            grid: e.grid.name(),
            latent: e.latent(),
            encode_s: encode.as_secs_f64(),
            encoded_grids_per_sec: env_steps / encode.as_secs_f64(),
            sim_env_steps_per_sec: env_steps / (wall - encode.as_secs_f64()),
        }),
    })
}

impl BenchReport {
    pub fn table(&self) -> String {
        let pct = |s: f64| 100.0 * s / self.wall_s;
        let mut t = format!(
            "{} | {} | {} envs x {} steps | {} beams, grids {}² + {}²\n  env steps/s  {:.0}\n  rays/s       {:.3e}\n  kinematics   {:.1}%\
                \n  raycast      {:.1}%\n  grids        {:.1}%\n  readback     {:.1}%\n  reset        {:.1}%  ({} episodes ended)",
            self.backend,
            self.env,
            self.envs,
            self.steps,
            self.beams,
            self.far_grid,
            self.near_grid,
            self.env_steps_per_sec,
            self.rays_per_sec,
            pct(self.kinematics_s),
            pct(self.raycast_s),
            pct(self.grids_s),
            pct(self.readback_s),
            pct(self.reset_s),
            self.episodes
        );
        if let Some(e) = &self.encoder {
            t += &format!(
                "\n  encode       {:.1}%  ({} encoder, latent {}: {:.0} grids/s; simulator alone {:.0} env steps/s)",
                pct(e.encode_s),
                e.grid,
                e.latent,
                e.encoded_grids_per_sec,
                e.sim_env_steps_per_sec
            );
        }
        t
    }
}
