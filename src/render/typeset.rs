//! A plotters backend that sets text itself: plotters 0.3.7's ab_glyph text drops each glyph's
//! left side bearing (a `·` lands on the letter before it), so the bitmap figures pass their
//! text through this wrapper, which places glyphs as ab_glyph lays them out (bearings and
//! kerning) in the embedded font and hands every other call to the backend it wraps.

use std::sync::Once;

use ab_glyph::{Font, FontRef, Glyph, PxScale, ScaleFont, point};
use anyhow::{Result, anyhow};
use image::RgbImage;
use plotters::coord::Shift;
use plotters::prelude::{BitMapBackend, DrawingArea, IntoDrawingArea};
use plotters::style::FontStyle;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind};

/// The family the embedded font is registered under; SVG viewers fall back to theirs.
pub(crate) const FONT: &str = "sans-serif";

/// Registers the embedded font with plotters once per process (it sizes legends with it).
pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT).is_err() {
            panic!("the embedded font parses");
        }
    });
}

/// A `size` (width, height) picture drawn by `draw` on plotters' bitmap backend, its text set
/// in the embedded font.
pub(crate) fn bitmap(size: (u32, u32), draw: impl FnOnce(&DrawingArea<Typeset<'_, BitMapBackend<'_>>, Shift>) -> Result<()>) -> Result<RgbImage> {
    register_font();
    let mut buf = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let font = FontRef::try_from_slice(epaint_default_fonts::UBUNTU_LIGHT)?;
        let root = Typeset { inner: BitMapBackend::with_buffer(&mut buf, size), font }.into_drawing_area();
        draw(&root)?;
        root.present().map_err(|e| anyhow!("drawing: {e}"))?;
    }
    RgbImage::from_raw(size.0, size.1, buf).ok_or_else(|| anyhow!("a picture buffer of the wrong size"))
}

/// `B` with its text set in `font`.
pub(crate) struct Typeset<'f, B> {
    pub inner: B,
    pub font: FontRef<'f>,
}

/// Plotters' sizes are 1.24 ems (its SVG backend writes `font-size` so); the same em here.
fn scale(size: f64) -> PxScale {
    PxScale::from((size / 1.24) as f32)
}

/// `text`'s glyphs placed on a baseline at y = 0 from x = 0 (advances and kerning), and the
/// width they take.
fn set<F: Font, S: ScaleFont<F>>(font: &S, text: &str) -> (Vec<Glyph>, f32) {
    let mut pen = 0.0f32;
    let mut glyphs = Vec::new();
    let mut previous = None;
    for c in text.chars() {
        let id = font.glyph_id(c);
        if let Some(p) = previous {
            pen += font.kern(p, id);
        }
        glyphs.push(id.with_scale_and_position(font.scale(), point(pen, 0.0)));
        pen += font.h_advance(id);
        previous = Some(id);
    }
    (glyphs, pen)
}

/// The width of `text` at plotters' `size` in the embedded font, px: what sizes a figure to
/// its caption.
pub(crate) fn text_width(text: &str, size: f64) -> f32 {
    let font = FontRef::try_from_slice(epaint_default_fonts::UBUNTU_LIGHT).expect("the embedded font parses");
    set(&font.as_scaled(scale(size)), text).1
}

impl<B: DrawingBackend> DrawingBackend for Typeset<'_, B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }

    fn draw_pixel(&mut self, point: BackendCoord, color: BackendColor) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(&mut self, from: BackendCoord, to: BackendCoord, style: &S) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(&mut self, a: BackendCoord, b: BackendCoord, style: &S, fill: bool) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(a, b, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(&mut self, path: I, style: &S) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_path(path, style)
    }

    fn draw_circle<S: BackendStyle>(&mut self, c: BackendCoord, r: u32, style: &S, fill: bool) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(c, r, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(&mut self, vert: I, style: &S) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }

    fn draw_text<S: BackendTextStyle>(&mut self, text: &str, style: &S, pos: BackendCoord) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let color = style.color();
        let font = self.font.as_scaled(scale(style.size()));
        let (glyphs, pen) = set(&font, text);
        let x = pos.0 as f32
            - match style.anchor().h_pos {
                HPos::Left => 0.0,
                HPos::Center => pen / 2.0,
                HPos::Right => pen,
            };
        // Centred text centres its capitals (height about 0.7 of the ascent) on `pos`.
        let baseline = pos.1 as f32
            + match style.anchor().v_pos {
                VPos::Top => font.ascent(),
                VPos::Center => 0.35 * font.ascent(),
                VPos::Bottom => font.descent(),
            };
        for mut glyph in glyphs {
            glyph.position = point(glyph.position.x + x, baseline);
            let Some(outline) = self.font.outline_glyph(glyph) else { continue };
            let b = outline.px_bounds();
            let mut result = Ok(());
            outline.draw(|gx, gy, coverage| {
                if result.is_ok() && coverage > 0.0 {
                    let at = (b.min.x as i32 + gx as i32, b.min.y as i32 + gy as i32);
                    result = self.inner.draw_pixel(at, BackendColor { alpha: color.alpha * coverage.min(1.0) as f64, rgb: color.rgb });
                }
            });
            result?;
        }
        Ok(())
    }
}
