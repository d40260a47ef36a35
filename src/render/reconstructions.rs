//! `hrlnav vae-eval --png`: grids beside their VAE reconstructions as a figure: a title that
//! says which VAE and data, the grids' extent in metres, "input" and "reconstruction" over
//! each pair, a colour key and a scale bar, text set in the embedded font.

use std::path::Path;

use anyhow::{Result, anyhow, ensure};
use burn::tensor::{Device, Tensor, TensorData};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::typeset::{FONT, bitmap};
use super::{GRID_FREE, GRID_OCCUPIED, GRID_UNKNOWN, START, TARGET, cell_color, save_png};
use crate::sim::sensor::{GRID_CHANNELS, GridSpec};
use crate::vae::data::{GridSet, has_target};
use crate::vae::{GridKind, TrainedVae};

/// Grids drawn: half with a target cell (the rarer kind), half without.
const SHOWN: usize = 16;
const PAIRS_PER_ROW: usize = 4;
/// Side of a grid, px (a multiple of both grids' cells, so that cells are whole pixels).
const PANEL: i32 = 192;
/// Between a grid and its reconstruction, between pairs, and around the figure, px.
const GAP: i32 = 8;
const PAIR_GAP: i32 = 28;
const MARGIN: i32 = 20;
/// The strips for the title, each row's labels and the key, px.
const HEADER: i32 = 76;
const LABELS: i32 = 30;
const KEY: i32 = 60;
const TITLE_TEXT: f64 = 23.0;
const TEXT: f64 = 20.0;
const INK: RGBColor = RGBColor(40, 40, 40);
const FRAME: RGBColor = RGBColor(150, 150, 150);

/// What the figure shows: pairs of `[2, size, size]` grids (an input, its reconstruction).
pub struct Reconstructions<'a> {
    pub title: String,
    /// Second line: where the grids come from.
    pub data: String,
    pub spec: GridSpec,
    pub pairs: Vec<(&'a [f32], &'a [f32])>,
}

fn rgb(c: image::Rgb<u8>) -> RGBColor {
    RGBColor(c.0[0], c.0[1], c.0[2])
}

/// The scale bar's length, m: the round length nearest half the grid's half side.
fn bar_length(extent: f32) -> f32 {
    let target = extent / 2.0;
    [0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0].into_iter().min_by(|a, b| (a - target).abs().total_cmp(&(b - target).abs())).expect("lengths")
}

impl Reconstructions<'_> {
    fn rows(&self) -> i32 {
        self.pairs.len().div_ceil(PAIRS_PER_ROW).max(1) as i32
    }

    fn size(&self) -> (u32, u32) {
        let pair = 2 * PANEL + GAP;
        let w = 2 * MARGIN + PAIRS_PER_ROW as i32 * pair + (PAIRS_PER_ROW as i32 - 1) * PAIR_GAP;
        let h = HEADER + self.rows() * (LABELS + PANEL + GAP) + KEY;
        (w as u32, h as u32)
    }

    /// Draws `grid` with its top-left corner at `(x0, y0)`, the robot at the centre facing right.
    fn grid<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, grid: &[f32], x0: i32, y0: i32) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let n = self.spec.size as i32;
        let cells = (n * n) as usize;
        let edge = |k: i32| k * PANEL / n;
        for row in 0..n {
            for col in 0..n {
                let color = rgb(cell_color(grid, cells, (row * n + col) as usize));
                let (a, b) = ((x0 + edge(col), y0 + edge(row)), (x0 + edge(col + 1), y0 + edge(row + 1)));
                root.draw(&Rectangle::new([a, b], color.filled()))?;
            }
        }
        // A frame, since a grid whose edge is free would have none on the white page.
        root.draw(&Rectangle::new([(x0 - 1, y0 - 1), (x0 + PANEL, y0 + PANEL)], FRAME.stroke_width(1)))?;
        let c = (x0 + PANEL / 2, y0 + PANEL / 2);
        root.draw(&Circle::new(c, 4, rgb(START).filled()))?;
        root.draw(&PathElement::new(vec![c, (c.0 + 12, c.1)], rgb(START).stroke_width(2)))
    }

    fn plot<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let left = |size: f64| TextStyle::from((FONT, size).into_font()).color(&INK).pos(Pos::new(HPos::Left, VPos::Top));
        root.draw_text(&self.title, &left(TITLE_TEXT), (MARGIN, 12))?;
        root.draw_text(&self.data, &left(TEXT), (MARGIN, 12 + TITLE_TEXT as i32 + 8))?;
        let centred = TextStyle::from((FONT, TEXT).into_font()).color(&INK).pos(Pos::new(HPos::Center, VPos::Bottom));
        for (k, (input, output)) in self.pairs.iter().enumerate() {
            let (col, row) = ((k % PAIRS_PER_ROW) as i32, (k / PAIRS_PER_ROW) as i32);
            let x0 = MARGIN + col * (2 * PANEL + GAP + PAIR_GAP);
            let y0 = HEADER + row * (LABELS + PANEL + GAP) + LABELS;
            root.draw_text("input", &centred, (x0 + PANEL / 2, y0 - 4))?;
            root.draw_text("reconstruction", &centred, (x0 + PANEL + GAP + PANEL / 2, y0 - 4))?;
            self.grid(root, input, x0, y0)?;
            self.grid(root, output, x0 + PANEL + GAP, y0)?;
        }
        self.key(root)
    }

    /// The colour key and scale bar along the bottom.
    fn key<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let y = self.size().1 as i32 - KEY / 2;
        let text = TextStyle::from((FONT, TEXT).into_font()).color(&INK).pos(Pos::new(HPos::Left, VPos::Center));
        let entries = [("free", GRID_FREE), ("occupied", GRID_OCCUPIED), ("unknown (not seen)", GRID_UNKNOWN), ("target", TARGET)];
        let mut x = MARGIN;
        for (name, color) in entries {
            root.draw(&Rectangle::new([(x, y - 10), (x + 20, y + 10)], rgb(color).filled()))?;
            root.draw(&Rectangle::new([(x, y - 10), (x + 20, y + 10)], INK.stroke_width(1)))?;
            root.draw_text(name, &text, (x + 28, y))?;
            x += 28 + super::typeset::text_width(name, TEXT) as i32 + 36;
        }
        root.draw(&Circle::new((x + 8, y), 4, rgb(START).filled()))?;
        root.draw(&PathElement::new(vec![(x + 8, y), (x + 20, y)], rgb(START).stroke_width(2)))?;
        root.draw_text("robot, facing right", &text, (x + 28, y))?;
        x += 28 + super::typeset::text_width("robot, facing right", TEXT) as i32 + 48;
        let metres = bar_length(self.spec.extent);
        let px = (metres / (2.0 * self.spec.extent) * PANEL as f32).round() as i32;
        root.draw(&Rectangle::new([(x, y - 2), (x + px, y + 2)], INK.filled()))?;
        root.draw_text(&format!("{metres} m"), &text, (x + px + 10, y))
    }

    pub fn draw(&self) -> Result<image::RgbImage> {
        bitmap(self.size(), |root| self.plot(root).map_err(|e| anyhow!("drawing the reconstructions: {e}")))
    }
}

/// The first grids of `set` with a target and as many without beside their reconstructions
/// by `trained`, as a PNG at `path` (`hrlnav vae-eval --png`); `spec` is the grid's size and
/// extent, `data` says where `set` comes from.
pub fn save_reconstructions(trained: &TrainedVae, set: &GridSet, grid: GridKind, spec: GridSpec, data: &str, device: &Device, path: &Path) -> Result<()> {
    let s = trained.config.size;
    ensure!(spec.size as usize == s, "the {} grid is {} cells wide, the VAE's {s}", grid.name(), spec.size);
    let with_target = (0..set.len()).filter(|&i| has_target(set.grid(grid, i))).take(SHOWN / 2);
    let picked: Vec<usize> = with_target.chain((0..set.len()).filter(|&i| !has_target(set.grid(grid, i))).take(SHOWN / 2)).collect();
    let inputs = set.batch(grid, &picked);
    let x = Tensor::<4>::from_data(TensorData::new(inputs.clone(), [picked.len(), GRID_CHANNELS, s, s]), device);
    let logits = trained.vae.reconstruct(x).into_data().try_into_vec::<f32>().map_err(|e| anyhow!("reconstruction logits: {e:?}"))?;
    let outputs = crate::vae::decode_grids(&logits, s);
    let floats = GRID_CHANNELS * s * s;
    let targets = (0..picked.len()).filter(|&k| has_target(set.grid(grid, picked[k]))).count();
    let cm = spec.cell_size() * 100.0;
    let figure = Reconstructions {
        title: format!("{} VAE: {} grids ({targets} with the target in view) and their reconstructions", grid.name(), picked.len()),
        data: format!("{data}; each grid {} m across, {s} x {s} cells of {cm} cm, the robot at its centre", 2.0 * spec.extent),
        spec,
        pairs: inputs.chunks_exact(floats).zip(outputs.chunks_exact(floats)).collect(),
    };
    save_png(&figure.draw()?, path)
}
