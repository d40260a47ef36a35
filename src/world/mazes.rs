//! `mazes`: a perfect maze carved by a randomised depth-first search on a fixed grid of
//! cells, optionally with a few extra walls removed to create loops.

use glam::Vec2;
use rand::Rng;
use rand::seq::IndexedRandom;

use super::Layout;
use super::geometry::Rect;
use crate::config::MazeConfig;

pub fn generate(cfg: &MazeConfig, rng: &mut impl Rng) -> Layout {
    let (cx, cy) = (cfg.cells_x as usize, cfg.cells_y as usize);
    // horizontal[j][i]: wall on the line y = j, spanning cell column i (j in 0..=cy).
    let mut horizontal = vec![vec![true; cx]; cy + 1];
    // vertical[j][i]: wall on the line x = i, spanning cell row j (i in 0..=cx).
    let mut vertical = vec![vec![true; cx + 1]; cy];
    let mut visited = vec![vec![false; cx]; cy];
    let start = (rng.random_range(0..cx), rng.random_range(0..cy));
    let mut stack = vec![start];
    visited[start.1][start.0] = true;
    while let Some(&(x, y)) = stack.last() {
        let mut next = Vec::with_capacity(4);
        if x + 1 < cx && !visited[y][x + 1] {
            next.push((x + 1, y));
        }
        if x > 0 && !visited[y][x - 1] {
            next.push((x - 1, y));
        }
        if y + 1 < cy && !visited[y + 1][x] {
            next.push((x, y + 1));
        }
        if y > 0 && !visited[y - 1][x] {
            next.push((x, y - 1));
        }
        let Some(&(nx, ny)) = next.choose(rng) else {
            stack.pop();
            continue;
        };
        remove_between(&mut horizontal, &mut vertical, (x, y), (nx, ny));
        visited[ny][nx] = true;
        stack.push((nx, ny));
    }
    for _ in 0..cfg.extra_openings {
        let mut interior: Vec<(bool, usize, usize)> = Vec::new();
        for (j, row) in horizontal.iter().enumerate().take(cy).skip(1) {
            interior.extend(row.iter().enumerate().filter(|(_, w)| **w).map(|(i, _)| (true, i, j)));
        }
        for (j, row) in vertical.iter().enumerate() {
            interior.extend(row.iter().enumerate().take(cx).skip(1).filter(|(_, w)| **w).map(|(i, _)| (false, i, j)));
        }
        let Some(&(is_h, i, j)) = interior.choose(rng) else { break };
        if is_h {
            horizontal[j][i] = false;
        } else {
            vertical[j][i] = false;
        }
    }

    let s = cfg.cell_size;
    let half = cfg.wall_thickness / 2.0;
    let mut walls = Vec::new();
    // Consecutive wall pieces on one line merge into one box: fewer segments to raycast.
    for (j, row) in horizontal.iter().enumerate() {
        for (i0, i1) in runs(row) {
            let y = j as f32 * s;
            walls.push(Rect::new(Vec2::new(i0 as f32 * s - half, y - half), Vec2::new(i1 as f32 * s + half, y + half)));
        }
    }
    for i in 0..=cx {
        let column: Vec<bool> = vertical.iter().map(|row| row[i]).collect();
        for (j0, j1) in runs(&column) {
            let x = i as f32 * s;
            walls.push(Rect::new(Vec2::new(x - half, j0 as f32 * s - half), Vec2::new(x + half, j1 as f32 * s + half)));
        }
    }
    let free = vec![Rect::new(Vec2::splat(half), Vec2::new(cx as f32 * s - half, cy as f32 * s - half))];
    Layout { walls, free }
}

fn remove_between(h: &mut [Vec<bool>], v: &mut [Vec<bool>], (x, y): (usize, usize), (nx, ny): (usize, usize)) {
    if nx > x {
        v[y][nx] = false;
    } else if nx < x {
        v[y][x] = false;
    } else if ny > y {
        h[ny][x] = false;
    } else {
        h[y][x] = false;
    }
}

/// Half-open index runs `[start, end)` of consecutive `true` entries.
fn runs(line: &[bool]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, &w) in line.iter().chain(std::iter::once(&false)).enumerate() {
        match (w, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push((s, i));
                start = None;
            }
            _ => {}
        }
    }
    out
}
