//! A classical reference beyond the paper: nearest-frontier exploration (Yamauchi 1997).
//! Each env's robot maps what its own lidar has shown it this episode, in its start frame by
//! odometry, drives the shortest known-free path to the nearest frontier (a free cell beside
//! unseen space), and to the target from the first beam that returns from the pole.
//!
//! It knows nothing the learned agents do not (no target position, no world map), but it
//! remembers every cell it has seen and recognises the pole without error. What it still
//! drives beyond the shortest path is what exploring a world without a target position
//! costs: its SPL is a yardstick for the learned agents' SPL in the same trials.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use anyhow::Result;
use glam::Vec2;
use rayon::prelude::*;

use super::Policy;
use crate::config::Config;
use crate::sim::motion::Motion;
use crate::sim::robot::RobotParams;
use crate::sim::sensor::{HitClass, LidarSpec, Observations};
use crate::sim::{Action, StepOutput};
use crate::world::geometry::{Pose, wrap_angle};

/// Mapping, planning and steering settings; lengths in metres, angles in radians.
#[derive(Debug, Clone, Copy)]
pub struct FrontierParams {
    /// Map cell size (0.1 m: a 1.4 m maze corridor is 14 cells).
    pub cell: f32,
    /// The map covers `±half_extent` around the start (20 m: any 12 m maze from any start).
    pub half_extent: f32,
    /// Wall clearance beyond the robot's radius that planned paths keep (0.15 m).
    pub clearance: f32,
    /// Path point steered at, this far along the path (0.3 m).
    pub lookahead: f32,
    /// Heading error above which the robot turns in place (0.6 rad).
    pub turn_in_place: f32,
    /// Turn rate per radian of heading error, 1/s (2.5).
    pub heading_gain: f32,
    /// Rays traced per lidar beam, each with the shorter of its two neighbours' ranges (4):
    /// 1° beams are 0.17 m apart at 10 m, and unseen gaps between them would be frontiers.
    pub rays_per_beam: usize,
}

impl Default for FrontierParams {
    fn default() -> Self {
        Self { cell: 0.1, half_extent: 20.0, clearance: 0.15, lookahead: 0.3, turn_in_place: 0.6, heading_gain: 2.5, rays_per_beam: 4 }
    }
}

const UNKNOWN: u8 = 0;
const FREE: u8 = 1;
const OCCUPIED: u8 = 2;
/// Path cost factor through free cells closer to a wall than the clearance: allowed (a
/// start pose may be that close), never preferred.
const NEAR_WALL_COST: f32 = 5.0;

/// One episode's map, in its start frame (x forward at the start), with planning scratch.
pub struct FrontierMap {
    cells: Vec<u8>,
    /// Per cell, how many occupied cells lie within the robot's radius plus the clearance.
    near_wall: Vec<u16>,
    /// Where the first return from the pole put its centre.
    target: Option<Vec2>,
    /// Dijkstra scratch: distance per cell (∞ when untouched), predecessor, touched cells.
    dist: Vec<f32>,
    prev: Vec<u32>,
    touched: Vec<u32>,
}

impl FrontierMap {
    /// Forgets everything: a new episode.
    pub fn reset(&mut self) {
        self.cells.fill(UNKNOWN);
        self.near_wall.fill(0);
        self.target = None;
    }
}

/// Where a planned path leads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Destination {
    Frontier,
    Target,
}

/// The map geometry and the scan-to-map and planning steps every map shares.
pub struct FrontierMapper {
    pub params: FrontierParams,
    /// Robot-frame unit direction of every ray (`rays_per_beam` per beam) and the two beams
    /// whose ranges bound it.
    rays: Vec<(Vec2, usize, usize)>,
    range_max: f32,
    target_radius: f32,
    /// Robot centre to pole centre distance that counts as reached, m.
    reach_distance: f32,
    side: usize,
    /// Cell offsets within the robot's radius plus the clearance.
    inflation: Vec<(i32, i32)>,
}

impl FrontierMapper {
    pub fn new(lidar: &LidarSpec, robot: &RobotParams, target_radius: f32, params: FrontierParams) -> Self {
        let beams = lidar.beams as usize;
        let k = params.rays_per_beam.max(1);
        // A scan that is not a full circle ends at its last beam: no rays past it.
        let rays = (0..beams)
            .flat_map(|b| {
                let next = if lidar.full_circle || b + 1 < beams { (b + 1) % beams } else { b };
                (0..if next == b { 1 } else { k }).map(move |j| (b, next, j))
            })
            .map(|(b, next, j)| {
                let phi = lidar.beam_angle(b as u32) + lidar.angle_increment * j as f32 / k as f32;
                (Vec2::from_angle(phi), b, if j == 0 { b } else { next })
            })
            .collect();
        let r = ((robot.radius + params.clearance) / params.cell).ceil() as i32;
        let reach = (robot.radius + params.clearance) / params.cell;
        let inflation = (-r..=r).flat_map(|dy| (-r..=r).map(move |dx| (dx, dy))).filter(|&(dx, dy)| ((dx * dx + dy * dy) as f32).sqrt() <= reach).collect();
        let side = (2.0 * params.half_extent / params.cell).ceil() as usize;
        Self { params, rays, range_max: lidar.range_max, target_radius, reach_distance: robot.reach_distance, side, inflation }
    }

    /// The mapper for the lidar, robot and pole of `cfg`, with the default settings.
    pub fn for_sim(cfg: &Config) -> Result<Self> {
        Ok(Self::new(&LidarSpec::from_config(&cfg.lidar)?, &RobotParams::from_config(cfg), cfg.world.target_radius, FrontierParams::default()))
    }

    pub fn new_map(&self) -> FrontierMap {
        let n = self.side * self.side;
        FrontierMap { cells: vec![UNKNOWN; n], near_wall: vec![0; n], target: None, dist: vec![f32::INFINITY; n], prev: vec![u32::MAX; n], touched: Vec::new() }
    }

    /// The cell in column `x`, row `y`, if the map has one.
    fn cell(&self, x: i64, y: i64) -> Option<usize> {
        let side = self.side as i64;
        ((0..side).contains(&x) && (0..side).contains(&y)).then(|| (y * side + x) as usize)
    }

    fn index(&self, q: Vec2) -> Option<usize> {
        // The cell is the floor of `l`; at and above zero a cast truncates to the same integer
        // (NaN to 0, as `floor` then a cast does), and below zero lies off the map. `floor`
        // itself is a libm call on the default x86-64 target, 6 % of a mazes training run.
        let l = (q + self.params.half_extent) / self.params.cell;
        if l.x < 0.0 || l.y < 0.0 {
            return None;
        }
        self.cell(l.x as i64, l.y as i64)
    }

    fn center(&self, i: usize) -> Vec2 {
        Vec2::new((i % self.side) as f32 + 0.5, (i / self.side) as f32 + 0.5) * self.params.cell - self.params.half_extent
    }

    fn mark_occupied(&self, m: &mut FrontierMap, i: usize) {
        if m.cells[i] == OCCUPIED {
            return;
        }
        m.cells[i] = OCCUPIED;
        let (x, y) = ((i % self.side) as i64, (i / self.side) as i64);
        for &(dx, dy) in &self.inflation {
            if let Some(j) = self.cell(x + dx as i64, y + dy as i64) {
                m.near_wall[j] += 1;
            }
        }
    }

    /// The 8 neighbours of cell `i` inside the map with their distance in cells (1 for the
    /// 4 edge neighbours).
    fn neighbours(&self, i: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        let (x, y) = ((i % self.side) as i64, (i / self.side) as i64);
        const D: f32 = std::f32::consts::SQRT_2;
        const STEPS: [(i64, i64, f32); 8] = [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0), (1, 1, D), (1, -1, D), (-1, 1, D), (-1, -1, D)];
        STEPS.iter().filter_map(move |&(dx, dy, l)| self.cell(x + dx, y + dy).map(|j| (j, l)))
    }

    /// A free cell beside unseen space (one of its 4 edge neighbours) that the robot fits into.
    fn is_frontier(&self, m: &FrontierMap, i: usize) -> bool {
        m.cells[i] == FREE && m.near_wall[i] == 0 && self.neighbours(i).any(|(j, l)| l == 1.0 && m.cells[j] == UNKNOWN)
    }

    /// Marks what one scan (`ranges`, `hits` of `B` beams) shows from `pose` (start frame).
    fn insert_scan(&self, m: &mut FrontierMap, pose: Pose, ranges: &[f32], hits: &[u32]) {
        let (origin, rot) = (pose.position, Vec2::from_angle(pose.theta));
        let step = 0.5 * self.params.cell;
        for &(dir_local, a, b) in &self.rays {
            let dir = rot.rotate(dir_local);
            let r = ranges[a].min(ranges[b]);
            let hit = if a == b { hits[a] } else { HitClass::None as u32 };
            let mut t = 0.0;
            while t < r - step {
                if let Some(i) = self.index(origin + dir * t)
                    && m.cells[i] == UNKNOWN
                {
                    m.cells[i] = FREE;
                }
                t += step;
            }
            // The pole stays off the wall map: the robot reaches it before it could touch it,
            // and inflated like a wall it would hide the cells from which it is reached.
            if hit == HitClass::Wall as u32 && r < self.range_max {
                if let Some(i) = self.index(origin + dir * (r + 0.25 * self.params.cell)) {
                    self.mark_occupied(m, i);
                }
            } else if hit == HitClass::Target as u32 && m.target.is_none() {
                m.target = Some(origin + dir * (r + self.target_radius));
            }
        }
    }

    /// One step of the explorer, as it and L3's frontier cue take it: `m` with the scan
    /// (`ranges`, `hits`) from `pose` added, then the first point at least `distance` from
    /// the robot along its shortest known-free path ([`Self::path`]; the path's end if it is
    /// shorter), start frame, and where the path leads; `None` when it knows no path.
    pub fn aim(&self, m: &mut FrontierMap, pose: Pose, ranges: &[f32], hits: &[u32], distance: f32) -> Option<(Vec2, Destination)> {
        self.insert_scan(m, pose, ranges, hits);
        let (path, to) = self.path(m, pose.position)?;
        let point = path.iter().copied().find(|c| c.distance(pose.position) >= distance).unwrap_or_else(|| *path.last().expect("a path has a cell"));
        Some((point, to))
    }

    /// The shortest known-free path from `position` (start frame) to the target once a beam
    /// has returned from it and a free cell within reach of it is known, else to the nearest
    /// frontier: cell centres, start frame, from the robot's cell on; `None` when neither is
    /// known.
    fn path(&self, m: &mut FrontierMap, position: Vec2) -> Option<(Vec<Vec2>, Destination)> {
        // Aim inside the reach circle, so that driving to the goal cell reaches the pole.
        let to_target = match m.target {
            Some(t) => self.dijkstra(m, position, |m, c| m.near_wall[c] == 0 && self.center(c).distance(t) < 0.8 * self.reach_distance),
            None => None,
        };
        let (cells, to) = match to_target {
            Some(cells) => (cells, Destination::Target),
            None => (self.dijkstra(m, position, |m, c| self.is_frontier(m, c))?, Destination::Frontier),
        };
        Some((cells.into_iter().map(|c| self.center(c)).collect(), to))
    }

    /// Dijkstra over free cells from the cell of `position` until a cell `is_goal` accepts is
    /// settled; the path to it, the robot's cell first.
    fn dijkstra(&self, m: &mut FrontierMap, position: Vec2, is_goal: impl Fn(&FrontierMap, usize) -> bool) -> Option<Vec<usize>> {
        for &i in &m.touched {
            m.dist[i as usize] = f32::INFINITY;
            m.prev[i as usize] = u32::MAX;
        }
        m.touched.clear();
        let start = self.index(position)?;
        m.dist[start] = 0.0;
        m.touched.push(start as u32);
        // f32 distances as ordered bits: non-negative floats sort like their bit patterns.
        let mut heap = BinaryHeap::from([Reverse((0u32, start))]);
        while let Some(Reverse((d, i))) = heap.pop() {
            let d = f32::from_bits(d);
            if d > m.dist[i] {
                continue;
            }
            if i != start && is_goal(m, i) {
                let mut path = vec![i];
                while let Some(&last) = path.last().filter(|&&c| c != start) {
                    path.push(m.prev[last] as usize);
                }
                path.reverse();
                return Some(path);
            }
            for (j, l) in self.neighbours(i) {
                if m.cells[j] != FREE {
                    continue;
                }
                let nd = d + l * if m.near_wall[j] > 0 { NEAR_WALL_COST } else { 1.0 };
                if nd < m.dist[j] {
                    if m.dist[j].is_infinite() {
                        m.touched.push(j as u32);
                    }
                    m.dist[j] = nd;
                    m.prev[j] = i as u32;
                    heap.push(Reverse((nd.to_bits(), j)));
                }
            }
        }
        None
    }
}

/// The explorer as a [`Policy`]: one map and odometry pose per env.
pub struct FrontierExplorer {
    mapper: FrontierMapper,
    robot: RobotParams,
    maps: Vec<FrontierMap>,
    /// Per env, the motion since the episode's start: the pose in the start frame.
    poses: Vec<Motion>,
}

impl FrontierExplorer {
    /// The explorer for the lidar, robot and pole of `cfg`, with the default settings.
    pub fn for_sim(cfg: &Config) -> Result<Self> {
        Ok(Self { mapper: FrontierMapper::for_sim(cfg)?, robot: RobotParams::from_config(cfg), maps: Vec::new(), poses: Vec::new() })
    }
}

impl Policy for FrontierExplorer {
    fn name(&self) -> &str {
        "frontier"
    }

    fn begin(&mut self, n: usize) {
        self.maps = (0..n).map(|_| self.mapper.new_map()).collect();
        self.poses = vec![Motion::default(); n];
    }

    fn act(&mut self, obs: &Observations, actions: &mut [Action]) {
        if self.maps.len() != obs.n {
            self.begin(obs.n);
        }
        let (mapper, robot, b) = (&self.mapper, &self.robot, obs.beams);
        (self.maps.par_iter_mut(), self.poses.par_iter(), actions.par_iter_mut()).into_par_iter().enumerate().for_each(|(i, (m, motion, a))| {
            let pose = motion.pose();
            *a = match mapper.aim(m, pose, &obs.ranges[i * b..(i + 1) * b], &obs.hits[i * b..(i + 1) * b], mapper.params.lookahead) {
                Some((aim, _)) => steer(&mapper.params, pose, aim, robot),
                // Nothing left to explore or reach: turn on the spot, which shows more.
                None => Action { v: 0.0, omega: robot.omega_max },
            };
        });
    }

    fn observe(&mut self, out: &StepOutput) {
        for ((m, pose), (info, odo)) in self.maps.iter_mut().zip(&mut self.poses).zip(out.info.iter().zip(out.obs.odometry.chunks(3))) {
            if info.is_some() {
                m.reset();
                *pose = Motion::default();
            } else {
                *pose = pose.then(odo.try_into().expect("3 floats of odometry"));
            }
        }
    }
}

/// `(v, ω)` towards `aim` (start frame): on the spot when it lies far off the heading, else
/// forward, slower the more it must turn.
fn steer(p: &FrontierParams, pose: Pose, aim: Vec2, robot: &RobotParams) -> Action {
    let to = aim - pose.position;
    let error = wrap_angle(to.y.atan2(to.x) - pose.theta);
    let omega = (p.heading_gain * error).clamp(-robot.omega_max, robot.omega_max);
    let v = if error.abs() > p.turn_in_place { 0.0 } else { robot.v_max * (1.0 - error.abs() / p.turn_in_place).max(0.3) };
    Action { v, omega }
}
