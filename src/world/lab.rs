//! `lab`: one rectangular room with fixed obstacles, the shape of the authors' lab room in
//! which the paper's §4.3 evaluates transfer (its Fig. 5). The same every episode; only the
//! robot's start and the target are drawn.

use glam::Vec2;

use super::Layout;
use super::geometry::Rect;
use crate::config::LabConfig;

pub fn generate(cfg: &LabConfig) -> Layout {
    let (w, d, t) = (cfg.width, cfg.depth, cfg.wall_thickness);
    let half = t / 2.0;
    // The outer walls on the centre-line rectangle [0, w] × [0, d], closed at the corners.
    let mut walls = vec![
        Rect::new(Vec2::new(-half, -half), Vec2::new(w + half, half)),
        Rect::new(Vec2::new(-half, d - half), Vec2::new(w + half, d + half)),
        Rect::new(Vec2::new(-half, -half), Vec2::new(half, d + half)),
        Rect::new(Vec2::new(w - half, -half), Vec2::new(w + half, d + half)),
    ];
    walls.extend(cfg.obstacles.iter().map(|o| Rect::new(Vec2::new(o[0], o[1]), Vec2::new(o[2], o[3]))));
    let free = vec![Rect::new(Vec2::splat(half), Vec2::new(w - half, d - half))];
    Layout { walls, free }
}
