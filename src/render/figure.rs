//! Paper figures of one episode, like Habitat's and NavRep's top-down maps: walls, start,
//! target with its reach radius, the path driven, SPL's geodesic shortest path dashed, L3's
//! goals and L2's subgoals, the lidar scan at a few steps, a cross where the robot collided, a
//! 1 m scale bar, a legend and a caption line. Drawn with plotters into a PNG (its bitmap
//! backend) or an SVG, the text in the embedded Ubuntu font so that no system font is needed;
//! [`super::animation`] animates the same drawing.

use std::path::Path;

use anyhow::{Result, anyhow};
use glam::Vec2;
use image::RgbImage;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::typeset::{FONT, bitmap, register_font, text_width};
use crate::eval::RecordedEpisode;
use crate::fsutil::write_atomic;
use crate::sim::sensor::{HitClass, LidarSpec};
use crate::world::geometry::Rect;

/// One episode and what its figure says about it.
pub struct Figure<'a> {
    pub episode: &'a RecordedEpisode,
    pub lidar: &'a LidarSpec,
    pub robot_radius: f32,
    pub reach_distance: f32,
    /// SPL's geodesic shortest path, world frame
    /// ([`crate::world::geodesic::shortest_path_points`]).
    pub geodesic: Option<Vec<Vec2>>,
    /// The line above the map: run, world, seed, outcome, steps, lengths, SPL.
    pub caption: String,
    /// The positions of the trajectory whose scans the still figure draws (those recorded).
    pub scan_at: Vec<usize>,
}

/// Text sizes as plotters reads them: 1.24 times the em, px.
const TEXT: f64 = 21.0;
const CAPTION_TEXT: f64 = 22.5;

/// The palette: Okabe and Ito's colours where they are distinct enough, so that the figures read
/// for colour-blind readers too.
pub const OUTSIDE: RGBColor = RGBColor(226, 226, 226);
pub const FLOOR: RGBColor = RGBColor(255, 255, 255);
pub const WALL: RGBColor = RGBColor(64, 64, 64);
pub const INK: RGBColor = RGBColor(25, 25, 25);
pub const START: RGBColor = RGBColor(0, 158, 115);
pub const TARGET: RGBColor = RGBColor(213, 0, 0);
pub const REACH: RGBColor = RGBColor(240, 150, 150);
pub const PATH: RGBColor = RGBColor(0, 114, 178);
pub const GEODESIC: RGBColor = RGBColor(70, 70, 70);
pub const GOAL: RGBColor = RGBColor(136, 46, 180);
pub const SUBGOAL: RGBColor = RGBColor(240, 150, 0);
pub const SUBGOAL_EDGE: RGBColor = RGBColor(150, 80, 0);
pub const SCAN: RGBColor = RGBColor(86, 180, 233);
pub const SCAN_POSE: RGBColor = RGBColor(30, 110, 160);
/// Pure black is drawn by nothing else, so a cross is found by its colour alone.
pub const COLLISION: RGBColor = RGBColor(0, 0, 0);

const MARGIN: i32 = 20;
const CAPTION_H: i32 = 44;
const LEGEND_W: i32 = 270;
const ROW: i32 = 30;
const MIN_WIDTH: u32 = 800;
/// The box the still figure's map is fitted into, px.
pub(crate) const STILL_MAP: (f32, f32) = (960.0, 700.0);

/// Where a picture of a figure puts things.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    bounds: Rect,
    /// px per m.
    scale: f32,
    map_h: i32,
    legend_x: i32,
    pub width: u32,
    pub height: u32,
}

impl Layout {
    /// The world's bounds fitted into `map_box` (px), with the legend's `rows` beside it and
    /// `caption` above.
    pub(crate) fn new(bounds: Rect, map_box: (f32, f32), rows: usize, caption: &str) -> Self {
        let size = bounds.size();
        let scale = (map_box.0 / size.x).min(map_box.1 / size.y);
        let (map_w, map_h) = ((size.x * scale).round() as i32, (size.y * scale).round() as i32);
        let legend_x = 2 * MARGIN + map_w;
        let caption_w = text_width(caption, CAPTION_TEXT).ceil() as i32 + 2 * MARGIN;
        let width = ((legend_x + LEGEND_W + MARGIN).max(caption_w) as u32).max(MIN_WIDTH);
        let height = (CAPTION_H + map_h.max(rows as i32 * ROW) + MARGIN) as u32;
        Self { bounds, scale, map_h, legend_x, width, height }
    }

    pub(crate) fn px(&self, p: Vec2) -> (i32, i32) {
        let d = (p - self.bounds.min) * self.scale;
        (MARGIN + d.x.round() as i32, CAPTION_H + self.map_h - d.y.round() as i32)
    }

    fn len(&self, metres: f32) -> i32 {
        (metres * self.scale).round() as i32
    }
}

/// What one picture of a figure shows: the episode up to trajectory position `upto`, with the
/// scans at `scans`.
pub(crate) struct View<'a> {
    pub upto: usize,
    pub scans: &'a [usize],
    pub layout: Layout,
    /// A frame of an animation: the markers issued by then, the robot where it is.
    pub animated: bool,
}

/// A legend entry.
#[derive(Debug, Clone, PartialEq)]
enum Entry {
    Start,
    Target,
    Path,
    Geodesic,
    Goals,
    Subgoals,
    Scan(String),
    Collision,
}

impl Entry {
    fn label(&self) -> String {
        match self {
            Entry::Start => "start".into(),
            Entry::Target => "target, reach radius".into(),
            Entry::Path => "path driven".into(),
            Entry::Geodesic => "geodesic shortest path".into(),
            Entry::Goals => "L3 goals".into(),
            Entry::Subgoals => "L2 subgoals".into(),
            Entry::Scan(steps) => format!("lidar scan, {steps}"),
            Entry::Collision => "collision".into(),
        }
    }
}

impl Figure<'_> {
    /// How many markers the view shows: those issued by its last position in an animation.
    fn markers_shown(&self, view: &View) -> usize {
        let ep = self.episode;
        match ep.scans.get(view.upto) {
            Some(scan) if view.animated => scan.markers.min(ep.markers.len()),
            _ => ep.markers.len(),
        }
    }

    fn collisions_shown<'v>(&'v self, view: &'v View) -> impl Iterator<Item = usize> + 'v {
        self.episode.collisions.iter().copied().filter(move |&k| k <= view.upto)
    }

    /// The legend of `view`: only what it shows.
    fn legend(&self, view: &View) -> Vec<Entry> {
        let markers = &self.episode.markers[..self.markers_shown(view)];
        let mut entries = vec![Entry::Start, Entry::Target, Entry::Path];
        if self.geodesic.is_some() {
            entries.push(Entry::Geodesic);
        }
        if markers.iter().any(|m| m.goal) {
            entries.push(Entry::Goals);
        }
        if markers.iter().any(|m| !m.goal) {
            entries.push(Entry::Subgoals);
        }
        let scans: Vec<String> = view.scans.iter().filter(|&&k| k < self.episode.scans.len()).map(|k| k.to_string()).collect();
        if !scans.is_empty() {
            let s = if scans.len() == 1 { "" } else { "s" };
            entries.push(Entry::Scan(format!("step{s} {}", scans.join(", "))));
        }
        if self.collisions_shown(view).next().is_some() {
            entries.push(Entry::Collision);
        }
        entries
    }

    /// The still figure's view: the whole episode, scans at `scan_at`.
    fn still(&self) -> View<'_> {
        let layout = |rows| Layout::new(self.episode.world.bounds, STILL_MAP, rows, &self.caption);
        let rows = self.legend(&View { upto: self.last(), scans: &self.scan_at, layout: layout(0), animated: false }).len();
        View { upto: self.last(), scans: &self.scan_at, layout: layout(rows), animated: false }
    }

    /// The last position of the trajectory.
    pub(crate) fn last(&self) -> usize {
        self.episode.trajectory.len().saturating_sub(1)
    }

    /// Where world point `p` lands in the still figure's pixels (PNG and SVG alike).
    pub fn pixel(&self, p: Vec2) -> (i32, i32) {
        self.still().layout.px(p)
    }

    /// The still figure as pixels.
    pub fn draw_rgb(&self) -> Result<RgbImage> {
        self.rgb(&self.still())
    }

    /// `view` as pixels.
    pub(crate) fn rgb(&self, view: &View) -> Result<RgbImage> {
        bitmap((view.layout.width, view.layout.height), |root| self.draw(root, view).map_err(|e| anyhow!("drawing the figure: {e}")))
    }

    /// The still figure as an SVG document.
    pub fn svg(&self) -> Result<String> {
        register_font();
        let view = self.still();
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (view.layout.width, view.layout.height)).into_drawing_area();
            self.draw(&root, &view).map_err(|e| anyhow!("drawing the figure: {e}"))?;
            root.present().map_err(|e| anyhow!("drawing the figure: {e}"))?;
        }
        Ok(text)
    }

    /// Writes the still figure to `path`, atomically: SVG where its extension is `svg`, PNG
    /// otherwise.
    pub fn save(&self, path: &Path) -> Result<()> {
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("svg")) {
            write_atomic(path, self.svg()?.as_bytes())
        } else {
            super::save_png(&self.draw_rgb()?, path)
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, view: &View) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let caption = TextStyle::from((FONT, CAPTION_TEXT).into_font()).color(&INK).pos(Pos::new(HPos::Left, VPos::Center));
        root.draw_text(&self.caption, &caption, (MARGIN, CAPTION_H / 2))?;
        self.draw_world(root, &view.layout)?;
        for &k in view.scans.iter().filter(|&&k| k < self.episode.scans.len()) {
            self.draw_scan(root, &view.layout, k)?;
        }
        self.draw_paths(root, view)?;
        self.draw_markers(root, view)?;
        for k in self.collisions_shown(view) {
            cross(root, view.layout.px(self.episode.trajectory[k]))?;
        }
        scale_bar(root, &view.layout)?;
        self.draw_legend(root, view)
    }

    fn draw_world<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, l: &Layout) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let world = &self.episode.world;
        let rect = |r: &Rect| [l.px(Vec2::new(r.min.x, r.max.y)), l.px(Vec2::new(r.max.x, r.min.y))];
        root.draw(&Rectangle::new(rect(&world.bounds), OUTSIDE.filled()))?;
        for r in &world.free {
            root.draw(&Rectangle::new(rect(r), FLOOR.filled()))?;
        }
        for w in &world.walls {
            root.draw(&Rectangle::new(rect(w), WALL.filled()))?;
        }
        Ok(())
    }

    /// The scan at trajectory position `k`: the area it saw lit, its returns as dots (the
    /// target's in the target's colour) and the robot where it took it.
    fn draw_scan<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, l: &Layout, k: usize) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let ep = self.episode;
        let scan = &ep.scans[k];
        let (origin, heading) = (ep.trajectory[k], ep.headings[k]);
        let ends: Vec<(Vec2, u8)> = scan
            .ranges
            .iter()
            .zip(&scan.hits)
            .enumerate()
            .map(|(b, (&r, &hit))| (clip_to(ep.world.bounds, origin, origin + Vec2::from_angle(heading + self.lidar.beam_angle(b as u32)) * r), hit))
            .collect();
        let lit: Vec<(i32, i32)> = ends.iter().map(|&(p, _)| l.px(p)).collect();
        root.draw(&Polygon::new(lit, SCAN.mix(0.22).filled()))?;
        for &(p, hit) in ends.iter().filter(|&&(_, hit)| hit != HitClass::None as u8) {
            let color = if hit == HitClass::Target as u8 { TARGET } else { SCAN_POSE };
            root.draw(&Circle::new(l.px(p), 2, color.filled()))?;
        }
        robot(root, l.px(origin), l.len(self.robot_radius), heading, SCAN_POSE)
    }

    fn draw_paths<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, view: &View) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let l = &view.layout;
        if let Some(path) = &self.geodesic {
            let points: Vec<(i32, i32)> = corners(path).into_iter().map(|p| l.px(p)).collect();
            root.draw(&DashedPathElement::new(points, 9, 6, GEODESIC.stroke_width(2)))?;
        }
        let world = &self.episode.world;
        let t = l.px(world.target);
        root.draw(&Circle::new(t, l.len(self.reach_distance), REACH.stroke_width(2)))?;
        root.draw(&Circle::new(t, l.len(world.target_radius).max(4), TARGET.filled()))?;
        let driven: Vec<(i32, i32)> = self.episode.trajectory[..=view.upto.min(self.last())].iter().map(|&p| l.px(p)).collect();
        root.draw(&PathElement::new(driven, PATH.stroke_width(3)))
    }

    fn draw_markers<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, view: &View) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let (l, ep) = (&view.layout, self.episode);
        let shown = &ep.markers[..self.markers_shown(view)];
        for m in shown.iter().filter(|m| !m.goal) {
            subgoal(root, l.px(m.position))?;
        }
        for m in shown.iter().filter(|m| m.goal) {
            goal(root, l.px(m.position))?;
        }
        let r = l.len(self.robot_radius);
        robot(root, l.px(ep.world.start.position), r, ep.world.start.theta, START)?;
        let k = view.upto.min(self.last());
        robot(root, l.px(ep.trajectory[k]), r, ep.headings.get(k).copied().unwrap_or(0.0), PATH)
    }

    fn draw_legend<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, view: &View) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let text = TextStyle::from((FONT, TEXT).into_font()).color(&INK).pos(Pos::new(HPos::Left, VPos::Center));
        let x = view.layout.legend_x;
        for (row, entry) in self.legend(view).iter().enumerate() {
            let y = CAPTION_H + ROW / 2 + row as i32 * ROW;
            let c = (x + 18, y);
            match entry {
                Entry::Start => robot(root, c, 9, 0.0, START)?,
                Entry::Target => {
                    root.draw(&Circle::new(c, 11, REACH.stroke_width(2)))?;
                    root.draw(&Circle::new(c, 4, TARGET.filled()))?;
                }
                Entry::Path => root.draw(&PathElement::new(vec![(x, y), (x + 36, y)], PATH.stroke_width(3)))?,
                Entry::Geodesic => root.draw(&DashedPathElement::new(vec![(x, y), (x + 36, y)], 9, 6, GEODESIC.stroke_width(2)))?,
                Entry::Goals => goal(root, c)?,
                Entry::Subgoals => subgoal(root, c)?,
                Entry::Scan(_) => {
                    root.draw(&Polygon::new(vec![(x + 18, y), (x + 36, y - 11), (x + 36, y + 11)], SCAN.mix(0.22).filled()))?;
                    root.draw(&Circle::new((x + 36, y - 5), 2, SCAN_POSE.filled()))?;
                    root.draw(&Circle::new((x + 36, y + 5), 2, SCAN_POSE.filled()))?;
                    robot(root, (x + 14, y), 7, 0.0, SCAN_POSE)?;
                }
                Entry::Collision => cross(root, c)?,
            }
            root.draw_text(&entry.label(), &text, (x + 48, y))?;
        }
        Ok(())
    }
}

/// `path` without the points in the middle of straight runs: the raster path moves one cell
/// at a time, and an SVG needs only its corners.
fn corners(path: &[Vec2]) -> Vec<Vec2> {
    let mut out: Vec<Vec2> = path.iter().take(1).copied().collect();
    for w in path.windows(3) {
        if (w[1] - w[0]).perp_dot(w[2] - w[1]).abs() > 1e-6 {
            out.push(w[1]);
        }
    }
    if path.len() > 1 {
        out.push(path[path.len() - 1]);
    }
    out
}

/// The segment from `a` (inside `bounds`) to `b`, cut where it leaves `bounds`: a beam that
/// returned nothing ends at the lidar's range, which may lie past the world.
fn clip_to(bounds: Rect, a: Vec2, b: Vec2) -> Vec2 {
    let d = b - a;
    let mut t = 1.0f32;
    for axis in 0..2 {
        if d[axis] > 0.0 {
            t = t.min((bounds.max[axis] - a[axis]) / d[axis]);
        } else if d[axis] < 0.0 {
            t = t.min((bounds.min[axis] - a[axis]) / d[axis]);
        }
    }
    a + d * t.max(0.0)
}

/// A robot of `r` px at `c` facing `heading` (world frame): its outline and a heading tick.
fn robot<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    c: (i32, i32),
    r: i32,
    heading: f32,
    color: RGBColor,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let r = r.max(4);
    root.draw(&Circle::new(c, r, color.stroke_width(2)))?;
    let tip = (c.0 + (heading.cos() * r as f32).round() as i32, c.1 - (heading.sin() * r as f32).round() as i32);
    root.draw(&PathElement::new(vec![c, tip], color.stroke_width(2)))
}

/// L3's goal: a diamond.
fn goal<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: (i32, i32)) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let diamond = |r: i32| vec![(c.0, c.1 - r), (c.0 + r, c.1), (c.0, c.1 + r), (c.0 - r, c.1)];
    root.draw(&Polygon::new(diamond(7), WHITE.filled()))?;
    root.draw(&Polygon::new(diamond(5), GOAL.filled()))
}

/// L2's subgoal: an orange dot with a darker rim.
fn subgoal<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: (i32, i32)) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.draw(&Circle::new(c, 4, SUBGOAL_EDGE.filled()))?;
    root.draw(&Circle::new(c, 3, SUBGOAL.filled()))
}

/// A collision: a black cross on a white halo, visible on walls and floor alike.
fn cross<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: (i32, i32)) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    const ARM: i32 = 8;
    for (width, color) in [(7, WHITE), (3, COLLISION)] {
        root.draw(&PathElement::new(vec![(c.0 - ARM, c.1 - ARM), (c.0 + ARM, c.1 + ARM)], color.stroke_width(width)))?;
        root.draw(&PathElement::new(vec![(c.0 - ARM, c.1 + ARM), (c.0 + ARM, c.1 - ARM)], color.stroke_width(width)))?;
    }
    Ok(())
}

/// A 1 m bar in the map's bottom-left corner, on a white plate.
fn scale_bar<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, l: &Layout) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let m = l.len(1.0);
    let (x0, y0) = (MARGIN + 12, CAPTION_H + l.map_h - 12);
    root.draw(&Rectangle::new([(x0 - 8, y0 - 36), (x0 + m + 8, y0 + 6)], WHITE.mix(0.85).filled()))?;
    root.draw(&Rectangle::new([(x0, y0 - 3), (x0 + m, y0)], INK.filled()))?;
    for x in [x0, x0 + m] {
        root.draw(&PathElement::new(vec![(x, y0 - 9), (x, y0)], INK.stroke_width(2)))?;
    }
    let text = TextStyle::from((FONT, TEXT).into_font()).color(&INK).pos(Pos::new(HPos::Center, VPos::Bottom));
    root.draw_text("1 m", &text, (x0 + m / 2, y0 - 10))
}
