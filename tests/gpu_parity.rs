//! GPU parity: the WGSL backend gives the CPU reference's observations on random worlds and
//! poses: ranges within 1e-4 m with equal hit classes, and equal grid cells, for at least
//! 99.9% of beams and cells (rays exactly through corners or tangent to the pole may
//! differ; the rates are printed). Partial sensing, world uploads after resets and slot
//! growth keep that agreement.

mod common;

use common::{KINDS, box_world, gpu_or_skip, random_pose, rng, world};
use glam::Vec2;
use hrlnav::config::{Config, WorldKind};
use hrlnav::gpu::GpuContext;
use hrlnav::sim::sensor::cpu::CpuSensor;
use hrlnav::sim::sensor::gpu::{GpuSensor, GridReadback};
use hrlnav::sim::sensor::{Observations, Rows, SensorBackend, SensorSpec};
use hrlnav::sim::{Action, RobotState, VecEnv};
use hrlnav::world::World;
use rand::Rng;

const RANGE_TOLERANCE: f32 = 1e-4;
const MIN_AGREEMENT: f64 = 0.999;

/// How far two observations agree, row by row over `rows`.
#[derive(Debug, Default)]
struct Agreement {
    beams: usize,
    beams_equal: usize,
    cells: usize,
    cells_equal: usize,
    max_range_error: f32,
}

impl Agreement {
    fn add(&mut self, cpu: &Observations, gpu: &Observations, rows: impl Iterator<Item = usize>) {
        let (b, f, n) = (cpu.beams, cpu.far_floats, cpu.near_floats);
        for i in rows {
            for k in i * b..(i + 1) * b {
                let err = (cpu.ranges[k] - gpu.ranges[k]).abs();
                let same = err <= RANGE_TOLERANCE && cpu.hits[k] == gpu.hits[k];
                if same {
                    self.max_range_error = self.max_range_error.max(err);
                }
                self.beams += 1;
                self.beams_equal += same as usize;
            }
            // One cell is its occupancy and its target value.
            for (grid_cpu, grid_gpu, width) in [(&cpu.far, &gpu.far, f), (&cpu.near, &gpu.near, n)] {
                let cells = width / 2;
                let (c, g) = (&grid_cpu[i * width..(i + 1) * width], &grid_gpu[i * width..(i + 1) * width]);
                for j in 0..cells {
                    self.cells += 1;
                    self.cells_equal += (c[j] == g[j] && c[cells + j] == g[cells + j]) as usize;
                }
            }
        }
    }

    fn assert_close(&self, what: &str) {
        let beam_rate = self.beams_equal as f64 / self.beams as f64;
        let cell_rate = self.cells_equal as f64 / self.cells as f64;
        eprintln!(
            "{what}: beams {}/{} agree ({:.6}), cells {}/{} agree ({:.6}), max range error {:.2e} m",
            self.beams_equal, self.beams, beam_rate, self.cells_equal, self.cells, cell_rate, self.max_range_error
        );
        assert!(self.beams > 0 && self.cells > 0, "{what}: nothing compared");
        assert!(beam_rate >= MIN_AGREEMENT, "{what}: only {beam_rate} of beams agree");
        assert!(cell_rate >= MIN_AGREEMENT, "{what}: only {cell_rate} of cells agree");
    }
}

fn sensors(cfg: &Config, ctx: GpuContext) -> (CpuSensor, GpuSensor) {
    let spec = SensorSpec::from_config(cfg).unwrap();
    (CpuSensor::new(spec.clone()), GpuSensor::new(spec, ctx, GridReadback::Host).unwrap())
}

type Pair = (CpuSensor, GpuSensor);

/// Both backends with `worlds` uploaded and all rows sensed once, and their observations.
fn first_sense(cfg: &Config, ctx: GpuContext, worlds: &[World], states: &[RobotState]) -> (Pair, (Observations, Observations)) {
    let mut pair = sensors(cfg, ctx);
    let spec = pair.0.spec().clone();
    let mut obs = (Observations::new(worlds.len(), &spec), Observations::new(worlds.len(), &spec));
    pair.1.worlds_changed(worlds, Rows::All).unwrap();
    sense_both(&mut pair, worlds, states, Rows::All, &mut obs);
    (pair, obs)
}

/// Both backends sense `rows` of the same worlds and states into their own observations.
fn sense_both((cpu, gpu): &mut Pair, worlds: &[World], states: &[RobotState], rows: Rows, (obs_cpu, obs_gpu): &mut (Observations, Observations)) {
    cpu.sense(worlds, states, rows, obs_cpu).unwrap();
    gpu.sense(worlds, states, rows, obs_gpu).unwrap();
}

#[test]
fn gpu_scans_and_grids_match_the_cpu_reference_on_random_worlds() {
    let Some(ctx) = gpu_or_skip("gpu_scans_and_grids_match_the_cpu_reference_on_random_worlds") else { return };
    let cfg = Config::default();
    let mut rng = rng(7);
    let (mut worlds, mut states) = (Vec::new(), Vec::new());
    for kind in KINDS {
        for seed in 0..100 {
            let w = world(&cfg, kind, 5000 + seed);
            for _ in 0..5 {
                states.push(random_pose(&w, &cfg, &mut rng));
                worlds.push(w.clone());
            }
        }
    }
    let (_, obs) = first_sense(&cfg, ctx, &worlds, &states);
    let targets = obs.0.hits.iter().filter(|&&h| h == 2).count();
    assert!(targets > 1000, "the pole must be seen often enough to compare its class ({targets})");
    let mut agreement = Agreement::default();
    agreement.add(&obs.0, &obs.1, 0..worlds.len());
    agreement.assert_close("1000 random poses in 200 worlds");
}

#[test]
fn gpu_partial_sensing_updates_only_the_selected_rows() {
    let Some(ctx) = gpu_or_skip("gpu_partial_sensing_updates_only_the_selected_rows") else { return };
    let cfg = Config::default();
    let mut rng = rng(8);
    let worlds: Vec<World> = (0..40).map(|s| world(&cfg, WorldKind::Rooms, 100 + s)).collect();
    let mut states: Vec<RobotState> = worlds.iter().map(|w| random_pose(w, &cfg, &mut rng)).collect();
    let (mut pair, mut obs) = first_sense(&cfg, ctx, &worlds, &states);
    let spec = pair.0.spec().clone();
    let before = obs.1.clone();
    let mask: Vec<bool> = (0..40).map(|i| i % 3 == 1).collect();
    for (i, s) in states.iter_mut().enumerate() {
        *s = random_pose(&worlds[i], &cfg, &mut rng);
    }
    sense_both(&mut pair, &worlds, &states, Rows::Only(&mask), &mut obs);
    let mut agreement = Agreement::default();
    agreement.add(&obs.0, &obs.1, (0..40).filter(|&i| mask[i]));
    agreement.assert_close("selected rows");
    for i in (0..40).filter(|&i| !mask[i]) {
        let (b, f) = (spec.lidar.beams as usize, spec.far.floats_per_env());
        assert_eq!(obs.1.ranges[i * b..(i + 1) * b], before.ranges[i * b..(i + 1) * b], "row {i} must be left alone");
        assert_eq!(obs.1.far[i * f..(i + 1) * f], before.far[i * f..(i + 1) * f], "row {i} must be left alone");
    }
}

#[test]
fn gpu_world_slots_grow_when_a_reset_brings_a_larger_world() {
    let Some(ctx) = gpu_or_skip("gpu_world_slots_grow_when_a_reset_brings_a_larger_world") else { return };
    let cfg = Config::default();
    let mut rng = rng(9);
    let small = box_world(3.0, 2.0, &[], Vec2::new(1.0, 1.0), Vec2::new(2.5, 1.5));
    let mut worlds = vec![small; 8];
    let mut states: Vec<RobotState> = worlds.iter().map(|w| random_pose(w, &cfg, &mut rng)).collect();
    let (mut pair, mut obs) = first_sense(&cfg, ctx, &worlds, &states);
    // A maze has many times the segments of a bare box: its slot cannot hold it.
    let mut mask = vec![false; 8];
    for i in [2, 5] {
        worlds[i] = world(&cfg, WorldKind::Mazes, i as u64);
        states[i] = random_pose(&worlds[i], &cfg, &mut rng);
        mask[i] = true;
    }
    pair.1.worlds_changed(&worlds, Rows::Only(&mask)).unwrap();
    sense_both(&mut pair, &worlds, &states, Rows::All, &mut obs);
    let mut agreement = Agreement::default();
    agreement.add(&obs.0, &obs.1, 0..8);
    agreement.assert_close("after slot growth");
}

#[test]
fn gpu_vecenv_matches_the_cpu_vecenv_through_autoresets() {
    let Some(ctx) = gpu_or_skip("gpu_vecenv_matches_the_cpu_vecenv_through_autoresets") else { return };
    let cfg = Config::default();
    let n = 48;
    let (cpu, gpu) = sensors(&cfg, ctx);
    let mut env_cpu = VecEnv::new(&cfg, WorldKind::Mazes, n, Box::new(cpu)).unwrap();
    let mut env_gpu = VecEnv::new(&cfg, WorldKind::Mazes, n, Box::new(gpu)).unwrap();
    let mut agreement = Agreement::default();
    agreement.add(env_cpu.reset(3).unwrap(), env_gpu.reset(3).unwrap(), 0..n);
    let mut rng = rng(10);
    let mut resets = 0;
    for _ in 0..40 {
        let actions: Vec<Action> = (0..n).map(|_| Action { v: rng.random_range(0.0..0.5), omega: rng.random_range(-1.0..1.0) }).collect();
        let out_cpu = env_cpu.step(&actions).unwrap();
        let out_gpu = env_gpu.step(&actions).unwrap();
        // Kinematics run on the CPU for both, so the episodes are the same.
        assert_eq!(out_cpu.final_obs.env, out_gpu.final_obs.env);
        resets += out_cpu.final_obs.env.len();
        agreement.add(&out_cpu.final_obs.obs, &out_gpu.final_obs.obs, 0..out_cpu.final_obs.env.len());
        agreement.add(out_cpu.obs, out_gpu.obs, 0..n);
    }
    assert!(resets > 10, "the run must exercise autoresets ({resets})");
    agreement.assert_close("48 envs x 40 steps with autoresets");
}
