//! [`HrlTrainer`]: the three-layer hierarchy trained on N parallel envs, TD3 on every layer,
//! HAC-style (Levy et al. 2019), batched rather than recursive, stepping through the same
//! [`Hierarchy`] as evaluation. [`HrlTrainer::vec_step`] reads top to bottom:
//! 1. [`Hierarchy::act`]: L3 issues goals to the envs whose goal ended, L2 subgoals to those
//!    whose subgoal ended (one forward pass over only those rows), L1 acts for all; each
//!    with Gaussian noise or a share of uniform actions (uniform during its warm-up),
//!    except below a tested (sub)goal ([`Explorer`]).
//! 2. The simulator steps; [`Hierarchy::end_of_step`] follows the odometry and says which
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

mod checkpoint;
mod explorer;
mod learner;
mod metrics;
mod p3_samples;

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::device::TrainDevice;
use super::hac::{
    self, GoalRule, Hindsight, SpanEnd, SpanStep, hindsight_goal_action, hindsight_goals, hindsight_subgoal_action, r_act, r_prog, r_speed, span_transitions,
};
use super::{Curriculum, MetricsRow, RunConfig, RunTrainer, Window};
use crate::agent::hrl::hierarchy::{Issued, SpanEnds};
use crate::agent::hrl::{Advance, EnvLayers, Hierarchy, HrlAgent, HrlSettings, Layer, Subgoal, f2};
use crate::rl::noise::EnvNoise;
use crate::rl::seeds;
use crate::run::{HRL_LAYER_PREFIX as PREFIX, RunFolder};
use crate::sim::VecEnv;
use crate::sim::motion::Motion;
use crate::sim::robot::RobotParams;
use crate::vae::GridKind;
use explorer::Explorer;
use learner::{LayerWindow, Learner};
pub(crate) use metrics::curves;
pub use metrics::{HrlRow, LayerRow, read_rows};
use p3_samples::P3Samples;

/// Value of the checkpoint's `format` metadata entry.
pub const FORMAT: &str = "hrlnav-hrl-checkpoint/1";
pub use crate::run::HRL_POLICY_FORMAT as POLICY_FORMAT;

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
    /// Goals L3 issued this episode (for `hrl.max_goals`).
    goals: u32,
}

/// What one step did, per env, that every layer's transitions read.
struct StepFacts<'a> {
    s: &'a HrlSettings,
    robot: &'a RobotParams,
    r_env: &'a [f32],
    terminated: &'a [bool],
    collided: &'a [bool],
    /// The layers after the step, and what it did to them.
    layers: &'a [EnvLayers],
    adv: &'a [Advance],
}

pub struct HrlTrainer {
    pub cfg: RunConfig,
    env: VecEnv,
    pub agent: HrlAgent,
    encoder_bytes: [Vec<u8>; 2],
    /// Indexed by [`Layer`].
    learners: [Learner; 3],
    /// The envs' layer state, stepped as evaluation steps it.
    hierarchy: Hierarchy,
    spans: Vec<Spans>,
    /// Each layer's exploration noise std per env, indexed by [`Layer`].
    noise: [EnvNoise; 3],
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
            t.agent.td3[layer].restore_nets(&file.reader, PREFIX[layer.index()]).with_context(|| format!("cannot load {}", file.path.display()))?;
        }
        Ok(t)
    }

    fn start(cfg: RunConfig, encoder_bytes: [Vec<u8>; 2], device: &TrainDevice, resumes: u64) -> Result<Self> {
        let t = &cfg.run.train;
        let mut agent = cfg.hrl_agent(&encoder_bytes[0], &encoder_bytes[1], &device.burn, seeds::stream(t.seed, seeds::LEARNER))?;
        let env = cfg.training_env(device)?;
        let h = &cfg.run.hrl;
        agent.validate_sensor(env.obs().beams)?;
        let frozen = |layer: Layer| layer != Layer::L3 && h.frozen_lower.is_some();
        let learners = Layer::ALL.map(|layer| Learner::new(h.learners()[layer], &agent.td3[layer], frozen(layer)));
        if device.gpu.is_some() {
            agent.td3.iter_mut().for_each(|td3| td3.keep_replay_on_device());
        }
        let n = t.envs;
        let mut trainer = Self {
            env,
            learners,
            hierarchy: Hierarchy::new(n),
            spans: vec![Spans::default(); n],
            noise: h.learners().map(|l| EnvNoise::new(n, l.exploration_noise, l.exploration_noise_range)),
            p3: P3Samples::new(h.p3.buffer_size, &agent.p3),
            rng: Pcg64Mcg::seed_from_u64(seeds::stream(t.seed, seeds::EXPLORATION)),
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
        let seed = seeds::resumed(self.cfg.run.train.seed, self.resumes);
        self.env.set_curriculum(self.curriculum.bound());
        self.env.reset(seed)?;
        self.hierarchy.begin_all();
        self.noise.iter_mut().for_each(|noise| noise.draw_all(&mut self.rng));
        Ok(())
    }

    /// One low-level vec step, its transitions and the updates they bought.
    fn vec_step(&mut self) -> Result<()> {
        let n = self.env.len();
        // 1. The layers act; each issued goal and subgoal starts its span.
        let t_encode = Instant::now();
        let mut actions = vec![Default::default(); n];
        let issued = {
            let Self { cfg, env, agent, learners, hierarchy, noise, rng, .. } = self;
            let (warm_up, frozen) = (learners.each_ref().map(Learner::warming_up), learners.each_ref().map(|l| l.frozen));
            let mut explorer = Explorer { rng, settings: &cfg.run.hrl, warm_up, frozen, noise };
            hierarchy.act(agent, env.obs(), &mut explorer, &mut actions)
        };
        self.start_spans(&issued);
        self.window.encode_s += t_encode.elapsed().as_secs_f64();

        // 2. The simulator steps.
        let Self { cfg, env, agent, learners, hierarchy, spans, noise, p3, rng, window, steps, episodes, curriculum, .. } = self;
        let t_sim = Instant::now();
        let out = env.step(&actions)?;
        window.sim_s += t_sim.elapsed().as_secs_f64();
        let ended: Vec<bool> = out.info.iter().map(Option::is_some).collect();
        // Next observations: the final ones for ended episodes.
        let next = out.next_obs();
        let s = &cfg.run.hrl;
        // p3's "not reached" samples from random running envs' current observations.
        let running: Vec<usize> = (0..n).filter(|&i| !ended[i]).collect();
        if !running.is_empty() && s.p3.negatives_per_step > 0 {
            let t_encode = Instant::now();
            let rows: Vec<usize> = (0..s.p3.negatives_per_step).map(|_| running[rng.random_range(0..running.len())]).collect();
            p3.add(&agent.p3, &agent.p3.encode_inputs(&agent.far, &agent.near, out.obs, &rows), false);
            window.encode_s += t_encode.elapsed().as_secs_f64();
        }

        // 3. L1 stores its step, every env: its span is one step.
        let before: Vec<Motion> = hierarchy.layers.iter().map(|e| e.sub_motion).collect();
        // A collision ends the (sub)goal under it even where the episode goes on.
        let adv = hierarchy.end_of_step(agent, &out, out.collided);
        let t_encode = Instant::now();
        let ends = hierarchy.observe_span_ends(agent, &next, &adv, &ended);
        window.encode_s += t_encode.elapsed().as_secs_f64();
        let facts =
            StepFacts { s, robot: &agent.robot, r_env: out.reward, terminated: out.terminated, collided: out.collided, layers: &hierarchy.layers, adv: &adv };
        store_l1(&facts, &issued, &before, spans, learners);
        // 4. L2 stores its span where the subgoal ended; L1 its hindsight goals where it missed.
        store_l2(&facts, &ends, agent.l2_sensing_dim(), spans, learners);
        // 5. L3 stores its span where the goal ended; L2 its hindsight goals where it missed;
        // p3 the final observations.
        store_l3(&facts, &ends, spans, learners);
        let d3 = agent.observations[Layer::L3].dim();
        for (k, &i) in ends.goal_rows.iter().enumerate() {
            if let Some(info) = out.info[i] {
                let inputs = agent.p3.l3_inputs(&agent.far, &agent.near, &next, i, &ends.l3_obs[k * d3..(k + 1) * d3], &agent.observations[Layer::L3]);
                p3.add(&agent.p3, &inputs, info.success);
            }
        }

        // The top layer's budget: the episode ends after the next step, whose goal is the one
        // past the budget.
        let cut: Vec<usize> = match s.max_goals {
            Some(m) => ends.goal_rows.iter().copied().filter(|&i| !ended[i] && spans[i].goals >= m).collect(),
            None => Vec::new(),
        };

        // 6. Episodes, the curriculum, fresh layer state for new episodes.
        let mut moved = false;
        for (i, info) in out.info.iter().enumerate() {
            if let Some(info) = info {
                window.episode(info, info.return_env);
                *episodes += 1;
                moved |= curriculum.record(info.success, &cfg.run.schedule);
                hierarchy.begin_episode(i);
                spans[i].goals = 0;
                noise.iter_mut().for_each(|noise| noise.draw(i, rng));
            }
        }
        cut.into_iter().for_each(|i| env.truncate_after_next_step(i));
        if moved {
            env.set_curriculum(curriculum.bound());
        }
        *steps += n as u64;
        window.steps += n as u64;

        // L3's host-side features were timed apart, inside the encoders' spans.
        let plan_s = agent.take_l3_features_s();
        window.plan_s += plan_s;
        window.encode_s -= plan_s;

        // 7. Updates.
        let t_learn = Instant::now();
        // The layers learn side by side: their nets, replays and noise streams are their own,
        // so the result does not depend on the threads.
        let ([l1, l2, l3], [t1, t2, t3]) = (learners, &mut agent.td3);
        let (u1, (u2, u3)) = rayon::join(|| l1.learn(t1), || rayon::join(|| l2.learn(t2), || l3.learn(t3)));
        window.updates += u1 + u2 + u3;
        if (*steps / n as u64).is_multiple_of(s.p3.update_every) {
            p3.train(&mut agent.p3, s.p3.batch_size, rng);
        }
        window.learn_s += t_learn.elapsed().as_secs_f64();
        Ok(())
    }

    /// Each goal and subgoal just issued starts its span; L3's observations join `p3`'s "not
    /// reached" samples (L3 never acts where the target is reached: that ends the episode).
    fn start_spans(&mut self, issued: &Issued) {
        let (goals, subgoals) = (&issued[Layer::L3], &issued[Layer::L2]);
        let ([_, d2, d3], [_, a2, a3]) = (self.learners.each_ref().map(|l| l.replay.obs_dim()), self.learners.each_ref().map(|l| l.replay.act_dim()));
        let obs = self.env.obs();
        for (k, &i) in goals.rows.iter().enumerate() {
            let l3_obs = &goals.obs[k * d3..(k + 1) * d3];
            self.spans[i].goal = Pending { obs: l3_obs.to_vec(), action: goals.action[k * a3..(k + 1) * a3].to_vec(), ..Default::default() };
            self.spans[i].under_goal.clear();
            self.spans[i].goals += 1;
            let a = &self.agent;
            self.p3.add(&a.p3, &a.p3.l3_inputs(&a.far, &a.near, obs, i, l3_obs, &a.observations[Layer::L3]), false);
        }
        for (k, &i) in subgoals.rows.iter().enumerate() {
            self.spans[i].subgoal = Pending {
                obs: subgoals.obs[k * d2..(k + 1) * d2].to_vec(),
                action: subgoals.action[k * a2..(k + 1) * a2].to_vec(),
                r_env: 0.0,
                goal_motion_at_issue: self.hierarchy.layers[i].goal_motion,
            };
            self.spans[i].under_subgoal.clear();
        }
    }

    /// Wall seconds of training so far, resumed runs included.
    pub fn wall_s(&self) -> f64 {
        self.wall_before + self.started.elapsed().as_secs_f64()
    }

    /// Gradient updates per layer so far.
    pub fn updates(&self) -> [u64; 3] {
        self.agent.td3.each_ref().map(|t| t.updates())
    }
}

/// How a higher layer that still collects hindsight transitions (`on`) stores its span.
fn hindsight(on: bool, s: &HrlSettings) -> Hindsight {
    match (on, s.issued_beside_hindsight) {
        (false, _) => Hindsight::Off,
        (true, false) => Hindsight::Replace,
        (true, true) => Hindsight::Beside,
    }
}

/// L1's transition of every env (its span is one step), remembered under the subgoal for
/// hindsight goals; `before`: each env's motion since its subgoal, before the step.
fn store_l1(f: &StepFacts, issued: &Issued, before: &[Motion], spans: &mut [Spans], learners: &mut [Learner; 3]) {
    let s = f.s;
    let l1 = &issued[Layer::L1];
    let (d1, a1) = (l1.obs.len() / f.layers.len(), l1.action.len() / f.layers.len());
    for (i, (e, a)) in f.layers.iter().zip(f.adv).enumerate() {
        // A (sub)goal issued inside its threshold would make r_prog's normalisation explode.
        let progress = r_prog(a.prog1_before, a.prog1_after, e.subgoal.position.length().max(s.subgoal_threshold), a.d1, s.prog_bonus);
        // The speed the odometry saw over the step.
        let speed = (e.sub_motion.translation - before[i].translation).length() / f.robot.dt;
        let speed_term = r_speed(speed, e.subgoal.velocity, s.l1_speed_weight, f.robot);
        let action = &l1.action[a1 * i..a1 * (i + 1)];
        let end = SpanEnd {
            obs: &l1.obs[d1 * i..d1 * (i + 1)],
            next: &s.l1_obs(e.subgoal, e.sub_motion, f.robot),
            issued: action,
            achieved: action,
            reward: hac::reward(Layer::L1, f.r_env[i], progress + speed_term),
            done: a.d1,
            terminated: f.terminated[i],
            collided: f.collided[i],
            tested: false,
            reached: a.d1,
        };
        learners[Layer::L1].store_all(span_transitions(&end, Hindsight::Off, s.test_penalty));
        let step = SpanStep {
            before: before[i],
            after: e.sub_motion,
            action: action.to_vec(),
            r_env: f.r_env[i],
            r_speed: speed_term,
            terminated: f.terminated[i],
            sensing_before: Vec::new(),
            sensing_after: Vec::new(),
        };
        spans[i].under_subgoal.push(step);
        spans[i].subgoal.r_env += f.r_env[i];
        spans[i].goal.r_env += f.r_env[i];
    }
}

/// L2's span where its subgoal ended, remembered under the goal; L1's hindsight goals where
/// it missed the subgoal.
fn store_l2(f: &StepFacts, ends: &SpanEnds, zs: usize, spans: &mut [Spans], learners: &mut [Learner; 3]) {
    let s = f.s;
    for (k, &i) in ends.sub_rows.iter().enumerate() {
        let (a, e, p) = (f.adv[i], f.layers[i], &spans[i].subgoal);
        let sensing_after = &ends.l2_sensing[k * zs..(k + 1) * zs];
        let progress = r_prog(e.prog2_at_subgoal, a.prog2, e.goal.length().max(s.goal_threshold), a.d2, s.prog_bonus);
        let end = SpanEnd {
            obs: &p.obs,
            next: &[sensing_after, &s.l2_extra(a.prog2)[..]].concat(),
            issued: &p.action,
            achieved: &hindsight_subgoal_action(e.sub_motion, e.steps_used, s.subgoal_range, f.robot),
            reward: hac::reward(Layer::L2, p.r_env, progress),
            done: a.d2,
            terminated: f.terminated[i],
            collided: f.collided[i],
            tested: e.sub_testing,
            reached: a.d1,
        };
        let stored = span_transitions(&end, hindsight(learners[Layer::L2].hindsight, s), s.test_penalty);
        let step = SpanStep {
            before: p.goal_motion_at_issue,
            after: e.goal_motion,
            action: stored[0].action.clone(),
            r_env: p.r_env,
            r_speed: 0.0,
            terminated: f.terminated[i],
            sensing_before: p.obs[..zs].to_vec(),
            sensing_after: sensing_after.to_vec(),
        };
        learners[Layer::L2].store_all(stored);
        let achieved = Subgoal { position: e.sub_motion.translation, velocity: e.subgoal.velocity };
        let rule = GoalRule { threshold: s.subgoal_threshold, bonus: s.prog_bonus };
        let hindsight = learners[Layer::L1].hindsight;
        let relabelled =
            hindsight_goals(Layer::L1, &spans[i].under_subgoal, achieved.position, rule, hindsight, !a.d1, |m| s.l1_obs(achieved, m, f.robot).to_vec());
        learners[Layer::L1].store_relabelled(relabelled);
        spans[i].under_goal.push(step);
    }
}

/// L3's span where its goal ended; L2's hindsight goals where it missed the goal.
fn store_l3(f: &StepFacts, ends: &SpanEnds, spans: &mut [Spans], learners: &mut [Learner; 3]) {
    let s = f.s;
    let d3 = ends.l3_obs.len() / ends.goal_rows.len().max(1);
    for (k, &i) in ends.goal_rows.iter().enumerate() {
        let (a, e, p) = (f.adv[i], f.layers[i], &spans[i].goal);
        let end = SpanEnd {
            obs: &p.obs,
            next: &ends.l3_obs[k * d3..(k + 1) * d3],
            issued: &p.action,
            achieved: &hindsight_goal_action(e.goal_motion.translation, s.goal_range),
            reward: hac::reward(Layer::L3, p.r_env, r_act(s.goal(&p.action), s.act_reward)),
            done: false,
            terminated: f.terminated[i],
            collided: f.collided[i],
            tested: e.goal_testing,
            reached: a.d2,
        };
        let mode = hindsight(learners[Layer::L3].hindsight, s);
        learners[Layer::L3].store_all(span_transitions(&end, mode, s.test_penalty));
        let achieved = e.goal_motion.translation;
        let rule = GoalRule { threshold: s.goal_threshold, bonus: s.prog_bonus };
        let hindsight = learners[Layer::L2].hindsight;
        let relabelled = hindsight_goals(Layer::L2, &spans[i].under_goal, achieved, rule, hindsight, !a.d2, |m| s.l2_extra(f2(achieved, m)).to_vec());
        learners[Layer::L2].store_relabelled(relabelled);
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

    fn exclude_wall(&mut self, d: std::time::Duration) {
        self.started += d;
    }
}
