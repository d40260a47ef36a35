//! `hrlnav render`: episodes of an agent, run as [`super::evaluate`] runs its trials and
//! drawn one env at a time with [`crate::render`].

use std::path::{Path, PathBuf};

use anyhow::Result;

use super::{Agent, Deployment, SimChoice, run_trials};
use crate::sim::EpisodeInfo;

/// What `hrlnav render` draws.
#[derive(Debug, Clone)]
pub struct RenderRequest {
    pub agent: Agent,
    /// The simulator; for a trained agent only `env` and `backend` apply.
    pub sim: SimChoice,
    /// Run folder of a trained agent (`hrlnav train --out`); its config applies.
    pub run: Option<PathBuf>,
    /// Seed of the first episode; episode `k` is seeded `seed + k`.
    pub seed: u64,
    /// Episodes to draw (at least one); more than one writes `<out stem>-<k>.png`.
    pub episodes: u32,
    pub out: PathBuf,
    /// Draw the far and near grids of the last step beside the map.
    pub grids: bool,
    /// Deploy a trained agent behind the safety filter with this margin, m, when its run
    /// trained without one ([`crate::agent::shield::SafetyFilter`]).
    pub shield_margin: Option<f32>,
}

/// One episode `hrlnav render` drew: where, and how it ended.
#[derive(Debug, Clone)]
pub struct Drawn {
    pub path: PathBuf,
    pub info: EpisodeInfo,
}

impl std::fmt::Display for Drawn {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        let i = &self.info;
        let outcome = if i.success {
            "target reached"
        } else if i.collision {
            "collision"
        } else {
            "timeout"
        };
        write!(f, "{}: {outcome} after {} steps, path {:.2} m", self.path.display(), i.steps, i.path_length)
    }
}

/// `hrlnav render`: runs and draws the episodes `req` asks for, one env at a time.
pub fn render(req: &RenderRequest) -> Result<Vec<Drawn>> {
    let mut d = Deployment::new(req.agent, &req.sim, req.run.as_deref(), req.shield_margin)?;
    let mut env = d.env(1)?;
    let mut drawn = Vec::new();
    for k in 0..req.episodes.max(1) {
        let seed = req.seed + k as u64;
        let policy = d.policy(&env, seed);
        let first = run_trials(&mut env, policy, 1, seed, || {})?.first;
        let path = if req.episodes > 1 { numbered(&req.out, k) } else { req.out.clone() };
        first.save_png(&env, req.grids, &path)?;
        drawn.push(Drawn { path, info: first.info });
    }
    Ok(drawn)
}

/// `dir/stem.ext` → `dir/stem-k.ext`.
fn numbered(path: &Path, k: u32) -> PathBuf {
    let stem = path.file_stem().map_or("episode".into(), |s| s.to_string_lossy().into_owned());
    let ext = path.extension().map_or("png".into(), |e| e.to_string_lossy().into_owned());
    path.with_file_name(format!("{stem}-{k}.{ext}"))
}
