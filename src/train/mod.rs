//! Training runs of the navigation agents: the run config, the curriculum, the metrics, the
//! run folder and the training loop, shared by the flat agent ([`flat`]) and the hierarchy
//! ([`hrl`]).
//!
//! A run config is one TOML file: the simulator's sections (`[world]`, `[reward]`,
//! `[episode]`, …) override `configs/default.toml`, and the run's own sections (`agent`,
//! `[td3]`, `[train]`, `[flat]`, `[hrl]`, `[schedule]`) override `configs/train.toml`. Both are
//! embedded; an unknown field or a bad value is an error naming the field and the file.
//!
//! A run folder holds:
//!
//! | file | content |
//! | --- | --- |
//! | `config.toml` | the resolved config (every field), what `--resume` and `eval --run` read |
//! | `encoder.bpk` | the frozen far VAE the run was trained with |
//! | `encoder-near.bpk` | the frozen near VAE (hierarchy only) |
//! | `checkpoint.bpk` | networks, Adam state, replay buffer, RNGs, counters, curriculum and metrics |
//! | `policy.bpk` | the networks alone (what `eval` and `render` load; small enough to commit) |
//! | `metrics.csv` | one row per `train.log_every` env steps (the hierarchy adds columns per layer) |
//! | `curves.png` | return and success rate over env steps, raw and Savitzky–Golay smoothed (the hierarchy adds each layer's reward and critic loss) |
//!
//! Every file is written atomically, at every `train.checkpoint_every` env steps and at the
//! end; a killed run loses only the steps after its last checkpoint.

pub mod flat;
pub mod hac;
pub mod hrl;

use std::collections::VecDeque;
use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use burn::store::burn_pack::Reader;
use burn::tensor::Device;

use crate::agent::hrl::HrlSettings;
use crate::config::{Config, CurriculumConfig, parse_over_defaults};
use crate::fsutil::read_burnpack;
use crate::render::chart::{Chart, Series, savitzky_golay};
use crate::rl::td3::Td3Config;
use crate::sim::sensor::gpu::GridReadback;
use crate::sim::sensor::open_backend;
use crate::sim::{EpisodeInfo, VecEnv};

/// Embedded defaults of the run sections.
pub const TRAIN_TOML: &str = include_str!("../../configs/train.toml");
/// Top-level keys that belong to the run rather than to the simulator.
const RUN_KEYS: [&str; 6] = ["agent", "td3", "train", "flat", "hrl", "schedule"];

/// Which agent a run trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum AgentKind {
    /// One TD3 actor over the far latent, velocity and last action (the paper's baseline).
    Flat,
    /// The three-layer hierarchy, TD3 on every layer.
    Hrl,
}

/// The run's own sections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSections {
    pub agent: AgentKind,
    pub td3: Td3Config,
    pub train: TrainSettings,
    pub flat: FlatSettings,
    pub hrl: HrlSettings,
    pub schedule: CurriculumSchedule,
}

impl RunSections {
    /// The safety filter margin the run's agent trains and acts with, if any.
    pub fn shield_margin(&self) -> Option<f32> {
        match self.agent {
            AgentKind::Flat => self.flat.shield_margin,
            AgentKind::Hrl => self.hrl.shield_margin,
        }
    }
}

/// `[train]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainSettings {
    /// Parallel envs; each vec step adds this many transitions.
    pub envs: usize,
    /// Env transitions in total, all envs together; `--steps` overrides.
    pub steps: u64,
    /// Env `i` starts seeded `seed + i`; networks `seed + 2³²`, exploration `seed + 2·2³²`.
    pub seed: u64,
    /// Env transitions between checkpoints (all run files are rewritten then).
    pub checkpoint_every: u64,
    /// Env transitions per row of `metrics.csv`.
    pub log_every: u64,
    /// Whether a collision ends a training episode (true: the paper's design). Beyond the
    /// paper, false: it costs `reward.collision` and stops the robot at the wall, the episode
    /// goes on, and the hierarchy's (sub)goal under it ends there. Evaluation always ends on
    /// a collision.
    #[serde(default = "collisions_end_episodes_default")]
    pub collisions_end_episodes: bool,
}

fn collisions_end_episodes_default() -> bool {
    true
}

/// `[flat]`: the flat agent's reward, as the top layer's: `r_env + r_act`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlatSettings {
    /// `r_act` per step at full forward speed: `r_act = act_reward · v / v_max`, the paper's
    /// "small reward correlating with the magnitude of the action, to emphasise doing anything".
    pub act_reward: f32,
    /// Beyond the paper: the commands pass [`crate::agent::shield::Shield`], which keeps the
    /// robot this far (m) from every wall return; leave out (the paper's design) for none.
    #[serde(default)]
    pub shield_margin: Option<f32>,
    /// Beyond the paper: the observation ends in the nearest lidar return of this many equal
    /// sectors ([`crate::agent::lidar_sectors`]); 0 (the paper's design, and runs from
    /// before this field) for none.
    #[serde(default)]
    pub lidar_sectors: usize,
    /// Those returns are cut to this range, m.
    #[serde(default = "crate::agent::default_lidar_range")]
    pub lidar_range: f32,
}

/// `[schedule]`: the paper's curriculum. Targets start close (a bound on the geodesic
/// start–target distance of new episodes) and the bound moves out by `increment` whenever
/// the success rate over the last `window` episodes reaches `success_threshold`; past
/// `release_at` the bound is dropped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurriculumSchedule {
    /// First bound, m; leave out for no curriculum.
    pub start_max_geodesic: Option<f32>,
    pub increment: f32,
    pub success_threshold: f64,
    pub window: usize,
    pub release_at: f32,
}

/// A complete run config.
#[derive(Debug, Clone)]
pub struct RunConfig {
    pub sim: Config,
    pub run: RunSections,
}

impl RunConfig {
    /// The `[train] envs` envs a trainer learns in: the configured sensor backend, grids read
    /// back to the host, collisions ending episodes or not as `[train]` says.
    pub fn training_env(&self) -> Result<VecEnv> {
        let sensor = open_backend(&self.sim, self.sim.sim.backend, GridReadback::Host)?;
        let mut env = VecEnv::new(&self.sim, self.sim.world.kind, self.run.train.envs, sensor)?;
        env.set_collisions_end_episodes(self.run.train.collisions_end_episodes);
        Ok(env)
    }

    /// Reads a run config file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read config file {}", path.display()))?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses `text` (named `origin` in errors) over both embedded defaults.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self> {
        let user: toml::Table = text.parse().map_err(|e| anyhow::anyhow!("{origin}: invalid TOML: {e}"))?;
        let (run, sim): (toml::Table, toml::Table) = user.into_iter().partition(|(k, _)| RUN_KEYS.contains(&k.as_str()));
        let sim = Config::from_toml_str(&toml::to_string(&sim)?, origin)?;
        let run: RunSections = parse_over_defaults(TRAIN_TOML, &toml::to_string(&run)?, origin)?;
        let cfg = Self { sim, run };
        cfg.validate().map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
        Ok(cfg)
    }

    pub fn validate(&self) -> Result<()> {
        self.run.td3.validate()?;
        self.run.hrl.validate()?;
        let (t, s) = (&self.run.train, &self.run.schedule);
        anyhow::ensure!(t.envs > 0, "field `train.envs` must be >= 1");
        anyhow::ensure!(t.checkpoint_every > 0, "field `train.checkpoint_every` must be >= 1");
        anyhow::ensure!(t.log_every > 0, "field `train.log_every` must be >= 1");
        anyhow::ensure!(s.window > 0, "field `schedule.window` must be >= 1");
        anyhow::ensure!(s.increment > 0.0, "field `schedule.increment` must be > 0");
        anyhow::ensure!((0.0..=1.0).contains(&s.success_threshold), "field `schedule.success_threshold` must be in [0, 1]");
        anyhow::ensure!(self.run.flat.shield_margin.is_none_or(|m| m >= 0.0), "field `flat.shield_margin` must be >= 0");
        anyhow::ensure!(self.run.flat.lidar_range > 0.0, "field `flat.lidar_range` must be > 0");
        Ok(())
    }

    /// Every field, as one TOML file that [`RunConfig::load`] reads back.
    pub fn to_toml(&self) -> Result<String> {
        let mut table = toml::Table::try_from(&self.sim)?;
        table.extend(toml::Table::try_from(&self.run)?);
        Ok(format!("# Resolved run config: every field, as this run used it.\n{}", toml::to_string(&table)?))
    }
}

/// A run folder's config and the reader of its `file` (of format `format`); errors name
/// the file.
pub fn open_run(dir: &Path, file: &str, format: &str) -> Result<(RunConfig, Reader)> {
    let cfg = RunConfig::load(&dir.join("config.toml")).with_context(|| format!("{} is not a run folder", dir.display()))?;
    let path = dir.join(file);
    let reader = std::fs::read(&path)
        .context("cannot read the file")
        .and_then(|raw| read_burnpack(raw, format))
        .with_context(|| format!("cannot load {}", path.display()))?;
    Ok((cfg, reader))
}

/// What a trainer writes into its run folder (see the module docs).
pub struct RunFiles<'a> {
    pub cfg: &'a RunConfig,
    /// `(file name, weights)` of the run's frozen encoders.
    pub encoders: &'a [(&'a str, &'a [u8])],
    /// The checkpoint's tensors, `format` and JSON `state` entries.
    pub checkpoint: Vec<burn::store::burn_pack::Tensor>,
    pub checkpoint_format: &'a str,
    pub state: String,
    /// The networks alone and the policy file's `format`.
    pub policy: Vec<burn::store::burn_pack::Tensor>,
    pub policy_format: &'a str,
    pub metrics_csv: String,
    pub curves: Vec<Chart>,
}

/// Writes every run file to `dir`, each atomically.
pub fn write_run_files(dir: &Path, f: RunFiles) -> Result<()> {
    use crate::fsutil::write_atomic;
    use burn::store::burn_pack::Writer;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    write_atomic(&dir.join("config.toml"), f.cfg.to_toml()?.as_bytes())?;
    for (name, bytes) in f.encoders {
        write_atomic(&dir.join(name), bytes)?;
    }
    let packed = Writer::new(f.checkpoint)
        .with_metadata("format", f.checkpoint_format)
        .with_metadata("state", &f.state)
        .into_bytes()
        .context("cannot encode the checkpoint")?;
    write_atomic(&dir.join("checkpoint.bpk"), &packed)?;
    let policy = Writer::new(f.policy).with_metadata("format", f.policy_format).into_bytes().context("cannot encode the policy")?;
    write_atomic(&dir.join("policy.bpk"), &policy)?;
    write_atomic(&dir.join("metrics.csv"), f.metrics_csv.as_bytes())?;
    crate::render::chart::save_stack(&f.curves, &dir.join("curves.png"))
}

/// The JSON `state` metadata entry of a checkpoint read from `path`.
pub fn read_state<T: serde::de::DeserializeOwned>(reader: &Reader, path: &Path) -> Result<T> {
    serde_json::from_str(reader.metadata().get("state").with_context(|| format!("{}: no `state` entry", path.display()))?)
        .with_context(|| format!("{}: invalid `state` entry", path.display()))
}

/// The bytes of the run's encoder weights `file`, checked to load on `device`.
pub fn read_encoder(dir: &Path, file: &str, device: &Device) -> Result<Vec<u8>> {
    let path = dir.join(file);
    let bytes = std::fs::read(&path).with_context(|| format!("cannot read the run's encoder {}", path.display()))?;
    crate::vae::TrainedVae::from_bytes(&bytes, device, &path.display().to_string())?;
    Ok(bytes)
}

/// What the training loop needs of a trainer.
pub trait RunTrainer {
    fn cfg(&self) -> &RunConfig;
    /// Moves the run's end to `steps` (`train.steps`, which its `config.toml` then records).
    fn set_steps(&mut self, steps: u64);
    /// Env transitions so far.
    fn steps(&self) -> u64;
    /// One vec step and its updates.
    fn step(&mut self) -> Result<()>;
    /// Closes the metrics window into a new row.
    fn log_row(&mut self);
    /// The rows so far (their common columns).
    fn rows(&self) -> Vec<&MetricsRow>;
    /// Writes every run file to `dir` atomically.
    fn save(&self, dir: &Path) -> Result<()>;
    fn episodes(&self) -> u64;
    /// Gradient updates so far, all learners together.
    fn updates(&self) -> u64;
    /// Wall seconds of training so far, resumed runs included.
    fn wall_s(&self) -> f64;
}

/// Trains until `until` env transitions, writing a metrics row every `train.log_every` and
/// every run file to `dir` every `train.checkpoint_every` and at the end; `progress` sees
/// the trainer after every vec step.
pub fn train<T: RunTrainer>(trainer: &mut T, until: u64, dir: &Path, mut progress: impl FnMut(&T)) -> Result<()> {
    let (log_every, checkpoint_every) = (trainer.cfg().run.train.log_every, trainer.cfg().run.train.checkpoint_every);
    while trainer.steps() < until {
        let before = trainer.steps();
        trainer.step()?;
        if trainer.steps() / log_every > before / log_every {
            trainer.log_row();
        }
        if trainer.steps() / checkpoint_every > before / checkpoint_every {
            trainer.save(dir)?;
        }
        progress(trainer);
    }
    trainer.save(dir)
}

/// The state of the curriculum.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Curriculum {
    /// The current bound, m; `None` once released (or without a curriculum).
    pub max_geodesic: Option<f32>,
    /// Outcomes of the latest episodes since the last change, at most `window`.
    recent: VecDeque<bool>,
}

impl Curriculum {
    pub fn new(schedule: &CurriculumSchedule) -> Self {
        Self { max_geodesic: schedule.start_max_geodesic, recent: VecDeque::new() }
    }

    /// The bound for newly drawn episodes.
    pub fn bound(&self) -> CurriculumConfig {
        CurriculumConfig { min_geodesic: None, max_geodesic: self.max_geodesic }
    }

    /// Records one finished episode; true when the bound moved.
    pub fn record(&mut self, success: bool, schedule: &CurriculumSchedule) -> bool {
        let Some(bound) = self.max_geodesic else { return false };
        self.recent.push_back(success);
        if self.recent.len() > schedule.window {
            self.recent.pop_front();
        }
        let rate = self.recent.iter().filter(|&&s| s).count() as f64 / schedule.window as f64;
        if self.recent.len() < schedule.window || rate < schedule.success_threshold {
            return false;
        }
        let next = bound + schedule.increment;
        self.max_geodesic = (next < schedule.release_at).then_some(next);
        self.recent.clear();
        true
    }
}

/// JSON has no NaN: a figure with nothing to average over (no episode ended in a window)
/// is stored as `null`.
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        if x.is_finite() { s.serialize_f64(*x) } else { s.serialize_none() }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// One row of `metrics.csv`: the episodes that ended and the updates made since the row
/// before; rates and means are NaN (empty in the CSV) when no episode ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsRow {
    pub step: u64,
    /// Episodes ended in total.
    pub episodes: u64,
    #[serde(with = "nan_as_null")]
    pub success_rate: f64,
    /// Mean return of the ended episodes (`r_env + r_act`).
    #[serde(with = "nan_as_null")]
    pub mean_return: f64,
    #[serde(with = "nan_as_null")]
    pub collision_rate: f64,
    #[serde(with = "nan_as_null")]
    pub timeout_rate: f64,
    #[serde(with = "nan_as_null")]
    pub critic_loss: f64,
    #[serde(with = "nan_as_null")]
    pub actor_loss: f64,
    pub env_steps_per_sec: f64,
    pub updates_per_sec: f64,
    /// The curriculum's bound, m (empty once released).
    pub max_geodesic: Option<f32>,
    pub wall_s: f64,
    /// Seconds of this window spent in the simulator, the encoder and the learner's updates
    /// (rows written before these were measured read 0).
    #[serde(default)]
    pub sim_s: f64,
    #[serde(default)]
    pub encode_s: f64,
    #[serde(default)]
    pub learn_s: f64,
}

impl MetricsRow {
    pub const HEADER: &str = "step,episodes,success_rate,mean_return,collision_rate,timeout_rate,critic_loss,actor_loss,env_steps_per_sec,updates_per_sec,max_geodesic,wall_s,sim_s,encode_s,learn_s";

    pub fn csv(&self) -> String {
        let f = |x: f64, digits: usize| if x.is_finite() { format!("{x:.digits$}") } else { String::new() };
        format!(
            "{},{},{},{},{},{},{},{},{:.1},{:.1},{},{:.1},{:.2},{:.2},{:.2}",
            self.step,
            self.episodes,
            f(self.success_rate, 4),
            f(self.mean_return, 4),
            f(self.collision_rate, 4),
            f(self.timeout_rate, 4),
            f(self.critic_loss, 5),
            f(self.actor_loss, 5),
            self.env_steps_per_sec,
            self.updates_per_sec,
            self.max_geodesic.map_or(String::new(), |g| format!("{g:.2}")),
            self.wall_s,
            self.sim_s,
            self.encode_s,
            self.learn_s
        )
    }
}

/// What happened since the last metrics row.
#[derive(Debug, Clone, Default)]
pub struct Window {
    episodes: u64,
    successes: u64,
    collisions: u64,
    timeouts: u64,
    return_sum: f64,
    critic_sum: f64,
    critic_n: u64,
    actor_sum: f64,
    actor_n: u64,
    pub steps: u64,
    pub updates: u64,
    pub sim_s: f64,
    pub encode_s: f64,
    pub learn_s: f64,
}

impl Window {
    pub fn episode(&mut self, info: &EpisodeInfo, episode_return: f32) {
        self.episodes += 1;
        self.successes += info.success as u64;
        self.collisions += info.collision as u64;
        self.timeouts += info.timeout as u64;
        self.return_sum += episode_return as f64;
    }

    pub fn losses(&mut self, critic: f32, actor: Option<f32>) {
        self.critic_sum += critic as f64;
        self.critic_n += 1;
        if let Some(a) = actor {
            self.actor_sum += a as f64;
            self.actor_n += 1;
        }
    }

    /// The row closing this window, `seconds` after it opened.
    pub fn row(&self, step: u64, episodes: u64, max_geodesic: Option<f32>, seconds: f64, wall_s: f64) -> MetricsRow {
        let per = |x: f64, n: u64| if n == 0 { f64::NAN } else { x / n as f64 };
        MetricsRow {
            step,
            episodes,
            success_rate: per(self.successes as f64, self.episodes),
            mean_return: per(self.return_sum, self.episodes),
            collision_rate: per(self.collisions as f64, self.episodes),
            timeout_rate: per(self.timeouts as f64, self.episodes),
            critic_loss: per(self.critic_sum, self.critic_n),
            actor_loss: per(self.actor_sum, self.actor_n),
            env_steps_per_sec: self.steps as f64 / seconds.max(1e-9),
            updates_per_sec: self.updates as f64 / seconds.max(1e-9),
            max_geodesic,
            wall_s,
            sim_s: self.sim_s,
            encode_s: self.encode_s,
            learn_s: self.learn_s,
        }
    }
}

/// Points per Savitzky–Golay window of the learning curves (odd), and its degree.
const SMOOTH_WINDOW: usize = 21;
const SMOOTH_ORDER: usize = 2;

/// `metrics.csv` of `rows`.
pub fn metrics_csv(rows: &[MetricsRow]) -> String {
    let mut s = format!("{}\n", MetricsRow::HEADER);
    for r in rows {
        s += &r.csv();
        s.push('\n');
    }
    s
}

/// The learning curves: mean return and success rate over env steps, raw and smoothed.
pub fn learning_curves(title: &str, rows: &[MetricsRow]) -> Vec<Chart> {
    let chart = |name: &str, f: fn(&MetricsRow) -> f64| {
        let rows: Vec<&MetricsRow> = rows.iter().filter(|r| f(r).is_finite()).collect();
        let y: Vec<f64> = rows.iter().map(|r| f(r)).collect();
        let x: Vec<f64> = rows.iter().map(|r| r.step as f64).collect();
        let smooth = savitzky_golay(&y, SMOOTH_WINDOW, SMOOTH_ORDER);
        Chart {
            title: format!("{title}: {name}"),
            x_label: "env steps".into(),
            series: vec![
                Series { name: format!("{name} (raw)"), color: [170, 190, 235], points: x.iter().copied().zip(y).collect() },
                Series { name: format!("{name} (Savitzky-Golay)"), color: [30, 90, 220], points: x.into_iter().zip(smooth).collect() },
            ],
        }
    };
    vec![chart("mean return", |r| r.mean_return), chart("success rate", |r| r.success_rate)]
}
