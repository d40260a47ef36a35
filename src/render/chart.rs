//! Line charts (loss and learning curves, Fig. 4), drawn with plotters into a PNG or an SVG:
//! the title and what the y axis measures above the plot, round-numbered ticks (env steps in
//! k and M), one line per series (dashed where asked) over shaded bands (a spread over seeds),
//! and a legend in the corner the data leave emptiest. Text is set in the embedded font.

use std::ops::Range;
use std::path::Path;

use anyhow::{Result, anyhow};
use image::{Rgb, RgbImage};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::typeset::{FONT, bitmap, register_font, text_width};
use crate::fsutil::write_atomic;

/// A chart's size, px (a stack of them is `HEIGHT` per chart).
pub const WIDTH: u32 = 960;
pub const HEIGHT: u32 = 540;
/// Text sizes as plotters reads them (1.24 times the em), px: at 960 px across a paper's
/// column (about 250 pt) the title reads at about 6 pt.
const TITLE_TEXT: f64 = 23.0;
const TEXT: f64 = 20.0;
/// The strip above the plot that holds the title and the y axis's label, px.
pub const HEADER: u32 = 70;
const MARGIN: i32 = 14;
const INK: RGBColor = RGBColor(40, 40, 40);
const GRIDLINE: RGBColor = RGBColor(225, 225, 225);
const LINE_WIDTH: u32 = 2;
/// Dash and gap lengths of a dashed series, px.
const DASH: (u32, u32) = (10, 6);
/// How opaque a band's shade is.
const BAND_ALPHA: f64 = 0.2;
/// The strips below and left of the plot for the ticks and the x axis's label, px.
const X_TICKS: u32 = 36;
const X_LABELS: u32 = 64;
const Y_LABELS: u32 = 84;
/// The plot's size within a chart with an x label, px, which places the legend.
const PLOT: (f64, f64) = ((WIDTH as i32 - 2 * MARGIN - 10 - Y_LABELS as i32) as f64, (HEIGHT - HEADER - X_LABELS) as f64);
/// The legend's text size, swatch width, margin and row height, px (plotters' legend rows are
/// about the text's size apart, plus its spacing).
const LEGEND_TEXT: f64 = TEXT * 0.9;
const LEGEND_SWATCH: f64 = 36.0;
const LEGEND_MARGIN: f64 = 12.0;
const LEGEND_ROW: f64 = LEGEND_TEXT + 8.0;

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

/// A shaded range beneath the lines, such as the spread of a curve over training seeds.
#[derive(Debug, Clone)]
pub struct Band {
    /// Its legend entry; none when empty.
    pub name: String,
    pub color: [u8; 3],
    /// `(x, low, high)` in data units; points with a non-finite value are skipped.
    pub points: Vec<(f64, f64, f64)>,
}

#[derive(Debug, Clone)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    /// What the y axis measures, written above it.
    pub y_label: String,
    pub series: Vec<Series>,
    pub bands: Vec<Band>,
    /// The x axis's range, data units; the data's extent where none (panels of one run share
    /// their steps so).
    pub x_range: Option<(f64, f64)>,
}

/// A tick's label: three decimals at most, thousands as k and millions as M.
fn label(v: f64) -> String {
    let round = |v: f64| format!("{}", (v * 1000.0).round() / 1000.0 + 0.0);
    match v.abs() {
        a if a >= 1e6 => format!("{} M", round(v / 1e6)),
        a if a >= 1e4 => format!("{} k", round(v / 1e3)),
        a if a == 0.0 || a >= 1e-2 => round(v),
        _ => format!("{v:.1e}"),
    }
}

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

impl Chart {
    /// Every finite point the chart draws, bands' edges included.
    fn points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        let lines = self.series.iter().flat_map(|s| s.points.iter().copied());
        let bands = self.bands.iter().flat_map(|b| b.points.iter().filter(|p| p.0.is_finite()).flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)]));
        lines.chain(bands).filter(|(x, y)| x.is_finite() && y.is_finite())
    }

    /// The data's extent (or `x_range`), y padded by 5 % either side; the unit square without
    /// data.
    fn extent(&self) -> (Range<f64>, Range<f64>) {
        let (mut x0, mut x1, mut y0, mut y1) =
            self.points().fold((f64::MAX, f64::MIN, f64::MAX, f64::MIN), |(a, b, c, d), (x, y)| (a.min(x), b.max(x), c.min(y), d.max(y)));
        if x0 > x1 {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if let Some((a, b)) = self.x_range {
            (x0, x1) = (a, b);
        }
        if x1 - x0 < 1e-12 {
            x1 = x0 + 1.0;
        }
        let pad = ((y1 - y0) * 0.05).max(1e-9);
        (x0..x1, y0 - pad..y1 + pad)
    }

    /// The legend's entries: named bands and series.
    fn legend_names(&self) -> Vec<&str> {
        let bands = self.bands.iter().map(|b| b.name.as_str());
        bands.chain(self.series.iter().map(|s| s.name.as_str())).filter(|n| !n.is_empty()).collect()
    }

    /// The legend's box as shares of the plot's width and height.
    fn legend_share(&self) -> (f64, f64) {
        let names = self.legend_names();
        let widest = names.iter().map(|n| text_width(n, LEGEND_TEXT)).fold(0.0f32, f32::max) as f64;
        let (w, h) = (widest + LEGEND_SWATCH + 3.0 * LEGEND_MARGIN, names.len() as f64 * LEGEND_ROW + 2.0 * LEGEND_MARGIN);
        (w / PLOT.0, h / PLOT.1)
    }

    /// Where the legend goes: the corner whose legend-sized box holds no point, the upper right
    /// first; where every corner holds some, the upper right over a y axis raised by the box's
    /// height, so that the legend covers no data. Returns the corner and the y range.
    fn legend_place(&self, x: &Range<f64>, y: Range<f64>) -> (SeriesLabelPosition, Range<f64>) {
        let (w, h) = self.legend_share();
        let corners = [
            (SeriesLabelPosition::UpperRight, true, true),
            (SeriesLabelPosition::UpperLeft, false, true),
            (SeriesLabelPosition::LowerRight, true, false),
            (SeriesLabelPosition::LowerLeft, false, false),
        ];
        let inside = |right: bool, upper: bool, (px, py): (f64, f64)| {
            let (u, v) = ((px - x.start) / (x.end - x.start), (py - y.start) / (y.end - y.start));
            (if right { u >= 1.0 - w } else { u <= w }) && (if upper { v >= 1.0 - h } else { v <= h })
        };
        for (corner, right, upper) in corners {
            if !self.points().any(|p| inside(right, upper, p)) {
                return (corner, y);
            }
        }
        let raised = y.end + (y.end - y.start) * h / (1.0 - h).max(0.2);
        (SeriesLabelPosition::UpperRight, y.start..raised)
    }

    /// Draws the chart on `root`.
    fn plot<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let (header, body) = root.split_vertically(HEADER);
        // A long title shrinks to the width rather than run off the picture.
        let room = (WIDTH as i32 - 2 * MARGIN) as f32;
        let title = TITLE_TEXT * (room / text_width(&self.title, TITLE_TEXT).max(1.0)).min(1.0) as f64;
        header.draw_text(&self.title, &TextStyle::from((FONT, title).into_font()).color(&INK), (MARGIN, 8))?;
        header.draw_text(&self.y_label, &TextStyle::from((FONT, TEXT).into_font()).color(&INK), (MARGIN, 8 + TITLE_TEXT as i32 + 6))?;
        let (x, y) = self.extent();
        let (corner, y) = if self.legend_names().is_empty() { (SeriesLabelPosition::UpperRight, y) } else { self.legend_place(&x, y) };
        let mut chart = ChartBuilder::on(&body)
            .margin_left(MARGIN)
            .margin_right(MARGIN + 10)
            .x_label_area_size(if self.x_label.is_empty() { X_TICKS } else { X_LABELS })
            .y_label_area_size(Y_LABELS)
            .build_cartesian_2d(x, y)?;
        let tick_label = |v: &f64| label(*v);
        let mut mesh = chart.configure_mesh();
        mesh.max_light_lines(0)
            .bold_line_style(GRIDLINE)
            .axis_style(INK)
            .label_style(TextStyle::from((FONT, TEXT).into_font()).color(&INK))
            .axis_desc_style(TextStyle::from((FONT, TEXT).into_font()).color(&INK))
            .x_labels(7)
            .y_labels(7)
            .x_label_formatter(&tick_label)
            .y_label_formatter(&tick_label);
        if !self.x_label.is_empty() {
            mesh.x_desc(self.x_label.as_str());
        }
        mesh.draw()?;
        let mut named = 0;
        for b in &self.bands {
            let shade = rgb(b.color).mix(BAND_ALPHA);
            let kept: Vec<(f64, f64, f64)> = b.points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite() && p.2.is_finite()).collect();
            let outline: Vec<(f64, f64)> = kept.iter().map(|p| (p.0, p.2)).chain(kept.iter().rev().map(|p| (p.0, p.1))).collect();
            let anno = chart.draw_series(std::iter::once(Polygon::new(outline, shade.filled())))?;
            if !b.name.is_empty() {
                named += 1;
                anno.label(b.name.as_str()).legend(move |(x, y)| Rectangle::new([(x, y - 8), (x + 28, y + 8)], shade.filled()));
            }
        }
        for s in &self.series {
            let style = rgb(s.color).stroke_width(LINE_WIDTH);
            let points: Vec<(f64, f64)> = s.points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
            let anno = if let [p] = points[..] {
                chart.draw_series(std::iter::once(Circle::new(p, 3, rgb(s.color).filled())))?
            } else if s.dashed {
                chart.draw_series(std::iter::once(DashedPathElement::new(points, DASH.0, DASH.1, style)))?
            } else {
                chart.draw_series(std::iter::once(PathElement::new(points, style)))?
            };
            if !s.name.is_empty() {
                named += 1;
                let anno = anno.label(s.name.as_str());
                if s.dashed {
                    anno.legend(move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 28, y)], 7, 4, style));
                } else {
                    anno.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 28, y)], style));
                }
            }
        }
        if named > 0 {
            chart
                .configure_series_labels()
                .position(corner)
                .margin(LEGEND_MARGIN as u32)
                .legend_area_size(LEGEND_SWATCH as u32)
                .label_font(TextStyle::from((FONT, LEGEND_TEXT).into_font()).color(&INK))
                .background_style(WHITE.mix(0.85))
                .border_style(GRIDLINE)
                .draw()?;
        }
        Ok(())
    }

    /// The chart as pixels.
    pub fn draw(&self) -> Result<RgbImage> {
        bitmap((WIDTH, HEIGHT), |root| self.plot(root).map_err(|e| anyhow!("drawing the chart `{}`: {e}", self.title)))
    }

    /// The chart as an SVG document.
    pub fn svg(&self) -> Result<String> {
        register_font();
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (WIDTH, HEIGHT)).into_drawing_area();
            self.plot(&root).map_err(|e| anyhow!("drawing the chart `{}`: {e}", self.title))?;
            root.present().map_err(|e| anyhow!("drawing the chart `{}`: {e}", self.title))?;
        }
        Ok(text)
    }

    /// Writes the chart to `path`, atomically: SVG where its extension is `svg`, PNG otherwise.
    pub fn save(&self, path: &Path) -> Result<()> {
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("svg")) {
            write_atomic(path, self.svg()?.as_bytes())
        } else {
            super::save_png(&self.draw()?, path)
        }
    }
}

/// Charts one above the other in one PNG at `path`, atomically.
pub fn save_stack(charts: &[Chart], path: &Path) -> Result<()> {
    let mut img = RgbImage::from_pixel(WIDTH, HEIGHT * charts.len().max(1) as u32, Rgb([255, 255, 255]));
    for (k, chart) in charts.iter().enumerate() {
        image::imageops::replace(&mut img, &chart.draw()?, 0, (k as u32 * HEIGHT) as i64);
    }
    super::save_png(&img, path)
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
