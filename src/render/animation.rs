//! An episode animated with its scan: the figure of [`super::figure`] drawn every k steps
//! (the path so far, the markers issued by then, the robot and its scan where it is) into a
//! looping GIF. Each frame after the first holds only the box of pixels that changed, the
//! unchanged ones transparent, so a 500-step episode stays well under 2 MB.

use std::collections::HashMap;
use std::path::Path;

use anyhow::{Context, Result};
use image::RgbImage;

use super::figure::{Figure, Layout, View};
use crate::fsutil::write_atomic;

/// The box the animation's map is fitted into, px: smaller than the still figure's, as a GIF
/// is seen on a screen.
const MAP: (f32, f32) = (600.0, 440.0);
/// Frames an episode is cut into at most when no step is given.
const FRAMES: usize = 120;
/// Delay between frames, and on the last, in hundredths of a second.
const DELAY: u16 = 8;
const LAST_DELAY: u16 = 250;

/// The trajectory positions an animation shows: every `every`-th, and the last.
pub fn frame_positions(last: usize, every: Option<usize>) -> Vec<usize> {
    let every = every.unwrap_or_else(|| last.div_ceil(FRAMES)).max(1);
    let mut at: Vec<usize> = (0..=last).step_by(every).collect();
    if at.last() != Some(&last) {
        at.push(last);
    }
    at
}

/// The GIF of `fig`'s episode, a frame every `every` steps (default: at most 120 frames).
pub fn gif_bytes(fig: &Figure, every: Option<usize>) -> Result<Vec<u8>> {
    let positions = frame_positions(fig.last(), every);
    // The legend's longest form: every entry the episode will show.
    let rows = 8;
    let layout = Layout::new(fig.episode.world.bounds, MAP, rows, &fig.caption);
    let (w, h) = (u16::try_from(layout.width)?, u16::try_from(layout.height)?);
    let mut encoder = gif::Encoder::new(Vec::new(), w, h, &[]).context("starting the GIF")?;
    encoder.set_repeat(gif::Repeat::Infinite)?;
    let mut previous: Option<RgbImage> = None;
    for (n, &k) in positions.iter().enumerate() {
        let img = fig.rgb(&View { upto: k, scans: &[k], layout, animated: true })?;
        let (x, y, fw, fh, pixels) = changed(previous.as_ref(), &img);
        let mut frame = indexed(fw, fh, &pixels);
        frame.left = x;
        frame.top = y;
        frame.dispose = gif::DisposalMethod::Keep;
        frame.delay = if n + 1 == positions.len() { LAST_DELAY } else { DELAY };
        encoder.write_frame(&frame)?;
        previous = Some(img);
    }
    Ok(encoder.into_inner()?)
}

/// Writes the GIF of `fig`'s episode to `path`, atomically.
pub fn save_gif(fig: &Figure, every: Option<usize>, path: &Path) -> Result<()> {
    write_atomic(path, &gif_bytes(fig, every)?)
}

/// The box of `img` that differs from `previous` (all of it for the first frame), the pixels
/// unchanged inside it `None`: `(left, top, width, height, pixels)`.
fn changed(previous: Option<&RgbImage>, img: &RgbImage) -> (u16, u16, u16, u16, Vec<Option<[u8; 3]>>) {
    let (w, h) = img.dimensions();
    let same = |x: u32, y: u32| previous.is_some_and(|p| p.get_pixel(x, y) == img.get_pixel(x, y));
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
    for y in 0..h {
        for x in 0..w {
            if !same(x, y) {
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
            }
        }
    }
    if x0 >= x1 {
        // Nothing changed: one transparent pixel keeps the frame's time.
        return (0, 0, 1, 1, vec![None]);
    }
    let pixels = (y0..y1).flat_map(|y| (x0..x1).map(move |x| (x, y))).map(|(x, y)| (!same(x, y)).then(|| img.get_pixel(x, y).0)).collect();
    (x0 as u16, y0 as u16, (x1 - x0) as u16, (y1 - y0) as u16, pixels)
}

/// A frame of `pixels` (`None`: transparent) with a palette of its own: its 255 most common
/// colours, each other one drawn as the nearest of them. A figure's flat colours are the
/// common ones and only the anti-aliased edges are rare, which keeps every flat colour exact
/// where a quantiser like NeuQuant would shift them all.
fn indexed(w: u16, h: u16, pixels: &[Option<[u8; 3]>]) -> gif::Frame<'static> {
    let mut counts: HashMap<[u8; 3], usize> = HashMap::new();
    for p in pixels.iter().flatten() {
        *counts.entry(*p).or_default() += 1;
    }
    let mut colours: Vec<([u8; 3], usize)> = counts.into_iter().collect();
    colours.sort_unstable_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    colours.truncate(255);
    let transparent = colours.len() as u8;
    let mut index: HashMap<[u8; 3], u8> = colours.iter().enumerate().map(|(i, &(c, _))| (c, i as u8)).collect();
    let distance = |a: [u8; 3], b: [u8; 3]| a.iter().zip(b).map(|(&x, y)| (x as i32 - y as i32).pow(2)).sum::<i32>();
    let mut nearest = |c: [u8; 3]| *index.entry(c).or_insert_with(|| (0..colours.len()).min_by_key(|&i| distance(c, colours[i].0)).unwrap_or(0) as u8);
    let buffer: Vec<u8> = pixels.iter().map(|p| p.map_or(transparent, &mut nearest)).collect();
    let mut palette: Vec<u8> = colours.iter().flat_map(|(c, _)| *c).collect();
    palette.extend_from_slice(&[0, 0, 0]);
    gif::Frame::from_palette_pixels(w, h, buffer, palette, Some(transparent))
}
