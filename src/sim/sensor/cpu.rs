//! The reference sensor backend: exact raycasts through each world's [`AccelGrid`] and the
//! table-driven grid gather, parallel across envs with rayon. Each env is computed on its
//! own, so results do not depend on the number of threads.
//!
//! [`AccelGrid`]: crate::world::accel::AccelGrid

use std::time::Instant;

use anyhow::Result;
use glam::Vec2;
use rayon::prelude::*;

use super::{GridTable, HitClass, NO_BEAM, Observations, Rows, SensorBackend, SensorSpec, SensorTiming, UNKNOWN, cell_state, heading};
use crate::sim::robot::RobotState;
use crate::world::World;
use crate::world::geometry::ray_circle;

pub struct CpuSensor {
    spec: SensorSpec,
    /// Robot-frame unit direction of every beam.
    beam_dirs: Vec<Vec2>,
    far_table: GridTable,
    near_table: GridTable,
}

impl CpuSensor {
    pub fn new(spec: SensorSpec) -> Self {
        let beam_dirs = spec.lidar.beam_directions();
        let far_table = GridTable::new(&spec.far, &spec.lidar);
        let near_table = GridTable::new(&spec.near, &spec.lidar);
        Self { spec, beam_dirs, far_table, near_table }
    }

    /// World-frame unit direction of beam `k` for a robot heading `theta`: the ray every
    /// backend casts (range accuracy is stated for this direction).
    #[inline]
    pub fn beam_direction(&self, theta: f32, k: usize) -> Vec2 {
        heading(theta).rotate(self.beam_dirs[k])
    }

    /// One scan from `state` in `world` into `ranges` and `hits` (`B` entries each).
    pub fn scan(&self, world: &World, state: &RobotState, ranges: &mut [f32], hits: &mut [u32]) {
        let origin = state.position();
        let (range_min, range_max) = (self.spec.lidar.range_min, self.spec.lidar.range_max);
        for (k, (range, hit)) in ranges.iter_mut().zip(hits.iter_mut()).enumerate() {
            let dir = self.beam_direction(state.theta, k);
            let t_pole = ray_circle(origin, dir, world.target, world.target_radius).unwrap_or(f32::INFINITY);
            let t_max = range_max.min(t_pole);
            let (t, class) = match world.accel.raycast(origin, dir, t_max) {
                Some(t) => (t, HitClass::Wall),
                None if t_pole <= range_max => (t_pole, HitClass::Target),
                None => (range_max, HitClass::None),
            };
            *range = t.max(range_min);
            *hit = class as u32;
        }
    }

    /// Fills one `[2, H, W]` grid from one scan.
    pub fn fill_grid(table: &GridTable, ranges: &[f32], hits: &[u32], grid: &mut [f32]) {
        let (occupancy, target) = grid.split_at_mut(table.cells.len());
        for ((&(beam, r), occ), tgt) in table.cells.iter().zip(occupancy.iter_mut()).zip(target.iter_mut()) {
            (*occ, *tgt) = if beam == NO_BEAM { (UNKNOWN, 0.0) } else { cell_state(r, table.half_cell, ranges[beam as usize], hits[beam as usize]) };
        }
    }
}

impl SensorBackend for CpuSensor {
    fn name(&self) -> String {
        format!("cpu (rayon, {} threads)", rayon::current_num_threads())
    }

    fn spec(&self) -> &SensorSpec {
        &self.spec
    }

    fn worlds_changed(&mut self, _worlds: &[World], _rows: Rows) -> Result<()> {
        // The CPU reads each env's world in place.
        Ok(())
    }

    fn sense(&mut self, worlds: &[World], states: &[RobotState], rows: Rows, obs: &mut Observations) -> Result<SensorTiming> {
        let b = obs.beams;
        let t0 = Instant::now();
        obs.ranges
            .par_chunks_mut(b)
            .zip(obs.hits.par_chunks_mut(b))
            .enumerate()
            .filter(|(i, _)| rows.contains(*i))
            .for_each(|(i, (ranges, hits))| self.scan(&worlds[i], &states[i], ranges, hits));
        let t1 = Instant::now();
        let (ranges, hits) = (&obs.ranges, &obs.hits);
        obs.far.par_chunks_mut(obs.far_floats).zip(obs.near.par_chunks_mut(obs.near_floats)).enumerate().filter(|(i, _)| rows.contains(*i)).for_each(
            |(i, (far, near))| {
                let (r, h) = (&ranges[i * b..(i + 1) * b], &hits[i * b..(i + 1) * b]);
                Self::fill_grid(&self.far_table, r, h, far);
                Self::fill_grid(&self.near_table, r, h, near);
            },
        );
        Ok(SensorTiming { raycast: t1 - t0, grids: t1.elapsed(), readback: Default::default() })
    }
}
