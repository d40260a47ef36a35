//! `hrlnav render`: episodes of an agent, run as [`super::evaluate`] runs its trials (one env,
//! episode seeded `seed` plays eval's trial of that seed) and drawn one at a time: the paper
//! figure of [`crate::render::figure`] (PNG or SVG), optionally its animation, or with
//! `--grids` the compact picture with the last step's grids.

use std::path::{Path, PathBuf};

use anyhow::Result;

use super::{Agent, Deployment, RecordedEpisode, Recording, SimChoice, run_trials_with, spl_term};
use crate::render::animation::save_gif;
use crate::render::figure::Figure;
use crate::sim::{EpisodeInfo, VecEnv};
use crate::world::geodesic;

/// Seeds tried, from `seed` on, for the episodes of an outcome before giving up.
pub const OUTCOME_TRIES: u64 = 1000;
/// Scans the still figure draws unless told.
pub const DEFAULT_SCANS: u32 = 3;

/// Which episodes `hrlnav render` draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Outcome {
    /// Every one, seeds `seed`, `seed + 1`, ….
    #[default]
    Any,
    /// Those that reached the target.
    Success,
    /// Those that did not: a collision or a time-out.
    Failure,
    Collision,
    Timeout,
}

impl Outcome {
    pub fn admits(self, info: &EpisodeInfo) -> bool {
        match self {
            Outcome::Any => true,
            Outcome::Success => info.success,
            Outcome::Failure => !info.success,
            Outcome::Collision => !info.success && info.collision,
            Outcome::Timeout => !info.success && !info.collision,
        }
    }
}

/// What `hrlnav render` draws.
#[derive(Debug, Clone)]
pub struct RenderRequest {
    pub agent: Agent,
    /// The simulator; for a trained agent only `env` and `backend` apply.
    pub sim: SimChoice,
    /// Run folder of a trained agent (`hrlnav train --out`); its config applies.
    pub run: Option<PathBuf>,
    /// Seed of the first episode tried; episode `k` tried is seeded `seed + k`.
    pub seed: u64,
    /// Episodes to draw (at least one); more than one writes `<out stem>-<k>.<ext>`.
    pub episodes: u32,
    /// The figure: SVG where the extension is `svg`, PNG otherwise.
    pub out: PathBuf,
    /// Also write the figure as SVG beside `out` (same stem).
    pub svg: bool,
    /// Draw the compact picture with the far and near grids of the last step instead.
    pub grids: bool,
    /// Deploy a trained agent behind the safety filter with this margin, m, when its run
    /// trained without one ([`crate::agent::shield::SafetyFilter`]).
    pub shield_margin: Option<f32>,
    /// Draw only episodes of this outcome, the first ones from `seed` on.
    pub outcome: Outcome,
    /// Steps whose lidar scan the figure draws, spread over the episode from its start to its end.
    pub scans: u32,
    /// Also animate each episode into this GIF (numbered like `out`).
    pub gif: Option<PathBuf>,
    /// A GIF frame every this many steps; default: at most 120 frames.
    pub gif_every: Option<u32>,
}

/// One episode `hrlnav render` drew: where, its seed and how it ended.
#[derive(Debug, Clone)]
pub struct Drawn {
    pub path: PathBuf,
    pub gif: Option<PathBuf>,
    pub seed: u64,
    pub info: EpisodeInfo,
}

impl std::fmt::Display for Drawn {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        let i = &self.info;
        write!(f, "{}: seed {}, {} after {} steps, path {:.2} m", self.path.display(), self.seed, outcome_name(i), i.steps, i.path_length)?;
        if let Some(gif) = &self.gif {
            write!(f, "; {}", gif.display())?;
        }
        Ok(())
    }
}

fn outcome_name(i: &EpisodeInfo) -> &'static str {
    if i.success {
        "success"
    } else if i.collision {
        "collision"
    } else {
        "timeout"
    }
}

/// `hrlnav render`: runs and draws the episodes `req` asks for, one env at a time.
pub fn render(req: &RenderRequest) -> Result<Vec<Drawn>> {
    let mut d = Deployment::new(req.agent, &req.sim, req.run.as_deref(), req.shield_margin)?;
    let mut env = d.env(1)?;
    let name = caption_name(req);
    let world_name = d.kind.name();
    let mut drawn = Vec::new();
    let mut seed = req.seed;
    let wanted = req.episodes.max(1);
    while drawn.len() < wanted as usize {
        anyhow::ensure!(
            seed < req.seed + OUTCOME_TRIES * wanted as u64,
            "no {} episode among seeds {}..{seed}: {} drawn of {wanted}",
            format!("{:?}", req.outcome).to_lowercase(),
            req.seed,
            drawn.len()
        );
        let policy = d.policy(&env, seed);
        let episode = run_trials_with(&mut env, policy, 1, seed, Recording::FirstWithScans, |_, _| {})?.first;
        seed += 1;
        if !req.outcome.admits(&episode.info) {
            continue;
        }
        let k = drawn.len() as u32;
        let number = |p: &Path| if wanted > 1 { numbered(p, k) } else { p.to_path_buf() };
        let (path, gif) = (number(&req.out), req.gif.as_deref().map(number));
        if req.grids {
            episode.save_png(&env, true, &path)?;
        } else {
            let fig = figure(&episode, &env, caption(&name, world_name, seed - 1, &episode.info), req.scans);
            fig.save(&path)?;
            if req.svg {
                fig.save(&path.with_extension("svg"))?;
            }
            if let Some(g) = &gif {
                save_gif(&fig, req.gif_every.map(|e| e as usize), g)?;
            }
        }
        drawn.push(Drawn { path, gif, seed: seed - 1, info: episode.info });
    }
    Ok(drawn)
}

/// The figure of `episode` (run in `env`) with `caption`, its scan drawn at `scans` steps
/// spread from its start to its end.
pub fn figure<'a>(episode: &'a RecordedEpisode, env: &'a VecEnv, caption: String, scans: u32) -> Figure<'a> {
    let robot = env.robot();
    let last = episode.trajectory.len().saturating_sub(1);
    let mut scan_at: Vec<usize> = match scans {
        0 => Vec::new(),
        1 => vec![last],
        n => (0..n as usize).map(|j| j * last / (n as usize - 1)).collect(),
    };
    scan_at.dedup();
    Figure {
        episode,
        lidar: &env.spec().lidar,
        robot_radius: robot.radius,
        reach_distance: robot.reach_distance,
        geodesic: geodesic::shortest_path_points(&episode.world, robot.radius, robot.reach_distance),
        caption,
        scan_at,
    }
}

/// The caption line: who (`name`), where, which seed, and how the episode went.
pub fn caption(name: &str, world: &str, seed: u64, i: &EpisodeInfo) -> String {
    let geodesic = i.shortest_path.map_or("none".to_string(), |l| format!("{l:.2} m"));
    let spl = spl_term(i.success, i.shortest_path, i.path_length);
    format!("{name} · {world} · seed {seed} · {} · {} steps · path {:.2} m / geodesic {geodesic} · SPL {spl:.2}", outcome_name(i), i.steps, i.path_length)
}

/// The run folder's last two components (`hrl/mazes`), or the agent's name without one.
fn caption_name(req: &RenderRequest) -> String {
    let Some(run) = &req.run else { return req.agent.name().to_string() };
    let parts: Vec<String> = run.components().rev().take(2).map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
    parts.into_iter().rev().collect::<Vec<_>>().join("/")
}

/// `dir/stem.ext` → `dir/stem-k.ext`.
fn numbered(path: &Path, k: u32) -> PathBuf {
    let stem = path.file_stem().map_or("episode".into(), |s| s.to_string_lossy().into_owned());
    let ext = path.extension().map_or("png".into(), |e| e.to_string_lossy().into_owned());
    path.with_file_name(format!("{stem}-{k}.{ext}"))
}
