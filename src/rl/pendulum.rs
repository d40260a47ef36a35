//! [`Pendulum`]: N copies of Gymnasium's `Pendulum-v1` stepped together, with its dynamics,
//! reward, limits and 200-step episodes, computed in `f64` like Gymnasium's NumPy code.
//!
//! Observation `[cos θ, sin θ, θ̇]`, action: torque in `[-2, 2]` N·m. The reward is
//! `−(θ_norm² + 0.1·θ̇² + 0.001·u²)` with `u` the clipped torque and `θ_norm ∈ [−π, π)`. An
//! episode never terminates; it is truncated after 200 steps. Like the VecEnv, env `i`
//! draws its initial states (`θ ~ U[−π, π]`, `θ̇ ~ U[−1, 1]`) from an RNG seeded `seed + i`,
//! and a truncated env is reset within the same `step`.

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

pub const OBS_DIM: usize = 3;
pub const ACT_DIM: usize = 1;
pub const MAX_SPEED: f64 = 8.0;
pub const MAX_TORQUE: f64 = 2.0;
pub const DT: f64 = 0.05;
pub const G: f64 = 10.0;
pub const M: f64 = 1.0;
pub const L: f64 = 1.0;
pub const MAX_EPISODE_STEPS: u32 = 200;

/// What [`Pendulum::step`] returns; every slice has one entry (or row) per env.
pub struct PendulumStep<'a> {
    /// `[N, 3]`: the observation to act on next (after autoreset where truncated).
    pub obs: &'a [f32],
    /// `[N, 3]`: the observation the step led to, before autoreset (what replay stores).
    pub next_obs: &'a [f32],
    pub reward: &'a [f32],
    /// Always `false`: Pendulum has no terminal state.
    pub terminated: &'a [bool],
    /// The 200-step limit was reached in this step.
    pub truncated: &'a [bool],
    /// Return of the episodes that ended in this step, `None` elsewhere.
    pub episode_return: &'a [Option<f64>],
}

/// The whole state of N pendulums, including their RNGs (checkpointed as is).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pendulum {
    theta: Vec<f64>,
    theta_dot: Vec<f64>,
    steps: Vec<u32>,
    returns: Vec<f64>,
    rngs: Vec<Pcg64Mcg>,
    out: StepBuffers,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct StepBuffers {
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    reward: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    episode_return: Vec<Option<f64>>,
}

/// Gymnasium's `angle_normalize`: `((x + π) mod 2π) − π`, with Python's floored modulo.
pub fn angle_normalize(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

impl Pendulum {
    /// `n` pendulums, env `i` seeded `seed + i`, each at a fresh initial state.
    pub fn new(n: usize, seed: u64) -> Self {
        assert!(n > 0, "Pendulum needs at least one env");
        let mut env = Self {
            theta: vec![0.0; n],
            theta_dot: vec![0.0; n],
            steps: vec![0; n],
            returns: vec![0.0; n],
            rngs: (0..n as u64).map(|i| Pcg64Mcg::seed_from_u64(seed.wrapping_add(i))).collect(),
            out: StepBuffers {
                obs: vec![0.0; n * OBS_DIM],
                next_obs: vec![0.0; n * OBS_DIM],
                reward: vec![0.0; n],
                terminated: vec![false; n],
                truncated: vec![false; n],
                episode_return: vec![None; n],
            },
        };
        for i in 0..n {
            env.reset_env(i);
        }
        env.write_obs();
        env
    }

    pub fn len(&self) -> usize {
        self.theta.len()
    }

    pub fn is_empty(&self) -> bool {
        self.theta.is_empty()
    }

    /// `[N, 3]`: the current observations.
    pub fn obs(&self) -> &[f32] {
        &self.out.obs
    }

    /// Puts env `i` at angle `theta` (rad) and angular velocity `theta_dot` (rad/s), as
    /// Gymnasium's `env.unwrapped.state = [θ, θ̇]`; its step count and return are kept.
    pub fn set_state(&mut self, i: usize, theta: f64, theta_dot: f64) {
        self.theta[i] = theta;
        self.theta_dot[i] = theta_dot;
        write_obs_row(&mut self.out.obs[i * OBS_DIM..(i + 1) * OBS_DIM], theta, theta_dot);
    }

    /// Angle and angular velocity of env `i`.
    pub fn state(&self, i: usize) -> (f64, f64) {
        (self.theta[i], self.theta_dot[i])
    }

    /// Applies torques `actions` `[N]` (clipped to ±2) to all envs; truncated envs restart.
    pub fn step(&mut self, actions: &[f32]) -> PendulumStep<'_> {
        let n = self.len();
        assert_eq!(actions.len(), n * ACT_DIM, "one torque per env");
        for (i, &action) in actions.iter().enumerate() {
            let (th, thdot) = (self.theta[i], self.theta_dot[i]);
            let u = (action as f64).clamp(-MAX_TORQUE, MAX_TORQUE);
            let cost = angle_normalize(th).powi(2) + 0.1 * thdot.powi(2) + 0.001 * u.powi(2);
            let new_thdot = (thdot + (3.0 * G / (2.0 * L) * th.sin() + 3.0 / (M * L * L) * u) * DT).clamp(-MAX_SPEED, MAX_SPEED);
            self.theta[i] = th + new_thdot * DT;
            self.theta_dot[i] = new_thdot;
            self.steps[i] += 1;
            self.returns[i] -= cost;
            write_obs_row(&mut self.out.next_obs[i * OBS_DIM..(i + 1) * OBS_DIM], self.theta[i], self.theta_dot[i]);
            let truncated = self.steps[i] >= MAX_EPISODE_STEPS;
            self.out.reward[i] = -cost as f32;
            self.out.terminated[i] = false;
            self.out.truncated[i] = truncated;
            self.out.episode_return[i] = truncated.then_some(self.returns[i]);
            if truncated {
                self.reset_env(i);
            }
        }
        self.write_obs();
        PendulumStep {
            obs: &self.out.obs,
            next_obs: &self.out.next_obs,
            reward: &self.out.reward,
            terminated: &self.out.terminated,
            truncated: &self.out.truncated,
            episode_return: &self.out.episode_return,
        }
    }

    fn reset_env(&mut self, i: usize) {
        let rng = &mut self.rngs[i];
        self.theta[i] = rng.random_range(-PI..PI);
        self.theta_dot[i] = rng.random_range(-1.0..1.0);
        self.steps[i] = 0;
        self.returns[i] = 0.0;
    }

    fn write_obs(&mut self) {
        for i in 0..self.len() {
            write_obs_row(&mut self.out.obs[i * OBS_DIM..(i + 1) * OBS_DIM], self.theta[i], self.theta_dot[i]);
        }
    }
}

fn write_obs_row(row: &mut [f32], theta: f64, theta_dot: f64) {
    row[0] = theta.cos() as f32;
    row[1] = theta.sin() as f32;
    row[2] = theta_dot as f32;
}
