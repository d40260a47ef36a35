//! The `hrlnav` command line: parse, load the config, call the library.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

use crate::agent::Policy;
use crate::agent::frontier::FrontierExplorer;
use crate::agent::random::RandomWalker;
use crate::agent::shield::{Shield, Shielded};
use crate::config::{BackendKind, Config, WorldKind};
use crate::eval::{RecordedEpisode, Summary, run_trials};
use crate::render::{EpisodePicture, GridPanels, save_episode};
use crate::rl::train::{TaskConfig, Trainer};
use crate::sim::VecEnv;
use crate::sim::sensor::GRID_CHANNELS;
use crate::sim::sensor::gpu::GridReadback;
use crate::sim::sensor::open_backend;
use crate::train::flat::FlatTrainer;
use crate::train::hrl::HrlTrainer;
use crate::train::{AgentKind as TrainedAgent, RunTrainer};
use crate::vae::data::{CollectSettings, GridSet};
use crate::vae::train::{VaeTrainConfig, VaeTrainer, show};
use crate::vae::{GridKind, TrainedVae};

#[derive(Parser)]
#[command(name = "hrlnav", version, about = "Sensor-based navigation with hierarchical RL: batched lidar simulator and agents")]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
enum AgentKind {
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

/// Tasks `hrlnav td3` can learn.
#[derive(Clone, Copy, ValueEnum)]
enum Task {
    /// Gymnasium's Pendulum-v1, built in (configs/td3-pendulum.toml).
    Pendulum,
}

#[derive(clap::Args)]
struct Common {
    /// TOML file overriding any subset of the embedded defaults (configs/default.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// World family; defaults to `world.kind`.
    #[arg(long)]
    env: Option<WorldKind>,
    /// Sensor backend; defaults to `sim.backend`.
    #[arg(long)]
    backend: Option<BackendKind>,
}

#[derive(Subcommand)]
enum Command {
    /// Env steps per second of the full simulator step with random actions.
    Bench {
        #[command(flatten)]
        common: Common,
        #[arg(long)]
        envs: Option<u32>,
        #[arg(long)]
        steps: Option<u32>,
        #[arg(long)]
        seed: Option<u64>,
        /// GPU backend: leave scans and grids in device memory, as for a learner on the same
        /// device, instead of copying them into host observations.
        #[arg(long)]
        device_grids: bool,
        /// Also encode every env's grid after every step with this grid's shipped VAE
        /// encoder (on the CPU), and report its share.
        #[arg(long, value_enum)]
        encoder: Option<GridKind>,
        /// Weights for `--encoder` (a `vae.bpk` of `train-vae`) instead of the shipped ones.
        #[arg(long, requires = "encoder")]
        encoder_weights: Option<PathBuf>,
        /// One JSON line instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Success, SPL, collision and timeout rates over many trials.
    Eval {
        #[command(flatten)]
        common: Common,
        #[arg(long, value_enum, default_value = "random")]
        agent: AgentKind,
        /// Run folder of a trained agent (`hrlnav train --out`); its config applies.
        #[arg(long, conflicts_with = "config")]
        run: Option<PathBuf>,
        #[arg(long)]
        trials: Option<u32>,
        #[arg(long)]
        seed: Option<u64>,
        /// Parallel envs; defaults to `eval.envs`.
        #[arg(long)]
        envs: Option<u32>,
        /// Also draw the first trial's trajectory into this PNG.
        #[arg(long)]
        png: Option<PathBuf>,
        /// Also write one CSV row per trial here (outcome, steps, path, geodesic shortest
        /// path, SPL term).
        #[arg(long)]
        trials_csv: Option<PathBuf>,
        /// Deploy the trained agent behind the safety filter (src/agent/shield.rs) with this
        /// margin, m, when its run trained without one.
        #[arg(long)]
        shield_margin: Option<f32>,
        #[arg(long)]
        json: bool,
    },
    /// Draws one episode (walls, target, start, trajectory) into a PNG.
    Render {
        #[command(flatten)]
        common: Common,
        #[arg(long, value_enum, default_value = "random")]
        agent: AgentKind,
        /// Run folder of a trained agent (`hrlnav train --out`); its config applies.
        #[arg(long, conflicts_with = "config")]
        run: Option<PathBuf>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Episodes to draw, seeds `seed`, `seed + 1`, …; more than one writes
        /// `<out stem>-<k>.png`.
        #[arg(long, default_value_t = 1)]
        episodes: u32,
        #[arg(long, default_value = "episode.png")]
        out: PathBuf,
        /// Draw the far and near grids of the last step beside the map.
        #[arg(long)]
        grids: bool,
        /// Deploy the trained agent behind the safety filter (src/agent/shield.rs) with this
        /// margin, m, when its run trained without one.
        #[arg(long)]
        shield_margin: Option<f32>,
    },
    /// Trains an agent on parallel envs; the run folder gets the resolved config, the
    /// encoder, checkpoints, `metrics.csv` and `curves.png`.
    Train {
        /// Run config (see configs/rooms-flat.toml); required unless resuming.
        #[arg(long, required_unless_present = "resume", conflicts_with = "resume")]
        config: Option<PathBuf>,
        /// Run folder to create.
        #[arg(long, required_unless_present = "resume", conflicts_with = "resume")]
        out: Option<PathBuf>,
        /// Continue the run in this folder from its last checkpoint.
        #[arg(long)]
        resume: Option<PathBuf>,
        /// Env transitions in total, overriding `train.steps` (also when resuming).
        #[arg(long)]
        steps: Option<u64>,
        /// Threads for the simulator and the learner; defaults to every core.
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Records far and near grids from random-walker rollouts, for `train-vae`.
    CollectGrids {
        /// Simulator config (worlds, lidar, grids) overriding the embedded defaults.
        #[arg(long)]
        config: Option<PathBuf>,
        /// World families, comma-separated; samples are split evenly over them.
        #[arg(long, value_delimiter = ',', default_value = "rooms,mazes")]
        env: Vec<WorldKind>,
        #[arg(long, default_value_t = 40_000)]
        samples: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Folder to write `grids.bpk` into.
        #[arg(long)]
        out: PathBuf,
    },
    /// Trains the VAE of one grid on collected grids; the run folder gets the weights
    /// (`vae.bpk`), a checkpoint, `metrics.csv` and `loss.png`, after every epoch.
    TrainVae {
        #[arg(long, value_enum)]
        grid: GridKind,
        /// Folder written by `collect-grids`.
        #[arg(long)]
        data: PathBuf,
        /// Run folder.
        #[arg(long)]
        out: PathBuf,
        /// TOML file overriding any subset of configs/vae-<grid>.toml.
        #[arg(long, conflicts_with = "resume")]
        config: Option<PathBuf>,
        /// Continue the run in `--out` from its checkpoint (its config applies).
        #[arg(long)]
        resume: bool,
        /// Total epochs, overriding `train.epochs` (also when resuming).
        #[arg(long)]
        epochs: Option<usize>,
    },
    /// Reconstruction quality of a VAE on grids from worlds not seen in training.
    VaeEval {
        #[arg(long, value_enum)]
        grid: GridKind,
        /// Weights file (`vae.bpk` of a train-vae run); defaults to the shipped weights.
        #[arg(long)]
        weights: Option<PathBuf>,
        /// Grids from `collect-grids`; by default, fresh ones from `--seed` in both families.
        #[arg(long)]
        data: Option<PathBuf>,
        /// Simulator config for fresh grids.
        #[arg(long, conflicts_with = "data")]
        config: Option<PathBuf>,
        /// Fresh grids to collect.
        #[arg(long, default_value_t = 4000, conflicts_with = "data")]
        samples: usize,
        /// Seed of the fresh grids' worlds; far from the training data's seeds.
        #[arg(long, default_value_t = 1_000_000, conflicts_with = "data")]
        seed: u64,
        /// Draw 16 inputs beside their reconstructions into this PNG.
        #[arg(long)]
        png: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// The paper's Table 1 beside ours: the random walker, the flat agent and the hierarchy
    /// in rooms and mazes, success and SPL, every cell evaluated on the same trials; writes
    /// Markdown (`--out`), the evaluations as JSON beside it, and one CSV row per trial in
    /// `trials/<agent>-<env>.csv` beside that.
    Report {
        /// Folder holding the run folders `flat/<world>/` and `hrl/<world>/`.
        #[arg(long, default_value = "results")]
        results: PathBuf,
        /// Trials per cell; defaults to `eval.trials` (1000).
        #[arg(long)]
        trials: Option<u32>,
        /// First evaluation seed; defaults to `eval.seed`.
        #[arg(long)]
        seed: Option<u64>,
        #[arg(long, default_value = "results/table.md")]
        out: PathBuf,
        /// Deploy every trained agent whose run has no safety filter behind one with this
        /// margin, m (the random walker stays as it is).
        #[arg(long)]
        shield_margin: Option<f32>,
    },
    /// The ablation table: one row per run folder under `RESULTS/ablations/<name>/<world>/`
    /// (and the headline runs), read from each folder's README, config, eval.json and metrics.
    Ablations {
        #[arg(long, default_value = "results")]
        results: PathBuf,
        #[arg(long, default_value = "docs/ablations.md")]
        out: PathBuf,
    },
    /// Trains TD3 on a task, then evaluates 10 deterministic episodes (`train.eval_episodes`).
    Td3 {
        #[arg(long, value_enum)]
        task: Task,
        /// TOML file overriding any subset of the task's embedded defaults.
        #[arg(long, conflicts_with = "resume")]
        config: Option<PathBuf>,
        /// Env transitions in total, all envs together; defaults to `train.steps`. With
        /// `--resume`, the total including the checkpoint's steps.
        #[arg(long)]
        steps: Option<u64>,
        #[arg(long, default_value_t = 0, conflicts_with = "resume")]
        seed: u64,
        /// Continue the run saved in this checkpoint (its config and seed apply).
        #[arg(long)]
        resume: Option<PathBuf>,
        /// Write a checkpoint here at the end, and every `--checkpoint-every` steps.
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        #[arg(long, requires = "checkpoint")]
        checkpoint_every: Option<u64>,
        /// Threads of the learner (flex's matmuls). One is the default: at these sizes the
        /// second core costs more in synchronisation than it gives (measured on 2 cores:
        /// 86.8 updates/s with 1 thread, 61.5 with 2, 400-300 nets).
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// One JSON line instead of a table.
        #[arg(long)]
        json: bool,
    },
}

/// Entry point of the binary.
pub fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

struct Setup {
    cfg: Config,
    kind: WorldKind,
}

fn setup(common: &Common) -> Result<Setup> {
    let mut cfg = Config::load(common.config.as_deref())?;
    if let Some(b) = common.backend {
        cfg.sim.backend = b;
    }
    let kind = common.env.unwrap_or(cfg.world.kind);
    Ok(Setup { cfg, kind })
}

/// The simulator setup and, for a trained agent, its policy: the random walker runs on
/// `common`'s config (`None`: the caller seeds one per run), a trained agent on its run's
/// config (whose world family `--env` may change).
fn agent_setup(common: &Common, agent: AgentKind, run: Option<&std::path::Path>, shield_margin: Option<f32>) -> Result<(Setup, Option<Box<dyn Policy>>)> {
    let device = burn::tensor::Device::flex();
    let (cfg, policy): (_, Box<dyn Policy>) = match agent {
        AgentKind::Random | AgentKind::Frontier => {
            anyhow::ensure!(run.is_none(), "--run is for trained agents; the random walker and the frontier explorer need none");
            anyhow::ensure!(shield_margin.is_none(), "--shield-margin is for trained agents");
            let s = setup(common)?;
            let explorer: Option<Box<dyn Policy>> = match agent {
                AgentKind::Frontier => Some(Box::new(FrontierExplorer::for_sim(&s.cfg)?)),
                _ => None,
            };
            return Ok((s, explorer));
        }
        AgentKind::Flat => {
            let run = run.context("--agent flat needs --run DIR (a folder written by `hrlnav train`)")?;
            let (cfg, policy) = crate::train::flat::load_policy(run, &device)?;
            (cfg, Box::new(policy))
        }
        AgentKind::Hrl => {
            let run = run.context("--agent hrl needs --run DIR (a folder written by `hrlnav train`)")?;
            let (cfg, policy) = crate::train::hrl::load_policy(run, &device)?;
            (cfg, Box::new(policy))
        }
    };
    anyhow::ensure!(shield_margin.is_none_or(|m| m >= 0.0), "--shield-margin must be >= 0");
    let policy = match shield_margin.filter(|_| cfg.run.shield_margin().is_none()) {
        Some(m) => Box::new(Shielded::new(policy, Shield::for_sim(&cfg.sim, Some(m))?.expect("a margin gives a filter"))),
        None => policy,
    };
    let mut sim = cfg.sim;
    if let Some(b) = common.backend {
        sim.sim.backend = b;
    }
    let kind = common.env.unwrap_or(sim.world.kind);
    // Evaluation draws from the whole distribution: no curriculum.
    sim.curriculum = Default::default();
    Ok((Setup { cfg: sim, kind }, Some(policy)))
}

/// The trained policy or the explorer, else the random walker seeded `seed`.
fn policy_or_walker(trained: Option<Box<dyn Policy>>, env: &VecEnv, seed: u64) -> Box<dyn Policy> {
    trained.unwrap_or_else(|| Box::new(RandomWalker::new(env.robot(), seed)))
}

/// Evaluates `agent` over `trials` (defaults from the config), drawing the first trial into
/// `png`; `quiet` hides the progress bar.
#[allow(clippy::too_many_arguments)]
fn evaluate(
    common: &Common,
    agent: AgentKind,
    run: Option<&std::path::Path>,
    trials: Option<u32>,
    seed: Option<u64>,
    envs: Option<u32>,
    png: Option<&std::path::Path>,
    trials_csv: Option<&std::path::Path>,
    shield_margin: Option<f32>,
    quiet: bool,
) -> Result<Summary> {
    let (s, trained) = agent_setup(common, agent, run, shield_margin)?;
    let trials = trials.unwrap_or(s.cfg.eval.trials) as usize;
    anyhow::ensure!(trials > 0, "--trials must be at least 1");
    let seed = seed.unwrap_or(s.cfg.eval.seed);
    let mut env = make_env(&s, envs.unwrap_or(s.cfg.eval.envs).min(trials as u32), GridReadback::Host)?;
    let mut policy = policy_or_walker(trained, &env, seed);
    let bar = if quiet { ProgressBar::hidden() } else { progress(trials as u64, "episodes") };
    let result = run_trials(&mut env, policy.as_mut(), trials, seed, || bar.inc(1))?;
    bar.finish_and_clear();
    if let Some(path) = png {
        save_recorded(&env, &result.first, false, path)?;
    }
    if let Some(path) = trials_csv {
        crate::fsutil::write_atomic(path, crate::eval::trials_csv(&result).as_bytes())?;
    }
    Ok(Summary::new(policy.name(), s.kind.name(), seed, &result.episodes).with_policy(policy.as_ref(), &result))
}

/// `dir/stem.ext` → `dir/stem-k.ext`.
fn numbered(path: &std::path::Path, k: u32) -> PathBuf {
    let stem = path.file_stem().map_or("episode".into(), |s| s.to_string_lossy().into_owned());
    let ext = path.extension().map_or("png".into(), |e| e.to_string_lossy().into_owned());
    path.with_file_name(format!("{stem}-{k}.{ext}"))
}

fn make_env(s: &Setup, n: u32, readback: GridReadback) -> Result<VecEnv> {
    let sensor = open_backend(&s.cfg, s.cfg.sim.backend, readback)?;
    VecEnv::new(&s.cfg, s.kind, n as usize, sensor)
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Bench { common, envs, steps, seed, device_grids, encoder, encoder_weights, json } => {
            let s = setup(&common)?;
            anyhow::ensure!(!(device_grids && encoder.is_some()), "--encoder reads host grids; leave out --device-grids");
            let device = burn::tensor::Device::flex();
            let encoder = match (encoder, &encoder_weights) {
                (Some(g), Some(path)) => {
                    let trained = TrainedVae::load(path, &device)?;
                    anyhow::ensure!(trained.grid == g, "{} holds the {} VAE, not the {} one", path.display(), trained.grid.name(), g.name());
                    Some(crate::vae::GridEncoder::new(trained, &device))
                }
                (Some(g), None) => Some(crate::vae::GridEncoder::shipped(g, &device)?),
                (None, _) => None,
            };
            let mut env = make_env(&s, envs.unwrap_or(s.cfg.bench.envs), if device_grids { GridReadback::Device } else { GridReadback::Host })?;
            let steps = steps.unwrap_or(s.cfg.bench.steps) as usize;
            let report = crate::bench::run(&mut env, s.kind.name(), steps, seed.unwrap_or(s.cfg.bench.seed), !device_grids, encoder.as_ref())?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                println!("{}", report.table());
            }
        }
        Command::Eval { common, agent, run, trials, seed, envs, png, trials_csv, shield_margin, json } => {
            let summary = evaluate(&common, agent, run.as_deref(), trials, seed, envs, png.as_deref(), trials_csv.as_deref(), shield_margin, json)?;
            if json {
                println!("{}", serde_json::to_string(&summary)?);
            } else {
                println!("{}", summary.table());
            }
        }
        Command::Report { results, trials, seed, out, shield_margin } => {
            let mut cells = Vec::new();
            for world in [WorldKind::Rooms, WorldKind::Mazes] {
                let common = Common { config: None, env: Some(world), backend: None };
                for (agent, name) in [(AgentKind::Random, "random"), (AgentKind::Flat, "flat"), (AgentKind::Hrl, "hrl"), (AgentKind::Frontier, "frontier")] {
                    let trained = matches!(agent, AgentKind::Flat | AgentKind::Hrl);
                    let run = trained.then(|| results.join(name).join(world.name()));
                    let summary = match &run {
                        Some(dir) if !dir.join("config.toml").is_file() => {
                            eprintln!("report: no run folder {}; its cell stays empty", dir.display());
                            None
                        }
                        _ => {
                            eprintln!("report: evaluating {name} in {}", world.name());
                            let csv = out.with_file_name("trials").join(format!("{name}-{}.csv", world.name()));
                            Some(evaluate(&common, agent, run.as_deref(), trials, seed, None, None, Some(&csv), shield_margin.filter(|_| trained), false)?)
                        }
                    };
                    if let (Some(dir), Some(summary)) = (&run, &summary) {
                        crate::report::write_eval(dir, summary)?;
                    }
                    let beyond_paper = match (&run, &summary) {
                        (Some(dir), Some(_)) => crate::report::beyond_paper(&crate::train::RunConfig::load(&dir.join("config.toml"))?.run, shield_margin),
                        _ if agent == AgentKind::Frontier => crate::report::FRONTIER.into(),
                        _ => String::new(),
                    };
                    cells.push(crate::report::Cell { agent: name.into(), world: world.name().into(), run, beyond_paper, summary });
                }
            }
            let command = format!("cargo run --release -- report{}", shield_margin.map_or(String::new(), |m| format!(" --shield-margin {m}")));
            let table = crate::report::table_md(&cells, &command);
            crate::fsutil::write_atomic(&out, table.as_bytes())?;
            crate::fsutil::write_atomic(&out.with_extension("json"), serde_json::to_string_pretty(&cells)?.as_bytes())?;
            println!("{table}\n{}: written, with the evaluations in {}", out.display(), out.with_extension("json").display());
        }
        Command::Ablations { results, out } => println!("{}\n{}: written", crate::ablations::write(&results, &out)?, out.display()),
        Command::Render { common, agent, run, seed, episodes, out, grids, shield_margin } => {
            let (s, trained) = agent_setup(&common, agent, run.as_deref(), shield_margin)?;
            let mut env = make_env(&s, 1, GridReadback::Host)?;
            let mut trained = trained;
            for k in 0..episodes.max(1) {
                let seed = seed + k as u64;
                let mut walker = RandomWalker::new(env.robot(), seed);
                let policy: &mut dyn Policy = match trained.as_mut() {
                    Some(p) => p.as_mut(),
                    None => &mut walker,
                };
                let first = run_trials(&mut env, policy, 1, seed, || {})?.first;
                let path = if episodes > 1 { numbered(&out, k) } else { out.clone() };
                save_recorded(&env, &first, grids, &path)?;
                let i = first.info;
                println!(
                    "{}: {} after {} steps, path {:.2} m",
                    path.display(),
                    if i.success {
                        "target reached"
                    } else if i.collision {
                        "collision"
                    } else {
                        "timeout"
                    },
                    i.steps,
                    i.path_length
                );
            }
        }
        Command::Train { config, out, resume, steps, threads } => {
            if let Some(t) = threads {
                rayon::ThreadPoolBuilder::new().num_threads(t.max(1)).build_global()?;
            }
            let device = burn::tensor::Device::flex();
            let far = || crate::vae::shipped_weights(GridKind::Far).to_vec();
            match (&resume, &config, &out) {
                (Some(dir), _, _) => {
                    match crate::train::RunConfig::load(&dir.join("config.toml")).with_context(|| format!("{} is not a run folder", dir.display()))?.run.agent {
                        TrainedAgent::Flat => train_run(FlatTrainer::resume(dir, &device)?, dir, steps),
                        TrainedAgent::Hrl => train_run(HrlTrainer::resume(dir, &device)?, dir, steps),
                    }
                }
                (None, Some(cfg), Some(dir)) => {
                    anyhow::ensure!(!dir.join("checkpoint.bpk").exists(), "{} already holds a run; continue it with --resume {}", dir.display(), dir.display());
                    let cfg = crate::train::RunConfig::load(cfg)?;
                    match cfg.run.agent {
                        TrainedAgent::Flat => train_run(FlatTrainer::new(cfg, far(), &device)?, dir, steps),
                        TrainedAgent::Hrl => train_run(HrlTrainer::new(cfg, far(), crate::vae::shipped_weights(GridKind::Near).to_vec(), &device)?, dir, steps),
                    }
                }
                _ => unreachable!("clap requires --config and --out without --resume"),
            }?;
        }
        Command::CollectGrids { config, env, samples, seed, out } => {
            let cfg = Config::load(config.as_deref())?;
            anyhow::ensure!(samples > 0, "--samples must be at least 1");
            let bar = progress(samples as u64, "grids");
            let set = crate::vae::data::collect(&cfg, &env, samples, seed, &CollectSettings::default(), |n| bar.set_position(n as u64))?;
            bar.finish_and_clear();
            set.save(&out)?;
            let i = &set.info;
            println!(
                "{}: {} grids ({}), target in the far grid in {:.1} %, in the near grid in {:.1} %",
                GridSet::path(&out).display(),
                i.samples,
                env.iter().map(|k| k.name()).collect::<Vec<_>>().join(", "),
                100.0 * i.target_in_far,
                100.0 * i.target_in_near
            );
        }
        Command::TrainVae { grid, data, out, config, resume, epochs } => {
            let device = burn::tensor::Device::flex();
            let set = GridSet::load(&data)?;
            let mut trainer =
                if resume { VaeTrainer::resume(&out, &device)? } else { VaeTrainer::new(VaeTrainConfig::load(grid, config.as_deref())?, &set, &device)? };
            anyhow::ensure!(trainer.cfg.grid == grid, "the run in {} trains the {} VAE, not the {} one", out.display(), trainer.cfg.grid.name(), grid.name());
            let total = epochs.unwrap_or(trainer.cfg.train.epochs);
            let per_epoch = trainer.split(&set).0.len() as u64;
            while trainer.epoch < total {
                let bar = progress(per_epoch, &format!("grids, epoch {}/{total}", trainer.epoch + 1));
                let log = trainer.train_epoch(&set, |n| bar.set_position(n as u64))?.clone();
                bar.finish_and_clear();
                trainer.save(&out)?;
                let v = &log.validation;
                println!(
                    "epoch {:>3}: train recon {:.2} kl {:.2} | validation recon {:.2} kl {:.2}, occupied IoU {}, target recall {} (precision {}) | {:.0} grids/s",
                    log.epoch,
                    log.train_recon,
                    log.train_kl,
                    v.recon_loss,
                    v.kl,
                    show(v.occupied_iou),
                    show(v.target_recall),
                    show(v.target_precision),
                    log.grids_per_sec
                );
            }
            println!("{}: weights after {} epochs", out.join("vae.bpk").display(), trainer.epoch);
        }
        Command::VaeEval { grid, weights, data, config, samples, seed, png, json } => {
            let device = burn::tensor::Device::flex();
            let trained = match &weights {
                Some(path) => TrainedVae::load(path, &device)?,
                None => TrainedVae::shipped(grid, &device)?,
            };
            anyhow::ensure!(trained.grid == grid, "the weights are of the {} VAE, not the {} one", trained.grid.name(), grid.name());
            let set = match &data {
                Some(dir) => GridSet::load(dir)?,
                None => {
                    anyhow::ensure!(samples > 0, "--samples must be at least 1");
                    crate::vae::data::collect(
                        &Config::load(config.as_deref())?,
                        &[WorldKind::Rooms, WorldKind::Mazes],
                        samples,
                        seed,
                        &CollectSettings::default(),
                        |_| {},
                    )?
                }
            };
            anyhow::ensure!(
                set.size(grid) == trained.config.size,
                "the data's {} grids are {} cells wide, the VAE's {}",
                grid.name(),
                set.size(grid),
                trained.config.size
            );
            let grids = set.batch(grid, &(0..set.len()).collect::<Vec<_>>());
            let e = crate::vae::train::evaluate(&trained.vae, &trained.config, &grids, &device);
            if let Some(path) = png {
                save_reconstructions(&trained, &set, grid, &device, &path)?;
            }
            let report = VaeEvalReport {
                grid: grid.name(),
                weights: weights.map_or("shipped".into(), |p| p.display().to_string()),
                data: data.map_or(format!("fresh: {samples} grids from rooms and mazes, seed {seed}"), |d| d.display().to_string()),
                latent: trained.config.latent,
                eval: e,
            };
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                let e = &report.eval;
                println!(
                    "{} VAE (latent {}) on {} grids ({})\n  occupied IoU      {}\n  target recall     {} ({} grids with a target)\n  target precision  {}\n  cell accuracy     {}\n  recon loss        {:.2}\n  KL                {:.2}",
                    report.grid,
                    report.latent,
                    e.samples,
                    report.data,
                    show(e.occupied_iou),
                    show(e.target_recall),
                    e.samples_with_target,
                    show(e.target_precision),
                    show(e.cell_accuracy),
                    e.recon_loss,
                    e.kl
                );
            }
        }
        Command::Td3 { task: Task::Pendulum, config, steps, seed, resume, checkpoint, checkpoint_every, threads, json } => {
            // Nothing has used rayon yet in this process, so its global pool is still unbuilt.
            rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build_global()?;
            let device = burn::tensor::Device::flex();
            let mut trainer = match &resume {
                Some(path) => crate::rl::checkpoint::load(path, &device)?,
                None => Trainer::new(TaskConfig::load_pendulum(config.as_deref())?, seed, &device)?,
            };
            let report = train_td3(&mut trainer, "pendulum", steps, checkpoint.as_deref(), checkpoint_every, json)?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                println!("{}", report.table());
            }
        }
    }
    Ok(())
}

/// Trains to `steps` (or `train.steps`), checkpointing as asked, and evaluates.
fn train_td3(
    trainer: &mut Trainer,
    task: &str,
    steps: Option<u64>,
    checkpoint: Option<&std::path::Path>,
    every: Option<u64>,
    quiet: bool,
) -> Result<Td3Report> {
    let total = steps.unwrap_or(trainer.config().train.steps);
    let (start_steps, start_updates) = (trainer.steps(), trainer.agent().updates());
    let bar = if quiet { ProgressBar::hidden() } else { progress(total, "steps") };
    let chunk = every.unwrap_or(1000).max(1);
    let t0 = std::time::Instant::now();
    while trainer.steps() < total {
        trainer.train(total.min(trainer.steps() + chunk));
        bar.set_position(trainer.steps());
        if let (Some(path), Some(_)) = (checkpoint, every) {
            crate::rl::checkpoint::save(trainer, path)?;
        }
    }
    let wall_s = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    if let Some(path) = checkpoint {
        crate::rl::checkpoint::save(trainer, path)?;
    }
    let eval = trainer.evaluate(trainer.config().train.eval_episodes);
    let updates = trainer.agent().updates() - start_updates;
    Ok(Td3Report {
        task: task.into(),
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
#[derive(serde::Serialize)]
struct Td3Report {
    task: String,
    /// Env transitions collected in total (including a resumed checkpoint's).
    steps: u64,
    steps_this_run: u64,
    seed: u64,
    mean_return: f64,
    std_return: f64,
    eval_episodes: usize,
    wall_s: f64,
    /// Gradient updates in this run.
    updates: u64,
    updates_per_sec: f64,
    hidden: Vec<usize>,
    envs: usize,
}

impl Td3Report {
    fn table(&self) -> String {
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

/// What `hrlnav vae-eval` prints.
#[derive(serde::Serialize)]
struct VaeEvalReport {
    grid: &'static str,
    weights: String,
    data: String,
    latent: usize,
    #[serde(flatten)]
    eval: crate::vae::train::Evaluation,
}

/// The first 16 samples (those with a target first) beside their reconstructions.
fn save_reconstructions(trained: &TrainedVae, set: &GridSet, grid: GridKind, device: &burn::tensor::Device, path: &std::path::Path) -> Result<()> {
    const SHOWN: usize = 16;
    let with_target = (0..set.len()).filter(|&i| crate::vae::data::has_target(set.grid(grid, i)));
    let picked: Vec<usize> =
        with_target.take(SHOWN / 2).chain((0..set.len()).filter(|&i| !crate::vae::data::has_target(set.grid(grid, i))).take(SHOWN / 2)).collect();
    let s = trained.config.size;
    let inputs = set.batch(grid, &picked);
    let x = burn::tensor::Tensor::<4>::from_data(burn::tensor::TensorData::new(inputs.clone(), [picked.len(), GRID_CHANNELS, s, s]), device);
    let logits = trained.vae.reconstruct(x).into_data().try_into_vec::<f32>().expect("f32 logits");
    let outputs = crate::vae::decode_grids(&logits, s);
    let floats = GRID_CHANNELS * s * s;
    let pairs: Vec<(&[f32], &[f32])> = inputs.chunks_exact(floats).zip(outputs.chunks_exact(floats)).collect();
    crate::render::save_grid_pairs(&pairs, s as u32, path)
}

/// Trains to `steps` (default: the config's) with a progress bar, then prints a summary.
fn train_run<T: RunTrainer>(mut trainer: T, dir: &std::path::Path, steps: Option<u64>) -> Result<()> {
    if let Some(steps) = steps {
        // An end before the checkpoint would be written into config.toml while the run's
        // checkpoint stands past it (a resume with --steps 3580000 of a run at 3.6 M did so).
        anyhow::ensure!(steps >= trainer.steps(), "{}: --steps {steps} is before the run's checkpoint at {} env steps", dir.display(), trainer.steps());
        trainer.set_steps(steps);
    }
    let total = trainer.cfg().run.train.steps;
    let bar = progress(total, "env steps");
    bar.set_position(trainer.steps());
    let mut rows = trainer.rows().len();
    crate::train::train(&mut trainer, total, dir, |t| {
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
    let log = trainer.rows();
    let last = log.last();
    println!(
        "{}: {} env steps, {} episodes, {} updates in {:.0} s; last window: success {:.3}, return {:.2}",
        dir.display(),
        trainer.steps(),
        trainer.episodes(),
        trainer.updates(),
        trainer.wall_s(),
        last.map_or(f64::NAN, |r| r.success_rate),
        last.map_or(f64::NAN, |r| r.mean_return)
    );
    Ok(())
}

fn progress(len: u64, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    let template = format!("{{bar:40}} {{pos}}/{{len}} {unit} [{{elapsed_precise}}, eta {{eta}}] {{msg}}");
    bar.set_style(ProgressStyle::with_template(&template).expect("valid template"));
    bar
}

fn save_recorded(env: &VecEnv, rec: &RecordedEpisode, grids: bool, path: &std::path::Path) -> Result<()> {
    let spec = env.spec();
    let pic = EpisodePicture {
        world: &rec.world,
        trajectory: &rec.trajectory,
        markers: &rec.markers,
        robot_radius: env.robot().radius,
        reach_distance: env.robot().reach_distance,
        grids: grids.then(|| GridPanels { far: (&rec.final_obs.far[..], spec.far), near: (&rec.final_obs.near[..], spec.near) }),
    };
    save_episode(&pic, path)
}
