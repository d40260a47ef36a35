//! [`HrlTrainer`]: the three-layer hierarchy trained on N parallel envs, TD3 on every layer,
//! HAC-style (Levy et al. 2019), batched rather than recursive.
//!
//! Every low-level step, top to bottom:
//! 1. [`HrlAgent::act`]: L3 issues goals to the envs whose goal ended, L2 subgoals to those
//!    whose subgoal ended (one forward pass over only those rows), L1 acts for all; each
//!    with Gaussian noise or a share of uniform actions (uniform during its warm-up),
//!    except below a tested (sub)goal.
//! 2. The simulator steps; [`EnvLayers::advance`] follows the odometry and says which
//!    subgoals and goals ended.
//! 3. Transitions, with `r_env` summed over the steps a higher action spanned:
//!    - L1 every step: `prog1 → prog1'`, reward `r_prog`, terminal on `d1` or termination;
//!    - L2 when its subgoal ended: reward `r_env + r_prog` (towards the goal), terminal on
//!      `d2` or termination; the action replaced by what L1 achieved (hindsight action);
//!    - L3 when its goal ended: reward `r_env + r_act`, terminal on termination; the action
//!      replaced by what L2 achieved.
//!    - Hindsight goals: a missed subgoal's L1 steps (a missed goal's L2 transitions) are
//!      stored again with the position actually reached as their (sub)goal, `r_prog`
//!      recomputed.
//!    - A (sub)goal whose span ended in a collision is stored with the action as issued
//!      too: the hindsight action stops at the wall, and without the issued one the critic
//!      never learns that (sub)goals inside walls end episodes (measured in mazes: 220 of
//!      270 evaluation collisions happened under a subgoal within the robot's radius of a
//!      wall, 2.5 % of all subgoals).
//!    - A tested (sub)goal that was missed adds a `test_penalty` transition, terminal.
//!    - Hindsight transitions stop for good once a layer's running reward passes its
//!      `hindsight_until`.
//! 4. `p3` collects the far latents of every episode's final observation (reached when the
//!    episode succeeded), of L3's observations and of a few random running envs per step
//!    (never reached: reaching ends the episode) and learns on balanced batches; each layer makes `updates_per_transition` updates per transition it collected.
//!
//! Collision or target ends the episode for all three layers with the terminal flag; a
//! time-out bootstraps. With `train.collisions_end_episodes = false` (beyond the paper) a
//! collision ends only the goal and subgoal under it, its transitions carrying the
//! collision reward without the terminal flag.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use burn::store::burn_pack::{Bytes, Reader, Tensor as PackTensor};
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::Device;
use glam::Vec2;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use super::{Curriculum, MetricsRow, RunConfig, RunFiles, RunTrainer, Window, learning_curves, open_run, read_encoder, read_state, write_run_files};
use crate::agent::features::EnvMemory;
use crate::agent::frontier::FrontierMapper;
use crate::agent::hrl::{
    EnvLayers, Explore, HrlAgent, HrlPolicy, HrlSettings, L1_OBS, L2_ACT, L3_ACT, Layer, LayerSettings, Motion, Subgoal, f2, gather, last_odometry, r_act,
    r_prog, reached,
};
use crate::agent::shield::Shield;
use crate::render::chart::{Chart, Series};
use crate::rl::checkpoint::{bytes_entry, entry, float_entry, floats, load_nets, load_replay, load_td3, replay_entries, td3_entries};
use crate::rl::replay::ReplayBuffer;
use crate::rl::td3::Td3;
use crate::sim::VecEnv;
use crate::sim::robot::RobotParams;
use crate::vae::{GridEncoder, GridKind, TrainedVae};

/// Value of the checkpoint's `format` metadata entry.
pub const FORMAT: &str = "hrlnav-hrl-checkpoint/1";
/// Value of the policy file's `format` metadata entry.
pub const POLICY_FORMAT: &str = "hrlnav-hrl-policy/1";
const SEED_STRIDE: u64 = 1 << 32;
/// As the flat trainer: a resumed run's envs start from seeds `seed + (k + 1)·2⁴⁰`.
const RESUME_STRIDE: u64 = 1 << 40;
/// Weight of the newest transition in a layer's running reward.
const RUNNING_RATE: f32 = 1e-3;
const LAYERS: [Layer; 3] = [Layer::L1, Layer::L2, Layer::L3];
const PREFIX: [&str; 3] = ["l1.", "l2.", "l3."];

fn idx(layer: Layer) -> usize {
    match layer {
        Layer::L1 => 0,
        Layer::L2 => 1,
        Layer::L3 => 2,
    }
}

fn layer_settings(s: &HrlSettings, layer: Layer) -> &LayerSettings {
    [&s.l1, &s.l2, &s.l3][idx(layer)]
}

/// A higher layer's transition in progress: its observation and action at issue, `r_env`
/// so far, and (L2) the goal's motion when the subgoal was issued.
#[derive(Debug, Clone, Default)]
struct Pending {
    obs: Vec<f32>,
    action: Vec<f32>,
    r_env: f32,
    goal_motion_at_issue: Motion,
}

/// One L1 step of the current subgoal, for hindsight goals.
#[derive(Debug, Clone, Copy)]
struct L1Step {
    before: Motion,
    after: Motion,
    action: [f32; 2],
    terminated: bool,
}

/// One L2 transition of the current goal, for hindsight goals.
#[derive(Debug, Clone)]
struct L2Step {
    /// L2's sensing (near latent and lidar sectors) where the subgoal was issued and where it ended.
    sensing_before: Vec<f32>,
    sensing_after: Vec<f32>,
    before: Motion,
    after: Motion,
    action: [f32; L2_ACT],
    r_env: f32,
    terminated: bool,
}

/// Latents of one class for `p3`, a ring.
#[derive(Debug, Clone, PartialEq)]
struct LatentRing {
    width: usize,
    capacity: usize,
    data: Vec<f32>,
    head: usize,
    len: usize,
}

impl LatentRing {
    fn new(capacity: usize, width: usize) -> Self {
        Self { width, capacity, data: vec![0.0; capacity * width], head: 0, len: 0 }
    }

    fn push(&mut self, x: &[f32]) {
        self.data[self.head * self.width..(self.head + 1) * self.width].copy_from_slice(x);
        self.head = (self.head + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    fn sample_into(&self, rng: &mut Pcg64Mcg, out: &mut Vec<f32>) {
        let i = rng.random_range(0..self.len);
        out.extend_from_slice(&self.data[i * self.width..(i + 1) * self.width]);
    }
}

/// One layer's share of a metrics window.
#[derive(Debug, Clone, Default)]
struct LayerWindow {
    transitions: u64,
    reward_sum: f64,
    updates: u64,
    critic_sum: f64,
    actor_sum: f64,
    actor_n: u64,
}

/// One layer's columns of a metrics row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LayerRow {
    /// Transitions stored in the window (hindsight and penalty ones included).
    pub transitions: u64,
    #[serde(with = "super::nan_as_null")]
    pub mean_reward: f64,
    #[serde(with = "super::nan_as_null")]
    pub critic_loss: f64,
    #[serde(with = "super::nan_as_null")]
    pub actor_loss: f64,
    pub updates_per_sec: f64,
    /// Whether hindsight transitions were still collected at the row's end.
    pub hindsight: bool,
}

/// A row of the hierarchy's `metrics.csv`: the common columns, then per layer, then `p3`
/// (its loss, and its precision and recall on the new samples before it learnt from them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HrlRow {
    pub common: MetricsRow,
    pub layers: [LayerRow; 3],
    #[serde(with = "super::nan_as_null")]
    pub p3_loss: f64,
    #[serde(with = "super::nan_as_null")]
    pub p3_precision: f64,
    #[serde(with = "super::nan_as_null")]
    pub p3_recall: f64,
}

impl HrlRow {
    pub fn header() -> String {
        let layer = |k: usize| format!("l{k}_transitions,l{k}_mean_reward,l{k}_critic_loss,l{k}_actor_loss,l{k}_updates_per_sec,l{k}_hindsight");
        format!("{},{},{},{},p3_loss,p3_precision,p3_recall", MetricsRow::HEADER, layer(1), layer(2), layer(3))
    }

    pub fn csv(&self) -> String {
        let f = |x: f64| if x.is_finite() { format!("{x:.5}") } else { String::new() };
        let mut s = self.common.csv();
        for l in &self.layers {
            s += &format!(",{},{},{},{},{:.1},{}", l.transitions, f(l.mean_reward), f(l.critic_loss), f(l.actor_loss), l.updates_per_sec, l.hindsight as u8);
        }
        s + &format!(",{},{},{}", f(self.p3_loss), f(self.p3_precision), f(self.p3_recall))
    }
}

/// `metrics.csv` of the hierarchy.
pub fn metrics_csv(rows: &[HrlRow]) -> String {
    let mut s = HrlRow::header() + "\n";
    for r in rows {
        s += &r.csv();
        s.push('\n');
    }
    s
}

/// The common curves, then each layer's mean reward and critic loss.
fn curves(title: &str, rows: &[HrlRow]) -> Vec<Chart> {
    let common: Vec<MetricsRow> = rows.iter().map(|r| r.common.clone()).collect();
    let mut charts = learning_curves(title, &common);
    let colors = [[30, 90, 220], [20, 160, 60], [220, 60, 30]];
    let per_layer = |name: &str, f: fn(&LayerRow) -> f64| Chart {
        title: format!("{title}: {name} per layer"),
        x_label: "env steps".into(),
        series: (0..3)
            .map(|k| Series {
                name: format!("L{}", k + 1),
                color: colors[k],
                points: rows.iter().map(|r| (r.common.step as f64, f(&r.layers[k]))).filter(|p| p.1.is_finite()).collect(),
            })
            .collect(),
    };
    charts.push(per_layer("mean reward per transition", |l| l.mean_reward));
    charts.push(per_layer("critic loss", |l| l.critic_loss));
    charts
}

/// The non-tensor state of a checkpoint, JSON.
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

/// Exploration of the layers: uniform during a layer's warm-up, then Gaussian noise or a
/// share of uniform actions; tests only once a layer learns.
struct Explorer<'a> {
    rng: &'a mut Pcg64Mcg,
    settings: &'a HrlSettings,
    warm_up: [bool; 3],
}

impl Explore for Explorer<'_> {
    fn test(&mut self, layer: Layer) -> bool {
        !self.warm_up[idx(layer)] && self.rng.random::<f32>() < self.settings.test_probability
    }

    fn perturb(&mut self, layer: Layer, action: &mut [f32]) {
        let l = layer_settings(self.settings, layer);
        if self.warm_up[idx(layer)] || self.rng.random::<f32>() < l.random_action_probability {
            action.iter_mut().for_each(|x| *x = self.rng.random_range(-1.0..1.0));
        } else {
            let noise = Normal::new(0.0, l.exploration_noise).expect("validated noise std");
            action.iter_mut().for_each(|x| *x = (*x + noise.sample(self.rng)).clamp(-1.0, 1.0));
        }
    }
}

pub struct HrlTrainer {
    pub cfg: RunConfig,
    env: VecEnv,
    pub agent: HrlAgent,
    encoder_bytes: [Vec<u8>; 2],
    replay: [ReplayBuffer; 3],
    /// Updates owed to each layer (fractions of `updates_per_transition` accumulate).
    credit: [f32; 3],
    /// Running mean reward per transition of each layer (`None` before the first).
    running: [Option<f32>; 3],
    /// Whether each layer still collects hindsight transitions.
    hindsight: [bool; 3],
    layers: Vec<EnvLayers>,
    /// What L3's observation features keep over each env's episode.
    memory: Vec<EnvMemory>,
    pending2: Vec<Pending>,
    pending3: Vec<Pending>,
    history1: Vec<Vec<L1Step>>,
    history2: Vec<Vec<L2Step>>,
    /// `p3`'s samples: reached, not reached.
    p3_data: [LatentRing; 2],
    /// Exploration, tests and `p3`'s batches.
    rng: Pcg64Mcg,
    pub steps: u64,
    pub episodes: u64,
    pub curriculum: Curriculum,
    pub log: Vec<HrlRow>,
    window: Window,
    layer_window: [LayerWindow; 3],
    p3_window: (f64, u64, crate::agent::hrl::DetectorCounts),
    window_start: Instant,
    wall_before: f64,
    started: Instant,
    resumes: u64,
}

fn layer_agent(agent: &mut HrlAgent, layer: Layer) -> &mut Td3 {
    match layer {
        Layer::L1 => &mut agent.l1,
        Layer::L2 => &mut agent.l2,
        Layer::L3 => &mut agent.l3,
    }
}

/// The hierarchy of a run config with the encoders `far`, `near` (weights files' bytes).
fn build_agent(cfg: &RunConfig, far: &[u8], near: &[u8], device: &Device, seed: u64) -> Result<HrlAgent> {
    let encoder = |bytes: &[u8], kind: GridKind, size: u32| -> Result<GridEncoder> {
        let trained = TrainedVae::from_bytes(bytes, device, &format!("(the run's {} encoder)", kind.name()))?;
        anyhow::ensure!(trained.grid == kind, "expected the {} grid's encoder, got the {} one", kind.name(), trained.grid.name());
        anyhow::ensure!(
            trained.config.size == size as usize,
            "the {} encoder reads {1}×{1} grids, the simulator makes {2}×{2}",
            kind.name(),
            trained.config.size,
            size
        );
        Ok(GridEncoder::new(trained, device))
    };
    let far = encoder(far, GridKind::Far, cfg.sim.grids.far.size)?;
    let near = encoder(near, GridKind::Near, cfg.sim.grids.near.size)?;
    let robot = RobotParams::from_config(&cfg.sim);
    let frontier = cfg.run.hrl.l3_frontier.then(|| FrontierMapper::for_sim(&cfg.sim)).transpose()?;
    Ok(HrlAgent::new(cfg.run.hrl.clone(), &cfg.run.td3, far, near, robot, device, seed)
        .with_shield(Shield::for_sim(&cfg.sim, cfg.run.hrl.shield_margin)?)
        .with_frontier(frontier))
}

impl HrlTrainer {
    /// A fresh run with the far and near encoders' weights files' bytes, on `device`.
    pub fn new(cfg: RunConfig, far: Vec<u8>, near: Vec<u8>, device: &Device) -> Result<Self> {
        Self::start(cfg, [far, near], device, 0)
    }

    fn start(cfg: RunConfig, encoder_bytes: [Vec<u8>; 2], device: &Device, resumes: u64) -> Result<Self> {
        let t = &cfg.run.train;
        let agent = build_agent(&cfg, &encoder_bytes[0], &encoder_bytes[1], device, t.seed.wrapping_add(SEED_STRIDE))?;
        let env = cfg.training_env()?;
        let h = &cfg.run.hrl;
        agent.validate_sensor(env.obs().beams)?;
        let zf = agent.far.latent();
        // Each layer's transitions are shaped as its learner (`HrlAgent::new` says how).
        let replay =
            [(&h.l1, &agent.l1), (&h.l2, &agent.l2), (&h.l3, &agent.l3)].map(|(l, td3)| ReplayBuffer::new(l.buffer_size, td3.obs_dim(), td3.act_dim()));
        let n = t.envs;
        let mut trainer = Self {
            env,
            replay,
            credit: [0.0; 3],
            running: [None; 3],
            hindsight: [true; 3],
            layers: vec![EnvLayers::default(); n],
            memory: EnvMemory::many(n),
            pending2: vec![Pending::default(); n],
            pending3: vec![Pending::default(); n],
            history1: vec![Vec::new(); n],
            history2: vec![Vec::new(); n],
            p3_data: [LatentRing::new(h.p3.buffer_size, zf), LatentRing::new(h.p3.buffer_size, zf)],
            rng: Pcg64Mcg::seed_from_u64(t.seed.wrapping_add(2 * SEED_STRIDE)),
            steps: 0,
            episodes: 0,
            curriculum: Curriculum::new(&cfg.run.schedule),
            log: Vec::new(),
            window: Window::default(),
            layer_window: Default::default(),
            p3_window: Default::default(),
            window_start: Instant::now(),
            wall_before: 0.0,
            started: Instant::now(),
            resumes,
            agent,
            encoder_bytes,
            cfg,
        };
        trainer.reset_envs()?;
        Ok(trainer)
    }

    /// New episodes in every env: from `seed + i` at the start, from fresh seeds on resume.
    fn reset_envs(&mut self) -> Result<()> {
        let seed = self.cfg.run.train.seed.wrapping_add(self.resumes * RESUME_STRIDE);
        self.env.set_curriculum(self.curriculum.bound());
        self.env.reset(seed)?;
        self.layers.fill(EnvLayers::default());
        Ok(())
    }

    /// Stores one transition of `layer` and follows its running reward.
    fn push(&mut self, layer: Layer, obs: &[f32], action: &[f32], reward: f32, next: &[f32], terminal: bool) {
        let k = idx(layer);
        self.replay[k].push(obs, action, &[reward], next, &[terminal]);
        self.credit[k] += layer_settings(&self.cfg.run.hrl, layer).updates_per_transition;
        let w = &mut self.layer_window[k];
        w.transitions += 1;
        w.reward_sum += reward as f64;
        let r = self.running[k].map_or(reward, |m| m + RUNNING_RATE * (reward - m));
        self.running[k] = Some(r);
        if let Some(level) = layer_settings(&self.cfg.run.hrl, layer).hindsight_until {
            self.hindsight[k] &= r < level;
        }
    }

    /// One low-level vec step, its transitions and the updates they bought.
    fn vec_step(&mut self) -> Result<()> {
        let n = self.env.len();
        let s = self.cfg.run.hrl.clone();
        let robot = self.agent.robot.clone();
        let warm_up = [0, 1, 2].map(|k| self.replay[k].len() < layer_settings(&s, LAYERS[k]).learning_starts);

        // 1. The layers act.
        let t_encode = Instant::now();
        let mut actions = vec![Default::default(); n];
        let issued = {
            let mut explorer = Explorer { rng: &mut self.rng, settings: &s, warm_up };
            self.agent.act(&mut self.layers, &mut self.memory, self.env.obs(), &mut explorer, &mut actions)
        };
        let (d3, zf) = (self.replay[2].obs_dim(), self.agent.far.latent());
        for (k, &i) in issued.goal_rows.iter().enumerate() {
            let obs = &issued.l3_obs[k * d3..(k + 1) * d3];
            self.pending3[i] = Pending { obs: obs.to_vec(), action: issued.l3_action[k * L3_ACT..(k + 1) * L3_ACT].to_vec(), ..Default::default() };
            self.history2[i].clear();
            // L3 never acts where the target is reached (that ends the episode).
            self.p3_sample(&obs[..zf], false);
        }
        let d2 = self.replay[1].obs_dim();
        for (k, &i) in issued.sub_rows.iter().enumerate() {
            self.pending2[i] = Pending {
                obs: issued.l2_obs[k * d2..(k + 1) * d2].to_vec(),
                action: issued.l2_action[k * L2_ACT..(k + 1) * L2_ACT].to_vec(),
                r_env: 0.0,
                goal_motion_at_issue: self.layers[i].goal_motion,
            };
            self.history1[i].clear();
        }
        self.window.encode_s += t_encode.elapsed().as_secs_f64();

        // 2. The simulator steps.
        let t_sim = Instant::now();
        let out = self.env.step(&actions)?;
        self.window.sim_s += t_sim.elapsed().as_secs_f64();
        let terminated = out.terminated.to_vec();
        let r_env = out.reward.to_vec();
        let ended: Vec<bool> = out.info.iter().map(|i| i.is_some()).collect();
        let odometry: Vec<[f32; 3]> = (0..n).map(|i| last_odometry(&out, i)).collect();
        let infos: Vec<_> = out.info.to_vec();
        let collided = out.collided.to_vec();
        // Next observations' grids: the final ones for ended episodes.
        let mut next_far = out.obs.far.clone();
        let mut next_near = out.obs.near.clone();
        let mut next_ranges = out.obs.ranges.clone();
        let mut next_hits = out.obs.hits.clone();
        let (ff, nf, nb) = (out.obs.far_floats, out.obs.near_floats, out.obs.beams);
        for (k, &i) in out.final_obs.env.iter().enumerate() {
            next_far[i * ff..(i + 1) * ff].copy_from_slice(&out.final_obs.obs.far[k * ff..(k + 1) * ff]);
            next_near[i * nf..(i + 1) * nf].copy_from_slice(&out.final_obs.obs.near[k * nf..(k + 1) * nf]);
            next_ranges[i * nb..(i + 1) * nb].copy_from_slice(&out.final_obs.obs.ranges[k * nb..(k + 1) * nb]);
            next_hits[i * nb..(i + 1) * nb].copy_from_slice(&out.final_obs.obs.hits[k * nb..(k + 1) * nb]);
        }

        // p3's "not reached" samples from random running envs' current observations.
        let running: Vec<usize> = (0..n).filter(|&i| !ended[i]).collect();
        if !running.is_empty() && s.p3.negatives_per_step > 0 {
            let t_encode = Instant::now();
            let rows: Vec<usize> = (0..s.p3.negatives_per_step).map(|_| running[self.rng.random_range(0..running.len())]).collect();
            let latents = self.agent.far.encode(&gather(&out.obs.far, ff, &rows));
            for latent in latents.chunks_exact(self.agent.far.latent()) {
                self.p3_sample(latent, false);
            }
            self.window.encode_s += t_encode.elapsed().as_secs_f64();
        }

        // 3. L1's transitions, every env.
        let mut adv = Vec::with_capacity(n);
        for i in 0..n {
            let before = self.layers[i].sub_motion;
            // A collision ends the (sub)goal under it even where the episode goes on.
            let a = self.layers[i].advance(odometry[i], ended[i] || collided[i], &s);
            let e = self.layers[i];
            // A (sub)goal issued inside its threshold would make r_prog's normalisation explode.
            let reward = r_prog(a.prog1_before, a.prog1_after, e.subgoal.position.length().max(s.subgoal_threshold), a.d1, s.prog_bonus);
            let next = s.l1_obs(e.subgoal, e.sub_motion, &robot);
            let action: [f32; 2] = issued.l1_action[2 * i..2 * i + 2].try_into().expect("2 floats");
            self.push(Layer::L1, &issued.l1_obs[L1_OBS * i..L1_OBS * (i + 1)], &action, reward, &next, terminated[i] || a.d1);
            self.history1[i].push(L1Step { before, after: e.sub_motion, action, terminated: terminated[i] });
            self.pending2[i].r_env += r_env[i];
            self.pending3[i].r_env += r_env[i];
            adv.push(a);
        }

        // 4. L2's transitions where the subgoal ended.
        let t_encode = Instant::now();
        let sub_rows: Vec<usize> = (0..n).filter(|&i| adv[i].sub_end).collect();
        let sensing = self.agent.l2_sensing(&next_near, nf, &next_ranges, &next_hits, nb, &sub_rows);
        let goal_rows: Vec<usize> = (0..n).filter(|&i| adv[i].goal_end).collect();
        let l3_next = self.agent.l3_obs(&next_far, ff, &next_ranges, &next_hits, nb, &self.layers, &mut self.memory, &goal_rows);
        self.window.encode_s += t_encode.elapsed().as_secs_f64();
        let zs = self.agent.l2_sensing_dim();
        for (k, &i) in sub_rows.iter().enumerate() {
            let (a, e, p) = (adv[i], self.layers[i], self.pending2[i].clone());
            let sensing_after = &sensing[k * zs..(k + 1) * zs];
            let next = [sensing_after, &s.l2_extra(a.prog2)[..]].concat();
            let reward = p.r_env + r_prog(e.prog2_at_subgoal, a.prog2, e.goal.length().max(s.goal_threshold), a.d2, s.prog_bonus);
            let action = if self.hindsight[1] { s.hindsight_subgoal_action(e.sub_motion, e.steps_used, &robot).to_vec() } else { p.action.clone() };
            self.push(Layer::L2, &p.obs, &action, reward, &next, terminated[i] || a.d2);
            if collided[i] && self.hindsight[1] {
                // The hindsight action stops at the wall; the subgoal L2 issued, usually
                // inside it, must carry the collision too, or the actor keeps choosing it.
                self.push(Layer::L2, &p.obs, &p.action, reward, &next, terminated[i]);
            }
            if e.sub_testing && !a.d1 && !terminated[i] {
                self.push(Layer::L2, &p.obs, &p.action, s.test_penalty, &next, true);
            }
            if self.hindsight[0] && !a.d1 {
                self.hindsight_subgoal(i, e.sub_motion.translation, e.subgoal.velocity, &robot);
            }
            self.history2[i].push(L2Step {
                sensing_before: p.obs[..zs].to_vec(),
                sensing_after: sensing_after.to_vec(),
                before: p.goal_motion_at_issue,
                after: e.goal_motion,
                action: action.try_into().expect("3 floats"),
                r_env: p.r_env,
                terminated: terminated[i],
            });
        }

        // 5. L3's transitions where the goal ended; p3's samples of final observations.
        for (k, &i) in goal_rows.iter().enumerate() {
            let (a, e, p) = (adv[i], self.layers[i], self.pending3[i].clone());
            let next = &l3_next[k * d3..(k + 1) * d3];
            let reward = p.r_env + r_act(s.goal(&p.action), s.act_reward);
            let action = if self.hindsight[2] { s.hindsight_goal_action(e.goal_motion.translation).to_vec() } else { p.action.clone() };
            self.push(Layer::L3, &p.obs, &action, reward, next, terminated[i]);
            if collided[i] && self.hindsight[2] {
                self.push(Layer::L3, &p.obs, &p.action, reward, next, terminated[i]);
            }
            if e.goal_testing && !a.d2 && !terminated[i] {
                self.push(Layer::L3, &p.obs, &p.action, s.test_penalty, next, true);
            }
            if self.hindsight[1] && !a.d2 {
                self.hindsight_goal(i, e.goal_motion.translation);
            }
            if let Some(info) = infos[i] {
                self.p3_sample(&next[..zf], info.success);
            }
        }

        // 6. Episodes, the curriculum, fresh layer state for new episodes.
        let mut moved = false;
        for i in 0..n {
            if let Some(info) = infos[i] {
                self.window.episode(&info, info.return_env);
                self.episodes += 1;
                moved |= self.curriculum.record(info.success, &self.cfg.run.schedule);
                self.layers[i] = EnvLayers::default();
            }
        }
        if moved {
            self.env.set_curriculum(self.curriculum.bound());
        }
        self.steps += n as u64;
        self.window.steps += n as u64;

        // 7. Updates.
        let t_learn = Instant::now();
        for layer in LAYERS {
            let k = idx(layer);
            let ready = self.replay[k].len() >= layer_settings(&s, layer).learning_starts.max(self.cfg.run.td3.batch_size);
            if !ready {
                self.credit[k] = 0.0;
                continue;
            }
            while self.credit[k] >= 1.0 {
                self.credit[k] -= 1.0;
                let l = layer_agent(&mut self.agent, layer).update(&self.replay[k]);
                let w = &mut self.layer_window[k];
                w.updates += 1;
                w.critic_sum += l.critic as f64;
                if let Some(a) = l.actor {
                    w.actor_sum += a as f64;
                    w.actor_n += 1;
                }
                self.window.updates += 1;
            }
        }
        if (self.steps / n as u64) % s.p3.update_every == 0 && self.p3_data.iter().all(|r| r.len > 0) {
            let half = s.p3.batch_size / 2;
            let (mut x, mut y) = (Vec::new(), Vec::new());
            for (class, ring) in self.p3_data.iter().enumerate() {
                for _ in 0..half {
                    ring.sample_into(&mut self.rng, &mut x);
                    y.push(if class == 0 { 1.0 } else { 0.0 });
                }
            }
            let loss = self.agent.p3.update(&x, &y);
            self.p3_window.0 += loss as f64;
            self.p3_window.1 += 1;
        }
        self.window.learn_s += t_learn.elapsed().as_secs_f64();
        Ok(())
    }

    /// A new sample for `p3`, first scored against its label.
    fn p3_sample(&mut self, latent: &[f32], reached: bool) {
        let fired = self.agent.p3.fires(latent)[0];
        self.p3_window.2.add(fired, reached);
        self.p3_data[if reached { 0 } else { 1 }].push(latent);
    }

    /// Hindsight goal transitions of L1: env `i`'s steps of its missed subgoal, stored again
    /// with the position reached (`achieved`, in the subgoal's issue frame) as the subgoal.
    fn hindsight_subgoal(&mut self, i: usize, achieved: Vec2, velocity: f32, robot: &RobotParams) {
        let s = self.cfg.run.hrl.clone();
        if achieved.length() < s.subgoal_threshold {
            return;
        }
        let sub = Subgoal { position: achieved, velocity };
        for step in std::mem::take(&mut self.history1[i]) {
            let (before, after) = (f2(achieved, step.before), f2(achieved, step.after));
            let d1 = reached(after, s.subgoal_threshold);
            let reward = r_prog(before, after, achieved.length(), d1, s.prog_bonus);
            self.push(Layer::L1, &s.l1_obs(sub, step.before, robot), &step.action, reward, &s.l1_obs(sub, step.after, robot), d1 || step.terminated);
        }
    }

    /// Hindsight goal transitions of L2: env `i`'s transitions of its missed goal, stored
    /// again with the position reached (`achieved`, in the goal's issue frame) as the goal.
    fn hindsight_goal(&mut self, i: usize, achieved: Vec2) {
        let s = self.cfg.run.hrl.clone();
        if achieved.length() < s.goal_threshold {
            return;
        }
        for step in std::mem::take(&mut self.history2[i]) {
            let (before, after) = (f2(achieved, step.before), f2(achieved, step.after));
            let d2 = reached(after, s.goal_threshold);
            let reward = step.r_env + r_prog(before, after, achieved.length(), d2, s.prog_bonus);
            let obs = [&step.sensing_before[..], &s.l2_extra(before)[..]].concat();
            let next = [&step.sensing_after[..], &s.l2_extra(after)[..]].concat();
            self.push(Layer::L2, &obs, &step.action, reward, &next, d2 || step.terminated);
        }
    }

    /// Wall seconds of training so far, resumed runs included.
    pub fn wall_s(&self) -> f64 {
        self.wall_before + self.started.elapsed().as_secs_f64()
    }

    /// Gradient updates per layer so far.
    pub fn updates(&self) -> [u64; 3] {
        [self.agent.l1.updates(), self.agent.l2.updates(), self.agent.l3.updates()]
    }

    fn p3_entries(&self) -> Result<Vec<PackTensor>> {
        let mut store = BurnpackStore::from_bytes(None);
        self.agent.p3.net.clone().save_into(&mut store).context("cannot pack p3")?;
        Ok(vec![
            bytes_entry("p3.net", store.get_bytes().context("cannot pack p3")?),
            bytes_entry("p3.optim", self.agent.p3.optim.into_bytes().context("cannot pack p3's Adam state")?),
        ])
    }

    fn save_files(&self, dir: &Path) -> Result<()> {
        let a = &self.agent;
        let td3s = [&a.l1, &a.l2, &a.l3];
        let state = State {
            steps: self.steps,
            episodes: self.episodes,
            updates: self.updates(),
            agent_rngs: td3s.map(|t| t.rng.clone()),
            replay_heads: [0, 1, 2].map(|k| self.replay[k].head),
            replay_lens: [0, 1, 2].map(|k| self.replay[k].len()),
            credit: self.credit,
            running: self.running,
            hindsight: self.hindsight,
            p3_heads: [self.p3_data[0].head, self.p3_data[1].head],
            p3_lens: [self.p3_data[0].len, self.p3_data[1].len],
            explore_rng: self.rng.clone(),
            curriculum: self.curriculum.clone(),
            log: self.log.clone(),
            resumes: self.resumes,
            wall_s: self.wall_s(),
        };
        let mut tensors = self.p3_entries()?;
        for k in 0..3 {
            tensors.extend(td3_entries(PREFIX[k], td3s[k])?);
            tensors.extend(replay_entries(PREFIX[k], &self.replay[k]));
        }
        for (name, ring) in [("p3.reached", &self.p3_data[0]), ("p3.not_reached", &self.p3_data[1])] {
            tensors.push(float_entry(name, &ring.data[..ring.len * ring.width], vec![ring.len, ring.width]));
        }
        let mut nets: Vec<PackTensor> = self.p3_entries()?.into_iter().filter(|t| t.name == "p3.net").collect();
        for k in 0..3 {
            nets.extend(td3_entries(PREFIX[k], td3s[k])?.into_iter().filter(|t| t.name == format!("{}nets", PREFIX[k])));
        }
        write_run_files(
            dir,
            RunFiles {
                cfg: &self.cfg,
                encoders: &[("encoder.bpk", &self.encoder_bytes[0]), ("encoder-near.bpk", &self.encoder_bytes[1])],
                checkpoint: tensors,
                checkpoint_format: FORMAT,
                state: serde_json::to_string(&state)?,
                policy: nets,
                policy_format: POLICY_FORMAT,
                metrics_csv: metrics_csv(&self.log),
                curves: curves(&format!("hierarchy, {}", self.cfg.sim.world.kind.name()), &self.log),
            },
        )
    }

    /// Continues the run in `dir`: its config, encoders and checkpoint; the envs start new
    /// episodes (those in progress at the checkpoint are lost with the steps after it).
    pub fn resume(dir: &Path, device: &Device) -> Result<Self> {
        let (cfg, reader) = open_run(dir, "checkpoint.bpk", FORMAT)?;
        let far = read_encoder(dir, "encoder.bpk", device)?;
        let near = read_encoder(dir, "encoder-near.bpk", device)?;
        let path = dir.join("checkpoint.bpk");
        let state: State = read_state(&reader, &path)?;
        let mut t = Self::start(cfg, [far, near], device, state.resumes + 1)?;
        let ctx = || format!("cannot resume from checkpoint {}", path.display());
        for layer in LAYERS {
            let k = idx(layer);
            load_td3(&reader, PREFIX[k], layer_agent(&mut t.agent, layer), state.updates[k], state.agent_rngs[k].clone()).with_context(ctx)?;
            load_replay(&reader, PREFIX[k], &mut t.replay[k], state.replay_lens[k], state.replay_heads[k]).with_context(ctx)?;
        }
        load_p3(&reader, &mut t.agent, true).with_context(ctx)?;
        for (j, name) in ["p3.reached", "p3.not_reached"].into_iter().enumerate() {
            let ring = &mut t.p3_data[j];
            anyhow::ensure!(
                state.p3_lens[j] <= ring.capacity && state.p3_heads[j] < ring.capacity,
                "{}: p3's samples do not fit `hrl.p3.buffer_size`",
                path.display()
            );
            let values = floats(&reader, name, state.p3_lens[j] * ring.width).with_context(ctx)?;
            ring.data[..values.len()].copy_from_slice(&values);
            (ring.len, ring.head) = (state.p3_lens[j], state.p3_heads[j]);
        }
        t.credit = state.credit;
        t.running = state.running;
        t.hindsight = state.hindsight;
        t.rng = state.explore_rng;
        t.steps = state.steps;
        t.episodes = state.episodes;
        t.curriculum = state.curriculum;
        t.log = state.log;
        t.wall_before = state.wall_s;
        t.reset_envs()?;
        Ok(t)
    }
}

/// Restores `p3`'s network (and with `optim` its Adam state).
fn load_p3(reader: &Reader, agent: &mut HrlAgent, optim: bool) -> Result<()> {
    let mut store = BurnpackStore::from_bytes(Some(Bytes::from_bytes_vec(entry(reader, "p3.net")?)));
    agent.p3.net.load_from(&mut store).context("entry `p3.net` does not fit the configured p3")?;
    if optim {
        agent.p3.optim = agent.p3.optim.clone().from_bytes(Bytes::from_bytes_vec(entry(reader, "p3.optim")?)).context("invalid entry `p3.optim`")?;
    }
    Ok(())
}

impl RunTrainer for HrlTrainer {
    fn cfg(&self) -> &RunConfig {
        &self.cfg
    }
    fn set_steps(&mut self, steps: u64) {
        self.cfg.run.train.steps = steps;
    }

    fn steps(&self) -> u64 {
        self.steps
    }

    fn step(&mut self) -> Result<()> {
        self.vec_step()
    }

    fn log_row(&mut self) {
        let seconds = self.window_start.elapsed().as_secs_f64();
        let mut common = self.window.row(self.steps, self.episodes, self.curriculum.max_geodesic, seconds, self.wall_s());
        let per = |x: f64, n: u64| if n == 0 { f64::NAN } else { x / n as f64 };
        let layers = [0, 1, 2].map(|k| {
            let w = &self.layer_window[k];
            LayerRow {
                transitions: w.transitions,
                mean_reward: per(w.reward_sum, w.transitions),
                critic_loss: per(w.critic_sum, w.updates),
                actor_loss: per(w.actor_sum, w.actor_n),
                updates_per_sec: w.updates as f64 / seconds.max(1e-9),
                hindsight: self.hindsight[k],
            }
        });
        // The common loss columns are the top layer's.
        (common.critic_loss, common.actor_loss) = (layers[2].critic_loss, layers[2].actor_loss);
        let (loss, n, counts) = &self.p3_window;
        self.log.push(HrlRow { common, layers, p3_loss: per(*loss, *n), p3_precision: counts.precision(), p3_recall: counts.recall() });
        self.window = Window::default();
        self.layer_window = Default::default();
        self.p3_window = Default::default();
        self.window_start = Instant::now();
    }

    fn rows(&self) -> Vec<&MetricsRow> {
        self.log.iter().map(|r| &r.common).collect()
    }

    fn save(&self, dir: &Path) -> Result<()> {
        self.save_files(dir)
    }

    fn episodes(&self) -> u64 {
        self.episodes
    }

    fn updates(&self) -> u64 {
        HrlTrainer::updates(self).iter().sum()
    }

    fn wall_s(&self) -> f64 {
        HrlTrainer::wall_s(self)
    }
}

/// The trained hierarchy of the run in `dir` (`policy.bpk`: the networks alone), for
/// evaluation and pictures.
pub fn load_policy(dir: &Path, device: &Device) -> Result<(RunConfig, HrlPolicy)> {
    let (cfg, reader) = open_run(dir, "policy.bpk", POLICY_FORMAT)?;
    let far = read_encoder(dir, "encoder.bpk", device)?;
    let near = read_encoder(dir, "encoder-near.bpk", device)?;
    let mut agent = build_agent(&cfg, &far, &near, device, 0)?;
    let ctx = || format!("cannot load {}", dir.join("policy.bpk").display());
    for layer in LAYERS {
        load_nets(&reader, PREFIX[idx(layer)], layer_agent(&mut agent, layer)).with_context(ctx)?;
    }
    load_p3(&reader, &mut agent, false).with_context(ctx)?;
    Ok((cfg, HrlPolicy::new(agent)))
}
