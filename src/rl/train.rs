//! [`Trainer`]: TD3 on a batched [`Pendulum`], the algorithm's outer loop top to bottom.
//!
//! Each vec step: all N envs act in one forward pass (uniformly random actions until
//! `learning_starts` transitions are collected, then the actor plus Gaussian exploration
//! noise), the N transitions go into replay, and once more than `learning_starts` are
//! collected, `N · updates_per_step` gradient updates follow (Stable-Baselines3's order).
//!
//! Seeds ([`super::seeds`]): env `i` is seeded `seed + i`; the networks, minibatches and
//! target noise `seed + 2³²`; exploration `seed + 2·2³²`; evaluation envs `seed + 3·2³² + i`.
//!
//! A checkpoint ([`Trainer::save`]) holds everything needed to continue a run bit for bit, in
//! one burnpack file written atomically (temp file, then rename):
//!
//! | entry | content |
//! | --- | --- |
//! | tensors `nets`, `actor_optim`, `critic_optim` (u8) | the learner ([`Td3::entries`]) |
//! | tensors `replay.*` (f32) | the replay buffer's valid rows ([`ReplayBuffer::entries`]) |
//! | metadata `format` | [`FORMAT`] |
//! | metadata `config` | the [`TaskConfig`], JSON |
//! | metadata `state` | seed, step and update counters, replay head, the RNGs and the envs' state, JSON |

use std::path::Path;

use anyhow::{Context, Result, bail};
use burn::store::burn_pack::Writer;
use burn::tensor::Device;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use super::ActionBounds;
use super::collect::{CollectConfig, accept_td3_spelling};
use super::noise::explore;
use super::pendulum::{self, Pendulum};
use super::replay::ReplayBuffer;
use super::seeds::{self, EVALUATION, EXPLORATION, LEARNER};
use super::td3::{Td3, Td3Config};
use crate::fsutil::{read_burnpack, write_atomic};

/// The embedded defaults of `hrlnav td3 --task pendulum`.
pub const PENDULUM_TOML: &str = include_str!("../../configs/td3-pendulum.toml");

/// Value of a checkpoint's `format` metadata entry; other values are refused.
pub const FORMAT: &str = "hrlnav-td3-checkpoint/1";

/// A TD3 task's config file: the learner and the loop around it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    pub td3: Td3Config,
    pub collect: CollectConfig,
    pub train: TrainConfig,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Envs acting in one forward pass.
    pub envs: usize,
    /// Env transitions to collect in total, all envs together.
    pub steps: u64,
    /// Deterministic evaluation episodes after training.
    pub eval_episodes: usize,
}

impl TaskConfig {
    /// The Pendulum defaults, overridden by the TOML file at `path` when given.
    pub fn load_pendulum(path: Option<&Path>) -> Result<Self> {
        let origin = path.map_or("<embedded defaults>".into(), |p| p.display().to_string());
        let text = match path {
            Some(p) => crate::config::read_config_file(p)?,
            None => String::new(),
        };
        let mut user: toml::Table = text.parse().map_err(|e| anyhow::anyhow!("{origin}: invalid TOML: {e}"))?;
        accept_td3_spelling(&mut user);
        let cfg: Self = crate::config::parse_over_defaults(PENDULUM_TOML, &toml::to_string(&user)?, &origin)?;
        cfg.validate().map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
        Ok(cfg)
    }

    /// The config a checkpoint saved (JSON), in either spelling ([`accept_td3_spelling`]).
    fn from_saved(json: &str) -> Result<Self> {
        let mut table = toml::Table::try_from(serde_json::from_str::<serde_json::Value>(json)?)?;
        accept_td3_spelling(&mut table);
        Ok(table.try_into()?)
    }

    pub fn validate(&self) -> Result<()> {
        self.td3.validate()?;
        self.collect.validate()?;
        anyhow::ensure!(self.train.envs > 0, "field `train.envs` must be >= 1");
        anyhow::ensure!(self.train.eval_episodes > 0, "field `train.eval_episodes` must be >= 1");
        Ok(())
    }
}

pub struct Trainer {
    cfg: TaskConfig,
    seed: u64,
    env: Pendulum,
    replay: ReplayBuffer,
    agent: Td3,
    /// Draws the random warm-up actions and the exploration noise.
    rng: Pcg64Mcg,
    /// Env transitions collected so far, all envs together.
    steps: u64,
    bounds: ActionBounds,
}

/// The non-tensor state of a checkpoint, JSON.
#[derive(Serialize, Deserialize)]
struct State {
    seed: u64,
    steps: u64,
    updates: u64,
    replay_head: usize,
    replay_len: usize,
    agent_rng: Pcg64Mcg,
    explore_rng: Pcg64Mcg,
    env: Pendulum,
}

impl Trainer {
    /// A fresh run on `device` (a plain device such as `Device::flex()`).
    pub fn new(cfg: TaskConfig, seed: u64, device: &Device) -> Result<Self> {
        cfg.validate()?;
        let agent = Td3::new(cfg.td3.clone(), pendulum::OBS_DIM, pendulum::ACT_DIM, device, seeds::stream(seed, LEARNER));
        Ok(Self {
            env: Pendulum::new(cfg.train.envs, seed),
            replay: ReplayBuffer::new(cfg.collect.buffer_size, pendulum::OBS_DIM, pendulum::ACT_DIM),
            agent,
            rng: Pcg64Mcg::seed_from_u64(seeds::stream(seed, EXPLORATION)),
            steps: 0,
            bounds: pendulum_bounds(),
            seed,
            cfg,
        })
    }

    pub fn config(&self) -> &TaskConfig {
        &self.cfg
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Env transitions collected so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    pub fn agent(&self) -> &Td3 {
        &self.agent
    }

    pub fn replay(&self) -> &ReplayBuffer {
        &self.replay
    }

    /// Collects and learns until at least `until` env transitions are collected.
    pub fn train(&mut self, until: u64) {
        let cfg = &self.cfg.collect;
        let (n, a) = (self.env.len(), pendulum::ACT_DIM);
        let mut actions = vec![0.0f32; n * a];
        let mut torques = vec![0.0f32; n * a];
        while self.steps < until {
            let obs = self.env.obs().to_vec();
            let warm_up = self.steps < cfg.learning_starts as u64;
            if !warm_up {
                self.agent.act(&obs, &mut actions);
            }
            for row in actions.chunks_exact_mut(a) {
                explore(&mut self.rng, row, warm_up, None, cfg.exploration_noise);
            }
            self.bounds.to_env(&actions, &mut torques);
            let out = self.env.step(&torques);
            self.replay.push(&obs, &actions, out.reward, out.next_obs, out.terminated);
            self.steps += n as u64;
            if self.steps > cfg.learning_starts as u64 {
                for _ in 0..n * cfg.updates_per_step {
                    self.agent.update(&self.replay);
                }
            }
        }
    }

    /// Mean return of `episodes` deterministic episodes on fresh envs (all in one batch).
    pub fn evaluate(&self, episodes: usize) -> EvalResult {
        let mut env = Pendulum::new(episodes, seeds::stream(self.seed, EVALUATION));
        let a = pendulum::ACT_DIM;
        let (mut actions, mut torques) = (vec![0.0f32; episodes * a], vec![0.0f32; episodes * a]);
        let mut returns: Vec<Option<f64>> = vec![None; episodes];
        while returns.iter().any(Option::is_none) {
            self.agent.act(env.obs(), &mut actions);
            self.bounds.to_env(&actions, &mut torques);
            let out = env.step(&torques);
            for (r, done) in returns.iter_mut().zip(out.episode_return) {
                if r.is_none() {
                    *r = *done;
                }
            }
        }
        let returns: Vec<f64> = returns.into_iter().flatten().collect();
        let mean = returns.iter().sum::<f64>() / episodes as f64;
        let std = (returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / episodes as f64).sqrt();
        EvalResult { mean_return: mean, std_return: std }
    }

    /// Writes this run to the checkpoint `path` atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        let r = &self.replay;
        let state = State {
            seed: self.seed,
            steps: self.steps,
            updates: self.agent.updates(),
            replay_head: r.head(),
            replay_len: r.len(),
            agent_rng: self.agent.rng().clone(),
            explore_rng: self.rng.clone(),
            env: self.env.clone(),
        };
        let tensors = [self.agent.entries("")?, r.entries("")].concat();
        let packed = Writer::new(tensors)
            .with_metadata("format", FORMAT)
            .with_metadata("config", &serde_json::to_string(&self.cfg)?)
            .with_metadata("state", &serde_json::to_string(&state)?)
            .into_bytes()
            .context("cannot encode the checkpoint")?;
        write_atomic(path, &packed)
    }

    /// Reads a checkpoint written by [`Self::save`]; the run continues on `device`. Every
    /// error names `path`.
    pub fn load(path: &Path, device: &Device) -> Result<Self> {
        Self::read(path, device).with_context(|| format!("cannot resume from checkpoint {}", path.display()))
    }

    fn read(path: &Path, device: &Device) -> Result<Self> {
        let raw = std::fs::read(path).context("cannot read the file")?;
        let reader = read_burnpack(raw, FORMAT)?;
        let meta = |key: &str| reader.metadata().get(key).with_context(|| format!("no `{key}` entry"));
        let cfg: TaskConfig = TaskConfig::from_saved(meta("config")?).context("invalid `config` entry")?;
        let state: State = serde_json::from_str(meta("state")?).context("invalid `state` entry")?;
        let mut trainer = Self::new(cfg, state.seed, device)?;
        trainer.agent.restore(&reader, "", state.updates, state.agent_rng)?;
        trainer.replay.restore(&reader, "", state.replay_len, state.replay_head)?;
        trainer.rng = state.explore_rng;
        trainer.steps = state.steps;
        if state.env.len() != trainer.cfg.train.envs {
            bail!("{} envs saved, config says {}", state.env.len(), trainer.cfg.train.envs);
        }
        trainer.env = state.env;
        Ok(trainer)
    }
}

/// Returns of deterministic evaluation episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EvalResult {
    pub mean_return: f64,
    /// Population standard deviation (as Stable-Baselines3's `evaluate_policy`).
    pub std_return: f64,
}

fn pendulum_bounds() -> ActionBounds {
    ActionBounds::new(vec![-pendulum::MAX_TORQUE as f32], vec![pendulum::MAX_TORQUE as f32])
}

/// What `hrlnav td3 --task pendulum` trains.
#[derive(Debug, Clone, Default)]
pub struct Td3Request {
    /// TOML file overriding any subset of the task's embedded defaults (a new run only).
    pub config: Option<std::path::PathBuf>,
    /// Seed of a new run.
    pub seed: u64,
    /// Continue the run saved in this checkpoint (its config and seed apply).
    pub resume: Option<std::path::PathBuf>,
    /// Env transitions in total, all envs together, the checkpoint's included; defaults to
    /// `train.steps`.
    pub steps: Option<u64>,
    /// Write a checkpoint here at the end, and every `checkpoint_every` steps.
    pub checkpoint: Option<std::path::PathBuf>,
    pub checkpoint_every: Option<u64>,
    /// Hide the progress bar.
    pub quiet: bool,
}

/// `hrlnav td3 --task pendulum`: trains a new or resumed run on `device` to `steps`,
/// checkpointing as asked, and evaluates it.
pub fn run_pendulum(req: &Td3Request, device: &Device) -> Result<Td3Report> {
    let mut trainer = match &req.resume {
        Some(path) => Trainer::load(path, device)?,
        None => Trainer::new(TaskConfig::load_pendulum(req.config.as_deref())?, req.seed, device)?,
    };
    let total = req.steps.unwrap_or(trainer.config().train.steps);
    let (start_steps, start_updates) = (trainer.steps(), trainer.agent().updates());
    let bar = if req.quiet { indicatif::ProgressBar::hidden() } else { crate::progress::bar(total, "steps") };
    let chunk = req.checkpoint_every.unwrap_or(1000).max(1);
    let t0 = std::time::Instant::now();
    while trainer.steps() < total {
        trainer.train(total.min(trainer.steps() + chunk));
        bar.set_position(trainer.steps());
        if let (Some(path), Some(_)) = (&req.checkpoint, req.checkpoint_every) {
            trainer.save(path)?;
        }
    }
    let wall_s = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    if let Some(path) = &req.checkpoint {
        trainer.save(path)?;
    }
    let eval = trainer.evaluate(trainer.config().train.eval_episodes);
    let updates = trainer.agent().updates() - start_updates;
    Ok(Td3Report {
        task: "pendulum".into(),
        steps: trainer.steps(),
        steps_this_run: trainer.steps() - start_steps,
        seed: trainer.seed(),
        mean_return: eval.mean_return,
        std_return: eval.std_return,
        eval_episodes: trainer.config().train.eval_episodes,
        wall_s,
        updates,
        updates_per_sec: updates as f64 / wall_s,
        hidden: trainer.config().td3.hidden.clone(),
        envs: trainer.config().train.envs,
    })
}

/// What `hrlnav td3` prints. `wall_s` and `updates_per_sec` cover this run's training
/// (collection and updates, not the evaluation), as the Stable-Baselines3 peer measures.
#[derive(Debug, Clone, Serialize)]
pub struct Td3Report {
    pub task: String,
    /// Env transitions collected in total (including a resumed checkpoint's).
    pub steps: u64,
    pub steps_this_run: u64,
    pub seed: u64,
    pub mean_return: f64,
    pub std_return: f64,
    pub eval_episodes: usize,
    pub wall_s: f64,
    /// Gradient updates in this run.
    pub updates: u64,
    pub updates_per_sec: f64,
    pub hidden: Vec<usize>,
    pub envs: usize,
}

impl Td3Report {
    /// A readable summary.
    pub fn table(&self) -> String {
        format!(
            "td3 {} seed {}: {} steps, return {:.1} ± {:.1} over {} episodes\ntraining {:.1} s, {} updates, {:.1} updates/s (hidden {:?}, {} envs)",
            self.task,
            self.seed,
            self.steps,
            self.mean_return,
            self.std_return,
            self.eval_episodes,
            self.wall_s,
            self.updates,
            self.updates_per_sec,
            self.hidden,
            self.envs
        )
    }
}
