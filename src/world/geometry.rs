//! Planar primitives in the world frame, and the exact queries on them that the lidar,
//! the collision check and the tests share: ray–segment, ray–circle, point–segment.

use bytemuck::{Pod, Zeroable};
use glam::Vec2;

/// A wall surface: a line segment from `a` to `b`, world frame, m. Walls are solid
/// rectangles; each contributes its four sides as segments.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct Segment {
    pub a: Vec2,
    pub b: Vec2,
}

/// An axis-aligned rectangle, world frame, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub min: Vec2,
    pub max: Vec2,
}

impl Rect {
    pub fn new(min: Vec2, max: Vec2) -> Self {
        Self { min: min.min(max), max: min.max(max) }
    }

    pub fn size(&self) -> Vec2 {
        self.max - self.min
    }

    pub fn area(&self) -> f32 {
        let s = self.size();
        s.x * s.y
    }

    pub fn contains(&self, p: Vec2) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }

    /// Euclidean distance from `p` to the rectangle (0 inside).
    pub fn distance(&self, p: Vec2) -> f32 {
        let d = (self.min - p).max(p - self.max).max(Vec2::ZERO);
        d.length()
    }

    /// The four sides, counter-clockwise from the bottom edge (solid on their left).
    pub fn sides(&self) -> [Segment; 4] {
        let (lo, hi) = (self.min, self.max);
        let c = [lo, Vec2::new(hi.x, lo.y), hi, Vec2::new(lo.x, hi.y)];
        [0, 1, 2, 3].map(|i| Segment { a: c[i], b: c[(i + 1) % 4] })
    }

    pub fn union(&self, o: &Rect) -> Rect {
        Rect { min: self.min.min(o.min), max: self.max.max(o.max) }
    }

    pub fn expand(&self, by: f32) -> Rect {
        Rect { min: self.min - Vec2::splat(by), max: self.max + Vec2::splat(by) }
    }
}

/// Squared distance from `p` to the closest point of `s`.
#[inline]
pub fn point_segment_distance_sq(p: Vec2, s: &Segment) -> f32 {
    let e = s.b - s.a;
    let len_sq = e.length_squared();
    let t = if len_sq > 0.0 { ((p - s.a).dot(e) / len_sq).clamp(0.0, 1.0) } else { 0.0 };
    (s.a + e * t - p).length_squared()
}

/// Distance `t >= 0` along the unit direction `dir` from `origin` to `s`, if the ray hits
/// the segment's front: walls are wound counter-clockwise (solid on the left of `a → b`), so
/// a ray from free space meets a wall's front sides first and its back sides, which this
/// skips, only behind them. A ray parallel to the segment grazes it and never hits.
#[inline]
pub fn ray_segment(origin: Vec2, dir: Vec2, s: &Segment) -> Option<f32> {
    let e = s.b - s.a;
    let denom = dir.perp_dot(e);
    if denom >= 0.0 {
        return None;
    }
    let ao = s.a - origin;
    // t = tn / denom >= 0 and u = un / denom in [0, 1], decided before dividing.
    let tn = ao.perp_dot(e);
    let un = ao.perp_dot(dir);
    (tn <= 0.0 && un <= 0.0 && un >= denom).then(|| tn / denom)
}

/// Distance `t >= 0` along the unit direction `dir` from `origin` to the circle's boundary.
/// An origin inside the circle reports 0.
/// Computed in f64: near the tangent the hit distance is ill-conditioned, and f32 would
/// turn the 1e-7 relative error of a 7 m offset into 3e-4 m of range.
#[inline]
pub fn ray_circle(origin: Vec2, dir: Vec2, center: Vec2, radius: f32) -> Option<f32> {
    let oc = origin.as_dvec2() - center.as_dvec2();
    // An f32 unit vector is off unit length by ~1e-7, enough to matter at the tangent.
    let dir = dir.as_dvec2().normalize();
    let r = radius as f64;
    if oc.length_squared() <= r * r {
        return Some(0.0);
    }
    let b = oc.dot(dir);
    if b > 0.0 {
        return None;
    }
    // r² minus the squared distance from the centre to the ray's line.
    let d = oc.perp_dot(dir).abs();
    let disc = (r - d) * (r + d);
    (disc >= 0.0).then(|| (-b - disc.sqrt()) as f32)
}

/// A pose in the world frame: position (m) and heading (rad, counter-clockwise from +x).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    pub position: Vec2,
    pub theta: f32,
}

/// Wraps an angle into [-pi, pi).
#[inline]
pub fn wrap_angle(a: f32) -> f32 {
    let two_pi = std::f32::consts::TAU;
    (a + std::f32::consts::PI).rem_euclid(two_pi) - std::f32::consts::PI
}
