//! The hierarchy trainer's checkpoint and policy files: each component writes its own entries
//! (the learners' TD3 and replay, `p3`, its samples), the trainer its counters and RNGs.

use std::path::Path;

use anyhow::{Context, Result};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use super::metrics::curves;
use super::{FORMAT, HrlRow, HrlTrainer, POLICY_FORMAT};
use crate::agent::hrl::Layer;
use crate::run::{HRL_LAYER_PREFIX as PREFIX, RunFile, RunFolder, encoder_file};
use crate::train::device::TrainDevice;
use crate::train::{Curriculum, RunFiles, metrics_csv, write_run_files};
use crate::vae::GridKind;

/// The non-tensor state of a checkpoint, JSON; per-layer arrays are indexed by [`Layer`].
#[derive(Serialize, Deserialize)]
struct State {
    steps: u64,
    episodes: u64,
    updates: [u64; 3],
    agent_rngs: [Pcg64Mcg; 3],
    replay_heads: [usize; 3],
    replay_lens: [usize; 3],
    credit: [f32; 3],
    running: [Option<f32>; 3],
    hindsight: [bool; 3],
    p3_heads: [usize; 2],
    p3_lens: [usize; 2],
    explore_rng: Pcg64Mcg,
    curriculum: Curriculum,
    log: Vec<HrlRow>,
    resumes: u64,
    wall_s: f64,
}

impl HrlTrainer {
    pub(super) fn save_files(&self, dir: &Path) -> Result<()> {
        let (td3, l) = (&self.agent.td3, &self.learners);
        let (p3_heads, p3_lens) = self.p3.positions();
        let state = State {
            steps: self.steps,
            episodes: self.episodes,
            updates: self.updates(),
            agent_rngs: td3.each_ref().map(|t| t.rng().clone()),
            replay_heads: l.each_ref().map(|l| l.replay.head()),
            replay_lens: l.each_ref().map(|l| l.replay.len()),
            credit: l.each_ref().map(|l| l.credit),
            running: l.each_ref().map(|l| l.running),
            hindsight: l.each_ref().map(|l| l.hindsight),
            p3_heads,
            p3_lens,
            explore_rng: self.rng.clone(),
            curriculum: self.curriculum.clone(),
            log: self.log.clone(),
            resumes: self.resumes,
            wall_s: self.wall_s(),
        };
        let mut tensors = self.agent.p3.entries(true)?;
        for layer in Layer::ALL {
            tensors.extend(td3[layer].entries(PREFIX[layer.index()])?);
            tensors.extend(l[layer].replay.entries(PREFIX[layer.index()]));
        }
        tensors.extend(self.p3.entries());
        // The policy file: the networks alone, without Adam states and replay.
        let mut nets = self.agent.p3.entries(false)?;
        for layer in Layer::ALL {
            nets.extend(td3[layer].policy_entries(PREFIX[layer.index()])?);
        }
        write_run_files(
            dir,
            RunFiles {
                cfg: &self.cfg,
                encoders: &[(encoder_file(GridKind::Far), &self.encoder_bytes[0]), (encoder_file(GridKind::Near), &self.encoder_bytes[1])],
                checkpoint: tensors,
                checkpoint_format: FORMAT,
                state: serde_json::to_string(&state)?,
                policy: nets,
                policy_format: POLICY_FORMAT,
                metrics_csv: metrics_csv(&self.log),
                curves: curves(&crate::train::curves::chart_title(&self.cfg), &self.log),
            },
        )
    }

    /// Continues the opened run folder `run`: its config, encoders and checkpoint; the envs start new
    /// episodes (those in progress at the checkpoint are lost with the steps after it).
    pub fn resume(run: RunFolder, device: &TrainDevice) -> Result<Self> {
        let checkpoint = run.checkpoint(FORMAT)?;
        let far = run.encoder(GridKind::Far, &device.burn)?;
        let near = run.encoder(GridKind::Near, &device.burn)?;
        let state: State = checkpoint.state()?;
        let RunFile { reader, path } = checkpoint;
        let mut t = Self::start(run.cfg, [far, near], device, state.resumes + 1)?;
        let ctx = || format!("cannot resume from checkpoint {}", path.display());
        for layer in Layer::ALL {
            let k = layer.index();
            t.agent.td3[layer].restore(&reader, PREFIX[k], state.updates[k], state.agent_rngs[k].clone()).with_context(ctx)?;
            t.learners[layer].replay.restore(&reader, PREFIX[k], state.replay_lens[k], state.replay_heads[k]).with_context(ctx)?;
            let learner = &mut t.learners[layer];
            (learner.credit, learner.running, learner.hindsight) = (state.credit[k], state.running[k], state.hindsight[k]);
        }
        t.agent.p3.restore(&reader, true).with_context(ctx)?;
        t.p3.restore(&reader, state.p3_heads, state.p3_lens, &path.display().to_string()).with_context(ctx)?;
        t.rng = state.explore_rng;
        // The resumed session's episodes are new: their noise comes from the run's stream.
        t.noise.iter_mut().for_each(|noise| noise.draw_all(&mut t.rng));
        t.steps = state.steps;
        t.episodes = state.episodes;
        t.curriculum = state.curriculum;
        t.log = state.log;
        t.wall_before = state.wall_s;
        t.reset_envs()?;
        Ok(t)
    }
}
