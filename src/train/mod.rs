//! Training runs of the navigation agents: the curriculum, the metrics, the run files and
//! the training loop, shared by the flat agent ([`flat`]) and the hierarchy ([`hrl`]). The run
//! config and the run folder's layout are [`crate::run`]'s.

pub mod curves;
pub mod device;
pub mod flat;
pub mod hac;
pub mod hrl;
pub mod metrics_file;
pub mod p3;
pub mod stop;
pub mod validation;

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use crate::config::CurriculumConfig;
use crate::render::chart::Chart;
use crate::rl::losses::LossLog;
pub use crate::run::{AgentKind, CurriculumSchedule, FlatSettings, RunConfig, RunSections, TRAIN_TOML, TrainSettings};
use crate::run::{CHECKPOINT_FILE, POLICY_FILE, RunFolder};
use crate::sim::EpisodeInfo;
use crate::vae::GridKind;
pub use curves::learning_curves;
use device::{DeviceKind, TrainDevice};
use flat::FlatTrainer;
use hrl::HrlTrainer;
use stop::{Budget, StopReason, StopRecord};

/// Where `hrlnav train` starts.
#[derive(Debug, Clone, Copy)]
pub enum Start<'a> {
    /// A new run of the run config file `config`, in the folder `out` (which must hold none),
    /// with `seed` instead of `train.seed` if given (`config.toml` records it).
    Fresh { config: &'a Path, out: &'a Path, seed: Option<u64> },
    /// The run in this folder, from its last checkpoint.
    Resume(&'a Path),
}

/// `hrlnav train`: trains the run `start` names to `steps` env transitions (the run's
/// `train.steps` if `None`, also when resuming), or until `minutes` of wall time or a signal
/// stop it at a checkpoint, with a progress bar, writing every run file as it goes; fresh
/// runs get the shipped encoders. The learners run on `device` (the run's `train.device` if
/// `None`), which the run's config.toml then records.
pub fn run(start: Start, steps: Option<u64>, minutes: Option<f64>, device: Option<DeviceKind>) -> Result<Trained> {
    let mut budget = Budget::new(minutes)?;
    stop::stop_on_signals()?;
    let far = || crate::vae::shipped_weights(GridKind::Far).to_vec();
    let open = |cfg: &mut RunConfig| -> Result<TrainDevice> {
        let device = TrainDevice::open(device.unwrap_or(cfg.run.train.device))?;
        cfg.run.train.device = device.kind();
        Ok(device)
    };
    match start {
        Start::Resume(dir) => {
            let mut run = RunFolder::open(dir)?;
            let device = open(&mut run.cfg)?;
            match run.cfg.run.agent {
                AgentKind::Flat => train_with_progress(FlatTrainer::resume(run, &device)?, dir, steps, &mut budget),
                AgentKind::Hrl => train_with_progress(HrlTrainer::resume(run, &device)?, dir, steps, &mut budget),
            }
        }
        Start::Fresh { config, out, seed } => {
            anyhow::ensure!(!out.join(CHECKPOINT_FILE).exists(), "{} already holds a run; continue it with --resume {}", out.display(), out.display());
            let mut cfg = RunConfig::load(config)?;
            if let Some(seed) = seed {
                cfg.run.train.seed = seed;
            }
            let device = open(&mut cfg)?;
            match cfg.run.agent {
                AgentKind::Flat => train_with_progress(FlatTrainer::new(cfg, far(), &device)?, out, steps, &mut budget),
                AgentKind::Hrl => {
                    let near = crate::vae::shipped_weights(GridKind::Near).to_vec();
                    train_with_progress(HrlTrainer::new(cfg, far(), near, &device)?, out, steps, &mut budget)
                }
            }
        }
    }
}

/// What `hrlnav train` did, for its last line.
#[derive(Debug, Clone)]
pub struct Trained {
    pub dir: PathBuf,
    pub steps: u64,
    pub episodes: u64,
    pub updates: u64,
    pub wall_s: f64,
    /// Success rate and mean return of the last metrics row (NaN without one).
    pub success_rate: f64,
    pub mean_return: f64,
    pub stopped: StopReason,
}

impl std::fmt::Display for Trained {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        let window = if self.success_rate.is_nan() {
            "no metrics window completed yet (train.log_every)".to_string()
        } else {
            format!("last window: success {:.3}, return {:.2}", self.success_rate, self.mean_return)
        };
        write!(
            f,
            "{}: {} env steps, {} episodes, {} updates in {:.0} s; {window}{}",
            self.dir.display(),
            self.steps,
            self.episodes,
            self.updates,
            self.wall_s,
            match self.stopped {
                StopReason::Steps => "",
                StopReason::Minutes => "; stopped at the first checkpoint after --minutes (continue with --resume)",
                StopReason::Signal => "; interrupted, checkpoint written (continue with --resume)",
            }
        )
    }
}

/// Trains to `steps` (default: the config's) with a progress bar that shows each new metrics
/// row (printed to stderr instead where there is no terminal).
fn train_with_progress<T: RunTrainer>(mut trainer: T, dir: &Path, steps: Option<u64>, budget: &mut Budget) -> Result<Trained> {
    if let Some(steps) = steps {
        // An end before the checkpoint would be written into config.toml while the run's
        // checkpoint stands past it (a resume with --steps 3580000 of a run at 3.6 M did so).
        anyhow::ensure!(steps >= trainer.steps(), "{}: --steps {steps} is before the run's checkpoint at {} env steps", dir.display(), trainer.steps());
        trainer.set_steps(steps);
    }
    let total = trainer.cfg().run.train.steps;
    let bar = crate::progress::bar(total, "env steps");
    bar.set_position(trainer.steps());
    let mut rows = trainer.rows().len();
    let stopped = train(&mut trainer, total, dir, budget, |t| {
        bar.set_position(t.steps());
        let log = t.rows();
        if log.len() > rows {
            rows = log.len();
            let r = log.last().expect("a new row");
            let line = format!(
                "step {}: {} episodes, success {:.3}, return {:.2}, collision {:.3}, {:.0} env steps/s, {:.0} updates/s, bound {}",
                r.step,
                r.episodes,
                r.success_rate,
                r.mean_return,
                r.collision_rate,
                r.env_steps_per_sec,
                r.updates_per_sec,
                r.max_geodesic.map_or("none".into(), |g| format!("{g:.1} m"))
            );
            // Without a terminal (nohup, CI) the bar is hidden: print each row instead.
            if bar.is_hidden() { eprintln!("{line}") } else { bar.set_message(line) }
        }
    })?;
    bar.finish_and_clear();
    let last = trainer.rows().last().map(|r| (r.success_rate, r.mean_return));
    Ok(Trained {
        dir: dir.to_path_buf(),
        steps: trainer.steps(),
        episodes: trainer.episodes(),
        updates: trainer.updates(),
        wall_s: trainer.wall_s(),
        success_rate: last.map_or(f64::NAN, |l| l.0),
        mean_return: last.map_or(f64::NAN, |l| l.1),
        stopped,
    })
}

/// What a trainer writes into its run folder (see [`crate::run`]).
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
    write_atomic(&dir.join(CHECKPOINT_FILE), &packed)?;
    let policy = Writer::new(f.policy).with_metadata("format", f.policy_format).into_bytes().context("cannot encode the policy")?;
    write_atomic(&dir.join(POLICY_FILE), &policy)?;
    write_atomic(&dir.join("metrics.csv"), f.metrics_csv.as_bytes())?;
    curves::save(dir, f.cfg, f.curves)
}

/// Draws a run's pictures again from the files it holds, as its trainer would now (`hrlnav
/// curves`), and returns the file written: an agent's `curves.png` from `config.toml`,
/// `metrics.csv` and `validation.csv`, or a VAE's `loss.png` from `metrics.csv` (a folder of
/// `train-vae`, told apart by its `train_recon` column) and the grid its `config.toml` names.
pub fn redraw_curves(dir: &Path) -> Result<PathBuf> {
    let table = metrics_file::MetricsTable::read(&dir.join("metrics.csv"))?;
    if table.column("train_recon")?.is_some() {
        return redraw_vae_loss(dir, &table);
    }
    let run = RunFolder::open(dir)?;
    let title = curves::chart_title(&run.cfg);
    let charts = match run.cfg.run.agent {
        AgentKind::Flat => learning_curves(&title, &table.rows()?),
        AgentKind::Hrl => hrl::curves(&title, &hrl::read_rows(&table)?),
    };
    curves::save(dir, &run.cfg, charts)?;
    Ok(dir.join("curves.png"))
}

fn redraw_vae_loss(dir: &Path, table: &metrics_file::MetricsTable) -> Result<PathBuf> {
    let path = dir.join("config.toml");
    let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let cfg: crate::vae::train::VaeTrainConfig = toml::from_str(&text).with_context(|| format!("{}: not a train-vae config", path.display()))?;
    let rows = crate::vae::train::loss_rows(|name| table.column(name)).with_context(|| format!("{}", dir.join("metrics.csv").display()))?;
    let out = dir.join("loss.png");
    crate::render::chart::save_stack(&crate::vae::train::loss_charts(cfg.grid, &rows), &out)?;
    Ok(out)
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
    /// Leaves `d` out of [`RunTrainer::wall_s`]: time spent on something else (a validation).
    fn exclude_wall(&mut self, d: std::time::Duration);
}

/// Trains until `until` env transitions, writing a metrics row every `train.log_every` and
/// every run file to `dir` every `train.checkpoint_every` and at the end; stops early at the
/// first checkpoint after `budget` is spent, or after the step a signal arrived in
/// ([`stop`]); `progress` sees the trainer after every step. The stop is recorded in `dir`.
pub fn train<T: RunTrainer>(trainer: &mut T, until: u64, dir: &Path, budget: &mut Budget, mut progress: impl FnMut(&T)) -> Result<StopReason> {
    let (log_every, checkpoint_every) = (trainer.cfg().run.train.log_every, trainer.cfg().run.train.checkpoint_every);
    let mut reason = StopReason::Steps;
    let mut validated = validation::last_step(dir)?;
    while trainer.steps() < until {
        let before = trainer.steps();
        trainer.step()?;
        if trainer.steps() / log_every > before / log_every {
            trainer.log_row();
        }
        progress(trainer);
        if trainer.steps() / checkpoint_every > before / checkpoint_every {
            trainer.save(dir)?;
            validate_if_due(trainer, dir, budget, &mut validated)?;
            if budget.spent() {
                reason = StopReason::Minutes;
                break;
            }
        }
        if stop::interrupted() {
            eprintln!("interrupted: writing a checkpoint, then stopping (interrupt again to stop without one)");
            reason = StopReason::Signal;
            break;
        }
    }
    if reason != StopReason::Minutes {
        // The budget stops right after a checkpoint; every other stop writes one here.
        trainer.save(dir)?;
        validate_if_due(trainer, dir, budget, &mut validated)?;
    }
    stop::record(
        dir,
        StopRecord { reason, step: trainer.steps(), wall_s: trainer.wall_s(), minutes: budget.minutes(), threads: Some(rayon::current_num_threads()) },
    )?;
    Ok(reason)
}

/// Validates the run just saved in `dir` when `train.validate_every` says so, leaving the time
/// out of the trainer's wall clock and the budget; `validated` is the last validated step.
fn validate_if_due<T: RunTrainer>(trainer: &mut T, dir: &Path, budget: &mut Budget, validated: &mut u64) -> Result<()> {
    let train = &trainer.cfg().run.train;
    if !validation::due(train, *validated, trainer.steps()) {
        return Ok(());
    }
    let started = std::time::Instant::now();
    let s = validation::validate(dir, trainer.cfg().run.agent, train, trainer.steps(), trainer.wall_s())?;
    eprintln!("step {}: validation success {:.3}, SPL {:.3}, collision {:.3} ({} trials)", trainer.steps(), s.success, s.spl, s.collision, s.trials);
    let spent = started.elapsed();
    trainer.exclude_wall(spent);
    budget.extend(spent);
    *validated = trainer.steps();
    Ok(())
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
        // An infinite bound is none: a finite one, however far, draws through the bounded
        // sampler, whose least start-target distance is shorter than evaluation's.
        Self { max_geodesic: schedule.start_max_geodesic.filter(|b| b.is_finite()), recent: VecDeque::new() }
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
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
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
    /// Seconds of this window spent building L3's observation features on the host beside the
    /// encoders (the frontier map and its path, in mazes the costly part), not in `encode_s`.
    #[serde(default)]
    pub plan_s: f64,
}

impl MetricsRow {
    pub const HEADER: &str = "step,episodes,success_rate,mean_return,collision_rate,timeout_rate,critic_loss,actor_loss,env_steps_per_sec,\
        updates_per_sec,max_geodesic,wall_s,sim_s,encode_s,learn_s,plan_s";
}

impl CsvRow for MetricsRow {
    fn header() -> String {
        Self::HEADER.into()
    }

    fn csv(&self) -> String {
        let f = |x: f64, digits: usize| if x.is_finite() { format!("{x:.digits$}") } else { String::new() };
        format!(
            "{},{},{},{},{},{},{},{},{:.1},{:.1},{},{:.1},{:.2},{:.2},{:.2},{:.2}",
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
            self.learn_s,
            self.plan_s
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
    /// The updates' losses, read back when the row is written.
    pub losses: LossLog,
    pub steps: u64,
    pub updates: u64,
    pub sim_s: f64,
    pub encode_s: f64,
    pub learn_s: f64,
    pub plan_s: f64,
}

impl Window {
    pub fn episode(&mut self, info: &EpisodeInfo, episode_return: f32) {
        self.episodes += 1;
        self.successes += info.success as u64;
        self.collisions += info.collision as u64;
        self.timeouts += info.timeout as u64;
        self.return_sum += episode_return as f64;
    }

    /// The row closing this window, `seconds` after it opened.
    pub fn row(&self, step: u64, episodes: u64, max_geodesic: Option<f32>, seconds: f64, wall_s: f64) -> MetricsRow {
        let per = |x: f64, n: u64| if n == 0 { f64::NAN } else { x / n as f64 };
        let losses = self.losses.sums();
        MetricsRow {
            step,
            episodes,
            success_rate: per(self.successes as f64, self.episodes),
            mean_return: per(self.return_sum, self.episodes),
            collision_rate: per(self.collisions as f64, self.episodes),
            timeout_rate: per(self.timeouts as f64, self.episodes),
            critic_loss: losses.critic_mean(),
            actor_loss: losses.actor_mean(),
            env_steps_per_sec: self.steps as f64 / seconds.max(1e-9),
            updates_per_sec: self.updates as f64 / seconds.max(1e-9),
            max_geodesic,
            wall_s,
            sim_s: self.sim_s,
            encode_s: self.encode_s,
            learn_s: self.learn_s,
            plan_s: self.plan_s,
        }
    }
}

/// A row of a training run's `metrics.csv`: the flat agent's [`MetricsRow`], the hierarchy's
/// [`hrl::HrlRow`].
pub trait CsvRow {
    fn header() -> String;
    fn csv(&self) -> String;
}

/// `metrics.csv` of `rows`.
pub fn metrics_csv<R: CsvRow>(rows: &[R]) -> String {
    let mut s = R::header() + "\n";
    for r in rows {
        s += &r.csv();
        s.push('\n');
    }
    s
}
