//! A learned cell's training seeds: its run folder `<results>/<column>/<world>` is the first,
//! and the sibling folders `<world>-seed<k>` (k = 1, 2, …) are further training seeds of the
//! same recipe. Each seed's training budget is read from its folder, so that the table can say
//! whether its columns trained like for like.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;

use crate::run::RunFolder;

/// One training seed's folder: `index` 0 for `<world>`, k for `<world>-seed<k>`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SeedFolder {
    pub index: u32,
    pub dir: PathBuf,
}

/// `k` of a sibling folder named `<world>-seed<k>` (k ≥ 1, digits only); `None` for any other
/// name, the first seed's own folder `<world>` included.
pub fn seed_index(name: &str, world: &str) -> Option<u32> {
    let k = name.strip_prefix(world)?.strip_prefix("-seed")?;
    if k.is_empty() || !k.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    k.parse().ok().filter(|&k| k >= 1)
}

/// The training seeds of the cell whose first run folder is `first` (`<results>/<column>/
/// <world>`), in the order of `k`: `first` itself and its siblings `<world>-seed<k>`, each
/// only where it holds a `config.toml` (a folder without one is no run yet). Empty when there
/// is none.
pub fn seed_folders(first: &Path) -> Result<Vec<SeedFolder>> {
    let is_run = |dir: &Path| dir.join("config.toml").is_file();
    let mut seeds = Vec::new();
    if is_run(first) {
        seeds.push(SeedFolder { index: 0, dir: first.to_path_buf() });
    }
    let (Some(parent), Some(world)) = (first.parent(), first.file_name().and_then(|n| n.to_str())) else {
        return Ok(seeds);
    };
    if !parent.is_dir() {
        return Ok(seeds);
    }
    for entry in std::fs::read_dir(parent).with_context(|| format!("reading {}", parent.display()))? {
        let dir = entry?.path();
        let index = dir.file_name().and_then(|n| n.to_str()).and_then(|n| seed_index(n, world));
        match index {
            Some(index) if is_run(&dir) => seeds.push(SeedFolder { index, dir }),
            Some(_) => eprintln!("report: {} holds no config.toml: not a training seed yet", dir.display()),
            None => {}
        }
    }
    seeds.sort_by_key(|s| s.index);
    Ok(seeds)
}

/// What a run trained under: the budget behind its cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Training {
    /// `train.seed` of its config.
    pub seed: u64,
    /// Env transitions at its last row of `metrics.csv`.
    pub steps: Option<u64>,
    /// Wall seconds of the whole run (resumed sessions included): the last `wall_s` of its
    /// `metrics.csv`.
    pub wall_s: Option<f64>,
    /// Threads it trained with: its last stop's in `stops.json`, else where its README's
    /// `Trained:` paragraph says (`--threads N`); `None`: not recorded (a run without
    /// `--threads` used every core of its machine).
    pub threads: Option<usize>,
}

impl Training {
    /// The record of the run in `folder`; a missing `metrics.csv` or README leaves its
    /// figures unknown.
    pub fn of(folder: &RunFolder) -> Result<Self> {
        let read = |name: &str| -> Result<Option<String>> {
            let path = folder.dir.join(name);
            if !path.is_file() {
                return Ok(None);
            }
            std::fs::read_to_string(&path).map(Some).with_context(|| format!("reading {}", path.display()))
        };
        let last = read("metrics.csv")?.and_then(|csv| last_step_and_wall(&csv));
        Ok(Self {
            seed: folder.cfg.run.train.seed,
            steps: last.map(|l| l.0),
            wall_s: last.map(|l| l.1),
            threads: match crate::train::stop::read(&folder.dir)?.last().and_then(|s| s.threads) {
                Some(n) => Some(n),
                None => read("README.md")?.and_then(|text| threads_from_readme(&text)),
            },
        })
    }
}

/// `step` and `wall_s` of the last row of a `metrics.csv` that has both; `None` when it has
/// no such row.
pub fn last_step_and_wall(csv: &str) -> Option<(u64, f64)> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next()?.split(',').collect();
    let column = |name: &str| header.iter().position(|h| h.trim() == name);
    let (step, wall) = (column("step")?, column("wall_s")?);
    let row = lines.rfind(|l| !l.trim().is_empty())?;
    let cells: Vec<&str> = row.split(',').collect();
    Some((cells.get(step)?.trim().parse().ok()?, cells.get(wall)?.trim().parse().ok()?))
}

/// `N` of `--threads N` in the paragraph of a run README that starts `Trained:` (the command
/// it trained with); `None` where that paragraph does not name it.
pub fn threads_from_readme(text: &str) -> Option<usize> {
    let start = text.find("Trained:")?;
    let paragraph = text[start..].split("\n\n").next()?;
    let mut words = paragraph.split_whitespace();
    words.by_ref().find(|w| *w == "--threads")?;
    let n: String = words.next()?.chars().take_while(char::is_ascii_digit).collect();
    n.parse().ok()
}

/// Checks that `other` is a further training seed of `first`'s recipe: the same resolved
/// config but for `train.seed`. The error names the first line that differs.
pub fn check_same_recipe(first: &RunFolder, other: &RunFolder) -> Result<()> {
    let without_seed = |f: &RunFolder| -> Result<String> {
        let mut cfg = f.cfg.clone();
        cfg.run.train.seed = 0;
        cfg.to_toml()
    };
    let (ta, tb) = (without_seed(first)?, without_seed(other)?);
    let (la, lb): (Vec<&str>, Vec<&str>) = (ta.lines().collect(), tb.lines().collect());
    if let Some(k) = (0..la.len().max(lb.len())).find(|&k| la.get(k) != lb.get(k)) {
        // The line alone may not say which table it is in: name the table above it.
        let table = la[..k.min(la.len())].iter().rev().find(|l| l.starts_with('[')).map_or(String::new(), |t| format!("{t} "));
        let line = |ls: &[&str]| ls.get(k).map_or("nothing".to_string(), |l| format!("`{l}`"));
        anyhow::bail!(
            "{} is not a further training seed of {}: their configs differ beyond train.seed ({table}{} against {})",
            other.dir.display(),
            first.dir.display(),
            line(&la),
            line(&lb)
        );
    }
    Ok(())
}
