//! `rooms`: one to three rectangular rooms or corridors chained together, each attached to
//! a side of the previous one and joined through a doorway or over their whole shared edge.
//! Side by side rooms, L-shapes and a corridor between two rooms all arise from this.

use glam::Vec2;
use rand::Rng;

use super::Layout;
use super::geometry::Rect;
use crate::config::RoomsConfig;

/// How many placements of a piece are tried before the chain stops shorter.
const PLACEMENT_TRIES: usize = 50;

/// An opening on a wall line: the wall centre line at `at` along axis `axis` (0: x = at,
/// 1: y = at), open over `[from, to]` along the other axis.
struct Opening {
    axis: usize,
    at: f32,
    from: f32,
    to: f32,
}

pub fn generate(cfg: &RoomsConfig, rng: &mut impl Rng) -> Layout {
    let t = cfg.wall_thickness;
    let pieces_wanted = rng.random_range(cfg.pieces_min..=cfg.pieces_max) as usize;
    // Pieces are given by their wall centre-line rectangles.
    let mut pieces = vec![Rect::new(Vec2::ZERO, draw_piece_size(cfg, rng))];
    let mut openings = Vec::new();
    'chain: while pieces.len() < pieces_wanted {
        let prev = *pieces.last().unwrap();
        for _ in 0..PLACEMENT_TRIES {
            let size = draw_piece_size(cfg, rng);
            // Attach along axis 0 (to the right) or 1 (on top); the other axis is `side`.
            let axis = rng.random_range(0..2usize);
            let side = 1 - axis;
            let min_overlap = cfg.door_width_min + 2.0 * t;
            let (p_lo, p_hi) = (prev.min[side], prev.max[side]);
            let (lo, hi) = (p_lo - size[side] + min_overlap, p_hi - min_overlap);
            if lo > hi {
                continue;
            }
            let mut min = Vec2::ZERO;
            min[axis] = prev.max[axis];
            min[side] = rng.random_range(lo..=hi);
            let piece = Rect::new(min, min + size);
            if pieces.iter().any(|q| interiors_overlap(q, &piece)) {
                continue;
            }
            // The shared edge's free span, inside the walls that meet it.
            let from = prev.min[side].max(piece.min[side]) + t / 2.0;
            let to = prev.max[side].min(piece.max[side]) - t / 2.0;
            let (from, to) = if rng.random::<f32>() < cfg.open_junction_probability {
                (from, to)
            } else {
                let width = rng.random_range(cfg.door_width_min..=cfg.door_width_max.min(to - from));
                let start = rng.random_range(from..=to - width);
                (start, start + width)
            };
            openings.push(Opening { axis, at: prev.max[axis], from, to });
            pieces.push(piece);
            continue 'chain;
        }
        break;
    }

    let half = t / 2.0;
    let mut walls = Vec::new();
    for p in &pieces {
        for axis in 0..2 {
            let side = 1 - axis;
            for at in [p.min[axis], p.max[axis]] {
                let cuts: Vec<(f32, f32)> = openings.iter().filter(|o| o.axis == axis && (o.at - at).abs() < 1e-5).map(|o| (o.from, o.to)).collect();
                for (a, b) in subtract((p.min[side] - half, p.max[side] + half), &cuts) {
                    let mut lo = Vec2::ZERO;
                    let mut hi = Vec2::ZERO;
                    lo[axis] = at - half;
                    hi[axis] = at + half;
                    lo[side] = a;
                    hi[side] = b;
                    walls.push(Rect::new(lo, hi));
                }
            }
        }
    }
    let free = pieces.iter().map(|p| p.expand(-half)).collect();
    Layout { walls, free }
}

/// A room (both sides drawn) or a corridor (a width and a length, either orientation).
fn draw_piece_size(cfg: &RoomsConfig, rng: &mut impl Rng) -> Vec2 {
    if rng.random::<f32>() < cfg.corridor_probability {
        let w = rng.random_range(cfg.corridor_width_min..=cfg.corridor_width_max);
        let l = rng.random_range(cfg.corridor_length_min..=cfg.corridor_length_max);
        if rng.random::<bool>() { Vec2::new(l, w) } else { Vec2::new(w, l) }
    } else {
        Vec2::new(rng.random_range(cfg.room_size_min..=cfg.room_size_max), rng.random_range(cfg.room_size_min..=cfg.room_size_max))
    }
}

fn interiors_overlap(a: &Rect, b: &Rect) -> bool {
    const EPS: f32 = 1e-4;
    a.min.x < b.max.x - EPS && b.min.x < a.max.x - EPS && a.min.y < b.max.y - EPS && b.min.y < a.max.y - EPS
}

/// `span` minus the union of `cuts`, as sorted intervals longer than a micrometre.
fn subtract(span: (f32, f32), cuts: &[(f32, f32)]) -> Vec<(f32, f32)> {
    let mut cuts = cuts.to_vec();
    cuts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = Vec::new();
    let mut cursor = span.0;
    for (a, b) in cuts {
        if a > cursor {
            out.push((cursor, a.min(span.1)));
        }
        cursor = cursor.max(b);
    }
    if cursor < span.1 {
        out.push((cursor, span.1));
    }
    out.retain(|(a, b)| b - a > 1e-6);
    out
}
