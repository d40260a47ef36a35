//! A run folder (`hrlnav train --out`) and its config: [`RunFolder`] opens one for
//! evaluation, pictures, the report and `train --resume`, with every format check in one place.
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
//! | `p3.bpk` | optional: a target detector trained after the fact (`hrlnav train-p3`), which replaces the `p3` of `policy.bpk` |
//!
//! The trainers ([`crate::train`]) write every file atomically, at every
//! `train.checkpoint_every` env steps and at the end; a killed run loses only the steps after
//! its last checkpoint.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use burn::store::burn_pack::{Reader, Writer};
use burn::tensor::Device;
use serde::{Deserialize, Serialize};

use crate::agent::Policy;
use crate::agent::flat::{ACT_DIM, FlatObserver, FlatPolicy};
use crate::agent::frontier::FrontierMapper;
use crate::agent::hrl::settings::accept_flat_l3_spelling;
use crate::agent::hrl::{HrlAgent, HrlPolicy, HrlSettings, P3, P3Settings};
use crate::agent::shield::SafetyFilter;
use crate::config::{Config, parse_over_defaults};
use crate::fsutil::read_burnpack;
use crate::rl::collect::{CollectConfig, accept_td3_spelling};
use crate::rl::td3::{Td3, Td3Config};
use crate::sim::VecEnv;
use crate::sim::robot::RobotParams;
use crate::sim::sensor::LidarSpec;
use crate::sim::sensor::gpu::GridReadback;
use crate::vae::{GridEncoder, GridKind, TrainedVae};

/// Embedded defaults of the run sections.
pub const TRAIN_TOML: &str = include_str!("../configs/train.toml");
/// Top-level keys that belong to the run rather than to the simulator.
const RUN_KEYS: [&str; 7] = ["agent", "td3", "collect", "train", "flat", "hrl", "schedule"];

/// The run folder's policy file and checkpoint.
pub const POLICY_FILE: &str = "policy.bpk";
pub const CHECKPOINT_FILE: &str = "checkpoint.bpk";
/// Value of the flat agent's policy file's `format` metadata entry.
pub const FLAT_POLICY_FORMAT: &str = "hrlnav-flat-policy/1";
/// Value of the hierarchy's policy file's `format` metadata entry.
pub const HRL_POLICY_FORMAT: &str = "hrlnav-hrl-policy/1";
/// A hierarchy's detector trained after the fact (`hrlnav train-p3`), and its `format`.
pub const P3_FILE: &str = "p3.bpk";
pub const P3_FORMAT: &str = "hrlnav-p3/1";
/// Entry-name prefixes of the hierarchy's three TD3 learners (L1, L2, L3) in its policy file
/// and checkpoint.
pub const HRL_LAYER_PREFIX: [&str; 3] = ["l1.", "l2.", "l3."];

/// The run folder's file holding the frozen encoder of `kind`'s grid.
pub fn encoder_file(kind: GridKind) -> &'static str {
    match kind {
        GridKind::Far => "encoder.bpk",
        GridKind::Near => "encoder-near.bpk",
    }
}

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
    /// The flat agent's experience gathering (the hierarchy's layers set their own).
    pub collect: CollectConfig,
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

    /// The filter the run's agent runs behind when deployed asking for a `deployed` margin
    /// (`--shield-margin`; `None` while training): see [`SafetyFilter::choose`].
    pub fn filter(&self, deployed: Option<f32>) -> SafetyFilter {
        SafetyFilter::choose(self.shield_margin(), deployed)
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
    /// Where the learners run: `cpu` (the committed runs), `gpu` or `auto`
    /// ([`crate::train::device`]); `hrlnav train --device` overrides it.
    #[serde(default)]
    pub device: crate::train::device::DeviceKind,
    /// Whether a collision ends a training episode (true: the paper's design). Beyond the
    /// paper, false: it costs `reward.collision` and stops the robot at the wall, the episode
    /// goes on, and the hierarchy's (sub)goal under it ends there. Evaluation always ends on
    /// a collision.
    #[serde(default = "collisions_end_episodes_default")]
    pub collisions_end_episodes: bool,
    /// Env transitions between validations ([`crate::train::validation`]): the first
    /// checkpoint after each plays `validate_trials` trials from `validate_seed` as `hrlnav
    /// eval` would, into `validation.csv`; their time counts neither in `wall_s` nor against
    /// `--minutes`. 0 (the committed runs): never.
    #[serde(default)]
    pub validate_every: u64,
    #[serde(default = "validate_trials_default")]
    pub validate_trials: u32,
    /// The first validation trial's seed; never one of [`table_seeds`].
    #[serde(default = "validate_seed_default")]
    pub validate_seed: u64,
}

fn collisions_end_episodes_default() -> bool {
    true
}

fn validate_trials_default() -> u32 {
    200
}

fn validate_seed_default() -> u64 {
    2_000_000
}

/// The table's evaluation seeds: `eval.seed` of the embedded defaults and its `eval.trials`
/// after it, which no validation may touch.
pub fn table_seeds() -> std::ops::Range<u64> {
    let eval = crate::config::Config::default().eval;
    eval.seed..eval.seed + eval.trials as u64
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
    /// Gradient updates per vectorised step on top of `collect.updates_per_step` per transition,
    /// whatever the number of envs (FastTD3's recipe for many envs); 0 (the committed runs)
    /// for none.
    #[serde(default)]
    pub updates_per_vec_step: usize,
    /// Beyond the paper: each env draws its own exploration noise std uniformly in
    /// `[low, high]` at the start of each episode ([`crate::rl::noise::EnvNoise`]); leave out
    /// (the committed runs) for `collect.exploration_noise` in every env.
    #[serde(default)]
    pub exploration_noise_range: Option<[f32; 2]>,
}

impl FlatSettings {
    /// The observer these settings ask for, over `sim`'s robot and lidar.
    pub fn observer(&self, sim: &Config) -> Result<FlatObserver> {
        let beams = LidarSpec::from_config(&sim.lidar)?.beams as usize;
        let observer = FlatObserver { robot: RobotParams::from_config(sim), lidar_sectors: self.lidar_sectors, lidar_range: self.lidar_range };
        observer.layout(0).validate_sensor(beams)?;
        Ok(observer)
    }
}

/// `[schedule]`: the paper's curriculum. Targets start close (a bound on the geodesic
/// start–target distance of new episodes) and the bound moves out by `increment` whenever
/// the success rate over the last `window` episodes reaches `success_threshold`; past
/// `release_at` the bound is dropped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurriculumSchedule {
    /// First bound, m; leave out, or `inf` in a file over the defaults (which set one), for
    /// no curriculum: every episode then draws its start and target as evaluation does.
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
    /// The training envs for learners on `device`: on a GPU, sensed there with the grids kept
    /// as device tensors; else on `sim.backend`, read back to the host.
    pub fn training_env(&self, device: &crate::train::device::TrainDevice) -> Result<VecEnv> {
        let (kind, n) = (self.sim.world.kind, self.run.train.envs);
        let mut env = match &device.gpu {
            Some(ctx) => {
                let sensor = crate::sim::sensor::gpu::GpuSensor::new(crate::sim::sensor::SensorSpec::from_config(&self.sim)?, ctx.clone(), device.readback())?;
                VecEnv::new(&self.sim, kind, n, Box::new(sensor))?
            }
            None => VecEnv::open(&self.sim, kind, n, GridReadback::Host)?,
        };
        env.set_collisions_end_episodes(self.run.train.collisions_end_episodes);
        Ok(env)
    }

    /// Reads a run config file (with its `base` files, [`crate::config::read_config_file`]).
    pub fn load(path: &Path) -> Result<Self> {
        Self::from_toml_str(&crate::config::read_config_file(path)?, &path.display().to_string())
    }

    /// Parses `text` (named `origin` in errors) over both embedded defaults.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self> {
        let user: toml::Table = text.parse().map_err(|e| anyhow::anyhow!("{origin}: invalid TOML: {e}"))?;
        let (mut run, sim): (toml::Table, toml::Table) = user.into_iter().partition(|(k, _)| RUN_KEYS.contains(&k.as_str()));
        accept_flat_l3_spelling(&mut run);
        accept_td3_spelling(&mut run);
        let sim = Config::from_toml_str(&toml::to_string(&sim)?, origin)?;
        let run: RunSections = parse_over_defaults(TRAIN_TOML, &toml::to_string(&run)?, origin)?;
        let cfg = Self { sim, run };
        cfg.validate().map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
        Ok(cfg)
    }

    pub fn validate(&self) -> Result<()> {
        self.run.td3.validate()?;
        self.run.collect.validate()?;
        self.run.hrl.validate()?;
        let (t, s) = (&self.run.train, &self.run.schedule);
        anyhow::ensure!(t.envs > 0, "field `train.envs` must be >= 1");
        anyhow::ensure!(t.checkpoint_every > 0, "field `train.checkpoint_every` must be >= 1");
        anyhow::ensure!(t.log_every > 0, "field `train.log_every` must be >= 1");
        if t.validate_every > 0 {
            anyhow::ensure!(t.validate_trials > 0, "field `train.validate_trials` must be >= 1");
            let (end, table) = (t.validate_seed.saturating_add(t.validate_trials as u64), table_seeds());
            anyhow::ensure!(
                end <= table.start || t.validate_seed >= table.end,
                "fields `train.validate_seed` and `train.validate_trials` reach the table's seeds {}…{}: validate elsewhere (2000000 is the project's)",
                table.start,
                table.end - 1
            );
        }
        anyhow::ensure!(s.window > 0, "field `schedule.window` must be >= 1");
        anyhow::ensure!(s.increment > 0.0, "field `schedule.increment` must be > 0");
        anyhow::ensure!((0.0..=1.0).contains(&s.success_threshold), "field `schedule.success_threshold` must be in [0, 1]");
        anyhow::ensure!(self.run.flat.shield_margin.is_none_or(|m| m >= 0.0), "field `flat.shield_margin` must be >= 0");
        anyhow::ensure!(self.run.flat.lidar_range > 0.0, "field `flat.lidar_range` must be > 0");
        crate::rl::noise::EnvNoise::validate_range(self.run.flat.exploration_noise_range, "flat.exploration_noise_range")
    }

    /// Every field the run's agent reads, as one TOML file that [`RunConfig::load`] reads back:
    /// a hierarchy's has no `[flat]`, no `[collect]` and no `td3.hidden` (its layers set their
    /// own), a flat agent's no `[hrl]`; loading fills those from the defaults, unread.
    pub fn to_toml(&self) -> Result<String> {
        let mut table = toml::Table::try_from(&self.sim)?;
        let mut run = toml::Table::try_from(&self.run)?;
        match self.run.agent {
            AgentKind::Hrl => {
                run.remove("flat");
                run.remove("collect");
                if let Some(toml::Value::Table(td3)) = run.get_mut("td3") {
                    td3.remove("hidden");
                }
            }
            AgentKind::Flat => {
                run.remove("hrl");
            }
        }
        table.extend(run);
        Ok(format!("# Resolved run config: every field this run's agent read, as it used it.\n{}", toml::to_string(&table)?))
    }

    /// The frozen encoder of `kind`'s grid in `bytes` (a weights file's), checked to read the
    /// grids this config's simulator makes.
    pub fn encoder(&self, bytes: &[u8], kind: GridKind, device: &Device) -> Result<GridEncoder> {
        let trained = TrainedVae::from_bytes(bytes, device, &format!("(the run's {} encoder)", kind.name()))?;
        anyhow::ensure!(trained.grid == kind, "expected the {} grid's encoder, got the {} one", kind.name(), trained.grid.name());
        let size = match kind {
            GridKind::Far => self.sim.grids.far.size,
            GridKind::Near => self.sim.grids.near.size,
        };
        anyhow::ensure!(
            trained.config.size == size as usize,
            "the {} encoder reads {1}×{1} grids, the simulator makes {2}×{2}",
            kind.name(),
            trained.config.size,
            size
        );
        Ok(GridEncoder::new(trained, device))
    }

    /// The hierarchy this config describes, with the encoders `far`, `near` (weights files'
    /// bytes), fresh learners seeded from `seed`, and the filter its run trains behind.
    pub fn hrl_agent(&self, far: &[u8], near: &[u8], device: &Device, seed: u64) -> Result<HrlAgent> {
        let far = self.encoder(far, GridKind::Far, device)?;
        let near = self.encoder(near, GridKind::Near, device)?;
        let robot = RobotParams::from_config(&self.sim);
        let frontier = self.run.hrl.l3.observation.frontier.then(|| FrontierMapper::for_sim(&self.sim)).transpose()?;
        Ok(HrlAgent::new(self.run.hrl.clone(), &self.run.td3, far, near, robot, device, seed)
            .with_shield(self.run.filter(None).agent_shield(&self.sim)?)
            .with_frontier(frontier))
    }
}

/// A burnpack file of a run folder, opened and checked for its `format`.
pub struct RunFile {
    pub path: PathBuf,
    pub reader: Reader,
}

impl RunFile {
    /// The JSON `state` metadata entry (a checkpoint's counters, RNGs and curriculum).
    pub fn state<T: serde::de::DeserializeOwned>(&self) -> Result<T> {
        let path = self.path.display();
        serde_json::from_str(self.reader.metadata().get("state").with_context(|| format!("{path}: no `state` entry"))?)
            .with_context(|| format!("{path}: invalid `state` entry"))
    }
}

/// A run folder with its config read and checked; its other files are opened on demand, each
/// error naming the file.
pub struct RunFolder {
    pub dir: PathBuf,
    pub cfg: RunConfig,
}

impl RunFolder {
    /// Reads `dir/config.toml`.
    pub fn open(dir: &Path) -> Result<Self> {
        let cfg = RunConfig::load(&dir.join("config.toml")).with_context(|| format!("{} is not a run folder", dir.display()))?;
        Ok(Self { dir: dir.to_path_buf(), cfg })
    }

    /// The folder's burnpack `file`, checked to be of `format`.
    pub fn file(&self, file: &str, format: &str) -> Result<RunFile> {
        let path = self.dir.join(file);
        let reader = std::fs::read(&path)
            .context("cannot read the file")
            .and_then(|raw| read_burnpack(raw, format))
            .with_context(|| format!("cannot load {}", path.display()))?;
        Ok(RunFile { path, reader })
    }

    /// The checkpoint, checked to be of the trainer's `format`.
    pub fn checkpoint(&self, format: &str) -> Result<RunFile> {
        self.file(CHECKPOINT_FILE, format)
    }

    /// The bytes of the run's frozen encoder of `kind`'s grid, checked to load on `device`.
    pub fn encoder(&self, kind: GridKind, device: &Device) -> Result<Vec<u8>> {
        let path = self.dir.join(encoder_file(kind));
        let bytes = std::fs::read(&path).with_context(|| format!("cannot read the run's encoder {}", path.display()))?;
        TrainedVae::from_bytes(&bytes, device, &path.display().to_string())?;
        Ok(bytes)
    }

    /// The trained `agent` (`policy.bpk`: the networks alone, small enough to commit) as a
    /// deterministic policy, behind the filter [`RunSections::filter`] chooses for a
    /// `deployed` margin (`--shield-margin`, which must be >= 0).
    pub fn policy(&self, agent: AgentKind, device: &Device, deployed: Option<f32>) -> Result<Box<dyn Policy>> {
        let policy: Box<dyn Policy> = match agent {
            AgentKind::Flat => Box::new(self.flat_policy(device)?),
            AgentKind::Hrl => Box::new(self.hrl_policy(device)?),
        };
        anyhow::ensure!(deployed.is_none_or(|m| m >= 0.0), "--shield-margin must be >= 0");
        self.cfg.run.filter(deployed).deploy(policy, &self.cfg.sim)
    }

    /// The trained flat agent, behind the filter it trained with (if any).
    pub fn flat_policy(&self, device: &Device) -> Result<FlatPolicy> {
        let file = self.file(POLICY_FILE, FLAT_POLICY_FORMAT)?;
        let encoder = self.cfg.encoder(&self.encoder(GridKind::Far, device)?, GridKind::Far, device)?;
        let observer = self.cfg.run.flat.observer(&self.cfg.sim)?;
        let mut agent = Td3::new(self.cfg.run.td3.clone(), observer.dim(encoder.latent()), ACT_DIM, device, 0);
        agent.restore_nets(&file.reader, "").with_context(|| format!("cannot load {}", file.path.display()))?;
        Ok(FlatPolicy::new(encoder, agent, observer, self.cfg.run.filter(None).agent_shield(&self.cfg.sim)?))
    }

    /// The trained hierarchy, behind the filter it trained with (if any).
    pub fn hrl_policy(&self, device: &Device) -> Result<HrlPolicy> {
        let file = self.file(POLICY_FILE, HRL_POLICY_FORMAT)?;
        let far = self.encoder(GridKind::Far, device)?;
        let near = self.encoder(GridKind::Near, device)?;
        let mut agent = self.cfg.hrl_agent(&far, &near, device, 0)?;
        let ctx = || format!("cannot load {}", file.path.display());
        for (prefix, td3) in HRL_LAYER_PREFIX.into_iter().zip(&mut agent.td3) {
            td3.restore_nets(&file.reader, prefix).with_context(ctx)?;
        }
        agent.p3.restore(&file.reader, false).with_context(ctx)?;
        if let Some((file, settings)) = self.trained_p3()? {
            agent.p3 = P3::new(settings, agent.far.latent(), agent.near.latent(), device, 0);
            agent.p3.restore(&file.reader, false).with_context(|| format!("cannot load {}", file.path.display()))?;
        }
        Ok(HrlPolicy::new(agent))
    }

    /// The detector trained after the fact ([`P3_FILE`]) and its settings, if the folder has one.
    pub fn trained_p3(&self) -> Result<Option<(RunFile, P3Settings)>> {
        if !self.dir.join(P3_FILE).is_file() {
            return Ok(None);
        }
        let file = self.file(P3_FILE, P3_FORMAT)?;
        let ctx = || format!("cannot load {}", file.path.display());
        let settings: P3Settings = serde_json::from_str(file.reader.metadata().get("settings").context("no `settings` entry").with_context(ctx)?)
            .context("invalid `settings` entry")
            .with_context(ctx)?;
        settings.validate().with_context(ctx)?;
        Ok(Some((file, settings)))
    }
}

/// Writes `p3` as the run folder `dir`'s [`P3_FILE`], atomically; returns its path.
pub fn save_p3(dir: &Path, p3: &P3) -> Result<PathBuf> {
    let packed = Writer::new(p3.entries(false)?)
        .with_metadata("format", P3_FORMAT)
        .with_metadata("settings", &serde_json::to_string(p3.settings())?)
        .into_bytes()
        .context("cannot encode p3")?;
    let path = dir.join(P3_FILE);
    crate::fsutil::write_atomic(&path, &packed)?;
    Ok(path)
}
