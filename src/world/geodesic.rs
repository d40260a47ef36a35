//! Geodesic distances: 8-connected Dijkstra on a raster of `CELL`-metre cells whose
//! obstacles are the walls (and optionally the pole) inflated by the robot's radius.
//! Gives SPL's shortest path `l_i` and bounds the curriculum's start–target distance.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use glam::Vec2;

use super::World;

/// Raster cell size, m.
pub const CELL: f32 = 0.05;

/// Free/blocked cells over a world's bounds; a cell is blocked when its centre is closer
/// than the robot's radius to a wall (or to the pole's surface).
pub struct Raster {
    pub origin: Vec2,
    pub cell: f32,
    pub nx: usize,
    pub ny: usize,
    pub blocked: Vec<bool>,
}

impl Raster {
    pub fn inflated(world: &World, robot_radius: f32, include_target: bool) -> Raster {
        let origin = world.bounds.min;
        let size = world.bounds.size();
        let nx = (size.x / CELL).ceil() as usize;
        let ny = (size.y / CELL).ceil() as usize;
        let mut r = Raster { origin, cell: CELL, nx, ny, blocked: vec![false; nx * ny] };
        for w in &world.walls {
            r.block_where(w.expand(robot_radius), |c| w.distance(c) < robot_radius);
        }
        if include_target {
            let reach = robot_radius + world.target_radius;
            let t = world.target;
            let bbox = super::geometry::Rect::new(t - reach, t + reach);
            r.block_where(bbox, |c| c.distance(t) < reach);
        }
        r
    }

    fn block_where(&mut self, bbox: super::geometry::Rect, blocked: impl Fn(Vec2) -> bool) {
        let (x0, y0) = self.clamped_index(bbox.min);
        let (x1, y1) = self.clamped_index(bbox.max);
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                if blocked(self.center(ix, iy)) {
                    self.blocked[iy * self.nx + ix] = true;
                }
            }
        }
    }

    fn clamped_index(&self, p: Vec2) -> (usize, usize) {
        let l = ((p - self.origin) / self.cell).floor();
        ((l.x.max(0.0) as usize).min(self.nx - 1), (l.y.max(0.0) as usize).min(self.ny - 1))
    }

    #[inline]
    pub fn center(&self, ix: usize, iy: usize) -> Vec2 {
        self.origin + (Vec2::new(ix as f32, iy as f32) + 0.5) * self.cell
    }

    /// Index of the free cell containing `p`, if any.
    pub fn free_index(&self, p: Vec2) -> Option<usize> {
        let l = ((p - self.origin) / self.cell).floor();
        if l.x < 0.0 || l.y < 0.0 || l.x as usize >= self.nx || l.y as usize >= self.ny {
            return None;
        }
        let i = l.y as usize * self.nx + l.x as usize;
        (!self.blocked[i]).then_some(i)
    }

    /// Indices of free cells whose centres lie within `radius` of `p`.
    fn free_cells_within(&self, p: Vec2, radius: f32) -> impl Iterator<Item = usize> + '_ {
        let (x0, y0) = self.clamped_index(p - radius);
        let (x1, y1) = self.clamped_index(p + radius);
        (y0..=y1).flat_map(move |iy| (x0..=x1).map(move |ix| (ix, iy))).filter_map(move |(ix, iy)| {
            let i = iy * self.nx + ix;
            (!self.blocked[i] && self.center(ix, iy).distance(p) <= radius).then_some(i)
        })
    }
}

/// The 8-connected moves out of cell `i` with their lengths; a diagonal move needs both
/// orthogonal neighbours free, so paths never cut a wall's corner. Moves are symmetric, so
/// they also lead back along a shortest path ([`shortest_path_points`]).
fn moves(raster: &Raster, i: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
    let (nx, ny) = (raster.nx as isize, raster.ny as isize);
    let straight = raster.cell;
    let diagonal = raster.cell * std::f32::consts::SQRT_2;
    let (ix, iy) = ((i % raster.nx) as isize, (i / raster.nx) as isize);
    [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)].into_iter().filter_map(move |(dx, dy)| {
        let (jx, jy) = (ix + dx, iy + dy);
        if jx < 0 || jy < 0 || jx >= nx || jy >= ny {
            return None;
        }
        let j = (jy * nx + jx) as usize;
        if raster.blocked[j] {
            return None;
        }
        let diag = dx != 0 && dy != 0;
        if diag && (raster.blocked[(iy * nx + jx) as usize] || raster.blocked[(jy * nx + ix) as usize]) {
            return None;
        }
        Some((j, if diag { diagonal } else { straight }))
    })
}

/// Dijkstra from the cell containing `start`, expanding nodes up to distance `limit`, until
/// `stop(cell)` holds for a settled cell. Returns the distance field (`INFINITY` where not
/// reached) and the first stopping cell with its distance.
fn dijkstra(raster: &Raster, start: Vec2, limit: f32, mut stop: impl FnMut(usize) -> bool) -> (Vec<f32>, Option<(usize, f32)>) {
    let mut dist = vec![f32::INFINITY; raster.blocked.len()];
    let Some(s) = raster.free_index(start) else { return (dist, None) };
    let mut settled = vec![false; dist.len()];
    let mut heap = BinaryHeap::new();
    dist[s] = 0.0;
    // Non-negative f32 bit patterns order like the floats.
    heap.push(Reverse((0u32, s as u32)));
    while let Some(Reverse((d_bits, i))) = heap.pop() {
        let i = i as usize;
        if settled[i] {
            continue;
        }
        settled[i] = true;
        let d = f32::from_bits(d_bits);
        if stop(i) {
            return (dist, Some((i, d)));
        }
        for (j, w) in moves(raster, i) {
            let nd = d + w;
            if nd < dist[j] && nd <= limit {
                dist[j] = nd;
                heap.push(Reverse((nd.to_bits(), j as u32)));
            }
        }
    }
    (dist, None)
}

/// Geodesic distance from `start` to every free cell, up to `limit` metres.
pub fn distance_field(raster: &Raster, start: Vec2, limit: f32) -> Vec<f32> {
    dijkstra(raster, start, limit, |_| false).0
}

/// Shortest distance in `field` to any free cell within `reach_distance` of `target`.
pub fn distance_to_reach(raster: &Raster, field: &[f32], target: Vec2, reach_distance: f32) -> Option<f32> {
    raster.free_cells_within(target, reach_distance).map(|i| field[i]).filter(|d| d.is_finite()).reduce(f32::min)
}

/// SPL's `l_i`: the geodesic length from the world's start to the reach radius around the
/// target, for a robot of `robot_radius`; `None` when no collision-free path exists.
pub fn shortest_path(world: &World, robot_radius: f32, reach_distance: f32) -> Option<f32> {
    search_to_reach(world, robot_radius, reach_distance).map(|(_, _, (_, d))| d)
}

/// The path whose length [`shortest_path`] gives, for figures: the start, then the centres of
/// the raster cells it crosses up to the first one within the reach radius.
pub fn shortest_path_points(world: &World, robot_radius: f32, reach_distance: f32) -> Option<Vec<Vec2>> {
    let (raster, dist, (goal, _)) = search_to_reach(world, robot_radius, reach_distance)?;
    let mut cells = vec![goal];
    let mut i = goal;
    // Back from the goal, each step to the neighbour a shortest path came from: the one whose
    // distance plus the move is least (cells Dijkstra did not settle are never below it).
    while dist[i] > 0.0 {
        let (j, via) = moves(&raster, i).map(|(j, w)| (j, dist[j] + w)).min_by(|a, b| a.1.total_cmp(&b.1))?;
        if !via.is_finite() || dist[j] >= dist[i] {
            return None;
        }
        cells.push(j);
        i = j;
    }
    cells.reverse();
    let mut points: Vec<Vec2> = cells.into_iter().map(|c| raster.center(c % raster.nx, c / raster.nx)).collect();
    points[0] = world.start.position;
    Some(points)
}

/// Dijkstra from the world's start to the reach radius around the target: the raster, the
/// distance field and the first cell reached with its distance.
fn search_to_reach(world: &World, robot_radius: f32, reach_distance: f32) -> Option<(Raster, Vec<f32>, (usize, f32))> {
    let raster = Raster::inflated(world, robot_radius, true);
    let mut goal = vec![false; raster.blocked.len()];
    for i in raster.free_cells_within(world.target, reach_distance) {
        goal[i] = true;
    }
    let (dist, reached) = dijkstra(&raster, world.start.position, f32::INFINITY, |i| goal[i]);
    Some((raster, dist, reached?))
}
