//! The `hrlnav` command line: parse, load the config, call the library.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

use crate::agent::random::RandomWalker;
use crate::config::{BackendKind, Config, WorldKind};
use crate::sim::sensor::gpu::GridReadback;
use crate::sim::sensor::open_backend;
use crate::eval::{RecordedEpisode, Summary, run_trials};
use crate::render::{EpisodePicture, GridPanels, save_episode};
use crate::sim::VecEnv;

#[derive(Parser)]
#[command(name = "hrlnav", version, about = "Sensor-based navigation with hierarchical RL: batched lidar simulator and agents")]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum AgentKind {
    /// Uniformly random velocity commands (the paper's random walker).
    Random,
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
        #[arg(long)]
        json: bool,
    },
    /// Draws one episode (walls, target, start, trajectory) into a PNG.
    Render {
        #[command(flatten)]
        common: Common,
        #[arg(long, value_enum, default_value = "random")]
        agent: AgentKind,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value = "episode.png")]
        out: PathBuf,
        /// Draw the far and near grids of the last step beside the map.
        #[arg(long)]
        grids: bool,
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

fn make_env(s: &Setup, n: u32, readback: GridReadback) -> Result<VecEnv> {
    let sensor = open_backend(&s.cfg, s.cfg.sim.backend, readback)?;
    VecEnv::new(&s.cfg, s.kind, n as usize, sensor)
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Bench { common, envs, steps, seed, device_grids, json } => {
            let s = setup(&common)?;
            let mut env = make_env(&s, envs.unwrap_or(s.cfg.bench.envs), if device_grids { GridReadback::Device } else { GridReadback::Host })?;
            let steps = steps.unwrap_or(s.cfg.bench.steps) as usize;
            let report = crate::bench::run(&mut env, s.kind.name(), steps, seed.unwrap_or(s.cfg.bench.seed), !device_grids)?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                println!("{}", report.table());
            }
        }
        Command::Eval { common, agent: AgentKind::Random, trials, seed, envs, png, json } => {
            let s = setup(&common)?;
            let trials = trials.unwrap_or(s.cfg.eval.trials) as usize;
            anyhow::ensure!(trials > 0, "--trials must be at least 1");
            let seed = seed.unwrap_or(s.cfg.eval.seed);
            let mut env = make_env(&s, envs.unwrap_or(s.cfg.eval.envs).min(trials as u32), GridReadback::Host)?;
            let mut policy = RandomWalker::new(env.robot(), seed);
            let bar = if json { ProgressBar::hidden() } else { progress(trials as u64) };
            let (episodes, first) = run_trials(&mut env, &mut policy, trials, seed, || bar.inc(1))?;
            bar.finish_and_clear();
            let summary = Summary::new("random", s.kind.name(), seed, &episodes);
            if let Some(path) = png {
                save_recorded(&env, &first, false, &path)?;
            }
            if json {
                println!("{}", serde_json::to_string(&summary)?);
            } else {
                println!("{}", summary.table());
            }
        }
        Command::Render { common, agent: AgentKind::Random, seed, out, grids } => {
            let s = setup(&common)?;
            let mut env = make_env(&s, 1, GridReadback::Host)?;
            let mut policy = RandomWalker::new(env.robot(), seed);
            let (_, first) = run_trials(&mut env, &mut policy, 1, seed, || {})?;
            save_recorded(&env, &first, grids, &out)?;
            let i = first.info;
            println!(
                "{}: {} after {} steps, path {:.2} m",
                out.display(),
                if i.success { "target reached" } else if i.collision { "collision" } else { "timeout" },
                i.steps,
                i.path_length
            );
        }
    }
    Ok(())
}

fn progress(len: u64) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} episodes [{elapsed_precise}, eta {eta}]").expect("valid template"));
    bar
}

fn save_recorded(env: &VecEnv, rec: &RecordedEpisode, grids: bool, path: &std::path::Path) -> Result<()> {
    let spec = env.spec();
    let pic = EpisodePicture {
        world: &rec.world,
        trajectory: &rec.trajectory,
        robot_radius: env.robot().radius,
        reach_distance: env.robot().reach_distance,
        grids: grids.then(|| GridPanels { far: (&rec.final_obs.far[..], spec.far), near: (&rec.final_obs.near[..], spec.near) }),
    };
    save_episode(&pic, path)
}
