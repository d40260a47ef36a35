//! The `hrlnav` command line: parse the arguments, call one library function per command, print.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};

use crate::bench::BenchRequest;
use crate::config::{BackendKind, WorldKind};
use crate::eval::render::RenderRequest;
use crate::eval::{Agent, EvalRequest, SimChoice, StopRule};
use crate::report::ReportRequest;
use crate::rl::train::Td3Request;
use crate::train::Start;
use crate::train::p3::TrainP3Request;
use crate::vae::GridKind;
use crate::vae::command::{TrainVaeRequest, VaeEvalRequest};

#[derive(Parser)]
#[command(name = "hrlnav", version, about = "Sensor-based navigation with hierarchical RL: batched lidar simulator and agents")]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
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

impl Common {
    fn sim(self) -> SimChoice {
        SimChoice { config: self.config, env: self.env, backend: self.backend, task_defaults: false }
    }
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
        agent: Agent,
        /// Run folder of a trained agent (`hrlnav train --out`); its config applies, with the
        /// task sections of `--config` (world, episode, reward, eval, sim) on top.
        #[arg(long)]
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
        /// Also sort the failed trials by kind into this folder: failures.json (counts, each
        /// failed trial's kind) and a picture of the first trial of each kind
        /// (src/eval/failures.rs).
        #[arg(long)]
        failures: Option<PathBuf>,
        /// Deploy the trained agent behind the safety filter (src/agent/shield.rs) with this
        /// margin, m, when its run trained without one.
        #[arg(long)]
        shield_margin: Option<f32>,
        /// Who ends an episode at the target: the simulator (the paper's evaluation), or the
        /// agent's own stop signal (`p3`: the episode ends when it fires, in success only
        /// within the reach distance).
        #[arg(long, value_enum, default_value = "simulator")]
        stop: StopRule,
        #[arg(long)]
        json: bool,
    },
    /// Draws episodes as paper figures (PNG or SVG, optionally a GIF), or compact pictures.
    Render {
        #[command(flatten)]
        common: Common,
        #[arg(long, value_enum, default_value = "random")]
        agent: Agent,
        /// Run folder of a trained agent (`hrlnav train --out`); its config applies, with the
        /// task sections of `--config` on top.
        #[arg(long)]
        run: Option<PathBuf>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Episodes to draw, the first of `--outcome` from seed `seed` on; more than one writes
        /// `<out stem>-<k>.<ext>`.
        #[arg(long, default_value_t = 1)]
        episodes: u32,
        /// The figure (legend, 1 m scale bar, caption line): SVG where the extension is
        /// `.svg`, PNG otherwise.
        #[arg(long, default_value = "episode.png")]
        out: PathBuf,
        /// Also write the figure as SVG beside `--out` (same stem).
        #[arg(long, conflicts_with = "grids")]
        svg: bool,
        /// Draw the compact picture with the far and near grids of the last step beside the
        /// map instead.
        #[arg(long)]
        grids: bool,
        /// Deploy the trained agent behind the safety filter (src/agent/shield.rs) with this
        /// margin, m, when its run trained without one.
        #[arg(long)]
        shield_margin: Option<f32>,
        /// Draw only episodes that end so (`failure`: a collision or a time-out), trying seeds
        /// `seed`, `seed + 1`, … up to 1000 per episode.
        #[arg(long, value_enum, default_value = "any")]
        outcome: crate::eval::render::Outcome,
        /// Steps whose lidar scan the figure draws, spread from the episode's start to its end.
        #[arg(long, default_value_t = crate::eval::render::DEFAULT_SCANS)]
        scans: u32,
        /// Also animate each episode with its scan into this GIF.
        #[arg(long)]
        gif: Option<PathBuf>,
        /// A GIF frame every this many steps (default: at most 120 frames).
        #[arg(long, requires = "gif")]
        gif_every: Option<u32>,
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
        /// Wall-clock budget of this session: stop at the first checkpoint after this many
        /// minutes (recorded in the run folder's stops.json; continue with --resume).
        #[arg(long)]
        minutes: Option<f64>,
        /// Threads for the simulator and the learner; defaults to every core.
        #[arg(long)]
        threads: Option<usize>,
        /// Where the learners run, overriding `train.device`: `cpu` (Burn's flex), `gpu` (Burn's
        /// wgpu on the GPU sensor's own device, grids kept there) or `auto`.
        #[arg(long, value_enum)]
        device: Option<crate::train::device::DeviceKind>,
        /// Seed of a new run, overriding `train.seed` (the seeds of a study from one config).
        #[arg(long, conflicts_with = "resume")]
        seed: Option<u64>,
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
        /// Learning rate from here on, overriding `train.learning_rate` (also when resuming,
        /// to lower it for the last epochs; the checkpoint records it).
        #[arg(long)]
        learning_rate: Option<f64>,
        /// KL weight from here on, overriding `model.kl_weight` (also when resuming, to let the
        /// latent carry more of the grid in a fine-tuning epoch; the checkpoint records it).
        #[arg(long)]
        kl_weight: Option<f32>,
        /// Weight of wall cells' cross-entropy from here on, overriding `model.occupied_weight`
        /// (also when resuming; it sets how sure the decoder must be to draw a wall).
        #[arg(long)]
        occupied_weight: Option<f32>,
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
    /// Trains a hierarchy's target detector `p3` again on what the frozen hierarchy sees
    /// (src/train/p3.rs) and writes it to the run folder's `p3.bpk`, which replaces the one in
    /// `policy.bpk`; prints its precision and recall on the validation episodes.
    TrainP3(TrainP3Request),
    /// Draws each run folder's `curves.png` again from its `metrics.csv`, `validation.csv` and
    /// `config.toml`, as training draws it now (src/train/curves.rs); a `train-vae` folder's
    /// `loss.png` from its `metrics.csv`.
    Curves {
        #[arg(required = true)]
        runs: Vec<PathBuf>,
    },
    /// The paper's Fig. 4 (the top layer trained alone, src/fig4.rs): `<runs>/fig4.png` and
    /// `<runs>/table.md` from the run folders `<runs>/<setup>/<world>/seed<k>/`.
    Fig4 {
        #[arg(long, default_value = "results/fig4")]
        runs: PathBuf,
    },
    /// The paper's Table 1 beside ours: the random walker, the flat agent and the hierarchy
    /// in rooms and mazes, success and SPL, every cell evaluated on the same trials; writes
    /// Markdown (`--out`), the evaluations as JSON beside it, and one CSV row per trial in
    /// `trials/<agent>-<env>.csv` beside that.
    Report {
        /// Folder holding the run folders `<column>/<world>/` (`flat-paper`, `hrl-paper`, `flat`,
        /// `hrl`) and their further training seeds `<column>/<world>-seed<k>/`.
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
        /// Take a seed's evaluation from the last report (`trials/<name>.json`) where the files
        /// its run deploys from and the trials are unchanged, instead of running it again; the
        /// evaluation is then the earlier build's.
        #[arg(long)]
        reuse_evaluations: bool,
    },
    /// The ablation table: one row per run folder under `RESULTS/ablations/<name>/<world>/`
    /// (and the headline runs), read from each folder's README, config, eval.json and metrics.
    Ablations {
        #[arg(long, default_value = "results")]
        results: PathBuf,
        #[arg(long, default_value = "docs/ablations.md")]
        out: PathBuf,
    },
    /// ROS 2 nodes: a trained run drives a robot (`drive`), the simulator is one (`sim`).
    Ros2 {
        #[command(subcommand)]
        command: Ros2Command,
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

#[derive(Subcommand)]
enum Ros2Command {
    /// Drives a ROS 2 robot with a trained run: /scan and /odom in, /cmd_vel out at the
    /// policy's rate, zero commands on stale or bad input (docs/ros2.md).
    Drive {
        /// Run folder of a trained flat agent or hierarchy (`hrlnav train --out`).
        #[arg(long)]
        run: PathBuf,
        /// Deploy behind the safety filter with this margin, m, when the run trained without one.
        #[arg(long)]
        shield_margin: Option<f32>,
        /// Whether `p3` firing stops the robot; defaults to p3 for a hierarchy, none otherwise.
        #[arg(long, value_enum)]
        stop: Option<crate::ros2::drive::DriveStop>,
        /// A return at least this intense is the target (a retro-reflective pole).
        #[arg(long, default_value_t = 0.5)]
        target_intensity: f32,
        #[command(flatten)]
        topics: crate::ros2::Topics,
        /// Exit after this many decisions, printing their latency as JSON.
        #[arg(long)]
        decisions: Option<u64>,
    },
    /// The simulator as a ROS 2 robot: /scan, /odom and /tf out, /cmd_vel in; one JSON line
    /// per finished episode.
    Sim {
        #[arg(long, value_enum)]
        env: WorldKind,
        /// Episode i starts on seed + i, as env i of `eval --seed` does.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Step once per command received, not on a 5 Hz clock.
        #[arg(long)]
        lockstep: bool,
        /// A simulator config, or a run folder's config.toml (the run's simulator).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Exit after this many episodes.
        #[arg(long)]
        episodes: Option<u64>,
        #[command(flatten)]
        topics: crate::ros2::Topics,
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

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Bench { common, envs, steps, seed, device_grids, encoder, encoder_weights, json } => {
            let report = crate::bench::bench(&BenchRequest { sim: common.sim(), envs, steps, seed, device_grids, encoder, encoder_weights })?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                println!("{}", report.table());
            }
        }
        Command::Eval { common, agent, run, trials, seed, envs, png, trials_csv, failures, shield_margin, stop, json } => {
            let req = EvalRequest { agent, sim: common.sim(), run, trials, seed, envs, png, trials_csv, failures, shield_margin, stop, quiet: json };
            let summary = crate::eval::evaluate(&req)?;
            if json {
                println!("{}", serde_json::to_string(&summary)?);
            } else {
                println!("{}", summary.table());
            }
        }
        Command::TrainP3(req) => println!("{}", serde_json::to_string(&crate::train::p3::train_p3(&req)?)?),
        Command::Curves { runs } => {
            for run in runs {
                println!("{}: written", crate::train::redraw_curves(&run)?.display());
            }
        }
        Command::Fig4 { runs } => println!("{}\n{}: written", crate::fig4::write(&runs)?, runs.join("fig4.png").display()),
        Command::Report { results, trials, seed, out, shield_margin, reuse_evaluations } => {
            let table = crate::report::run(&ReportRequest { results, trials, seed, out: out.clone(), shield_margin, reuse_evaluations })?;
            println!("{table}\n{}: written, with the evaluations in {}", out.display(), out.with_extension("json").display());
        }
        Command::Ablations { results, out } => println!("{}\n{}: written", crate::ablations::write(&results, &out)?, out.display()),
        Command::Render { common, agent, run, seed, episodes, out, svg, grids, shield_margin, outcome, scans, gif, gif_every } => {
            let req = RenderRequest { agent, sim: common.sim(), run, seed, episodes, out, svg, grids, shield_margin, outcome, scans, gif, gif_every };
            for drawn in crate::eval::render::render(&req)? {
                println!("{drawn}");
            }
        }
        Command::Train { config, out, resume, steps, minutes, threads, device, seed } => {
            if let Some(t) = threads {
                rayon::ThreadPoolBuilder::new().num_threads(t.max(1)).build_global()?;
            }
            let start = match (&resume, &config, &out) {
                (Some(dir), _, _) => Start::Resume(dir),
                (None, Some(config), Some(out)) => Start::Fresh { config, out, seed },
                _ => unreachable!("clap requires --config and --out without --resume"),
            };
            println!("{}", crate::train::run(start, steps, minutes, device)?);
        }
        Command::CollectGrids { config, env, samples, seed, out } => {
            println!("{}", crate::vae::command::collect_grids(config.as_deref(), &env, samples, seed, &out)?);
        }
        Command::TrainVae { grid, data, out, config, resume, epochs, learning_rate, kl_weight, occupied_weight } => {
            let req = TrainVaeRequest { grid, data, out, config, resume, epochs, learning_rate, kl_weight, occupied_weight };
            println!("{}", crate::vae::command::train_vae(&req, &burn::tensor::Device::flex(), |line| println!("{line}"))?);
        }
        Command::VaeEval { grid, weights, data, config, samples, seed, png, json } => {
            let report = crate::vae::command::vae_eval(&VaeEvalRequest { grid, weights, data, config, samples, seed, png }, &burn::tensor::Device::flex())?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                println!("{}", report.table());
            }
        }
        Command::Ros2 { command: Ros2Command::Drive { run, shield_margin, stop, target_intensity, topics, decisions } } => {
            let req = crate::ros2::drive::DriveRequest { run, shield_margin, stop, target_intensity, topics, decisions };
            if let Some(report) = crate::ros2::drive::drive(&req)? {
                println!("{}", serde_json::to_string(&report)?);
            }
        }
        Command::Ros2 { command: Ros2Command::Sim { env, seed, lockstep, config, episodes, topics } } => {
            let req = crate::ros2::sim::SimRequest { env, seed, lockstep, config, episodes, topics };
            crate::ros2::sim::sim(&req, |line| println!("{}", serde_json::to_string(line).expect("an episode line serialises")))?;
        }
        Command::Td3 { task: Task::Pendulum, config, steps, seed, resume, checkpoint, checkpoint_every, threads, json } => {
            // Nothing has used rayon yet in this process, so its global pool is still unbuilt.
            rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build_global()?;
            let req = Td3Request { config, seed, resume, steps, checkpoint, checkpoint_every, quiet: json };
            let report = crate::rl::train::run_pendulum(&req, &burn::tensor::Device::flex())?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                println!("{}", report.table());
            }
        }
    }
    Ok(())
}
