//! The paper's flat agent (the baseline of Table 1): one TD3 actor over the far grid's frozen
//! VAE latent, the current velocity and the last action, acting `(v, ω)` at 5 Hz.
//!
//! Observation of env `i`, `[OBS_EXTRA + z]` floats:
//! `[μ_far (z) | v_measured / v_max | ω_measured / ω_max | v_cmd / v_max | ω_cmd / ω_max]`.
//! The current velocity is measured by odometry (the pose change over the last step), the
//! last action is the command the robot executed; they differ when the robot hits a wall or
//! accelerations are limited. Both are zero after a reset, so the observation needs no
//! state beyond the simulator's.

use crate::rl::ActionBounds;
use crate::rl::td3::Td3;
use crate::sim::Action;
use crate::sim::robot::RobotParams;
use crate::sim::sensor::Observations;
use crate::vae::GridEncoder;

use super::Policy;
use super::shield::Shield;

/// Floats of the observation besides the latent.
pub const OBS_EXTRA: usize = 4;
/// `(v, ω)`.
pub const ACT_DIM: usize = 2;

/// The action bounds of `robot`: `v ∈ [v_min, v_max]`, `ω ∈ [−ω_max, ω_max]`.
pub fn action_bounds(robot: &RobotParams) -> ActionBounds {
    ActionBounds::new(vec![robot.v_min, -robot.omega_max], vec![robot.v_max, robot.omega_max])
}

/// Writes the observations of `obs`'s rows, given their far latents `[N, z]`, into `out`.
pub fn observe(latents: &[f32], obs: &Observations, robot: &RobotParams, out: &mut Vec<f32>) {
    let z = latents.len() / obs.n.max(1);
    out.clear();
    for i in 0..obs.n {
        out.extend_from_slice(&latents[i * z..(i + 1) * z]);
        let odo = &obs.odometry[3 * i..3 * i + 3];
        out.push(odo[0] / robot.dt / robot.v_max);
        out.push(odo[2] / robot.dt / robot.omega_max);
        out.push(obs.velocity[2 * i] / robot.v_max);
        out.push(obs.velocity[2 * i + 1] / robot.omega_max);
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
    robot: RobotParams,
    bounds: ActionBounds,
    /// The safety filter its run asks for (`flat.shield_margin`).
    shield: Option<Shield>,
    obs: Vec<f32>,
    normalized: Vec<f32>,
}

impl FlatPolicy {
    pub fn new(encoder: GridEncoder, agent: Td3, robot: RobotParams, shield: Option<Shield>) -> Self {
        Self { bounds: action_bounds(&robot), encoder, agent, robot, shield, obs: Vec::new(), normalized: Vec::new() }
    }
}

impl Policy for FlatPolicy {
    fn name(&self) -> &str {
        "flat"
    }

    fn act(&mut self, obs: &Observations, actions: &mut [Action]) {
        let latents = self.encoder.encode(&obs.far);
        observe(&latents, obs, &self.robot, &mut self.obs);
        self.normalized.resize(obs.n * ACT_DIM, 0.0);
        self.agent.act(&self.obs, &mut self.normalized);
        to_actions(&self.normalized, &self.bounds, actions);
        if let Some(shield) = &self.shield {
            shield.filter_all(obs, &self.bounds, actions, &mut self.normalized);
        }
    }
}
