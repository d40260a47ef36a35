//! A uniform grid over a world's wall segments: the acceleration structure shared by the
//! lidar (DDA traversal, Amanatides & Woo 1987), the collision check and world generation.
//! Stored as CSR (`cell_start`, `items`) so the same arrays can be uploaded to a GPU.

use bytemuck::Zeroable;
use glam::Vec2;

use super::geometry::{Rect, Segment, point_segment_distance_sq, ray_segment};

#[derive(Debug, Clone)]
pub struct AccelGrid {
    /// World-frame position of the grid's lower-left corner, m.
    pub origin: Vec2,
    /// Side length of one cell, m.
    pub cell: f32,
    pub nx: u32,
    pub ny: u32,
    /// `items[cell_start[c]..cell_start[c + 1]]` are the segments overlapping cell
    /// `c = iy * nx + ix`; length `nx * ny + 1`.
    pub cell_start: Vec<u32>,
    /// Copies of the segments, cell by cell: traversal reads them without indirection.
    pub items: Vec<Segment>,
}

/// Segments touching a cell boundary are registered on both sides of it.
const REGISTER_EPS: f32 = 1e-4;

impl AccelGrid {
    /// Grid over `bounds` (which must contain every segment) with cells of `cell` metres.
    pub fn build(segments: &[Segment], bounds: Rect, cell: f32) -> Self {
        let size = bounds.size();
        let nx = ((size.x / cell).ceil() as u32).max(1);
        let ny = ((size.y / cell).ceil() as u32).max(1);
        let mut grid = AccelGrid { origin: bounds.min, cell, nx, ny, cell_start: Vec::new(), items: Vec::new() };
        let ranges: Vec<_> = segments.iter().map(|s| grid.cell_range(s)).collect();
        let mut counts = vec![0u32; (nx * ny) as usize + 1];
        for &(x0, y0, x1, y1) in &ranges {
            for iy in y0..=y1 {
                for ix in x0..=x1 {
                    counts[(iy * nx + ix) as usize + 1] += 1;
                }
            }
        }
        for i in 1..counts.len() {
            counts[i] += counts[i - 1];
        }
        let mut fill = counts.clone();
        let mut items = vec![Segment::zeroed(); *counts.last().unwrap() as usize];
        for (s, &(x0, y0, x1, y1)) in ranges.iter().enumerate() {
            for iy in y0..=y1 {
                for ix in x0..=x1 {
                    let c = (iy * nx + ix) as usize;
                    items[fill[c] as usize] = segments[s];
                    fill[c] += 1;
                }
            }
        }
        grid.cell_start = counts;
        grid.items = items;
        grid
    }

    /// Inclusive cell index range of the segment's bounding box.
    fn cell_range(&self, s: &Segment) -> (u32, u32, u32, u32) {
        let lo = (s.a.min(s.b) - self.origin - REGISTER_EPS) / self.cell;
        let hi = (s.a.max(s.b) - self.origin + REGISTER_EPS) / self.cell;
        let (cx, cy) = (self.nx as i32 - 1, self.ny as i32 - 1);
        (
            (lo.x.floor() as i32).clamp(0, cx) as u32,
            (lo.y.floor() as i32).clamp(0, cy) as u32,
            (hi.x.floor() as i32).clamp(0, cx) as u32,
            (hi.y.floor() as i32).clamp(0, cy) as u32,
        )
    }

    #[inline]
    fn items_of(&self, ix: u32, iy: u32) -> &[Segment] {
        let c = (iy * self.nx + ix) as usize;
        &self.items[self.cell_start[c] as usize..self.cell_start[c + 1] as usize]
    }

    /// Distance to the closest wall hit along the unit direction `dir` from `origin`, if
    /// closer than `t_max`. Exact: every segment of every traversed cell is intersected
    /// analytically; traversal stops once a hit lies within the current cell.
    pub fn raycast(&self, origin: Vec2, dir: Vec2, t_max: f32) -> Option<f32> {
        let local = (origin - self.origin) / self.cell;
        if local.x < 0.0 || local.y < 0.0 {
            // Every sensing origin lies inside the walls, hence inside the grid.
            return None;
        }
        // Non-negative, so truncation is floor (and avoids a libm call).
        let mut ix = local.x as i32;
        let mut iy = local.y as i32;
        if ix >= self.nx as i32 || iy >= self.ny as i32 {
            return None;
        }
        let step_x = if dir.x > 0.0 { 1 } else { -1 };
        let step_y = if dir.y > 0.0 { 1 } else { -1 };
        let boundary = |i: i32, step: i32, o: f32, d: f32| -> f32 {
            if d == 0.0 {
                f32::INFINITY
            } else {
                let edge = (i + (step > 0) as i32) as f32 * self.cell;
                (edge - o) / d
            }
        };
        let mut t_next_x = boundary(ix, step_x, origin.x - self.origin.x, dir.x);
        let mut t_next_y = boundary(iy, step_y, origin.y - self.origin.y, dir.y);
        let dt_x = if dir.x == 0.0 { f32::INFINITY } else { self.cell / dir.x.abs() };
        let dt_y = if dir.y == 0.0 { f32::INFINITY } else { self.cell / dir.y.abs() };
        let mut best_t = t_max;
        loop {
            for s in self.items_of(ix as u32, iy as u32) {
                if let Some(t) = ray_segment(origin, dir, s) {
                    best_t = best_t.min(t);
                }
            }
            let t_exit = t_next_x.min(t_next_y);
            if best_t <= t_exit {
                break;
            }
            if t_next_x < t_next_y {
                ix += step_x;
                t_next_x += dt_x;
                if ix < 0 || ix >= self.nx as i32 {
                    break;
                }
            } else {
                iy += step_y;
                t_next_y += dt_y;
                if iy < 0 || iy >= self.ny as i32 {
                    break;
                }
            }
        }
        (best_t < t_max).then_some(best_t)
    }

    /// Distance from `p` to the nearest segment, or `r_max` if none is closer.
    pub fn distance_within(&self, p: Vec2, r_max: f32) -> f32 {
        let lo = ((p - r_max - self.origin) / self.cell).floor();
        let hi = ((p + r_max - self.origin) / self.cell).floor();
        let x0 = (lo.x as i32).max(0);
        let y0 = (lo.y as i32).max(0);
        let x1 = (hi.x as i32).min(self.nx as i32 - 1);
        let y1 = (hi.y as i32).min(self.ny as i32 - 1);
        let mut best = r_max * r_max;
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                for s in self.items_of(ix as u32, iy as u32) {
                    best = best.min(point_segment_distance_sq(p, s));
                }
            }
        }
        best.sqrt()
    }
}
