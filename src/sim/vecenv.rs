//! [`VecEnv`]: N navigation envs in struct-of-arrays form, stepped together.
//!
//! Autoreset happens within `step`: an env that terminates (target or collision) or is
//! truncated (step limit) reports its final observation in [`StepOutput::final_obs`] and its
//! [`EpisodeInfo`], and its row of `obs` already shows the first observation of a new
//! episode in a new world. [`StepOutput::next_obs`] is what the step led to in every env (as
//! EnvPool's and Gymnasium's `next_obs`): the final observation where the episode ended, the
//! row of `obs` elsewhere. Env `i` draws all its worlds from one RNG seeded `seed + i`, so a
//! run is reproducible bit for bit whatever the number of rayon threads.
//!
//! A collision ends the episode (the paper's design), unless a trainer asked otherwise with
//! [`VecEnv::set_collisions_end_episodes`]: then it costs the collision reward and stops
//! the robot at the wall, and the episode goes on.
//!
//! Reaching the target ends the episode in success ([`Arrival::Simulator`]), unless the
//! robot must say itself that it has arrived ([`Arrival::Declared`], as a deployed robot
//! does with the paper's `p3`): then reaching ends nothing, and an episode ends in success
//! only where [`VecEnv::step_with_stops`] is told to stop it while the robot is within the
//! reach distance; a stop anywhere else is a failure.

use std::borrow::Cow;
use std::time::{Duration, Instant};

use anyhow::Result;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use super::robot::{self, Action, RobotParams, RobotState};
use super::sensor::gpu::GridReadback;
use super::sensor::{DeviceGrids, Observations, Rows, SensorBackend, SensorSpec, SensorTiming, open_backend};
use crate::config::{Config, CurriculumConfig, RewardConfig, WorldKind};
use crate::world::{World, WorldParams, geodesic};

/// How an episode ended, for learners and metrics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeInfo {
    /// The target was reached within the step limit (without collision, unless collisions
    /// do not end episodes).
    pub success: bool,
    /// The robot collided: the episode's last step, unless collisions do not end episodes,
    /// where any step of it.
    pub collision: bool,
    /// Truncated by the step limit.
    pub timeout: bool,
    pub steps: u32,
    pub return_env: f32,
    /// Path driven, m.
    pub path_length: f32,
    /// Geodesic shortest path from start to the reach radius (SPL's `l_i`), m, for successful
    /// episodes, and for failures too after [`VecEnv::set_geodesic_for_failures`] (so
    /// evaluations can tell far targets from near ones); `None` otherwise and when no
    /// collision-free path exists.
    pub shortest_path: Option<f32>,
}

/// Who says that the target is reached.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Arrival {
    /// The simulator: reaching the target ends the episode in success (the paper's training
    /// and evaluation).
    #[default]
    Simulator,
    /// The robot: its stop signal ends the episode, in success where it is within the reach
    /// distance then.
    Declared,
}

/// Final observations of the envs that finished in the last step (before autoreset).
#[derive(Debug, Clone, Default)]
pub struct FinalObservations {
    /// `env[k]` is the env whose final observation is row `k` of `obs`.
    pub env: Vec<usize>,
    pub obs: Observations,
    /// The robot's final state in each of those envs.
    pub states: Vec<RobotState>,
    /// Every env's grids before the autoreset (the grids of [`StepOutput::next_obs`]), when
    /// the sensor keeps grids on a device; `obs.device` holds those envs' rows of it.
    pub next_device: Option<DeviceGrids>,
}

/// Cumulative wall time per phase of `step`.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepTiming {
    pub kinematics: Duration,
    pub raycast: Duration,
    pub grids: Duration,
    /// Sensor results copied from the device (GPU backend only).
    pub readback: Duration,
    /// Shortest paths of finished episodes, new worlds, and their first observations.
    pub reset: Duration,
}

/// What `step` returns; every slice has one entry per env.
pub struct StepOutput<'a> {
    pub obs: &'a Observations,
    /// Robot states after the step (after autoreset for finished envs).
    pub states: &'a [RobotState],
    /// `r_env` of this step.
    pub reward: &'a [f32],
    pub terminated: &'a [bool],
    pub truncated: &'a [bool],
    /// The robot collided in this step (ending its episode, unless collisions do not).
    pub collided: &'a [bool],
    /// The robot ends the step within the reach distance of the target (before autoreset):
    /// the ground truth of a stop signal. Under [`Arrival::Simulator`] only where the step
    /// reached it, as reaching ends the episode.
    pub at_target: &'a [bool],
    /// Who ended episodes at the target in this step.
    pub arrival: Arrival,
    /// `Some` for the envs whose episode ended in this step.
    pub info: &'a [Option<EpisodeInfo>],
    pub final_obs: &'a FinalObservations,
}

impl<'a> StepOutput<'a> {
    /// Where env `i`'s next observation (what its step led to) is: `(final_obs.obs, k)` where
    /// its episode ended in this step, `(obs, i)` elsewhere.
    pub fn next_row(&self, i: usize) -> (&'a Observations, usize) {
        match self.final_obs.env.binary_search(&i) {
            Ok(k) => (&self.final_obs.obs, k),
            Err(_) => (self.obs, i),
        }
    }

    /// The robot's state after env `i`'s step: the final one where its episode ended.
    pub fn next_state(&self, i: usize) -> RobotState {
        match self.final_obs.env.binary_search(&i) {
            Ok(k) => self.final_obs.states[k],
            Err(_) => self.states[i],
        }
    }

    /// The observations the step led to, `[N, …]`: `obs` with the final observation of every
    /// env whose episode ended spliced into its row. Borrowed, without a copy, when no episode
    /// ended; a copy of `obs` otherwise.
    pub fn next_obs(&self) -> Cow<'a, Observations> {
        if self.final_obs.env.is_empty() {
            return Cow::Borrowed(self.obs);
        }
        let mut next = self.obs.clone();
        for (k, &i) in self.final_obs.env.iter().enumerate() {
            next.copy_row(i, &self.final_obs.obs, k);
        }
        next.device = self.final_obs.next_device.clone();
        Cow::Owned(next)
    }

    /// `of_obs` (`[N, w]`, anything computed row by row from `obs`, such as encoded grids) with
    /// the rows of the envs whose episode ended replaced by `of_final` (`[K, w]`, the same
    /// computed from `final_obs.obs`): that quantity of the next observations, computed once
    /// for the envs that go on.
    pub fn splice_final<T: Copy>(&self, of_obs: &[T], of_final: &[T]) -> Vec<T> {
        let w = of_obs.len() / self.obs.n.max(1);
        assert_eq!(of_final.len(), self.final_obs.env.len() * w, "one row of width {w} per ended env");
        let mut next = of_obs.to_vec();
        for (k, &i) in self.final_obs.env.iter().enumerate() {
            next[i * w..(i + 1) * w].copy_from_slice(&of_final[k * w..(k + 1) * w]);
        }
        next
    }
}

impl StepTiming {
    fn add_sensor(&mut self, t: SensorTiming) {
        self.raycast += t.raycast;
        self.grids += t.grids;
        self.readback += t.readback;
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct EpisodeState {
    steps: u32,
    path_length: f32,
    return_env: f32,
    collided: bool,
    /// The next step truncates the episode whatever its count ([`VecEnv::truncate_after_next_step`]).
    cut: bool,
}

pub struct VecEnv {
    world_params: WorldParams,
    robot: RobotParams,
    reward_cfg: RewardConfig,
    max_steps: u32,
    /// Odometry noise on translation and rotation, when configured.
    odom_noise: Option<(Normal<f32>, Normal<f32>)>,
    sensor: Box<dyn SensorBackend>,
    worlds: Vec<World>,
    rngs: Vec<Pcg64Mcg>,
    states: Vec<RobotState>,
    episodes: Vec<EpisodeState>,
    obs: Observations,
    final_obs: FinalObservations,
    reward: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    collided: Vec<bool>,
    at_target: Vec<bool>,
    info: Vec<Option<EpisodeInfo>>,
    done: Vec<bool>,
    /// Whether failed episodes get their geodesic too (a Dijkstra per episode end, costly
    /// next to the random walker's short episodes).
    geodesic_for_failures: bool,
    /// Whether a collision ends the episode ([`VecEnv::set_collisions_end_episodes`]).
    collisions_end_episodes: bool,
    /// The stops of the current step ([`VecEnv::step_with_stops`]), one per env.
    stops: Vec<bool>,
    /// The envs held still this step ([`VecEnv::step_holding`]), one per env, and the others:
    /// a held env's scan and grids stay as they were (its pose did not change), so only the
    /// others are sensed.
    holds: Vec<bool>,
    moving: Vec<bool>,
    timing: StepTiming,
}

impl VecEnv {
    /// `n` envs of world family `kind`, sensed by `sensor`; call [`VecEnv::reset`] next.
    pub fn new(cfg: &Config, kind: WorldKind, n: usize, sensor: Box<dyn SensorBackend>) -> Result<Self> {
        anyhow::ensure!(n > 0, "a VecEnv needs at least one env");
        let spec = sensor.spec().clone();
        let host_grids = sensor.grids_on_host();
        let r = &cfg.robot;
        let odom_noise = if r.odom_noise_xy > 0.0 || r.odom_noise_theta > 0.0 {
            Some((Normal::new(0.0, r.odom_noise_xy)?, Normal::new(0.0, r.odom_noise_theta)?))
        } else {
            None
        };
        Ok(Self {
            world_params: WorldParams::from_config(cfg, kind),
            robot: RobotParams::from_config(cfg),
            reward_cfg: cfg.reward.clone(),
            max_steps: cfg.episode.max_steps(kind),
            odom_noise,
            sensor,
            worlds: Vec::new(),
            rngs: Vec::new(),
            states: vec![RobotState::default(); n],
            episodes: vec![EpisodeState::default(); n],
            obs: Observations::with_host_grids(n, &spec, host_grids),
            final_obs: FinalObservations { env: Vec::new(), obs: Observations::with_host_grids(0, &spec, host_grids), states: Vec::new(), next_device: None },
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            collided: vec![false; n],
            at_target: vec![false; n],
            info: vec![None; n],
            done: vec![false; n],
            geodesic_for_failures: false,
            collisions_end_episodes: true,
            stops: vec![false; n],
            holds: vec![false; n],
            moving: vec![true; n],
            timing: StepTiming::default(),
        })
    }

    /// `n` envs of world family `kind` sensed by `cfg`'s `sim.backend`, grids read back as
    /// `readback` says.
    pub fn open(cfg: &Config, kind: WorldKind, n: usize, readback: GridReadback) -> Result<Self> {
        Self::new(cfg, kind, n, open_backend(cfg, cfg.sim.backend, readback)?)
    }

    /// A CPU-sensed VecEnv (the reference backend).
    pub fn cpu(cfg: &Config, kind: WorldKind, n: usize) -> Result<Self> {
        let sensor = super::sensor::cpu::CpuSensor::new(SensorSpec::from_config(cfg)?);
        Self::new(cfg, kind, n, Box::new(sensor))
    }

    pub fn len(&self) -> usize {
        self.states.len()
    }

    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    pub fn spec(&self) -> &SensorSpec {
        self.sensor.spec()
    }

    pub fn backend_name(&self) -> String {
        self.sensor.name()
    }

    pub fn adapter(&self) -> Option<crate::gpu::AdapterReport> {
        self.sensor.adapter()
    }

    pub fn robot(&self) -> &RobotParams {
        &self.robot
    }

    pub fn worlds(&self) -> &[World] {
        &self.worlds
    }

    pub fn states(&self) -> &[RobotState] {
        &self.states
    }

    pub fn obs(&self) -> &Observations {
        &self.obs
    }

    /// Bounds the geodesic start–target distance of episodes drawn from now on.
    pub fn set_curriculum(&mut self, c: CurriculumConfig) {
        self.world_params.curriculum = c;
    }

    /// From now on, failed episodes get their geodesic `shortest_path` too.
    pub fn set_geodesic_for_failures(&mut self, on: bool) {
        self.geodesic_for_failures = on;
    }

    /// Whether a collision ends the episode (true by default, as in the paper and in every
    /// evaluation). Off, a trainer's episodes live through collisions, each costing the
    /// collision reward, so the top layer sees long episodes while its lower layers still
    /// hit walls.
    pub fn set_collisions_end_episodes(&mut self, on: bool) {
        self.collisions_end_episodes = on;
    }

    /// Who ends an episode at the target ([`Arrival`]); [`Arrival::Simulator`] by default.
    pub fn set_arrival(&mut self, arrival: Arrival) {
        self.robot.stop_on_reach = arrival == Arrival::Simulator;
    }

    /// Who ends an episode at the target: the robot's kinematics stop at the target exactly
    /// where the simulator does.
    pub fn arrival(&self) -> Arrival {
        if self.robot.stop_on_reach { Arrival::Simulator } else { Arrival::Declared }
    }

    /// Time spent per phase since the last call.
    pub fn take_timing(&mut self) -> StepTiming {
        std::mem::take(&mut self.timing)
    }

    /// New episodes in all envs; env `i` is seeded `seed + i`.
    pub fn reset(&mut self, seed: u64) -> Result<&Observations> {
        let n = self.len();
        self.rngs = (0..n as u64).map(|i| Pcg64Mcg::seed_from_u64(seed.wrapping_add(i))).collect();
        let params = &self.world_params;
        self.worlds = self.rngs.par_iter_mut().map(|rng| World::generate(params, rng)).collect();
        for (s, w) in self.states.iter_mut().zip(&self.worlds) {
            *s = RobotState::at(w.start);
        }
        self.episodes.fill(EpisodeState::default());
        self.obs.velocity.fill(0.0);
        self.obs.odometry.fill(0.0);
        self.sensor.worlds_changed(&self.worlds, Rows::All)?;
        let t = self.sensor.sense(&self.worlds, &self.states, Rows::All, &mut self.obs)?;
        self.timing.add_sensor(t);
        Ok(&self.obs)
    }

    /// Env `i`'s episode ends after its next step, as a truncation (bootstrapped, as the step
    /// limit's) unless that step terminates it: an agent's own episode limit (the hierarchy's
    /// top-layer budget, `hrl.max_goals`) without a second step counter here.
    pub fn truncate_after_next_step(&mut self, i: usize) {
        self.episodes[i].cut = true;
    }

    /// Applies one action per env (`actions.len() == len()`), then autoresets finished envs.
    pub fn step(&mut self, actions: &[Action]) -> Result<StepOutput<'_>> {
        self.step_with_stops(actions, &[])
    }

    /// As [`VecEnv::step`], where under [`Arrival::Declared`] the robot of every env whose
    /// `stops` entry is true stays where it is and its episode ends: in success if it is
    /// within the reach distance of the target, else as a failure. `stops` is empty (no
    /// stop) or one per env.
    pub fn step_with_stops(&mut self, actions: &[Action], stops: &[bool]) -> Result<StepOutput<'_>> {
        self.step_with(actions, stops, &[])
    }

    /// As [`VecEnv::step`], where every env whose `holds` entry is true ignores its action and
    /// does not take a step: it stays as it is, earns nothing, ends nothing and counts no step
    /// (Gymnasium's next-step autoreset, where the step after an episode's end hands out the
    /// new episode's first observation). `holds` is empty (none held) or one per env.
    pub fn step_holding(&mut self, actions: &[Action], holds: &[bool]) -> Result<StepOutput<'_>> {
        self.step_with(actions, &[], holds)
    }

    /// [`VecEnv::step_with_stops`] and [`VecEnv::step_holding`] at once (an evaluation holds
    /// the envs that have played their trials; a held env's stop does nothing).
    pub fn step_with(&mut self, actions: &[Action], stops: &[bool], holds: &[bool]) -> Result<StepOutput<'_>> {
        self.take_controls(actions, stops, holds)?;
        let t0 = Instant::now();
        self.integrate(actions);
        let t1 = Instant::now();
        self.timing.kinematics += t1 - t0;

        let rows = if self.holds.contains(&true) { Rows::Only(&self.moving) } else { Rows::All };
        let t = self.sensor.sense(&self.worlds, &self.states, rows, &mut self.obs)?;
        self.timing.add_sensor(t);

        let t2 = Instant::now();
        self.keep_final_observations();
        if !self.final_obs.env.is_empty() {
            self.autoreset()?;
        }
        self.timing.reset += t2.elapsed();
        Ok(self.last_output())
    }

    /// Checks a step's arguments (reset first, then each one's length in the order they are
    /// passed) and keeps its stops and holds.
    fn take_controls(&mut self, actions: &[Action], stops: &[bool], holds: &[bool]) -> Result<()> {
        anyhow::ensure!(!self.worlds.is_empty(), "step called before reset");
        anyhow::ensure!(actions.len() == self.len(), "step got {} actions for {} envs", actions.len(), self.len());
        anyhow::ensure!(stops.is_empty() || stops.len() == self.len(), "step got {} stops for {} envs", stops.len(), self.len());
        anyhow::ensure!(holds.is_empty() || holds.len() == self.len(), "step got {} holds for {} envs", holds.len(), self.len());
        anyhow::ensure!(
            !stops.contains(&true) || self.arrival() == Arrival::Declared,
            "a stop ends an episode only where the robot declares its arrival (VecEnv::set_arrival)"
        );
        self.stops.fill(false);
        self.stops[..stops.len()].copy_from_slice(stops);
        self.holds.fill(false);
        self.holds[..holds.len()].copy_from_slice(holds);
        for (moving, held) in self.moving.iter_mut().zip(&self.holds) {
            *moving = !held;
        }
        Ok(())
    }

    /// Every env's kinematics, rewards, episode ends and odometry over one control step.
    fn integrate(&mut self, actions: &[Action]) {
        let (robot, rew, max_steps, noise, collisions_end) = (&self.robot, &self.reward_cfg, self.max_steps, &self.odom_noise, self.collisions_end_episodes);
        let declared = self.arrival() == Arrival::Declared;
        (
            self.states.par_iter_mut(),
            self.episodes.par_iter_mut(),
            self.worlds.par_iter(),
            self.rngs.par_iter_mut(),
            actions.par_iter(),
            self.reward.par_iter_mut(),
            self.terminated.par_iter_mut(),
            self.truncated.par_iter_mut(),
            (self.collided.par_iter_mut(), self.at_target.par_iter_mut(), self.stops.par_iter(), self.holds.par_iter()),
            self.info.par_iter_mut(),
            self.obs.velocity.par_chunks_mut(2),
            self.obs.odometry.par_chunks_mut(3),
        )
            .into_par_iter()
            .for_each(|(state, ep, world, rng, &action, reward, term, trunc, (collided, at_target, &stop, &hold), info, vel, odom)| {
                let before = *state;
                let within = |s: &RobotState| s.position().distance_squared(world.target) <= robot.reach_distance * robot.reach_distance;
                if hold {
                    (*reward, *term, *trunc, *collided, *at_target, *info) = (0.0, false, false, false, within(state), None);
                    vel.copy_from_slice(&[state.v, state.omega]);
                    odom.fill(0.0);
                    return;
                }
                let mut ev = if stop {
                    state.v = 0.0;
                    state.omega = 0.0;
                    robot::StepEvents { reached: within(state), ..Default::default() }
                } else {
                    robot::step(state, action, world, robot)
                };
                *at_target = if declared { within(state) } else { ev.reached };
                // Passing the target ends nothing where the robot must stop there itself.
                ev.reached &= !declared || stop;
                ep.steps += 1;
                ep.path_length += ev.distance;
                *reward = if ev.reached {
                    rew.reach
                } else if ev.collided {
                    rew.collision
                } else {
                    0.0
                };
                ep.return_env += *reward;
                ep.collided |= ev.collided;
                *collided = ev.collided;
                *term = ev.reached || stop || (ev.collided && collisions_end);
                *trunc = !*term && (ep.steps >= max_steps || ep.cut);
                *info = (*term || *trunc).then_some(EpisodeInfo {
                    success: ev.reached,
                    collision: ep.collided,
                    timeout: *trunc,
                    steps: ep.steps,
                    return_env: ep.return_env,
                    path_length: ep.path_length,
                    shortest_path: None,
                });
                let mut o = robot::odometry(&before, state);
                if let Some((n_xy, n_th)) = noise {
                    o[0] += n_xy.sample(rng);
                    o[1] += n_xy.sample(rng);
                    o[2] += n_th.sample(rng);
                }
                vel.copy_from_slice(&[state.v, state.omega]);
                odom.copy_from_slice(&o);
            });
    }

    /// The envs whose episode ended, with their final observations and states (before the
    /// autoreset replaces their rows).
    fn keep_final_observations(&mut self) {
        for (d, i) in self.done.iter_mut().zip(&self.info) {
            *d = i.is_some();
        }
        self.final_obs.env.clear();
        self.final_obs.env.extend((0..self.len()).filter(|&i| self.done[i]));
        self.final_obs.obs.resize(self.final_obs.env.len());
        self.final_obs.states.clear();
        for (k, &i) in self.final_obs.env.iter().enumerate() {
            self.final_obs.obs.copy_row(k, &self.obs, i);
            self.final_obs.states.push(self.states[i]);
        }
        // Re-sensing the new episodes replaces `obs.device`; the tensors kept here are copies.
        self.final_obs.next_device = self.obs.device.clone();
        self.final_obs.obs.device = self.obs.device.as_ref().filter(|_| !self.final_obs.env.is_empty()).map(|d| d.select(&self.final_obs.env));
    }

    /// New worlds and first observations for the envs whose episode ended, after the
    /// geodesic of the ended episodes.
    fn autoreset(&mut self) -> Result<()> {
        let (params, for_failures) = (&self.world_params, self.geodesic_for_failures);
        (
            self.worlds.par_iter_mut(),
            self.rngs.par_iter_mut(),
            self.states.par_iter_mut(),
            self.episodes.par_iter_mut(),
            self.info.par_iter_mut(),
            self.obs.velocity.par_chunks_mut(2),
            self.obs.odometry.par_chunks_mut(3),
        )
            .into_par_iter()
            .filter(|(_, _, _, _, info, _, _)| info.is_some())
            .for_each(|(world, rng, state, ep, info, vel, odom)| {
                let info = info.as_mut().expect("filtered");
                if info.success || for_failures {
                    info.shortest_path = geodesic::shortest_path(world, params.robot_radius, params.reach_distance);
                }
                *world = World::generate(params, rng);
                *state = RobotState::at(world.start);
                *ep = EpisodeState::default();
                vel.fill(0.0);
                odom.fill(0.0);
            });
        self.sensor.worlds_changed(&self.worlds, Rows::Only(&self.done))?;
        self.sensor.sense(&self.worlds, &self.states, Rows::Only(&self.done), &mut self.obs)?;
        Ok(())
    }

    /// Swaps the observation buffers with `spare` (shaped as [`VecEnv::obs`]): `spare` gets
    /// the current observations without a copy. What the env keeps in exchange is stale until
    /// the next step or reset, which rewrite every row of every field; so `spare`'s contents
    /// stay valid until the step after next (double buffering, for callers that hand out
    /// views of the buffers).
    pub fn swap_obs(&mut self, spare: &mut Observations) {
        assert!(
            (spare.n, spare.beams, spare.far_floats, spare.near_floats) == (self.obs.n, self.obs.beams, self.obs.far_floats, self.obs.near_floats),
            "a spare buffer shaped as the env's observations"
        );
        std::mem::swap(&mut self.obs, spare);
    }

    /// What the last step returned (after [`VecEnv::reset`]: nothing ended, nothing earned).
    pub fn last_output(&self) -> StepOutput<'_> {
        StepOutput {
            obs: &self.obs,
            states: &self.states,
            reward: &self.reward,
            terminated: &self.terminated,
            truncated: &self.truncated,
            collided: &self.collided,
            at_target: &self.at_target,
            arrival: self.arrival(),
            info: &self.info,
            final_obs: &self.final_obs,
        }
    }
}
