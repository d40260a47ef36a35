//! Checkpoints of a [`Trainer`]: everything needed to continue a run bit for bit, in one
//! burnpack file (burn-store's format), written atomically (temp file, then rename).
//!
//! | entry | content |
//! | --- | --- |
//! | tensor `nets` (u8) | burn-store pack of [`Td3Nets`]: actor, twin critic and both targets, with parameter ids |
//! | tensors `actor_optim`, `critic_optim` (u8) | burn-optim's Adam state packs (moments and step count per parameter id) |
//! | tensors `replay.*` (f32) | the replay buffer's valid rows: `obs`, `action`, `reward`, `next_obs`, `not_terminated` |
//! | metadata `format` | [`FORMAT`] |
//! | metadata `config` | the [`TaskConfig`], JSON |
//! | metadata `state` | seed, step and update counters, replay head, the RNGs and the envs' state, JSON |

use std::path::Path;

use anyhow::{Context, Result, bail};
use burn::store::burn_pack::{Bytes, DType, Reader, Tensor as PackTensor, Writer};
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::Device;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use super::pendulum::Pendulum;
use super::replay::ReplayBuffer;
use super::td3::{Td3, Td3Nets};
use super::train::{TaskConfig, Trainer};
use crate::fsutil::{read_burnpack, write_atomic};

/// Value of the `format` metadata entry; other values are refused.
pub const FORMAT: &str = "hrlnav-td3-checkpoint/1";

/// The non-tensor state, serialised as JSON.
#[derive(Serialize, Deserialize)]
struct State {
    seed: u64,
    steps: u64,
    updates: u64,
    replay_head: usize,
    replay_len: usize,
    agent_rng: Pcg64Mcg,
    explore_rng: Pcg64Mcg,
    env: Pendulum,
}

/// Writes `trainer` to `path` atomically.
pub fn save(trainer: &Trainer, path: &Path) -> Result<()> {
    let r = &trainer.replay;
    let state = State {
        seed: trainer.seed,
        steps: trainer.steps,
        updates: trainer.agent.updates,
        replay_head: r.head,
        replay_len: r.len(),
        agent_rng: trainer.agent.rng.clone(),
        explore_rng: trainer.rng.clone(),
        env: trainer.env.clone(),
    };
    let tensors = [td3_entries("", &trainer.agent)?, replay_entries("", r)].concat();
    let packed = Writer::new(tensors)
        .with_metadata("format", FORMAT)
        .with_metadata("config", &serde_json::to_string(&trainer.cfg)?)
        .with_metadata("state", &serde_json::to_string(&state)?)
        .into_bytes()
        .context("cannot encode the checkpoint")?;
    write_atomic(path, &packed)
}

/// The entries `{prefix}nets`, `{prefix}actor_optim` and `{prefix}critic_optim` of a TD3
/// learner (a prefix tells several learners in one file apart).
pub fn td3_entries(prefix: &str, agent: &Td3) -> Result<Vec<PackTensor>> {
    let nets = Td3Nets {
        actor: agent.nets.actor.clone(),
        critic: agent.nets.critic.clone(),
        actor_target: agent.nets.actor_target.clone(),
        critic_target: agent.nets.critic_target.clone(),
    };
    let mut store = BurnpackStore::from_bytes(None);
    nets.save_into(&mut store).context("cannot pack the networks")?;
    let mut entries = vec![
        bytes_entry(&format!("{prefix}nets"), store.get_bytes().context("cannot pack the networks")?),
        bytes_entry(&format!("{prefix}actor_optim"), agent.actor_optim.into_bytes().context("cannot pack the actor's Adam state")?),
        bytes_entry(&format!("{prefix}critic_optim"), agent.critic_optim.into_bytes().context("cannot pack the critics' Adam state")?),
    ];
    if let Some(r) = &agent.recurrent {
        let mut store = BurnpackStore::from_bytes(None);
        r.gru.clone().save_into(&mut store).context("cannot pack the GRU")?;
        entries.push(bytes_entry(&format!("{prefix}gru"), store.get_bytes().context("cannot pack the GRU")?));
        entries.push(bytes_entry(&format!("{prefix}gru_optim"), r.optim.into_bytes().context("cannot pack the GRU's Adam state")?));
    }
    if let Some(e) = &agent.encoder {
        let mut store = BurnpackStore::from_bytes(None);
        e.net.clone().save_into(&mut store).context("cannot pack the trained encoder")?;
        entries.push(bytes_entry(&format!("{prefix}encoder"), store.get_bytes().context("cannot pack the trained encoder")?));
        entries.push(bytes_entry(&format!("{prefix}encoder_optim"), e.optim.into_bytes().context("cannot pack the encoder's Adam state")?));
    }
    Ok(entries)
}

/// The entries `{prefix}replay.*` of a replay buffer's valid rows.
pub fn replay_entries(prefix: &str, r: &ReplayBuffer) -> Vec<PackTensor> {
    let (o, a, n) = (r.obs_dim(), r.act_dim(), r.len());
    let floats = |name: &str, v: &[f32], shape: Vec<usize>| float_entry(&format!("{prefix}{name}"), v, shape);
    vec![
        floats("replay.obs", &r.obs[..n * o], vec![n, o]),
        floats("replay.action", &r.action[..n * a], vec![n, a]),
        floats("replay.reward", &r.reward[..n], vec![n]),
        floats("replay.next_obs", &r.next_obs[..n * o], vec![n, o]),
        floats("replay.not_terminated", &r.not_terminated[..n], vec![n]),
    ]
}

/// An f32 tensor entry.
pub fn float_entry(name: &str, v: &[f32], shape: Vec<usize>) -> PackTensor {
    let raw: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    PackTensor::new(name.into(), DType::F32, shape, None, Bytes::from_bytes_vec(raw))
}

/// The f32 values of entry `name`, which must hold `len` of them.
pub fn floats(reader: &Reader, name: &str, len: usize) -> Result<Vec<f32>> {
    let raw = entry(reader, name)?;
    if raw.len() != 4 * len {
        bail!("entry `{name}` holds {} bytes, expected {}", raw.len(), 4 * len);
    }
    Ok(raw.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect())
}

/// A u8 entry holding `b`.
pub fn bytes_entry(name: &str, b: Bytes) -> PackTensor {
    PackTensor::new(name.into(), DType::U8, vec![b.len()], None, b)
}

/// The bytes of entry `name`, or an error naming it.
pub fn entry(reader: &Reader, name: &str) -> Result<Vec<u8>> {
    reader.tensor_data(name).with_context(|| format!("cannot read entry `{name}`"))
}

/// The entries of [`td3_entries`] that a policy file keeps: the networks without their Adam
/// states ([`load_nets`] reads them).
pub const NET_ENTRIES: [&str; 3] = ["nets", "gru", "encoder"];

/// Restores the networks alone (entry `{prefix}nets`, `{prefix}gru` for a learner with a
/// GRU, `{prefix}encoder` for one with a trained encoder) into `agent` (built with the same
/// config).
pub fn load_nets(reader: &Reader, prefix: &str, agent: &mut Td3) -> Result<()> {
    let mut store = BurnpackStore::from_bytes(Some(Bytes::from_bytes_vec(entry(reader, &format!("{prefix}nets"))?)));
    agent.nets.load_from(&mut store).with_context(|| format!("entry `{prefix}nets` does not fit the configured networks"))?;
    if let Some(r) = agent.recurrent.as_mut() {
        let mut store = BurnpackStore::from_bytes(Some(Bytes::from_bytes_vec(entry(reader, &format!("{prefix}gru"))?)));
        r.gru.load_from(&mut store).with_context(|| format!("entry `{prefix}gru` does not fit the configured GRU"))?;
    }
    if let Some(e) = agent.encoder.as_mut() {
        let mut store = BurnpackStore::from_bytes(Some(Bytes::from_bytes_vec(entry(reader, &format!("{prefix}encoder"))?)));
        e.net.load_from(&mut store).with_context(|| format!("entry `{prefix}encoder` does not fit the configured encoder"))?;
    }
    Ok(())
}

/// Restores what [`td3_entries`] saved into `agent` (built with the same config).
pub fn load_td3(reader: &Reader, prefix: &str, agent: &mut Td3, updates: u64, rng: Pcg64Mcg) -> Result<()> {
    load_nets(reader, prefix, agent)?;
    let optim = |name: &str, o: burn::optim::ModuleOptimizer| -> Result<_> {
        let name = format!("{prefix}{name}");
        o.from_bytes(Bytes::from_bytes_vec(entry(reader, &name)?)).with_context(|| format!("invalid entry `{name}`"))
    };
    agent.actor_optim = optim("actor_optim", agent.actor_optim.clone())?;
    agent.critic_optim = optim("critic_optim", agent.critic_optim.clone())?;
    if let Some(r) = agent.recurrent.as_mut() {
        r.optim = optim("gru_optim", r.optim.clone())?;
    }
    if let Some(e) = agent.encoder.as_mut() {
        e.optim = optim("encoder_optim", e.optim.clone())?;
    }
    agent.updates = updates;
    agent.rng = rng;
    Ok(())
}

/// Restores what [`replay_entries`] saved: `len` rows, next write at `head`.
pub fn load_replay(reader: &Reader, prefix: &str, r: &mut ReplayBuffer, len: usize, head: usize) -> Result<()> {
    let (o, a, n) = (r.obs_dim(), r.act_dim(), len);
    if n > r.capacity() || head >= r.capacity() {
        bail!("replay buffer state does not fit its capacity {}", r.capacity());
    }
    for (name, dst, len) in [
        ("replay.obs", &mut r.obs, n * o),
        ("replay.action", &mut r.action, n * a),
        ("replay.reward", &mut r.reward, n),
        ("replay.next_obs", &mut r.next_obs, n * o),
        ("replay.not_terminated", &mut r.not_terminated, n),
    ] {
        dst[..len].copy_from_slice(&floats(reader, &format!("{prefix}{name}"), len)?);
    }
    r.head = head;
    r.len = n;
    // Every row is new to a device copy.
    r.written += n as u64;
    Ok(())
}

/// Reads a checkpoint written by [`save`]; the run continues on `device`. Every error names
/// `path`.
pub fn load(path: &Path, device: &Device) -> Result<Trainer> {
    read(path, device).with_context(|| format!("cannot resume from checkpoint {}", path.display()))
}

fn read(path: &Path, device: &Device) -> Result<Trainer> {
    let raw = std::fs::read(path).context("cannot read the file")?;
    let reader = read_burnpack(raw, FORMAT)?;
    let meta = |key: &str| reader.metadata().get(key).with_context(|| format!("no `{key}` entry"));
    let cfg: TaskConfig = serde_json::from_str(meta("config")?).context("invalid `config` entry")?;
    let state: State = serde_json::from_str(meta("state")?).context("invalid `state` entry")?;
    let mut trainer = Trainer::new(cfg, state.seed, device)?;
    load_td3(&reader, "", &mut trainer.agent, state.updates, state.agent_rng)?;
    load_replay(&reader, "", &mut trainer.replay, state.replay_len, state.replay_head)?;
    trainer.rng = state.explore_rng;
    trainer.steps = state.steps;
    if state.env.len() != trainer.cfg.train.envs {
        bail!("{} envs saved, config says {}", state.env.len(), trainer.cfg.train.envs);
    }
    trainer.env = state.env;
    Ok(trainer)
}
