//! [`HrlTrainer`]: the three-layer hierarchy trained on N parallel envs, TD3 on every layer,
//! HAC-style (Levy et al. 2019), batched rather than recursive. [`HrlTrainer::vec_step`] reads
//! top to bottom:
//! 1. [`HrlAgent::act`]: L3 issues goals to the envs whose goal ended, L2 subgoals to those
//!    whose subgoal ended (one forward pass over only those rows), L1 acts for all; each
//!    with Gaussian noise or a share of uniform actions (uniform during its warm-up),
//!    except below a tested (sub)goal.
//! 2. The simulator steps; [`EnvLayers::advance`] follows the odometry and says which
//!    subgoals and goals ended.
//! 3. Each layer whose span ended stores its transitions ([`hac`](super::hac) says which
//!    kinds, with `r_env` summed over the steps the span covered): L1 every step, L2 where its
//!    subgoal ended, L3 where its goal ended; and the layer below stores hindsight goals for
//!    the (sub)goal it missed.
//! 4. `p3` collects the far latents of every episode's final observation (reached when the
//!    episode succeeded), of L3's observations and of a few random running envs per step
//!    (never reached: reaching ends the episode).
//! 5. Each layer's [`Learner`] makes the updates its transitions bought
//!    (`updates_per_transition` each, plus `updates_per_vec_step`); `p3` learns on balanced
//!    batches.
//!
//! Collision or target ends the episode for all three layers with the terminal flag; a
//! time-out bootstraps. With `train.collisions_end_episodes = false` (beyond the paper) a
//! collision ends only the goal and subgoal under it, its transitions carrying the
//! collision reward without the terminal flag.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use burn::store::burn_pack::Tensor as PackTensor;
use burn::store::{BurnpackStore, ModuleSnapshot};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use super::device::TrainDevice;
use super::hac::{self, GoalRule, SpanEnd, SpanStep, Transition, hindsight_goal_action, hindsight_goals, hindsight_subgoal_action, span_transitions};
use super::{CsvRow, Curriculum, MetricsRow, RunConfig, RunFiles, RunTrainer, Window, learning_curves, metrics_csv, write_run_files};
use crate::agent::features::EnvMemory;
use crate::agent::hrl::{DetectorCounts, EnvLayers, Explore, HrlAgent, HrlSettings, Known, Layer, LayerSettings, Motion, P3, Subgoal, f2, r_act, r_prog};
use crate::render::chart::{Chart, Series};
use crate::rl::checkpoint::{bytes_entry, float_entry, floats};
use crate::rl::losses::LossLog;
use crate::rl::noise::EnvNoise;
use crate::rl::replay::ReplayBuffer;
use crate::rl::td3::Td3;
use crate::run::{RunFile, RunFolder, encoder_file, load_p3};
use crate::sim::VecEnv;
use crate::sim::sensor::Observations;
use crate::vae::GridKind;

/// Value of the checkpoint's `format` metadata entry.
pub const FORMAT: &str = "hrlnav-hrl-checkpoint/1";
pub use crate::run::HRL_POLICY_FORMAT as POLICY_FORMAT;
const SEED_STRIDE: u64 = 1 << 32;
/// As the flat trainer: a resumed run's envs start from seeds `seed + (k + 1)·2⁴⁰`.
const RESUME_STRIDE: u64 = 1 << 40;
/// Weight of the newest transition in a layer's running reward.
const RUNNING_RATE: f32 = 1e-3;
const LAYERS: [Layer; 3] = [Layer::L1, Layer::L2, Layer::L3];
use crate::run::HRL_LAYER_PREFIX as PREFIX;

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

/// A higher layer's action in progress: its observation and action at issue, `r_env` so far,
/// and (L2) the goal's motion when the subgoal was issued.
#[derive(Debug, Clone, Default)]
struct Pending {
    obs: Vec<f32>,
    action: Vec<f32>,
    r_env: f32,
    goal_motion_at_issue: Motion,
}

/// One env's actions in progress above L1, and the transitions the layer below stored under
/// each so far (for hindsight goals).
#[derive(Debug, Clone, Default)]
struct Spans {
    goal: Pending,
    subgoal: Pending,
    /// L2's transitions under the current goal.
    under_goal: Vec<SpanStep>,
    /// L1's transitions under the current subgoal.
    under_subgoal: Vec<SpanStep>,
}

/// One layer's learning beside its TD3 networks (the agent holds those: acting needs them):
/// its replay, the updates it is owed, its running reward, whether it still collects
/// hindsight transitions, and its share of the metrics window.
#[derive(Debug, Clone)]
struct Learner {
    settings: LayerSettings,
    replay: ReplayBuffer,
    /// Updates owed (fractions of `updates_per_transition` and `updates_per_vec_step`
    /// accumulate).
    credit: f32,
    /// Running mean reward per transition (`None` before the first).
    running: Option<f32>,
    hindsight: bool,
    window: LayerWindow,
    /// A frozen layer (`hrl.frozen_lower`) stores nothing and learns nothing.
    frozen: bool,
}

impl Learner {
    fn new(settings: &LayerSettings, td3: &Td3, frozen: bool) -> Self {
        // A frozen layer's replay is never filled.
        let capacity = if frozen { 1 } else { settings.buffer_size };
        Self {
            settings: settings.clone(),
            replay: ReplayBuffer::new(capacity, td3.obs_dim(), td3.act_dim()),
            credit: 0.0,
            running: None,
            hindsight: true,
            window: LayerWindow::default(),
            frozen,
        }
    }

    /// The layer acts uniformly at random until its replay holds `learning_starts` transitions.
    fn warming_up(&self) -> bool {
        !self.frozen && self.replay.len() < self.settings.learning_starts
    }

    /// Stores `t`, owes its updates, and follows the running reward, which ends hindsight
    /// transitions for good once it passes `hindsight_until`.
    fn store(&mut self, t: &Transition) {
        if self.frozen {
            return;
        }
        self.replay.push(&t.obs, &t.action, &[t.reward], &t.next, &[t.terminal]);
        self.credit += self.settings.updates_per_transition;
        self.window.transitions += 1;
        self.window.reward_sum += t.reward as f64;
        let r = self.running.map_or(t.reward, |m| m + RUNNING_RATE * (t.reward - m));
        self.running = Some(r);
        if let Some(level) = self.settings.hindsight_until {
            self.hindsight &= r < level;
        }
    }

    fn store_all(&mut self, transitions: Vec<Transition>) {
        transitions.iter().for_each(|t| self.store(t));
    }

    /// The updates owed, on `td3`, once the replay holds a batch and the warm-up is over (owed
    /// updates lapse before); how many were made.
    fn learn(&mut self, td3: &mut Td3) -> u64 {
        if self.frozen {
            return 0;
        }
        if self.settings.updates_per_vec_step > 0.0 {
            self.credit += self.settings.updates_per_vec_step;
        }
        if self.replay.len() < self.settings.learning_starts.max(td3.config().batch_size) {
            self.credit = 0.0;
            return 0;
        }
        let mut made = 0;
        while self.credit >= 1.0 {
            self.credit -= 1.0;
            self.window.losses.push(td3.update(&self.replay));
            self.window.updates += 1;
            made += 1;
        }
        made
    }
}

/// Input rows of one class for `p3`, a ring.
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
    /// Read back when the row is written.
    losses: LossLog,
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

impl CsvRow for HrlRow {
    fn header() -> String {
        let layer = |k: usize| format!("l{k}_transitions,l{k}_mean_reward,l{k}_critic_loss,l{k}_actor_loss,l{k}_updates_per_sec,l{k}_hindsight");
        format!("{},{},{},{},p3_loss,p3_precision,p3_recall", MetricsRow::HEADER, layer(1), layer(2), layer(3))
    }

    fn csv(&self) -> String {
        let f = |x: f64| if x.is_finite() { format!("{x:.5}") } else { String::new() };
        let mut s = self.common.csv();
        for l in &self.layers {
            s += &format!(",{},{},{},{},{:.1},{}", l.transitions, f(l.mean_reward), f(l.critic_loss), f(l.actor_loss), l.updates_per_sec, l.hindsight as u8);
        }
        s + &format!(",{},{},{}", f(self.p3_loss), f(self.p3_precision), f(self.p3_recall))
    }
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
                dashed: false,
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
    /// Layers that do not learn (`hrl.frozen_lower`) act as trained.
    frozen: [bool; 3],
    /// Each layer's noise std per env.
    noise: &'a [EnvNoise; 3],
}

impl Explore for Explorer<'_> {
    fn test(&mut self, layer: Layer) -> bool {
        !self.frozen[idx(layer)] && !self.warm_up[idx(layer)] && self.rng.random::<f32>() < self.settings.test_probability
    }

    fn perturb(&mut self, layer: Layer, env: usize, action: &mut [f32]) {
        if self.frozen[idx(layer)] {
            return;
        }
        let l = layer_settings(self.settings, layer);
        if self.warm_up[idx(layer)] || self.rng.random::<f32>() < l.random_action_probability {
            action.iter_mut().for_each(|x| *x = self.rng.random_range(-1.0..1.0));
        } else {
            let noise = Normal::new(0.0, self.noise[idx(layer)].std(env)).expect("validated noise std");
            action.iter_mut().for_each(|x| *x = (*x + noise.sample(self.rng)).clamp(-1.0, 1.0));
        }
    }
}

pub struct HrlTrainer {
    pub cfg: RunConfig,
    env: VecEnv,
    pub agent: HrlAgent,
    encoder_bytes: [Vec<u8>; 2],
    /// L1, L2, L3.
    learners: [Learner; 3],
    layers: Vec<EnvLayers>,
    spans: Vec<Spans>,
    /// What L3's observation features keep over each env's episode.
    memory: Vec<EnvMemory>,
    /// L1's, L2's and L3's exploration noise std per env.
    noise: [EnvNoise; 3],
    /// L2's sensing and L3's observation of the current observation, where the last step
    /// computed them: L2 and L3 act on them next.
    known: Known,
    p3: P3Samples,
    /// Exploration, tests and `p3`'s batches.
    rng: Pcg64Mcg,
    pub steps: u64,
    pub episodes: u64,
    pub curriculum: Curriculum,
    pub log: Vec<HrlRow>,
    window: Window,
    window_start: Instant,
    wall_before: f64,
    started: Instant,
    resumes: u64,
}

/// `p3`'s samples (reached, not reached) and its share of the metrics window: loss sum,
/// updates, and its decisions on the new samples before it learnt from them.
#[derive(Debug, Clone)]
struct P3Samples {
    rings: [LatentRing; 2],
    loss_sum: f64,
    updates: u64,
    counts: DetectorCounts,
}

impl P3Samples {
    /// A new sample, first scored against its label.
    /// New samples `[R, p3.dim()]`, all of one class.
    fn add(&mut self, p3: &P3, inputs: &[f32], reached: bool) {
        for (x, fired) in inputs.chunks_exact(p3.dim()).zip(p3.fires(inputs)) {
            self.counts.add(fired, reached);
            self.rings[if reached { 0 } else { 1 }].push(x);
        }
    }

    /// The window's columns start again.
    fn new_window(&mut self) {
        (self.loss_sum, self.updates, self.counts) = (0.0, 0, DetectorCounts::default());
    }
}

fn layer_agent(agent: &mut HrlAgent, layer: Layer) -> &mut Td3 {
    match layer {
        Layer::L1 => &mut agent.l1,
        Layer::L2 => &mut agent.l2,
        Layer::L3 => &mut agent.l3,
    }
}

impl HrlTrainer {
    /// A fresh run with the far and near encoders' weights files' bytes, on `device`; with
    /// `hrl.frozen_lower`, that run's encoders, L1 and L2 instead.
    pub fn new(cfg: RunConfig, far: Vec<u8>, near: Vec<u8>, device: &TrainDevice) -> Result<Self> {
        let Some(dir) = cfg.run.hrl.frozen_lower.clone() else { return Self::start(cfg, [far, near], device, 0) };
        let source = RunFolder::open(&dir).context("field `hrl.frozen_lower`")?;
        anyhow::ensure!(source.cfg.run.agent == crate::run::AgentKind::Hrl, "field `hrl.frozen_lower`: {} is not a hierarchy's run", dir.display());
        anyhow::ensure!(
            source.cfg.run.hrl.with_top_of(&cfg.run.hrl) == cfg.run.hrl,
            "field `hrl.frozen_lower`: every [hrl] field but L3's own (l3, l3_*, p3) must be the frozen run's ({})",
            dir.display()
        );
        let bytes = [source.encoder(GridKind::Far, &device.burn)?, source.encoder(GridKind::Near, &device.burn)?];
        let mut t = Self::start(cfg, bytes, device, 0)?;
        let file = source.file(crate::run::POLICY_FILE, POLICY_FORMAT)?;
        for layer in [Layer::L1, Layer::L2] {
            layer_agent(&mut t.agent, layer).restore_nets(&file.reader, PREFIX[idx(layer)]).with_context(|| format!("cannot load {}", file.path.display()))?;
        }
        Ok(t)
    }

    fn start(cfg: RunConfig, encoder_bytes: [Vec<u8>; 2], device: &TrainDevice, resumes: u64) -> Result<Self> {
        let t = &cfg.run.train;
        let mut agent = cfg.hrl_agent(&encoder_bytes[0], &encoder_bytes[1], &device.burn, t.seed.wrapping_add(SEED_STRIDE))?;
        let env = cfg.training_env(device)?;
        let h = &cfg.run.hrl;
        agent.validate_sensor(env.obs().beams)?;
        let frozen = h.frozen_lower.is_some();
        let learners = [(&h.l1, &agent.l1, frozen), (&h.l2, &agent.l2, frozen), (&h.l3, &agent.l3, false)].map(|(l, td3, f)| Learner::new(l, td3, f));
        if device.gpu.is_some() {
            LAYERS.into_iter().for_each(|layer| layer_agent(&mut agent, layer).keep_replay_on_device());
        }
        let n = t.envs;
        let mut trainer = Self {
            env,
            learners,
            layers: vec![EnvLayers::default(); n],
            spans: vec![Spans::default(); n],
            memory: EnvMemory::many(n),
            noise: [&h.l1, &h.l2, &h.l3].map(|l| EnvNoise::new(n, l.exploration_noise, l.exploration_noise_range)),
            known: Known::new(n),
            p3: P3Samples {
                rings: [LatentRing::new(h.p3.buffer_size, agent.p3.dim()), LatentRing::new(h.p3.buffer_size, agent.p3.dim())],
                loss_sum: 0.0,
                updates: 0,
                counts: DetectorCounts::default(),
            },
            rng: Pcg64Mcg::seed_from_u64(t.seed.wrapping_add(2 * SEED_STRIDE)),
            steps: 0,
            episodes: 0,
            curriculum: Curriculum::new(&cfg.run.schedule),
            log: Vec::new(),
            window: Window::default(),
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
        self.known.clear();
        self.noise.iter_mut().for_each(|noise| noise.draw_all(&mut self.rng));
        Ok(())
    }

    /// One low-level vec step, its transitions and the updates they bought.
    fn vec_step(&mut self) -> Result<()> {
        let Self { cfg, env, agent, learners, layers, spans, memory, noise, known, p3, rng, window, steps, episodes, curriculum, .. } = self;
        let s = &cfg.run.hrl;
        let robot = &agent.robot;
        let n = env.len();
        let [d1, d2, d3] = [0, 1, 2].map(|k| learners[k].replay.obs_dim());
        let [a1, a2, a3] = [0, 1, 2].map(|k| learners[k].replay.act_dim());

        // 1. The layers act; each issued goal and subgoal starts its span.
        let t_encode = Instant::now();
        let mut actions = vec![Default::default(); n];
        let warm_up = learners.each_ref().map(Learner::warming_up);
        let frozen = learners.each_ref().map(|l| l.frozen);
        let issued = agent.act_known(layers, memory, env.obs(), &mut Explorer { rng, settings: s, warm_up, frozen, noise }, &mut actions, known);
        known.clear();
        for (k, &i) in issued.goal_rows.iter().enumerate() {
            let obs = &issued.l3_obs[k * d3..(k + 1) * d3];
            spans[i].goal = Pending { obs: obs.to_vec(), action: issued.l3_action[k * a3..(k + 1) * a3].to_vec(), ..Default::default() };
            spans[i].under_goal.clear();
            // L3 never acts where the target is reached (that ends the episode).
            p3.add(&agent.p3, &agent.p3.l3_inputs(&agent.far, env.obs(), i, obs, &agent.observations[2]), false);
        }
        for (k, &i) in issued.sub_rows.iter().enumerate() {
            spans[i].subgoal = Pending {
                obs: issued.l2_obs[k * d2..(k + 1) * d2].to_vec(),
                action: issued.l2_action[k * a2..(k + 1) * a2].to_vec(),
                r_env: 0.0,
                goal_motion_at_issue: layers[i].goal_motion,
            };
            spans[i].under_subgoal.clear();
        }
        window.encode_s += t_encode.elapsed().as_secs_f64();

        // 2. The simulator steps.
        let t_sim = Instant::now();
        let out = env.step(&actions)?;
        window.sim_s += t_sim.elapsed().as_secs_f64();
        let (terminated, r_env, infos, collided) = (out.terminated, out.reward, out.info, out.collided);
        let ended: Vec<bool> = infos.iter().map(|i| i.is_some()).collect();
        // Next observations: the final ones for ended episodes.
        let next = out.next_obs();

        // p3's "not reached" samples from random running envs' current observations.
        let running: Vec<usize> = (0..n).filter(|&i| !ended[i]).collect();
        if !running.is_empty() && s.p3.negatives_per_step > 0 {
            let t_encode = Instant::now();
            let rows: Vec<usize> = (0..s.p3.negatives_per_step).map(|_| running[rng.random_range(0..running.len())]).collect();
            p3.add(&agent.p3, &agent.p3.encode_inputs(&agent.far, out.obs, &rows), false);
            window.encode_s += t_encode.elapsed().as_secs_f64();
        }

        // 3. L1 stores its step, every env: its span is one step.
        let mut adv = Vec::with_capacity(n);
        for i in 0..n {
            let before = layers[i].sub_motion;
            // A collision ends the (sub)goal under it even where the episode goes on.
            let odometry = next.odometry[3 * i..3 * i + 3].try_into().expect("3 floats");
            let a = layers[i].advance(odometry, ended[i] || collided[i], s);
            let e = layers[i];
            // A (sub)goal issued inside its threshold would make r_prog's normalisation explode.
            let progress = r_prog(a.prog1_before, a.prog1_after, e.subgoal.position.length().max(s.subgoal_threshold), a.d1, s.prog_bonus);
            let action = &issued.l1_action[a1 * i..a1 * (i + 1)];
            let end = SpanEnd {
                obs: &issued.l1_obs[d1 * i..d1 * (i + 1)],
                next: &s.l1_obs(e.subgoal, e.sub_motion, robot),
                issued: action,
                achieved: action,
                reward: hac::reward(Layer::L1, r_env[i], progress),
                done: a.d1,
                terminated: terminated[i],
                collided: collided[i],
                tested: false,
                reached: a.d1,
            };
            learners[0].store_all(span_transitions(&end, false, s.test_penalty));
            let step = SpanStep {
                before,
                after: e.sub_motion,
                action: action.to_vec(),
                r_env: r_env[i],
                terminated: terminated[i],
                sensing_before: Vec::new(),
                sensing_after: Vec::new(),
            };
            spans[i].under_subgoal.push(step);
            spans[i].subgoal.r_env += r_env[i];
            spans[i].goal.r_env += r_env[i];
            adv.push(a);
        }

        // 4. L2 stores its span where the subgoal ended; L1 its hindsight goals where it missed.
        let t_encode = Instant::now();
        let sub_rows: Vec<usize> = (0..n).filter(|&i| adv[i].sub_end).collect();
        let sensing = agent.l2_sensing(&next, &sub_rows);
        let goal_rows: Vec<usize> = (0..n).filter(|&i| adv[i].goal_end).collect();
        let l3_next = agent.l3_obs(&next, layers, memory, &goal_rows);
        window.encode_s += t_encode.elapsed().as_secs_f64();
        let zs = agent.l2_sensing_dim();
        for (k, &i) in sub_rows.iter().enumerate() {
            let (a, e, p) = (adv[i], layers[i], &spans[i].subgoal);
            let sensing_after = &sensing[k * zs..(k + 1) * zs];
            let progress = r_prog(e.prog2_at_subgoal, a.prog2, e.goal.length().max(s.goal_threshold), a.d2, s.prog_bonus);
            let end = SpanEnd {
                obs: &p.obs,
                next: &[sensing_after, &s.l2_extra(a.prog2)[..]].concat(),
                issued: &p.action,
                achieved: &hindsight_subgoal_action(e.sub_motion, e.steps_used, s.subgoal_range, robot),
                reward: hac::reward(Layer::L2, p.r_env, progress),
                done: a.d2,
                terminated: terminated[i],
                collided: collided[i],
                tested: e.sub_testing,
                reached: a.d1,
            };
            let stored = span_transitions(&end, learners[1].hindsight, s.test_penalty);
            let step = SpanStep {
                before: p.goal_motion_at_issue,
                after: e.goal_motion,
                action: stored[0].action.clone(),
                r_env: p.r_env,
                terminated: terminated[i],
                sensing_before: p.obs[..zs].to_vec(),
                sensing_after: sensing_after.to_vec(),
            };
            learners[1].store_all(stored);
            if infos[i].is_none() {
                known.l2[i] = Some(sensing_after.to_vec());
            }
            let achieved = Subgoal { position: e.sub_motion.translation, velocity: e.subgoal.velocity };
            let rule = GoalRule { threshold: s.subgoal_threshold, bonus: s.prog_bonus };
            let relabelled = hindsight_goals(Layer::L1, &spans[i].under_subgoal, achieved.position, rule, learners[0].hindsight, !a.d1, |m| {
                s.l1_obs(achieved, m, robot).to_vec()
            });
            learners[0].store_all(relabelled);
            spans[i].under_goal.push(step);
        }

        // 5. L3 stores its span where the goal ended; L2 its hindsight goals where it missed;
        // p3 the final observations.
        let next_obs: &Observations = &next;
        for (k, &i) in goal_rows.iter().enumerate() {
            let (a, e, p) = (adv[i], layers[i], &spans[i].goal);
            let next = &l3_next[k * d3..(k + 1) * d3];
            if infos[i].is_none() {
                known.l3[i] = Some(next.to_vec());
            }
            let end = SpanEnd {
                obs: &p.obs,
                next,
                issued: &p.action,
                achieved: &hindsight_goal_action(e.goal_motion.translation, s.goal_range),
                reward: hac::reward(Layer::L3, p.r_env, r_act(s.goal(&p.action), s.act_reward)),
                done: false,
                terminated: terminated[i],
                collided: collided[i],
                tested: e.goal_testing,
                reached: a.d2,
            };
            learners[2].store_all(span_transitions(&end, learners[2].hindsight, s.test_penalty));
            let achieved = e.goal_motion.translation;
            let rule = GoalRule { threshold: s.goal_threshold, bonus: s.prog_bonus };
            let relabelled =
                hindsight_goals(Layer::L2, &spans[i].under_goal, achieved, rule, learners[1].hindsight, !a.d2, |m| s.l2_extra(f2(achieved, m)).to_vec());
            learners[1].store_all(relabelled);
            if let Some(info) = infos[i] {
                p3.add(&agent.p3, &agent.p3.l3_inputs(&agent.far, next_obs, i, next, &agent.observations[2]), info.success);
            }
        }

        // 6. Episodes, the curriculum, fresh layer state for new episodes.
        let mut moved = false;
        for i in 0..n {
            if let Some(info) = infos[i] {
                window.episode(&info, info.return_env);
                *episodes += 1;
                moved |= curriculum.record(info.success, &cfg.run.schedule);
                layers[i] = EnvLayers::default();
                noise.iter_mut().for_each(|noise| noise.draw(i, rng));
            }
        }
        if moved {
            env.set_curriculum(curriculum.bound());
        }
        *steps += n as u64;
        window.steps += n as u64;

        // 7. Updates.
        let t_learn = Instant::now();
        // The layers learn side by side: their nets, replays and noise streams are their own,
        // so the result does not depend on the threads.
        let [l1, l2, l3] = learners;
        let (t1, t2, t3) = (&mut agent.l1, &mut agent.l2, &mut agent.l3);
        let (u1, (u2, u3)) = rayon::join(|| l1.learn(t1), || rayon::join(|| l2.learn(t2), || l3.learn(t3)));
        window.updates += u1 + u2 + u3;
        if (*steps / n as u64).is_multiple_of(s.p3.update_every) && p3.rings.iter().all(|r| r.len > 0) {
            let half = s.p3.batch_size / 2;
            let (mut x, mut y) = (Vec::new(), Vec::new());
            for (class, ring) in p3.rings.iter().enumerate() {
                for _ in 0..half {
                    ring.sample_into(rng, &mut x);
                    y.push(if class == 0 { 1.0 } else { 0.0 });
                }
            }
            p3.loss_sum += agent.p3.update(&x, &y) as f64;
            p3.updates += 1;
        }
        window.learn_s += t_learn.elapsed().as_secs_f64();
        Ok(())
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
        let l = &self.learners;
        let state = State {
            steps: self.steps,
            episodes: self.episodes,
            updates: self.updates(),
            agent_rngs: td3s.map(|t| t.rng().clone()),
            replay_heads: l.each_ref().map(|l| l.replay.head()),
            replay_lens: l.each_ref().map(|l| l.replay.len()),
            credit: l.each_ref().map(|l| l.credit),
            running: l.each_ref().map(|l| l.running),
            hindsight: l.each_ref().map(|l| l.hindsight),
            p3_heads: self.p3.rings.each_ref().map(|r| r.head),
            p3_lens: self.p3.rings.each_ref().map(|r| r.len),
            explore_rng: self.rng.clone(),
            curriculum: self.curriculum.clone(),
            log: self.log.clone(),
            resumes: self.resumes,
            wall_s: self.wall_s(),
        };
        let mut tensors = self.p3_entries()?;
        for k in 0..3 {
            tensors.extend(td3s[k].entries(PREFIX[k])?);
            tensors.extend(l[k].replay.entries(PREFIX[k]));
        }
        for (name, ring) in [("p3.reached", &self.p3.rings[0]), ("p3.not_reached", &self.p3.rings[1])] {
            tensors.push(float_entry(name, &ring.data[..ring.len * ring.width], vec![ring.len, ring.width]));
        }
        // The policy file: the networks alone, without Adam states and replay.
        let mut nets: Vec<PackTensor> = tensors.iter().filter(|t| t.name == "p3.net").cloned().collect();
        for k in 0..3 {
            nets.extend(td3s[k].policy_entries(PREFIX[k])?);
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
                curves: curves(&format!("hierarchy, {}", self.cfg.sim.world.kind.name()), &self.log),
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
        for layer in LAYERS {
            let k = idx(layer);
            layer_agent(&mut t.agent, layer).restore(&reader, PREFIX[k], state.updates[k], state.agent_rngs[k].clone()).with_context(ctx)?;
            t.learners[k].replay.restore(&reader, PREFIX[k], state.replay_lens[k], state.replay_heads[k]).with_context(ctx)?;
            let learner = &mut t.learners[k];
            (learner.credit, learner.running, learner.hindsight) = (state.credit[k], state.running[k], state.hindsight[k]);
        }
        load_p3(&reader, &mut t.agent, true).with_context(ctx)?;
        for (j, name) in ["p3.reached", "p3.not_reached"].into_iter().enumerate() {
            let ring = &mut t.p3.rings[j];
            anyhow::ensure!(
                state.p3_lens[j] <= ring.capacity && state.p3_heads[j] < ring.capacity,
                "{}: p3's samples do not fit `hrl.p3.buffer_size`",
                path.display()
            );
            let values = floats(&reader, name, state.p3_lens[j] * ring.width).with_context(ctx)?;
            ring.data[..values.len()].copy_from_slice(&values);
            (ring.len, ring.head) = (state.p3_lens[j], state.p3_heads[j]);
        }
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
        let layers = self.learners.each_ref().map(|l| {
            let w = &l.window;
            let losses = w.losses.sums();
            LayerRow {
                transitions: w.transitions,
                mean_reward: per(w.reward_sum, w.transitions),
                critic_loss: losses.critic_mean(),
                actor_loss: losses.actor_mean(),
                updates_per_sec: w.updates as f64 / seconds.max(1e-9),
                hindsight: l.hindsight,
            }
        });
        // The common loss columns are the top layer's.
        (common.critic_loss, common.actor_loss) = (layers[2].critic_loss, layers[2].actor_loss);
        let p3 = &self.p3;
        self.log.push(HrlRow { common, layers, p3_loss: per(p3.loss_sum, p3.updates), p3_precision: p3.counts.precision(), p3_recall: p3.counts.recall() });
        self.window = Window::default();
        self.learners.iter_mut().for_each(|l| l.window = LayerWindow::default());
        self.p3.new_window();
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
