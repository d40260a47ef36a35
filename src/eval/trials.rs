//! Running trials: env `i` plays trials `i, i + N, i + 2N, …` (so short episodes do not crowd
//! out long ones, and a trial's world depends only on its env's seed and place in line), the
//! envs that have played theirs are held still, and the episodes asked for are recorded.

use std::path::Path;

use anyhow::Result;
use glam::Vec2;

use crate::agent::{Marker, Policy};
use crate::render::{EpisodePicture, GridPanels, save_episode};
use crate::sim::sensor::{HitClass, Observations};
use crate::sim::{Action, Arrival, EpisodeInfo, StepOutput, VecEnv};
use crate::world::World;

/// One episode as it was played: where, the path driven, how it ended and what the policy
/// issued on the way.
#[derive(Debug, Clone)]
pub struct RecordedEpisode {
    pub world: World,
    /// Robot positions after reset and after every step, world frame.
    pub trajectory: Vec<Vec2>,
    /// The robot's heading at each position of `trajectory`, rad.
    pub headings: Vec<f32>,
    /// The steps in which the robot collided (index `k`: the step to `trajectory[k]`).
    pub collisions: Vec<usize>,
    pub info: EpisodeInfo,
    /// Final observation of the episode (one row).
    pub final_obs: Observations,
    /// The policy's goals and subgoals, world frame, in the order issued.
    pub markers: Vec<Marker>,
    /// Whether any beam of any of the episode's scans returned from the target pole.
    pub saw_target: bool,
    /// The scan at each position of `trajectory`, where the recording asked for them
    /// ([`Recording::FirstWithScans`]); empty otherwise.
    pub scans: Vec<Scan>,
}

/// One lidar scan as the robot saw it, and what the policy had issued on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    /// Per beam, m.
    pub ranges: Vec<f32>,
    /// Per beam, a [`HitClass`] as `u8`.
    pub hits: Vec<u8>,
    /// How many of the episode's markers the policy had issued once it acted on this scan.
    pub markers: usize,
}

impl RecordedEpisode {
    /// Draws this episode (run in `env`), with its last grids beside the map if `grids`, into
    /// the PNG `path`.
    pub fn save_png(&self, env: &VecEnv, grids: bool, path: &Path) -> Result<()> {
        let spec = env.spec();
        let pic = EpisodePicture {
            world: &self.world,
            trajectory: &self.trajectory,
            markers: &self.markers,
            robot_radius: env.robot().radius,
            reach_distance: env.robot().reach_distance,
            grids: grids.then(|| GridPanels { far: (&self.final_obs.far[..], spec.far), near: (&self.final_obs.near[..], spec.near) }),
        };
        save_episode(&pic, path)
    }
}

/// What [`run_trials`] returns.
pub struct Trials {
    /// In trial order.
    pub episodes: Vec<EpisodeInfo>,
    /// Per trial, [`Policy::stopped_on_success`].
    pub stops: Vec<Option<bool>>,
    /// Env 0's first episode (trial 0).
    pub first: RecordedEpisode,
}

/// Which trials [`run_trials_with`] records.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Recording {
    /// Trial 0 alone (env 0's first episode).
    First,
    /// Every trial.
    Every,
    /// Trial 0 alone, with its scans ([`RecordedEpisode::scans`]): for figures and
    /// animations, where their copies are worth their time.
    FirstWithScans,
}

/// One env's episode in progress.
struct Recorder {
    world: World,
    trajectory: Vec<Vec2>,
    headings: Vec<f32>,
    collisions: Vec<usize>,
    saw_target: bool,
    /// `Some` where the scans are recorded.
    scans: Option<Vec<Scan>>,
}

/// Row `k` of `obs` as a [`Scan`], before the policy has acted on it.
fn scan_of(obs: &Observations, k: usize) -> Scan {
    let beams = k * obs.beams..(k + 1) * obs.beams;
    Scan { ranges: obs.ranges[beams.clone()].to_vec(), hits: obs.hits[beams].iter().map(|&h| h as u8).collect(), markers: 0 }
}

/// Whether row `k` of `obs` has a return from the target pole.
fn sees_target(obs: &Observations, k: usize) -> bool {
    obs.hits[k * obs.beams..(k + 1) * obs.beams].contains(&(HitClass::Target as u32))
}

impl Recorder {
    /// Env `i`'s episode from its first observation on.
    fn start(env: &VecEnv, i: usize, scans: bool) -> Self {
        let state = env.states()[i];
        Self {
            world: env.worlds()[i].clone(),
            trajectory: vec![state.position()],
            headings: vec![state.theta],
            collisions: Vec::new(),
            saw_target: sees_target(env.obs(), i),
            scans: scans.then(|| vec![scan_of(env.obs(), i)]),
        }
    }

    /// After the policy acted on the last scan: how many markers it has issued by then.
    fn acted(&mut self, policy: &dyn Policy, i: usize) {
        if let Some(last) = self.scans.as_mut().and_then(|s| s.last_mut()) {
            last.markers = policy.markers_so_far(i).len();
        }
    }

    fn step(&mut self, out: &StepOutput, i: usize) {
        let state = out.next_state(i);
        self.trajectory.push(state.position());
        self.headings.push(state.theta);
        if out.collided[i] {
            self.collisions.push(self.trajectory.len() - 1);
        }
        let (obs, k) = out.next_row(i);
        self.saw_target |= sees_target(obs, k);
        if let Some(scans) = self.scans.as_mut() {
            scans.push(scan_of(obs, k));
        }
    }

    /// The episode that ended in env `i` with `out`; the policy's markers turn from the
    /// episode's start frame into the world frame.
    fn finish(self, out: &StepOutput, i: usize, policy: &dyn Policy) -> RecordedEpisode {
        let (last, k) = out.next_row(i);
        let start = self.world.start;
        let to_world = |m: Marker| Marker { position: start.position + Vec2::from_angle(start.theta).rotate(m.position), ..m };
        let markers: Vec<Marker> = policy.markers(i).into_iter().map(to_world).collect();
        let mut scans = self.scans.unwrap_or_default();
        // No act follows the final scan: everything issued was issued by then.
        if let Some(last) = scans.last_mut() {
            last.markers = markers.len();
        }
        RecordedEpisode {
            info: out.info[i].expect("an ended episode"),
            final_obs: last.row(k),
            markers,
            saw_target: self.saw_target,
            trajectory: self.trajectory,
            headings: self.headings,
            collisions: self.collisions,
            scans,
            world: self.world,
        }
    }
}

/// Runs `policy` on `env` until `trials` episodes have ended and returns them in trial
/// order (every one with its geodesic shortest path), with trial 0 recorded; `on_episode` is
/// called once per counted episode (progress bars). Where the robot declares its arrival
/// ([`VecEnv::set_arrival`]), the policy's [`Policy::stops`] end episodes.
pub fn run_trials(env: &mut VecEnv, policy: &mut dyn Policy, trials: usize, seed: u64, mut on_episode: impl FnMut()) -> Result<Trials> {
    run_trials_with(env, policy, trials, seed, Recording::First, |_, _| on_episode())
}

/// [`run_trials`], recording the trials `recording` asks for: `on_trial(trial, recorded)` is
/// called once per counted episode, with its recording where there is one.
pub fn run_trials_with(
    env: &mut VecEnv,
    policy: &mut dyn Policy,
    trials: usize,
    seed: u64,
    recording: Recording,
    mut on_trial: impl FnMut(usize, Option<&RecordedEpisode>),
) -> Result<Trials> {
    let n = env.len();
    let mut episodes: Vec<Option<EpisodeInfo>> = vec![None; trials];
    let mut stops = vec![None; trials];
    let mut played = vec![0usize; n];
    let mut remaining = trials;
    env.set_geodesic_for_failures(true);
    env.reset(seed)?;
    policy.begin(n);
    // An env that has played its trials is held still, and the policy skips it. None is held
    // yet, also where the policy was held in an earlier run (`hrlnav render`'s next seed).
    let mut held = vec![false; n];
    policy.hold(&held);
    let records = |i: usize, played: usize| played * n + i < trials && (recording == Recording::Every || (i == 0 && played == 0));
    let scans = recording == Recording::FirstWithScans;
    let mut recorders: Vec<Option<Recorder>> = (0..n).map(|i| records(i, 0).then(|| Recorder::start(env, i, scans))).collect();
    let mut first = None;
    let mut actions = vec![Action::default(); n];
    let declared = env.arrival() == Arrival::Declared;
    anyhow::ensure!(!declared || policy.stops().is_some(), "agent {} has no stop signal to declare its arrival", policy.name());
    while remaining > 0 {
        policy.act(env.obs(), &mut actions);
        if scans {
            for (i, r) in recorders.iter_mut().enumerate() {
                if let Some(r) = r {
                    r.acted(policy, i);
                }
            }
        }
        let arrived = if declared { policy.stops().expect("checked above").to_vec() } else { Vec::new() };
        let out = env.step_with(&actions, &arrived, &held)?;
        policy.observe(&out);
        let mut restarted = Vec::new();
        for (i, info) in out.info.iter().enumerate() {
            if let Some(r) = recorders[i].as_mut() {
                r.step(&out, i);
            }
            let Some(info) = info else { continue };
            let recorded = recorders[i].take().map(|r| r.finish(&out, i, policy));
            let trial = played[i] * n + i;
            played[i] += 1;
            if trial < trials {
                episodes[trial] = Some(*info);
                stops[trial] = policy.stopped_on_success(i);
                remaining -= 1;
                on_trial(trial, recorded.as_ref());
            }
            if trial == 0 {
                first = recorded;
            }
            held[i] = played[i] * n + i >= trials;
            restarted.push(i);
        }
        if restarted.iter().any(|&i| held[i]) {
            policy.hold(&held);
        }
        for i in restarted.into_iter().filter(|&i| records(i, played[i])) {
            recorders[i] = Some(Recorder::start(env, i, scans));
        }
    }
    let episodes = episodes.into_iter().map(|e| e.expect("every trial ran")).collect();
    Ok(Trials { episodes, stops, first: first.expect("trial 0 is env 0's first episode") })
}
