//! The paper's flat agent (the baseline of Table 1): one TD3 actor over the far grid's frozen
//! VAE latent, the current velocity and the last action, acting `(v, ω)` at 5 Hz.
//!
//! Observation of env `i`, `[z + 4 + K]` floats ([`flat_layout`]):
//! `[μ_far (z) | v_measured / v_max | ω_measured / ω_max | v_cmd / v_max | ω_cmd / ω_max | sectors (K)]`.
//! The current velocity is measured by odometry (the pose change over the last step), the
//! last action is the command the robot executed; they differ when the robot hits a wall or
//! accelerations are limited. Both are zero after a reset, so the observation needs no
//! state beyond the simulator's. Beyond the paper, `K = flat.lidar_sectors` (0 in the
//! paper's design) lidar sectors ([`super::lidar_sectors`]) follow: the far latent draws walls too
//! vaguely (occupied IoU 0.25) to steer a 0.2 m robot by.

use crate::rl::ActionBounds;
use crate::rl::td3::Td3;
use crate::sim::Action;
use crate::sim::robot::RobotParams;
use crate::sim::sensor::{Observations, scatter};
use crate::vae::GridEncoder;

use super::Policy;
use super::features::{ObsLayout, Row, flat_layout};
use super::shield::Shield;

/// `(v, ω)`.
pub const ACT_DIM: usize = 2;

/// The action bounds of `robot`: `v ∈ [v_min, v_max]`, `ω ∈ [−ω_max, ω_max]`.
pub fn action_bounds(robot: &RobotParams) -> ActionBounds {
    ActionBounds::new(vec![robot.v_min, -robot.omega_max], vec![robot.v_max, robot.omega_max])
}

/// Builds the flat agent's observations (module docs) from far latents and the simulator's
/// observations.
#[derive(Debug, Clone)]
pub struct FlatObserver {
    pub robot: RobotParams,
    /// `K`: lidar sectors after the velocities; 0 for the paper's design.
    pub lidar_sectors: usize,
    /// The sectors' returns are cut to this range, m.
    pub lidar_range: f32,
}

impl FlatObserver {
    /// Its features over a `z`-float latent ([`flat_layout`]).
    pub fn layout(&self, z: usize) -> ObsLayout {
        flat_layout(z, self.lidar_sectors, self.lidar_range)
    }

    /// Floats per observation over a `z`-float latent.
    pub fn dim(&self, z: usize) -> usize {
        self.layout(z).dim()
    }

    /// Writes the observations of `obs`'s rows, given their far latents `[N, z]`, into `out`
    /// (`[N, dim(z)]`).
    pub fn observe(&self, latents: &[f32], obs: &Observations, out: &mut Vec<f32>) {
        let z = latents.len() / obs.n.max(1);
        let layout = self.layout(z);
        out.clear();
        for i in 0..obs.n {
            let mut row = Row {
                latent: &latents[i * z..(i + 1) * z],
                ranges: &obs.ranges[i * obs.beams..(i + 1) * obs.beams],
                odometry: &obs.odometry[3 * i..3 * i + 3],
                velocity: &obs.velocity[2 * i..2 * i + 2],
                robot: Some(&self.robot),
                ..Row::default()
            };
            layout.write(&mut row, out);
        }
    }
}

/// Converts normalised actions `[N, 2]` in `[-1, 1]` to velocity commands.
pub fn to_actions(normalized: &[f32], bounds: &ActionBounds, actions: &mut [Action]) {
    let mut env = vec![0.0f32; normalized.len()];
    bounds.to_env(normalized, &mut env);
    for (a, c) in actions.iter_mut().zip(env.chunks_exact(ACT_DIM)) {
        *a = Action { v: c[0], omega: c[1] };
    }
}

/// The trained flat agent as a deterministic [`Policy`] (evaluation, pictures).
pub struct FlatPolicy {
    pub encoder: GridEncoder,
    pub agent: Td3,
    observer: FlatObserver,
    bounds: ActionBounds,
    /// The safety filter its run asks for (`flat.shield_margin`).
    shield: Option<Shield>,
    obs: Vec<f32>,
    normalized: Vec<f32>,
    /// Envs the caller holds still ([`Policy::hold`]): their grids are not encoded.
    held: Vec<bool>,
}

impl FlatPolicy {
    pub fn new(encoder: GridEncoder, agent: Td3, observer: FlatObserver, shield: Option<Shield>) -> Self {
        Self { bounds: action_bounds(&observer.robot), encoder, agent, observer, shield, obs: Vec::new(), normalized: Vec::new(), held: Vec::new() }
    }

    /// Every row's far latent `[N, z]`, zeros where the env is held (a latent does not depend on
    /// the rows encoded beside it).
    fn latents(&self, obs: &Observations) -> Vec<f32> {
        if !self.held.contains(&true) {
            return self.encoder.encode_all(obs);
        }
        let rows: Vec<usize> = (0..obs.n).filter(|&i| !self.held[i]).collect();
        scatter(&self.encoder.encode_rows(obs, &rows), self.encoder.latent(), &rows, obs.n)
    }
}

impl Policy for FlatPolicy {
    fn name(&self) -> &str {
        "flat"
    }

    fn act(&mut self, obs: &Observations, actions: &mut [Action]) {
        let latents = self.latents(obs);
        self.observer.observe(&latents, obs, &mut self.obs);
        self.normalized.resize(obs.n * ACT_DIM, 0.0);
        self.agent.act(&self.obs, &mut self.normalized);
        to_actions(&self.normalized, &self.bounds, actions);
        if let Some(shield) = &self.shield {
            shield.filter_all(obs, &self.bounds, actions, &mut self.normalized);
        }
    }

    fn hold(&mut self, held: &[bool]) {
        self.held.clear();
        self.held.extend_from_slice(held);
    }
}
