//! [`FlatTrainer`]: TD3 for the flat agent on N parallel envs, top to bottom.
//!
//! Each vec step: the far grids of all N envs go through the frozen encoder once, the actor
//! acts for all of them (uniformly random actions before `collect.learning_starts` transitions,
//! then with Gaussian exploration noise), the simulator steps and autoresets, and the N
//! transitions enter replay with the latents, never the grids. A finished env's transition
//! ends in its final observation (encoded separately); `terminated` (target or collision)
//! stops bootstrapping, a time-out does not. Then `N · updates_per_step` updates follow.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use super::device::TrainDevice;
use super::{Curriculum, MetricsRow, RunConfig, RunFiles, RunTrainer, Window, learning_curves, metrics_csv, write_run_files};
use crate::agent::flat::{ACT_DIM, FlatObserver, action_bounds, to_actions};
use crate::agent::shield::Shield;
use crate::rl::ActionBounds;
use crate::rl::noise::{EnvNoise, explore};
use crate::rl::replay::ReplayBuffer;
use crate::rl::seeds::{self, EXPLORATION, LEARNER};
use crate::rl::td3::Td3;
use crate::run::{FLAT_POLICY_FORMAT, RunFolder, encoder_file};
use crate::sim::{Action, VecEnv};
use crate::vae::{GridEncoder, GridKind};

/// Value of the checkpoint's `format` metadata entry.
pub const FORMAT: &str = "hrlnav-flat-checkpoint/1";

/// The non-tensor state of a checkpoint, JSON.
#[derive(Serialize, Deserialize)]
struct State {
    steps: u64,
    episodes: u64,
    updates: u64,
    replay_head: usize,
    replay_len: usize,
    agent_rng: Pcg64Mcg,
    explore_rng: Pcg64Mcg,
    curriculum: Curriculum,
    log: Vec<MetricsRow>,
    resumes: u64,
    wall_s: f64,
}

pub struct FlatTrainer {
    pub cfg: RunConfig,
    env: VecEnv,
    encoder: GridEncoder,
    encoder_bytes: Vec<u8>,
    pub agent: Td3,
    replay: ReplayBuffer,
    bounds: ActionBounds,
    observer: FlatObserver,
    /// The safety filter the run trains behind ([`crate::run::RunSections::filter`]).
    shield: Option<Shield>,
    /// Warm-up actions and exploration noise.
    rng: Pcg64Mcg,
    /// Exploration noise std per env.
    noise: EnvNoise,
    pub steps: u64,
    pub episodes: u64,
    pub curriculum: Curriculum,
    pub log: Vec<MetricsRow>,
    window: Window,
    window_start: Instant,
    /// Wall seconds of training before this process (resumed runs).
    wall_before: f64,
    started: Instant,
    resumes: u64,
    /// Current observations `[N, observer.dim(z)]` and returns so far per env.
    obs: Vec<f32>,
    returns: Vec<f32>,
}

impl FlatTrainer {
    /// A fresh run with the far encoder in `encoder_weights` (a weights file's bytes), on
    /// `device`.
    pub fn new(cfg: RunConfig, encoder_weights: Vec<u8>, device: &TrainDevice) -> Result<Self> {
        Self::start(cfg, encoder_weights, device, 0)
    }

    fn start(cfg: RunConfig, encoder_weights: Vec<u8>, device: &TrainDevice, resumes: u64) -> Result<Self> {
        let encoder = cfg.encoder(&encoder_weights, GridKind::Far, &device.burn)?;
        let t = &cfg.run.train;
        let env = cfg.training_env(device)?;
        let observer = cfg.run.flat.observer(&cfg.sim)?;
        let obs_dim = observer.dim(encoder.latent());
        let mut agent = Td3::new(cfg.run.td3.clone(), obs_dim, ACT_DIM, &device.burn, seeds::stream(t.seed, LEARNER));
        if device.gpu.is_some() {
            agent.keep_replay_on_device();
        }
        let curriculum = Curriculum::new(&cfg.run.schedule);
        let mut trainer = Self {
            replay: ReplayBuffer::new(cfg.run.collect.buffer_size, obs_dim, ACT_DIM),
            bounds: action_bounds(env.robot()),
            observer,
            shield: cfg.run.filter(None).agent_shield(&cfg.sim)?,
            rng: Pcg64Mcg::seed_from_u64(seeds::stream(t.seed, EXPLORATION)),
            noise: EnvNoise::new(t.envs, cfg.run.collect.exploration_noise, cfg.run.flat.exploration_noise_range),
            steps: 0,
            episodes: 0,
            curriculum,
            log: Vec::new(),
            window: Window::default(),
            window_start: Instant::now(),
            wall_before: 0.0,
            started: Instant::now(),
            resumes,
            obs: Vec::new(),
            returns: vec![0.0; t.envs],
            encoder,
            encoder_bytes: encoder_weights,
            agent,
            env,
            cfg,
        };
        trainer.reset_envs()?;
        Ok(trainer)
    }

    /// New episodes in every env: from `seed + i` at the start, from fresh seeds on resume
    /// ([`seeds::resumed`]).
    fn reset_envs(&mut self) -> Result<()> {
        let seed = seeds::resumed(self.cfg.run.train.seed, self.resumes);
        self.env.set_curriculum(self.curriculum.bound());
        let obs = self.env.reset(seed)?;
        let latents = self.encoder.encode_all(obs);
        self.observer.observe(&latents, obs, &mut self.obs);
        self.returns.fill(0.0);
        self.noise.draw_all(&mut self.rng);
        Ok(())
    }

    /// One vec step and its updates.
    fn vec_step(&mut self) -> Result<()> {
        let n = self.env.len();
        let collect = &self.cfg.run.collect;
        let mut normalized = vec![0.0f32; n * ACT_DIM];
        let warm_up = self.steps < collect.learning_starts as u64;
        if !warm_up {
            self.agent.act(&self.obs, &mut normalized);
        }
        for (i, a) in normalized.chunks_exact_mut(ACT_DIM).enumerate() {
            explore(&mut self.rng, a, warm_up, None, self.noise.std(i));
        }
        let mut actions = vec![Action::default(); n];
        to_actions(&normalized, &self.bounds, &mut actions);
        if let Some(shield) = &self.shield {
            shield.filter_all(self.env.obs(), &self.bounds, &mut actions, &mut normalized);
        }
        let v_max = self.env.robot().v_max;
        let act_reward = self.cfg.run.flat.act_reward;
        let t_sim = Instant::now();
        let out = self.env.step(&actions)?;
        self.window.sim_s += t_sim.elapsed().as_secs_f64();

        // r_env + r_act, episode bookkeeping and the curriculum.
        let reward: Vec<f32> = out.reward.iter().zip(&actions).map(|(r, a)| r + act_reward * a.v / v_max).collect();
        let mut moved = false;
        for (i, info) in out.info.iter().enumerate() {
            self.returns[i] += reward[i];
            if let Some(info) = info {
                self.window.episode(info, self.returns[i]);
                self.returns[i] = 0.0;
                self.episodes += 1;
                moved |= self.curriculum.record(info.success, &self.cfg.run.schedule);
                self.noise.draw(i, &mut self.rng);
            }
        }

        // Next observations; a finished env's transition ends in its final observation.
        let t_encode = Instant::now();
        let mut next = Vec::new();
        self.observer.observe(&self.encoder.encode_all(out.obs), out.obs, &mut next);
        let fin = out.final_obs;
        let next_for_replay = if fin.env.is_empty() {
            next.clone()
        } else {
            let mut last = Vec::new();
            self.observer.observe(&self.encoder.encode_all(&fin.obs), &fin.obs, &mut last);
            out.splice_final(&next, &last)
        };
        self.window.encode_s += t_encode.elapsed().as_secs_f64();
        self.replay.push(&self.obs, &normalized, &reward, &next_for_replay, out.terminated);
        self.obs = next;
        if moved {
            self.env.set_curriculum(self.curriculum.bound());
        }
        self.steps += n as u64;
        self.window.steps += n as u64;
        if self.steps >= collect.learning_starts as u64 {
            let t_learn = Instant::now();
            for _ in 0..n * collect.updates_per_step + self.cfg.run.flat.updates_per_vec_step {
                self.window.losses.push(self.agent.update(&self.replay));
                self.window.updates += 1;
            }
            self.window.learn_s += t_learn.elapsed().as_secs_f64();
        }
        Ok(())
    }

    /// Wall seconds of training so far, resumed runs included.
    pub fn wall_s(&self) -> f64 {
        self.wall_before + self.started.elapsed().as_secs_f64()
    }

    /// Writes every run file to `dir` atomically (see [`crate::run`]).
    fn save_files(&self, dir: &Path) -> Result<()> {
        let state = State {
            steps: self.steps,
            episodes: self.episodes,
            updates: self.agent.updates(),
            replay_head: self.replay.head(),
            replay_len: self.replay.len(),
            agent_rng: self.agent.rng().clone(),
            explore_rng: self.rng.clone(),
            curriculum: self.curriculum.clone(),
            log: self.log.clone(),
            resumes: self.resumes,
            wall_s: self.wall_s(),
        };
        write_run_files(
            dir,
            RunFiles {
                cfg: &self.cfg,
                encoders: &[(encoder_file(GridKind::Far), &self.encoder_bytes)],
                checkpoint: [self.agent.entries("")?, self.replay.entries("")].concat(),
                checkpoint_format: FORMAT,
                state: serde_json::to_string(&state)?,
                policy: self.agent.policy_entries("")?,
                policy_format: FLAT_POLICY_FORMAT,
                metrics_csv: metrics_csv(&self.log),
                curves: learning_curves(&super::curves::chart_title(&self.cfg), &self.log),
            },
        )
    }

    /// Continues the opened run folder `run`: its config, encoder and checkpoint; the envs start new
    /// episodes (those in progress at the checkpoint are lost with the steps after it).
    pub fn resume(run: RunFolder, device: &TrainDevice) -> Result<Self> {
        let checkpoint = run.checkpoint(FORMAT)?;
        let encoder = run.encoder(GridKind::Far, &device.burn)?;
        let state: State = checkpoint.state()?;
        let mut trainer = Self::start(run.cfg, encoder, device, state.resumes + 1)?;
        let ctx = || format!("cannot resume from checkpoint {}", checkpoint.path.display());
        trainer.agent.restore(&checkpoint.reader, "", state.updates, state.agent_rng).with_context(ctx)?;
        trainer.replay.restore(&checkpoint.reader, "", state.replay_len, state.replay_head).with_context(ctx)?;
        trainer.rng = state.explore_rng;
        // The resumed session's episodes are new: their noise comes from the run's stream.
        trainer.noise.draw_all(&mut trainer.rng);
        trainer.steps = state.steps;
        trainer.episodes = state.episodes;
        trainer.curriculum = state.curriculum;
        trainer.log = state.log;
        trainer.wall_before = state.wall_s;
        trainer.reset_envs()?;
        Ok(trainer)
    }
}

impl RunTrainer for FlatTrainer {
    fn cfg(&self) -> &RunConfig {
        &self.cfg
    }
    fn set_steps(&mut self, steps: u64) {
        self.cfg.run.train.steps = steps;
    }

    fn steps(&self) -> u64 {
        self.steps
    }

    fn step(&mut self) -> Result<()> {
        self.vec_step()
    }

    fn log_row(&mut self) {
        let row = self.window.row(self.steps, self.episodes, self.curriculum.max_geodesic, self.window_start.elapsed().as_secs_f64(), self.wall_s());
        self.log.push(row);
        self.window = Window::default();
        self.window_start = Instant::now();
    }

    fn rows(&self) -> Vec<&MetricsRow> {
        self.log.iter().collect()
    }

    fn save(&self, dir: &Path) -> Result<()> {
        self.save_files(dir)
    }

    fn episodes(&self) -> u64 {
        self.episodes
    }

    fn updates(&self) -> u64 {
        self.agent.updates()
    }

    fn wall_s(&self) -> f64 {
        FlatTrainer::wall_s(self)
    }

    fn exclude_wall(&mut self, d: std::time::Duration) {
        self.started += d;
    }
}
