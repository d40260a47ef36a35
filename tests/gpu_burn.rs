//! One device for simulator and learner: the GPU sensor's grids become Burn tensors on the
//! simulator's own wgpu device, with the values the sensor read back to the host, and Burn
//! computes with them.

mod common;

use common::{gpu_or_skip, gpu_sensed, random_pose, rng, world};
use hrlnav::config::{Config, WorldKind};
use hrlnav::sim::RobotState;
use hrlnav::sim::sensor::{Rows, SensorBackend};
use hrlnav::world::World;

#[test]
fn gpu_grids_become_burn_tensors_on_the_shared_device() {
    let Some(ctx) = gpu_or_skip("gpu_grids_become_burn_tensors_on_the_shared_device") else { return };
    let cfg = Config::default();
    let mut rng = rng(11);
    let worlds: Vec<World> = (0..6).map(|s| world(&cfg, WorldKind::Mazes, 40 + s)).collect();
    let mut states: Vec<RobotState> = worlds.iter().map(|w| random_pose(w, &cfg, &mut rng)).collect();
    let (mut sensor, mut obs) = gpu_sensed(&cfg, &ctx, &worlds, &states);
    for round in 0..2 {
        if round > 0 {
            sensor.sense(&worlds, &states, Rows::All, &mut obs).unwrap();
        }
        let (far, near) = sensor.grid_tensors().unwrap();
        assert_eq!(far.dims(), [6, 2, 64, 64]);
        assert_eq!(near.dims(), [6, 2, 32, 32]);
        assert_eq!(far.device(), ctx.burn_device().unwrap(), "tensors live on the shared device");
        let occupied_sum: f32 = far.clone().sum().into_scalar();
        assert_eq!(far.into_data().try_to_vec::<f32>().unwrap(), obs.far, "round {round}: far grid");
        assert_eq!(near.into_data().try_to_vec::<f32>().unwrap(), obs.near, "round {round}: near grid");
        let expected: f64 = obs.far.iter().map(|&x| x as f64).sum();
        assert!((occupied_sum as f64 - expected).abs() < 1e-3 * expected, "Burn sums the grid: {occupied_sum} vs {expected}");
        // The next round sees other poses, so stale tensors would fail the comparison.
        for (s, w) in states.iter_mut().zip(&worlds) {
            *s = random_pose(w, &cfg, &mut rng);
        }
    }
}
