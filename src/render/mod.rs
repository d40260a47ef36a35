//! Headless PNG pictures: a world from above with walls, target, start and trajectory (with
//! the hierarchy's goals as green markers and subgoals as small dots, as in the paper's
//! Fig. 1 and 3), and optionally the robot-centric far and near grids of the last step beside
//! it ([`save_episode`]: `eval --png`, `eval --failures`, `render --grids`); grids beside their VAE
//! reconstructions ([`reconstructions`]); learning curves ([`chart`]); paper figures of
//! an episode as PNG or SVG ([`figure`]) and its animation ([`animation`]).

pub mod animation;
pub mod chart;
pub mod figure;
pub mod reconstructions;
mod typeset;

use std::path::Path;

use anyhow::{Context, Result};
use glam::Vec2;
use image::{Rgb, RgbImage};

use crate::fsutil::write_atomic;
use crate::sim::sensor::{GRID_CHANNELS, GridSpec, OCCUPIED, UNKNOWN};
use crate::world::World;
use crate::world::geometry::{Pose, Rect};

/// Pixels per metre of the map.
const SCALE: f32 = 40.0;
/// Border around the map and between panels, px.
const MARGIN: u32 = 16;
/// Side of each grid panel, px.
const GRID_PANEL: u32 = 256;

const BACKGROUND: Rgb<u8> = Rgb([235, 235, 235]);
const FLOOR: Rgb<u8> = Rgb([255, 255, 255]);
const WALL: Rgb<u8> = Rgb([60, 60, 60]);
const TARGET: Rgb<u8> = Rgb([220, 30, 30]);
const REACH: Rgb<u8> = Rgb([240, 150, 150]);
const START: Rgb<u8> = Rgb([20, 160, 60]);
const PATH: Rgb<u8> = Rgb([30, 90, 220]);
const GOAL: Rgb<u8> = Rgb([20, 170, 40]);
const SUBGOAL: Rgb<u8> = Rgb([240, 140, 0]);
const GRID_FREE: Rgb<u8> = Rgb([255, 255, 255]);
const GRID_UNKNOWN: Rgb<u8> = Rgb([170, 170, 170]);
const GRID_OCCUPIED: Rgb<u8> = Rgb([0, 0, 0]);

/// The last step's grids, `[2, H, W]` each, to draw beside the map.
pub struct GridPanels<'a> {
    pub far: (&'a [f32], GridSpec),
    pub near: (&'a [f32], GridSpec),
}

/// Everything one episode picture shows.
pub struct EpisodePicture<'a> {
    pub world: &'a World,
    /// Robot positions, world frame.
    pub trajectory: &'a [Vec2],
    /// Goals and subgoals, world frame.
    pub markers: &'a [crate::agent::Marker],
    pub robot_radius: f32,
    pub reach_distance: f32,
    pub grids: Option<GridPanels<'a>>,
}

/// Maps world coordinates onto the map panel.
struct MapFrame {
    bounds: Rect,
}

impl MapFrame {
    fn px(&self, p: Vec2) -> Vec2 {
        Vec2::new(MARGIN as f32 + (p.x - self.bounds.min.x) * SCALE, MARGIN as f32 + (self.bounds.max.y - p.y) * SCALE)
    }
}

pub fn draw_episode(pic: &EpisodePicture) -> RgbImage {
    let bounds = pic.world.bounds;
    let map_w = (bounds.size().x * SCALE).ceil() as u32;
    let map_h = (bounds.size().y * SCALE).ceil() as u32;
    let (panel_w, panel_h) = if pic.grids.is_some() { (GRID_PANEL + MARGIN, 2 * GRID_PANEL + MARGIN) } else { (0, 0) };
    let width = map_w + 2 * MARGIN + panel_w;
    let height = map_h.max(panel_h) + 2 * MARGIN;
    let mut img = RgbImage::from_pixel(width, height, BACKGROUND);
    let frame = MapFrame { bounds };
    for r in &pic.world.free {
        fill_rect(&mut img, frame.px(Vec2::new(r.min.x, r.max.y)), frame.px(Vec2::new(r.max.x, r.min.y)), FLOOR);
    }
    for w in &pic.world.walls {
        fill_rect(&mut img, frame.px(Vec2::new(w.min.x, w.max.y)), frame.px(Vec2::new(w.max.x, w.min.y)), WALL);
    }
    let target = frame.px(pic.world.target);
    ring(&mut img, target, pic.reach_distance * SCALE, 1.0, REACH);
    disc(&mut img, target, (pic.world.target_radius * SCALE).max(2.0), TARGET);
    for pair in pic.trajectory.windows(2) {
        line(&mut img, frame.px(pair[0]), frame.px(pair[1]), 1.5, PATH);
    }
    for m in pic.markers.iter().filter(|m| !m.goal) {
        disc(&mut img, frame.px(m.position), 1.5, SUBGOAL);
    }
    for m in pic.markers.iter().filter(|m| m.goal) {
        disc(&mut img, frame.px(m.position), 4.0, GOAL);
    }
    draw_robot(&mut img, &frame, pic.world.start, pic.robot_radius, START);
    if let Some(&last) = pic.trajectory.last() {
        ring(&mut img, frame.px(last), pic.robot_radius * SCALE, 1.5, PATH);
    }
    if let Some(g) = &pic.grids {
        let x0 = map_w + 2 * MARGIN;
        draw_grid(&mut img, g.far.0, g.far.1.size, GRID_PANEL, x0, MARGIN);
        draw_grid(&mut img, g.near.0, g.near.1.size, GRID_PANEL, x0, 2 * MARGIN + GRID_PANEL);
    }
    img
}

/// Draws and writes the picture atomically as PNG.
pub fn save_episode(pic: &EpisodePicture, path: &Path) -> Result<()> {
    save_png(&draw_episode(pic), path)
}

/// Writes `img` as PNG to `path`, atomically.
pub(crate) fn save_png(img: &RgbImage, path: &Path) -> Result<()> {
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png).context("encoding PNG")?;
    write_atomic(path, &bytes)
}

fn draw_robot(img: &mut RgbImage, frame: &MapFrame, pose: Pose, radius: f32, color: Rgb<u8>) {
    let c = frame.px(pose.position);
    ring(img, c, radius * SCALE, 1.5, color);
    let tip = frame.px(pose.position + Vec2::from_angle(pose.theta) * radius);
    line(img, c, tip, 1.5, color);
}

/// The colour of cell `i` of a `[2, size, size]` grid of `cells` cells a channel: the target
/// over occupancy.
fn cell_color(grid: &[f32], cells: usize, i: usize) -> Rgb<u8> {
    let occ = grid[i];
    if grid[cells + i] > 0.5 {
        TARGET
    } else if occ >= OCCUPIED {
        GRID_OCCUPIED
    } else if occ >= UNKNOWN {
        GRID_UNKNOWN
    } else {
        GRID_FREE
    }
}

/// A `[2, H, W]` grid as a `GRID_PANEL`-pixel square, robot in the centre facing right.
/// Draws `grid` (`[2, size, size]`) as a `panel`-pixel square with its top-left at `x0, y0`.
fn draw_grid(img: &mut RgbImage, grid: &[f32], size: u32, panel: u32, x0: u32, y0: u32) {
    let n = size as usize;
    let cells = n * n;
    debug_assert_eq!(grid.len(), GRID_CHANNELS * cells);
    let px = panel as f32 / n as f32;
    for row in 0..n {
        for col in 0..n {
            let color = cell_color(grid, cells, row * n + col);
            let a = Vec2::new(x0 as f32 + col as f32 * px, y0 as f32 + row as f32 * px);
            fill_rect(img, a, a + px, color);
        }
    }
    let centre = Vec2::new(x0 as f32, y0 as f32) + panel as f32 / 2.0;
    disc(img, centre, 3.0, START);
    line(img, centre, centre + Vec2::new(8.0, 0.0), 1.0, START);
}

pub(crate) fn put(img: &mut RgbImage, x: i64, y: i64, color: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, color);
    }
}

/// Pixels whose centres lie in the box from `a` (top left) to `b` (bottom right).
fn fill_rect(img: &mut RgbImage, a: Vec2, b: Vec2, color: Rgb<u8>) {
    for y in (a.y.round() as i64)..(b.y.round() as i64).max(a.y.round() as i64 + 1) {
        for x in (a.x.round() as i64)..(b.x.round() as i64).max(a.x.round() as i64 + 1) {
            put(img, x, y, color);
        }
    }
}

fn disc(img: &mut RgbImage, c: Vec2, r: f32, color: Rgb<u8>) {
    ring(img, c, r / 2.0, r / 2.0, color);
}

/// Pixels within `half_width` of the circle of radius `r` around `c`.
fn ring(img: &mut RgbImage, c: Vec2, r: f32, half_width: f32, color: Rgb<u8>) {
    let outer = r + half_width;
    for y in (c.y - outer).floor() as i64..=(c.y + outer).ceil() as i64 {
        for x in (c.x - outer).floor() as i64..=(c.x + outer).ceil() as i64 {
            let d = Vec2::new(x as f32 + 0.5, y as f32 + 0.5).distance(c);
            if (d - r).abs() <= half_width {
                put(img, x, y, color);
            }
        }
    }
}

/// Pixels within `half_width` of the segment from `a` to `b`.
pub(crate) fn line(img: &mut RgbImage, a: Vec2, b: Vec2, half_width: f32, color: Rgb<u8>) {
    let lo = a.min(b) - half_width;
    let hi = a.max(b) + half_width;
    let e = b - a;
    let len_sq = e.length_squared().max(1e-12);
    for y in lo.y.floor() as i64..=hi.y.ceil() as i64 {
        for x in lo.x.floor() as i64..=hi.x.ceil() as i64 {
            let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
            let t = ((p - a).dot(e) / len_sq).clamp(0.0, 1.0);
            if (a + e * t).distance(p) <= half_width {
                put(img, x, y, color);
            }
        }
    }
}
