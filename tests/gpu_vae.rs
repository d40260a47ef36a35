//! The frozen encoders on the GPU: the shipped far and near encoders, loaded onto the
//! simulator's own wgpu device and fed the GPU sensor's grid tensors directly, give the
//! latents the CPU (flex) reference computes from the host grids.

mod common;

use burn::tensor::Device;
use common::{gpu_or_skip, gpu_sensed, random_pose, rng, world};
use hrlnav::config::{Config, WorldKind};
use hrlnav::sim::RobotState;
use hrlnav::vae::{GridEncoder, GridKind};
use hrlnav::world::World;

#[test]
fn gpu_encoders_agree_with_the_cpu_reference() {
    let Some(ctx) = gpu_or_skip("gpu_encoders_agree_with_the_cpu_reference") else { return };
    let cfg = Config::default();
    let mut rng = rng(21);
    let worlds: Vec<World> = (0..16).map(|s| world(&cfg, if s % 2 == 0 { WorldKind::Rooms } else { WorldKind::Mazes }, 70 + s)).collect();
    let states: Vec<RobotState> = worlds.iter().map(|w| random_pose(w, &cfg, &mut rng)).collect();
    let (sensor, obs) = gpu_sensed(&cfg, &ctx, &worlds, &states);
    let (far, near) = sensor.grid_tensors().unwrap();
    let gpu = ctx.burn_device().unwrap();
    for (kind, tensor, host) in [(GridKind::Far, far, &obs.far), (GridKind::Near, near, &obs.near)] {
        let reference = GridEncoder::shipped(kind, &Device::flex()).unwrap().encode(host);
        let on_gpu = GridEncoder::shipped(kind, &gpu).unwrap();
        let from_tensor = on_gpu.encode_tensor(tensor).into_data().try_to_vec::<f32>().unwrap();
        let from_host = on_gpu.encode(host);
        let scale = reference.iter().fold(0.0f32, |m, x| m.max(x.abs())).max(1.0);
        for (name, got) in [("sensor tensors", &from_tensor), ("host grids", &from_host)] {
            assert_eq!(got.len(), reference.len());
            let worst = got.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
            println!("{} encoder on {}: worst |μ_gpu − μ_cpu| = {worst:.2e} (latents up to {scale:.2})", kind.name(), name);
            assert!(worst <= 1e-3 * scale, "{} encoder from {name}: GPU and CPU latents differ by {worst}", kind.name());
        }
    }
}
