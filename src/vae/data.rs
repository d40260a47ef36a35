//! Grid datasets for the VAEs: far and near grids recorded from random-walker rollouts of
//! the simulator (CPU reference backend), so that they are exactly what the agents will see.
//!
//! Episodes are cut to `episode_steps` for collection, so samples spread over many worlds
//! and over start poses drawn uniformly from the free space, and envs are recorded every
//! `every` steps, so that consecutive samples are not near-copies.
//!
//! File layout, `DIR/grids.bpk` (a burnpack, burn-store's format):
//!
//! | entry | dtype | shape | content |
//! | --- | --- | --- | --- |
//! | tensor `far` | u8 | `[N, 2, S_far, S_far]` | channel 0: 0 free, 1 unknown, 2 occupied; channel 1: 1 on target cells |
//! | tensor `near` | u8 | `[N, 2, S_near, S_near]` | the same |
//! | tensor `world` | u8 | `[N]` | 0 rooms, 1 mazes |
//! | metadata `format` | | | [`FORMAT`] |
//! | metadata `info` | | | [`CollectInfo`], JSON |

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use burn::store::burn_pack::{Bytes, DType, Tensor as PackTensor, Writer};
use serde::{Deserialize, Serialize};

use super::{GridKind, class_value, occupancy_class};
use crate::agent::Policy;
use crate::agent::random::RandomWalker;
use crate::config::{Config, WorldKind};
use crate::fsutil::{read_burnpack, write_atomic};
use crate::sim::sensor::GRID_CHANNELS;
use crate::sim::{Action, VecEnv};

/// Value of the `format` metadata entry; other values are refused.
pub const FORMAT: &str = "hrlnav-grids/1";
/// File name inside a dataset folder.
pub const FILE: &str = "grids.bpk";
/// Seeds of world family `j` start at `seed + j · SEED_STRIDE`.
const SEED_STRIDE: u64 = 1 << 32;

/// How grids are collected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CollectSettings {
    /// Parallel envs per world family.
    pub envs: usize,
    /// Steps after which a collection episode is cut (a new world and start follow).
    pub episode_steps: u32,
    /// Steps between two recordings of an env.
    pub every: u32,
}

impl Default for CollectSettings {
    fn default() -> Self {
        Self { envs: 64, episode_steps: 64, every: 8 }
    }
}

/// What a dataset holds and how it was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CollectInfo {
    pub seed: u64,
    pub worlds: Vec<WorldKind>,
    pub samples: usize,
    pub far_size: usize,
    pub near_size: usize,
    pub settings: CollectSettings,
    /// Share of samples whose far grid has a target cell.
    pub target_in_far: f64,
    /// Share of samples whose near grid has a target cell.
    pub target_in_near: f64,
}

/// Grids stored one byte per cell and channel (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct GridSet {
    pub info: CollectInfo,
    pub far: Vec<u8>,
    pub near: Vec<u8>,
    pub world: Vec<u8>,
}

/// One grid `[2, S, S]` of floats as one byte per cell and channel.
pub fn quantize(grid: &[f32], out: &mut Vec<u8>) {
    let cells = grid.len() / GRID_CHANNELS;
    out.extend(grid[..cells].iter().map(|&v| occupancy_class(v) as u8));
    out.extend(grid[cells..].iter().map(|&v| (v > 0.5) as u8));
}

/// The inverse of [`quantize`], appending floats.
pub fn dequantize(bytes: &[u8], out: &mut Vec<f32>) {
    let cells = bytes.len() / GRID_CHANNELS;
    out.extend(bytes[..cells].iter().map(|&c| class_value(c as usize)));
    out.extend(bytes[cells..].iter().map(|&t| t as f32));
}

impl GridSet {
    pub fn len(&self) -> usize {
        self.world.len()
    }

    pub fn is_empty(&self) -> bool {
        self.world.is_empty()
    }

    pub fn size(&self, kind: GridKind) -> usize {
        match kind {
            GridKind::Far => self.info.far_size,
            GridKind::Near => self.info.near_size,
        }
    }

    /// Bytes of sample `i`'s grid of `kind`.
    pub fn grid(&self, kind: GridKind, i: usize) -> &[u8] {
        let len = GRID_CHANNELS * self.size(kind).pow(2);
        let all = match kind {
            GridKind::Far => &self.far,
            GridKind::Near => &self.near,
        };
        &all[i * len..(i + 1) * len]
    }

    /// The grids of `kind` for samples `indices`, as floats `[len, 2, S, S]`.
    pub fn batch(&self, kind: GridKind, indices: &[usize]) -> Vec<f32> {
        let mut out = Vec::with_capacity(indices.len() * GRID_CHANNELS * self.size(kind).pow(2));
        for &i in indices {
            dequantize(self.grid(kind, i), &mut out);
        }
        out
    }

    pub fn path(dir: &Path) -> PathBuf {
        dir.join(FILE)
    }

    /// Writes `DIR/grids.bpk` atomically, creating `dir`.
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let n = self.len();
        let (f, s) = (self.info.far_size, self.info.near_size);
        let entry = |name: &str, v: &[u8], shape: Vec<usize>| PackTensor::new(name.into(), DType::U8, shape, None, Bytes::from_bytes_vec(v.to_vec()));
        let packed = Writer::new(vec![
            entry("far", &self.far, vec![n, GRID_CHANNELS, f, f]),
            entry("near", &self.near, vec![n, GRID_CHANNELS, s, s]),
            entry("world", &self.world, vec![n]),
        ])
        .with_metadata("format", FORMAT)
        .with_metadata("info", &serde_json::to_string(&self.info)?)
        .into_bytes()
        .context("cannot encode the grid dataset")?;
        write_atomic(&Self::path(dir), &packed)
    }

    /// Reads a dataset written by [`GridSet::save`]; errors name the file.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = Self::path(dir);
        Self::read(&path).with_context(|| format!("cannot load grid dataset {}", path.display()))
    }

    fn read(path: &Path) -> Result<Self> {
        let raw = std::fs::read(path).context("cannot read the file (make one with `hrlnav collect-grids`)")?;
        let reader = read_burnpack(raw, FORMAT)?;
        let meta = |key: &str| reader.metadata().get(key).with_context(|| format!("no `{key}` entry"));
        let info: CollectInfo = serde_json::from_str(meta("info")?).context("invalid `info` entry")?;
        let entry = |name: &str, len: usize| -> Result<Vec<u8>> {
            let v = reader.tensor_data(name).with_context(|| format!("cannot read entry `{name}`"))?;
            if v.len() != len {
                bail!("entry `{name}` holds {} bytes, expected {len}", v.len());
            }
            Ok(v)
        };
        let n = info.samples;
        Ok(Self {
            far: entry("far", n * GRID_CHANNELS * info.far_size.pow(2))?,
            near: entry("near", n * GRID_CHANNELS * info.near_size.pow(2))?,
            world: entry("world", n)?,
            info,
        })
    }
}

/// Records `samples` grids, split evenly over `worlds`, from random walkers in `cfg`'s
/// worlds; family `j`'s env `i` is seeded `seed + j·2³² + i`. `progress` gets the number
/// of samples recorded so far.
pub fn collect(cfg: &Config, worlds: &[WorldKind], samples: usize, seed: u64, settings: &CollectSettings, mut progress: impl FnMut(usize)) -> Result<GridSet> {
    anyhow::ensure!(!worlds.is_empty(), "no world family to collect grids in");
    anyhow::ensure!(settings.envs > 0 && settings.every > 0 && settings.episode_steps > 0, "collection needs envs, every and episode_steps >= 1");
    let mut cfg = cfg.clone();
    cfg.episode.max_steps_rooms = settings.episode_steps;
    cfg.episode.max_steps_mazes = settings.episode_steps;
    let mut set = GridSet {
        info: CollectInfo {
            seed,
            worlds: worlds.to_vec(),
            samples,
            far_size: cfg.grids.far.size as usize,
            near_size: cfg.grids.near.size as usize,
            settings: settings.clone(),
            target_in_far: 0.0,
            target_in_near: 0.0,
        },
        far: Vec::new(),
        near: Vec::new(),
        world: Vec::with_capacity(samples),
    };
    for (j, &kind) in worlds.iter().enumerate() {
        let quota = samples / worlds.len() + usize::from(j < samples % worlds.len());
        let family_seed = seed.wrapping_add(j as u64 * SEED_STRIDE);
        let mut env = VecEnv::cpu(&cfg, kind, settings.envs)?;
        let mut walker = RandomWalker::new(env.robot(), family_seed);
        let mut actions = vec![Action::default(); settings.envs];
        env.reset(family_seed)?;
        let mut recorded = 0;
        let mut step = 0u32;
        while recorded < quota {
            walker.act(env.obs(), &mut actions);
            env.step(&actions)?;
            step += 1;
            if !step.is_multiple_of(settings.every) {
                continue;
            }
            let obs = env.obs();
            for i in 0..settings.envs.min(quota - recorded) {
                quantize(&obs.far[i * obs.far_floats..(i + 1) * obs.far_floats], &mut set.far);
                quantize(&obs.near[i * obs.near_floats..(i + 1) * obs.near_floats], &mut set.near);
                set.world.push(kind as u8);
                recorded += 1;
            }
            progress(set.len());
        }
    }
    let share = |kind: GridKind| (0..set.len()).filter(|&i| has_target(set.grid(kind, i))).count() as f64 / set.len().max(1) as f64;
    let (far, near) = (share(GridKind::Far), share(GridKind::Near));
    set.info.target_in_far = far;
    set.info.target_in_near = near;
    Ok(set)
}

/// Whether a quantized grid has a target cell.
pub fn has_target(grid: &[u8]) -> bool {
    grid[grid.len() / GRID_CHANNELS..].iter().any(|&t| t != 0)
}
