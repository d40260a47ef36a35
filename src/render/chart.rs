//! Line charts as PNG (loss and learning curves): axes with round-numbered ticks, one
//! coloured line per series and a legend, text in the embedded Hack font.

use std::path::Path;

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};
use anyhow::Result;
use glam::Vec2;
use image::{Rgb, RgbImage};

use super::{line, put};

const WIDTH: u32 = 800;
const HEIGHT: u32 = 480;
/// Plot area inside the picture: left, top, right, bottom margins, px.
const MARGINS: (f32, f32, f32, f32) = (80.0, 40.0, 20.0, 50.0);
const TEXT_PX: f32 = 14.0;
const TICKS: usize = 6;
const INK: Rgb<u8> = Rgb([40, 40, 40]);
const GRIDLINE: Rgb<u8> = Rgb([225, 225, 225]);

/// One line of a chart.
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub color: [u8; 3],
    /// `(x, y)` in data units, drawn in order; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// Drawn in dashes (its legend swatch too) rather than solid.
    pub dashed: bool,
}

#[derive(Debug, Clone)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    /// What the y axis measures, written above it.
    pub y_label: String,
    pub series: Vec<Series>,
}

/// Tick values covering `[lo, hi]` at a step of 1, 2 or 5 times a power of ten.
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let raw = (hi - lo) / TICKS as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

fn label(v: f64) -> String {
    if v == 0.0 || (1e-2..1e5).contains(&v.abs()) { format!("{}", (v * 1000.0).round() / 1000.0) } else { format!("{v:.1e}") }
}

impl Chart {
    pub fn draw(&self) -> RgbImage {
        let mut img = RgbImage::from_pixel(WIDTH, HEIGHT, Rgb([255, 255, 255]));
        let font = FontRef::try_from_slice(epaint_default_fonts::HACK_REGULAR).expect("the embedded font parses");
        let finite = || self.series.iter().flat_map(|s| s.points.iter()).filter(|(x, y)| x.is_finite() && y.is_finite());
        let (mut x0, mut x1, mut y0, mut y1) =
            finite().fold((f64::MAX, f64::MIN, f64::MAX, f64::MIN), |(a, b, c, d), &(x, y)| (a.min(x), b.max(x), c.min(y), d.max(y)));
        if x0 > x1 {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if x1 - x0 < 1e-12 {
            x1 = x0 + 1.0;
        }
        let pad = ((y1 - y0) * 0.05).max(1e-9);
        (y0, y1) = (y0 - pad, y1 + pad);
        let (ml, mt, mr, mb) = MARGINS;
        let (pw, ph) = (WIDTH as f32 - ml - mr, HEIGHT as f32 - mt - mb);
        let to_px = |x: f64, y: f64| Vec2::new(ml + ((x - x0) / (x1 - x0)) as f32 * pw, mt + ph - ((y - y0) / (y1 - y0)) as f32 * ph);

        for t in ticks(y0, y1) {
            let p = to_px(x0, t);
            line(&mut img, p, Vec2::new(ml + pw, p.y), 0.5, GRIDLINE);
            let s = label(t);
            text(&mut img, &font, &s, Vec2::new(ml - 6.0 - text_width(&font, &s), p.y - TEXT_PX / 2.0), INK);
        }
        for t in ticks(x0, x1) {
            let p = to_px(t, y0);
            line(&mut img, Vec2::new(p.x, mt), Vec2::new(p.x, mt + ph), 0.5, GRIDLINE);
            let s = label(t);
            text(&mut img, &font, &s, Vec2::new(p.x - text_width(&font, &s) / 2.0, mt + ph + 6.0), INK);
        }
        let corners = [Vec2::new(ml, mt), Vec2::new(ml + pw, mt), Vec2::new(ml + pw, mt + ph), Vec2::new(ml, mt + ph)];
        for k in 0..4 {
            line(&mut img, corners[k], corners[(k + 1) % 4], 0.6, INK);
        }
        for s in &self.series {
            let color = Rgb(s.color);
            let pts: Vec<Vec2> = s.points.iter().filter(|(x, y)| x.is_finite() && y.is_finite()).map(|&(x, y)| to_px(x, y)).collect();
            let mut along = 0.0;
            for w in pts.windows(2) {
                if s.dashed {
                    dashes(&mut img, w[0], w[1], &mut along, color);
                } else {
                    line(&mut img, w[0], w[1], 1.0, color);
                }
            }
            if let [p] = pts[..] {
                line(&mut img, p, p, 2.0, color);
            }
        }
        let legend_w = self.series.iter().map(|s| text_width(&font, &s.name)).fold(0.0, f32::max) + 36.0;
        for (k, s) in self.series.iter().enumerate() {
            let y = mt + 8.0 + k as f32 * (TEXT_PX + 4.0);
            let x = ml + pw - legend_w;
            let (a, b) = (Vec2::new(x, y + TEXT_PX / 2.0), Vec2::new(x + 20.0, y + TEXT_PX / 2.0));
            if s.dashed {
                dashes(&mut img, a, b, &mut 0.0, Rgb(s.color));
            } else {
                line(&mut img, a, b, 1.5, Rgb(s.color));
            }
            text(&mut img, &font, &s.name, Vec2::new(x + 26.0, y), INK);
        }
        text(&mut img, &font, &self.title, Vec2::new(ml, 4.0), INK);
        text(&mut img, &font, &self.y_label, Vec2::new(8.0, mt - TEXT_PX - 6.0), INK);
        text(&mut img, &font, &self.x_label, Vec2::new(ml + pw / 2.0 - text_width(&font, &self.x_label) / 2.0, HEIGHT as f32 - 22.0), INK);
        img
    }

    /// Draws the chart into a PNG at `path`, atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        super::save_png(&self.draw(), path)
    }
}

/// Charts one above the other in one PNG at `path`, atomically.
pub fn save_stack(charts: &[Chart], path: &Path) -> Result<()> {
    let mut img = RgbImage::from_pixel(WIDTH, HEIGHT * charts.len().max(1) as u32, Rgb([255, 255, 255]));
    for (k, chart) in charts.iter().enumerate() {
        image::imageops::replace(&mut img, &chart.draw(), 0, (k as u32 * HEIGHT) as i64);
    }
    super::save_png(&img, path)
}

/// Dash and gap lengths of a dashed series, px.
const DASH: (f32, f32) = (7.0, 5.0);

/// The segment `a`–`b` in dashes, `along` the length of its polyline drawn so far (so that the
/// pattern runs on across segments).
fn dashes(img: &mut RgbImage, a: Vec2, b: Vec2, along: &mut f32, color: Rgb<u8>) {
    let (len, period) = (a.distance(b), DASH.0 + DASH.1);
    let mut t = 0.0;
    while t < len {
        let phase = (*along + t) % period;
        let step = if phase < DASH.0 { DASH.0 - phase } else { period - phase };
        let end = (t + step).min(len);
        if phase < DASH.0 {
            line(img, a.lerp(b, t / len), a.lerp(b, end / len), 1.0, color);
        }
        t = end;
    }
    *along += len;
}

fn text_width(font: &FontRef, s: &str) -> f32 {
    let f = font.as_scaled(PxScale::from(TEXT_PX));
    s.chars().map(|c| f.h_advance(f.glyph_id(c))).sum()
}

/// Writes `s` with its top-left corner at `at`, blending glyph coverage over the background.
fn text(img: &mut RgbImage, font: &FontRef, s: &str, at: Vec2, color: Rgb<u8>) {
    let f = font.as_scaled(PxScale::from(TEXT_PX));
    let mut x = at.x;
    for c in s.chars() {
        let glyph = f.glyph_id(c).with_scale_and_position(TEXT_PX, point(x, at.y + f.ascent()));
        x += f.h_advance(glyph.id);
        if let Some(outline) = font.outline_glyph(glyph) {
            let b = outline.px_bounds();
            outline.draw(|gx, gy, coverage| {
                let (px, py) = (b.min.x as i64 + gx as i64, b.min.y as i64 + gy as i64);
                if px < 0 || py < 0 || px as u32 >= img.width() || py as u32 >= img.height() {
                    return;
                }
                let bg = *img.get_pixel(px as u32, py as u32);
                let mix = |k: usize| (bg.0[k] as f32 + (color.0[k] as f32 - bg.0[k] as f32) * coverage.clamp(0.0, 1.0)).round() as u8;
                put(img, px, py, Rgb([mix(0), mix(1), mix(2)]));
            });
        }
    }
}

/// Savitzky–Golay smoothing (as the paper's learning curves, Fig. 4): each point becomes
/// the value at that point of the least-squares polynomial of degree `order` through the
/// `window` points around it. Near the ends the window is shifted inwards rather than
/// shrunk (scipy's `mode="interp"`), so the ends are smoothed as much as the middle. A
/// polynomial of degree `order` or less passes through unchanged. Series shorter than the
/// window are smoothed over their whole length (degree capped below their length).
pub fn savitzky_golay(y: &[f64], window: usize, order: usize) -> Vec<f64> {
    let n = y.len();
    let w = window.max(1).min(n);
    let order = order.min(w.saturating_sub(1));
    (0..n)
        .map(|i| {
            let start = i.saturating_sub(w / 2).min(n - w);
            let xs = (start..start + w).map(|j| j as f64 - i as f64);
            polyfit_at_zero(xs.zip(y[start..start + w].iter().copied()), order)
        })
        .collect()
}

/// The constant term of the least-squares polynomial of degree `order` through `points`,
/// from the normal equations (Gaussian elimination with partial pivoting).
fn polyfit_at_zero(points: impl Iterator<Item = (f64, f64)>, order: usize) -> f64 {
    let m = order + 1;
    let mut a = vec![vec![0.0; m + 1]; m];
    for (x, y) in points {
        let powers: Vec<f64> = (0..2 * m).map(|k| x.powi(k as i32)).collect();
        for (r, row) in a.iter_mut().enumerate() {
            for c in 0..m {
                row[c] += powers[r + c];
            }
            row[m] += powers[r] * y;
        }
    }
    for col in 0..m {
        let pivot = (col..m).max_by(|&p, &q| a[p][col].abs().total_cmp(&a[q][col].abs())).expect("rows left");
        a.swap(col, pivot);
        for r in 0..m {
            if r != col && a[col][col] != 0.0 {
                let f = a[r][col] / a[col][col];
                let pivot_row = a[col].clone();
                for (x, p) in a[r][col..].iter_mut().zip(&pivot_row[col..]) {
                    *x -= f * p;
                }
            }
        }
    }
    if a[0][0] == 0.0 { 0.0 } else { a[0][m] / a[0][0] }
}
