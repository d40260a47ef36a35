//! Evaluation: success rate, SPL (Anderson et al. 2018), collision and timeout rates and
//! path length over a fixed number of trials, and the runner that collects them; [`render`],
//! the same runner's episodes drawn.

pub mod bootstrap;
pub mod failures;
pub mod render;
mod trials;

pub use trials::{RecordedEpisode, Recording, Scan, Trials, run_trials, run_trials_with};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use crate::agent::Policy;
use crate::agent::frontier::FrontierExplorer;
use crate::agent::random::RandomWalker;
use crate::config::{BackendKind, Config, WorldKind};
use crate::run::{AgentKind, RunFolder};
use crate::sim::sensor::gpu::GridReadback;
use crate::sim::{Arrival, EpisodeInfo, VecEnv};

/// An agent to evaluate or draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Agent {
    /// Uniformly random velocity commands (the paper's random walker).
    Random,
    /// The flat TD3 agent of a training run (`--run`).
    Flat,
    /// The three-layer hierarchy of a training run (`--run`).
    Hrl,
    /// Beyond the paper, a classical yardstick: nearest-frontier exploration on a map of
    /// everything its lidar has shown it this episode (src/agent/frontier.rs).
    Frontier,
}

impl Agent {
    /// Its name in reports and file names.
    pub fn name(self) -> &'static str {
        match self {
            Self::Random => "random",
            Self::Flat => "flat",
            Self::Hrl => "hrl",
            Self::Frontier => "frontier",
        }
    }

    /// The kind of training run it comes from; `None` for the agents that are not trained.
    pub fn trained(self) -> Option<AgentKind> {
        match self {
            Self::Flat => Some(AgentKind::Flat),
            Self::Hrl => Some(AgentKind::Hrl),
            Self::Random | Self::Frontier => None,
        }
    }
}

/// Who ends an episode at the target (`eval --stop`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum StopRule {
    /// The simulator, on reaching it (the paper's evaluation).
    #[default]
    Simulator,
    /// The agent's stop signal, the hierarchy's `p3`: the episode ends when it fires, in
    /// success only where the robot is within the reach distance then
    /// ([`crate::sim::Arrival::Declared`]).
    P3,
}

/// The simulator an agent that is not trained runs in (the CLI's `--config`, `--env`,
/// `--backend`); a trained agent runs in its run's, where only `env` and `backend` apply.
#[derive(Debug, Clone, Default)]
pub struct SimChoice {
    /// TOML file overriding any subset of the embedded defaults (configs/default.toml).
    pub config: Option<PathBuf>,
    /// World family; defaults to `world.kind`.
    pub env: Option<WorldKind>,
    /// Sensor backend; defaults to `sim.backend`.
    pub backend: Option<BackendKind>,
    /// Run a trained agent in the embedded defaults' task sections (world, episode, reward,
    /// eval, sim) instead of its run's: the report's worlds, the same for every agent.
    pub task_defaults: bool,
}

impl SimChoice {
    /// The config (`config` over the embedded defaults, `backend` applied) and world family.
    pub fn load(&self) -> Result<(Config, WorldKind)> {
        Ok(self.apply(Config::load(self.config.as_deref())?))
    }

    /// `cfg` with `backend` applied, and `env` or `cfg`'s world family.
    fn apply(&self, mut cfg: Config) -> (Config, WorldKind) {
        if let Some(b) = self.backend {
            cfg.sim.backend = b;
        }
        let kind = self.env.unwrap_or(cfg.world.kind);
        (cfg, kind)
    }
}

/// An agent ready to run: the simulator it runs in and its policy.
pub struct Deployment {
    pub cfg: Config,
    pub kind: WorldKind,
    /// The trained policy or the explorer; `None` for the random walker, which
    /// [`Deployment::policy`] seeds per run.
    trained: Option<Box<dyn Policy>>,
    walker: Option<RandomWalker>,
}

impl Deployment {
    /// `agent` in the simulator `sim` names; a trained agent (`run`, its run folder) in its
    /// run's simulator, with the task sections of `sim.config` on top
    /// ([`crate::config::Config::with_task_from`]), without the curriculum (evaluation draws
    /// from the whole distribution),
    /// behind the safety filter its run and `shield_margin` choose
    /// ([`crate::run::RunFolder::policy`]).
    pub fn new(agent: Agent, sim: &SimChoice, run: Option<&Path>, shield_margin: Option<f32>) -> Result<Self> {
        let Some(kind) = agent.trained() else {
            anyhow::ensure!(run.is_none(), "--run is for trained agents; the random walker and the frontier explorer need none");
            anyhow::ensure!(shield_margin.is_none(), "--shield-margin is for trained agents");
            let (cfg, kind) = sim.load()?;
            let explorer: Option<Box<dyn Policy>> = match agent {
                Agent::Frontier => Some(Box::new(FrontierExplorer::for_sim(&cfg)?)),
                _ => None,
            };
            return Ok(Self { cfg, kind, trained: explorer, walker: None });
        };
        let dir = run.with_context(|| format!("--agent {} needs --run DIR (a folder written by `hrlnav train`)", agent.name()))?;
        let folder = RunFolder::open(dir)?;
        let policy = folder.policy(kind, &burn::tensor::Device::flex(), shield_margin)?;
        let run_cfg = if sim.task_defaults { folder.cfg.sim.with_default_task() } else { folder.cfg.sim };
        let run_cfg = match &sim.config {
            Some(path) => run_cfg.with_task_from(path)?,
            None => run_cfg,
        };
        let (mut cfg, kind) = sim.apply(run_cfg);
        cfg.curriculum = Default::default();
        Ok(Self { cfg, kind, trained: Some(policy), walker: None })
    }

    /// `n` envs of its world family, observations on the host (as its policy reads them).
    pub fn env(&self, n: usize) -> Result<VecEnv> {
        VecEnv::open(&self.cfg, self.kind, n, GridReadback::Host)
    }

    /// The policy to run in `env`: the trained one or the explorer, else a random walker
    /// seeded `seed`.
    pub fn policy(&mut self, env: &VecEnv, seed: u64) -> &mut dyn Policy {
        match &mut self.trained {
            Some(p) => p.as_mut(),
            None => self.walker.insert(RandomWalker::new(env.robot(), seed)),
        }
    }
}

/// What `hrlnav eval` evaluates, and what it writes besides the summary.
#[derive(Debug, Clone)]
pub struct EvalRequest {
    pub agent: Agent,
    /// The simulator; for a trained agent, `env`, `backend` and the task sections of `config`
    /// apply over its run's.
    pub sim: SimChoice,
    /// Run folder of a trained agent (`hrlnav train --out`); its config applies.
    pub run: Option<PathBuf>,
    /// Trials; defaults to `eval.trials`.
    pub trials: Option<u32>,
    /// Seed of the first trial's world ([`run_trials`]); defaults to `eval.seed`.
    pub seed: Option<u64>,
    /// Parallel envs, at most `trials`; defaults to `eval.envs`.
    pub envs: Option<u32>,
    /// Draw the first trial's trajectory into this PNG.
    pub png: Option<PathBuf>,
    /// Write one CSV row per trial here ([`trials_csv`]).
    pub trials_csv: Option<PathBuf>,
    /// Sort the failed trials by kind into this folder ([`failures`]).
    pub failures: Option<PathBuf>,
    /// Deploy a trained agent behind the safety filter with this margin, m, when its run
    /// trained without one ([`crate::agent::shield::SafetyFilter`]).
    pub shield_margin: Option<f32>,
    /// Who ends an episode at the target.
    pub stop: StopRule,
    /// Hide the progress bar.
    pub quiet: bool,
}

/// `hrlnav eval`: evaluates the agent `req` names over its trials and writes what it asks.
pub fn evaluate(req: &EvalRequest) -> Result<Summary> {
    Ok(evaluate_episodes(req)?.0)
}

/// [`evaluate`], with the episodes behind the summary in trial order (the report's bootstrap
/// resamples them).
pub fn evaluate_episodes(req: &EvalRequest) -> Result<(Summary, Vec<EpisodeInfo>)> {
    let mut d = Deployment::new(req.agent, &req.sim, req.run.as_deref(), req.shield_margin)?;
    let trials = req.trials.unwrap_or(d.cfg.eval.trials) as usize;
    anyhow::ensure!(trials > 0, "--trials must be at least 1");
    let seed = req.seed.unwrap_or(d.cfg.eval.seed);
    let mut env = d.env(req.envs.unwrap_or(d.cfg.eval.envs).min(trials as u32) as usize)?;
    if req.stop == StopRule::P3 {
        anyhow::ensure!(req.agent == Agent::Hrl, "--stop p3 needs an agent with a stop signal: --agent hrl");
        env.set_arrival(Arrival::Declared);
    }
    let kind = d.kind;
    let policy = d.policy(&env, seed);
    let bar = if req.quiet { indicatif::ProgressBar::hidden() } else { crate::progress::bar(trials as u64, "episodes") };
    let mut failures = req.failures.as_ref().map(|_| failures::Failures::default());
    let recording = if failures.is_some() { Recording::Every } else { Recording::First };
    let radius = env.robot().radius;
    let result = run_trials_with(&mut env, policy, trials, seed, recording, |trial, recorded| {
        bar.inc(1);
        if let (Some(f), Some(ep)) = (failures.as_mut(), recorded) {
            f.add(trial, ep, radius);
        }
    })?;
    bar.finish_and_clear();
    if let (Some(dir), Some(f)) = (&req.failures, failures.as_mut()) {
        f.write(dir, trials, &env)?;
    }
    if let Some(path) = &req.png {
        result.first.save_png(&env, false, path)?;
    }
    if let Some(path) = &req.trials_csv {
        crate::fsutil::write_atomic(path, trials_csv(&result).as_bytes())?;
    }
    Ok((Summary::new(policy.name(), kind.name(), seed, &result.episodes).with_policy(policy, &result), result.episodes))
}

/// SPL's per-episode term `S_i · l_i / max(p_i, l_i)`. A success whose shortest path could
/// not be computed counts 0, so SPL never overstates.
pub fn spl_term(success: bool, shortest_path: Option<f32>, path_length: f32) -> f64 {
    match (success, shortest_path) {
        (true, Some(l)) if l.max(path_length) > 0.0 => l as f64 / l.max(path_length) as f64,
        (true, Some(_)) => 1.0,
        _ => 0.0,
    }
}

/// Success weighted by (normalised inverse) path length: the mean of [`spl_term`].
pub fn spl(episodes: &[EpisodeInfo]) -> f64 {
    mean(episodes.iter().map(|e| spl_term(e.success, e.shortest_path, e.path_length)))
}

fn mean(xs: impl ExactSizeIterator<Item = f64>) -> f64 {
    let n = xs.len();
    if n == 0 { 0.0 } else { xs.sum::<f64>() / n as f64 }
}

/// Lower edges of the bands of [`Summary::by_distance`], m; the last band has no upper edge.
pub const DISTANCE_BANDS: [f32; 5] = [0.0, 5.0, 10.0, 15.0, 20.0];

/// Trials whose geodesic start–target distance lies in `[from_m, to_m)`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DistanceBand {
    pub from_m: f32,
    /// `None` for the last, open band.
    pub to_m: Option<f32>,
    pub trials: usize,
    pub success: f64,
    pub spl: f64,
}

impl DistanceBand {
    /// `"5-10 m"`, or `"20+ m"` for the open band.
    pub fn label(&self) -> String {
        match self.to_m {
            Some(t) => format!("{}-{} m", self.from_m, t),
            None => format!("{}+ m", self.from_m),
        }
    }
}

fn by_distance(episodes: &[EpisodeInfo]) -> Vec<DistanceBand> {
    DISTANCE_BANDS
        .iter()
        .enumerate()
        .map(|(k, &from_m)| {
            let to_m = DISTANCE_BANDS.get(k + 1).copied();
            let band: Vec<EpisodeInfo> =
                episodes.iter().filter(|e| e.shortest_path.is_some_and(|l| l >= from_m && to_m.is_none_or(|t| l < t))).copied().collect();
            DistanceBand { from_m, to_m, trials: band.len(), success: mean(band.iter().map(|e| e.success as u8 as f64)), spl: spl(&band) }
        })
        .collect()
}

/// One row of the results table.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    pub agent: String,
    pub env: String,
    pub trials: usize,
    pub success: f64,
    pub spl: f64,
    pub collision: f64,
    pub timeout: f64,
    /// Mean path driven per episode, m.
    pub mean_path_length: f64,
    pub mean_steps: f64,
    pub seed: u64,
    /// Success and SPL per band of geodesic start–target distance ([`DISTANCE_BANDS`]):
    /// where an agent fails, near targets or far ones.
    pub by_distance: Vec<DistanceBand>,
    /// The policy's own figures ([`Policy::figures`]) and, for a policy with a stop signal,
    /// `success_p3_stop`: the share of trials that its stop signal would have ended in success.
    #[serde(flatten)]
    pub extra: BTreeMap<String, f64>,
}

impl Summary {
    pub fn new(agent: &str, env: &str, seed: u64, episodes: &[EpisodeInfo]) -> Self {
        let rate = |f: fn(&EpisodeInfo) -> bool| mean(episodes.iter().map(|e| f(e) as u8 as f64));
        Self {
            agent: agent.to_string(),
            env: env.to_string(),
            trials: episodes.len(),
            success: rate(|e| e.success),
            spl: spl(episodes),
            collision: rate(|e| e.collision),
            timeout: rate(|e| e.timeout),
            mean_path_length: mean(episodes.iter().map(|e| e.path_length as f64)),
            mean_steps: mean(episodes.iter().map(|e| e.steps as f64)),
            seed,
            by_distance: by_distance(episodes),
            extra: BTreeMap::new(),
        }
    }

    /// This summary with the policy's figures and the stop-signal success of `trials`.
    pub fn with_policy(mut self, policy: &dyn Policy, trials: &Trials) -> Self {
        self.extra.extend(policy.figures().into_iter().map(|(k, v)| (k.to_string(), v)));
        if let Some(stops) = trials.stops.iter().copied().collect::<Option<Vec<bool>>>() {
            self.extra.insert("success_p3_stop".into(), mean(stops.iter().map(|&s| s as u8 as f64)));
        }
        self
    }

    /// A readable table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "agent {:<8} env {:<6} trials {}\n  success    {:.3}\n  SPL        {:.3}\n  collision  {:.3}\n  timeout    {:.3}\n  path [m]   {:.2}\
                \n  steps      {:.1}\n  by geodesic distance:",
            self.agent, self.env, self.trials, self.success, self.spl, self.collision, self.timeout, self.mean_path_length, self.mean_steps
        );
        for b in self.by_distance.iter().filter(|b| b.trials > 0) {
            s += &format!("\n    {:<8} trials {:>4}  success {:.3}  SPL {:.3}", b.label(), b.trials, b.success, b.spl);
        }
        s
    }
}

/// One row per trial (`eval --trials-csv`): its outcome, the path driven against the
/// geodesic shortest path, SPL's term, and whether the policy's stop signal (if it has one)
/// would have ended it in success.
pub fn trials_csv(trials: &Trials) -> String {
    let mut out = String::from("trial,success,collision,timeout,steps,path_length,shortest_path,spl,stop_success\n");
    let opt = |x: Option<String>| x.unwrap_or_default();
    for (k, (e, stop)) in trials.episodes.iter().zip(&trials.stops).enumerate() {
        out += &format!(
            "{k},{},{},{},{},{:.3},{},{:.4},{}\n",
            e.success as u8,
            e.collision as u8,
            e.timeout as u8,
            e.steps,
            e.path_length,
            opt(e.shortest_path.map(|l| format!("{l:.3}"))),
            spl_term(e.success, e.shortest_path, e.path_length),
            opt(stop.map(|s| (s as u8).to_string())),
        );
    }
    out
}
