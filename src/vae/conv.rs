//! The frozen encoders' forward pass on the CPU (`grids → μ`), as im2col into the `gemm`
//! crate's matrix product, the one burn-flex itself calls.
//!
//! Why not Burn's conv: on the encoders' shapes, flex runs one matrix product per grid and
//! output tile with the few output channels (8 to 64) as the product's rows, converts each
//! layer's input to channels-last and its output back, and allocates per call; the shipped far
//! encoder runs near 8 GFLOP/s there. Here every layer stays channels-last, the output cells
//! are the product's rows and the output channels its columns, small maps of several grids
//! share a product, and the buffers are kept from call to call.
//!
//! Layout, per grid: a layer's input is `[P, P, C]` floats, `P = side + 2·pad`, with a zero
//! border `pad` cells wide, so that the patch of output cell `(oy, ox)` is `kernel` runs of
//! `kernel · C` contiguous floats. The im2col matrix has one row per output cell (row-major)
//! and columns `(ky, kx, ci)`; the weights are `[(ky, kx, ci), co]`; the product is the next
//! layer's `[side/2, side/2, C']` interior. The last layer's output is the features row in
//! `(y, x, c)` order, and the μ head's rows are Burn's `(c, y, x)` rows permuted to match.
//!
//! Same floats whatever the batch and the thread count: every product has a fixed shape (a
//! layer's group of grids, [`BLOCK`] for the head; the rows of missing grids are computed and
//! dropped) and runs on one thread, and gemm's order of summation depends on the shape alone.
//! So a latent depends on its own grid only, as [`super::GridEncoder::encode_tensor`] promises.

use std::sync::Mutex;

use burn::nn::Linear;
use burn::nn::conv::Conv2d;
use burn::tensor::Tensor;
use rayon::prelude::*;

use super::VaeConfig;
use crate::sim::sensor::GRID_CHANNELS;

/// Grids per unit of parallel work, and per head product.
const BLOCK: usize = 8;

/// Rows a layer's product should have at least: a layer with smaller maps multiplies several
/// grids' rows at once, so that gemm's cost per call (dispatch, packing the weights) is paid
/// once per group.
const MIN_ROWS: usize = 512;

/// One stride-2 convolution with its ReLU.
struct Conv {
    cin: usize,
    cout: usize,
    kernel: usize,
    pad: usize,
    /// Input side in cells, without the border.
    side: usize,
    /// Adjacent output cells of a row per im2col row: 2 when `cout` is under the 16 lanes
    /// of a vector, so that the product has `2 · cout` columns (gemm vectorises over them:
    /// the first layers' 8 channels ran at a third of the speed of 16). The weights then hold
    /// zeros where a cell's kernel does not reach, which leave each sum exactly as it is.
    span: usize,
    /// Grids per product, a power of two dividing [`BLOCK`].
    group: usize,
    /// `[(ky, kx, ci), (j, co)]`, `kx` over the `kernel + 2 · (span - 1)` input columns the
    /// `span` cells `j` read.
    weight: Vec<f32>,
    /// `[co]`
    bias: Vec<f32>,
}

impl Conv {
    fn new(conv: &Conv2d, side: usize, cfg: &VaeConfig) -> Self {
        let [cout, cin, k, kw] = conv.weight.val().dims();
        assert!(k == cfg.kernel && kw == k && conv.stride == [2, 2], "the encoder's convolutions are stride-2 {0}×{0}", cfg.kernel);
        let out_side = side / 2;
        let span = if cout < 16 && out_side.is_multiple_of(2) { 2 } else { 1 };
        let cells = out_side * out_side;
        let group = MIN_ROWS.div_ceil(cells).next_power_of_two().min(BLOCK);
        let burn = floats(conv.weight.val());
        let width = k + 2 * (span - 1);
        // Burn's `[co, ci, ky, kx]` → `[(ky, kx + 2j, ci), (j, co)]`.
        let mut weight = vec![0.0; k * width * cin * span * cout];
        for j in 0..span {
            for co in 0..cout {
                for ci in 0..cin {
                    for ky in 0..k {
                        for kx in 0..k {
                            weight[((ky * width + kx + 2 * j) * cin + ci) * span * cout + j * cout + co] = burn[((co * cin + ci) * k + ky) * k + kx];
                        }
                    }
                }
            }
        }
        let bias = conv.bias.as_ref().map_or(vec![0.0; cout], |b| floats(b.val()));
        let conv = Self { cin, cout, kernel: k, pad: (k - 2) / 2, side, span, group, weight, bias };
        assert_eq!(conv.out_side(), out_side, "a stride-2 convolution halves the map");
        conv
    }

    /// Side of the input with its border.
    fn padded(&self) -> usize {
        self.side + 2 * self.pad
    }

    fn out_side(&self) -> usize {
        (self.padded() - self.kernel) / 2 + 1
    }

    fn cells(&self) -> usize {
        self.out_side() * self.out_side()
    }

    /// Floats of one im2col row: `kernel` runs of the spanned input columns.
    fn depth(&self) -> usize {
        self.kernel * self.run()
    }

    /// Floats of one input row segment of an im2col row.
    fn run(&self) -> usize {
        (self.kernel + 2 * (self.span - 1)) * self.cin
    }

    /// `input: [P, P, cin]` (bordered) → `col: [cells / span, depth]`.
    fn im2col(&self, input: &[f32], col: &mut [f32]) {
        let (o, p, run) = (self.out_side(), self.padded(), self.run());
        let mut rows = col.chunks_exact_mut(self.depth());
        for oy in 0..o {
            for ox in (0..o).step_by(self.span) {
                let row = rows.next().expect("one im2col row per span of cells");
                for (ky, dst) in row.chunks_exact_mut(run).enumerate() {
                    let src = ((2 * oy + ky) * p + 2 * ox) * self.cin;
                    copy(dst, &input[src..src + run]);
                }
            }
        }
    }

    /// `relu(product + bias)` of one grid's `[cells, cout]` into its slot: output row `oy`
    /// (`side · cout` floats) at `offset + oy · row_stride` (the bordered input of the next
    /// layer, or the features row).
    fn store(&self, product: &[f32], slot: &mut [f32], offset: usize, row_stride: usize) {
        let width = self.out_side() * self.cout;
        for (oy, values) in product.chunks_exact(width).enumerate() {
            let at = offset + oy * row_stride;
            for (dst, cell) in slot[at..at + width].chunks_exact_mut(self.cout).zip(values.chunks_exact(self.cout)) {
                for ((d, &v), &b) in dst.iter_mut().zip(cell).zip(&self.bias) {
                    *d = (v + b).max(0.0);
                }
            }
        }
    }
}

/// Where a layer's output goes: the next layer's bordered input, or the features rows (no
/// border), one slot of `side² · channels` floats, `side` with the border, per grid.
#[derive(Clone, Copy)]
struct Slots {
    side: usize,
    pad: usize,
    channels: usize,
}

impl Slots {
    fn floats(self) -> usize {
        self.side * self.side * self.channels
    }
}

/// The encoder `grids → μ` of a [`super::Vae`], weights copied out of its modules.
pub(crate) struct CpuEncoder {
    /// Grid side in cells.
    size: usize,
    convs: Vec<Conv>,
    /// `[(y, x, c), z]`
    head: Vec<f32>,
    /// `[z]`
    head_bias: Vec<f32>,
    latent: usize,
    /// Buffers of earlier calls, for the next: fresh ones (about 1 MB for the far encoder)
    /// cost their page faults, as much as encoding a few grids.
    spare: Mutex<Vec<Scratch>>,
}

impl CpuEncoder {
    pub(crate) fn new(convs: &[Conv2d], mu: &Linear, cfg: &VaeConfig) -> Self {
        let mut side = cfg.size;
        let convs: Vec<Conv> = convs
            .iter()
            .map(|c| {
                let conv = Conv::new(c, side, cfg);
                side = conv.out_side();
                conv
            })
            .collect();
        assert_eq!(convs[0].cin, GRID_CHANNELS, "the first convolution reads the grid's channels");
        assert!(convs.windows(2).all(|w| w[0].group <= w[1].group), "maps shrink layer by layer");
        let channels = convs.last().expect("an encoder has convolutions").cout;
        let [flat, latent] = mu.weight.val().dims();
        assert_eq!(flat, channels * side * side, "the μ head reads the last feature map");
        let burn = floats(mu.weight.val());
        // Burn flattens `[c, y, x]`; the features here are `[y, x, c]`.
        let mut head = vec![0.0; burn.len()];
        for c in 0..channels {
            for cell in 0..side * side {
                let (src, dst) = (c * side * side + cell, cell * channels + c);
                head[dst * latent..(dst + 1) * latent].copy_from_slice(&burn[src * latent..(src + 1) * latent]);
            }
        }
        let head_bias = mu.bias.as_ref().map_or(vec![0.0; latent], |b| floats(b.val()));
        Self { size: cfg.size, convs, head, head_bias, latent, spare: Mutex::new(Vec::new()) }
    }

    /// Floats of one grid `[2, S, S]`.
    fn grid_floats(&self) -> usize {
        GRID_CHANNELS * self.size * self.size
    }

    /// Floats of the features row the head reads.
    fn flat(&self) -> usize {
        self.head.len() / self.latent
    }

    /// The input slots of layer `l`; `l` = the number of layers: the features rows.
    fn slots(&self, l: usize) -> Slots {
        match self.convs.get(l) {
            Some(c) => Slots { side: c.padded(), pad: c.pad, channels: c.cin },
            None => {
                let last = self.convs.last().expect("an encoder has convolutions");
                Slots { side: last.out_side(), pad: 0, channels: last.cout }
            }
        }
    }

    /// Grids per product of layer `l`, and slots of its input buffer; `l` = the number of
    /// layers: the head's.
    fn group(&self, l: usize) -> usize {
        self.convs.get(l).map_or(BLOCK, |c| c.group)
    }

    /// `grids: [N, 2, S, S]` flat → `μ: [N, z]` flat, blocks of grids in parallel.
    pub(crate) fn encode(&self, grids: &[f32]) -> Vec<f32> {
        let g = self.grid_floats();
        assert_eq!(grids.len() % g, 0, "grids are [N, 2, {0}, {0}]", self.size);
        let mut latents = vec![0.0; grids.len() / g * self.latent];
        latents
            .par_chunks_mut(BLOCK * self.latent)
            .zip(grids.par_chunks(BLOCK * g))
            .for_each_init(|| Lent::new(self), |lent, (out, block)| self.encode_block(block, out, &mut lent.scratch));
        latents
    }

    /// Up to [`BLOCK`] grids → their latents. Grid `g` goes through each layer as soon as the
    /// layer's group of grids is complete. Every product runs over a full group, missing grids
    /// included: their rows hold whatever an earlier block left, and a product's row depends
    /// on its own input row only.
    fn encode_block(&self, grids: &[f32], latents: &mut [f32], s: &mut Scratch) {
        let (floats, count) = (self.slots(0).floats(), grids.len() / self.grid_floats());
        for g in 0..BLOCK {
            if let Some(grid) = grids.chunks_exact(self.grid_floats()).nth(g) {
                let slot = g % self.group(0);
                self.load(grid, &mut s.inputs[0][slot * floats..(slot + 1) * floats]);
            }
            for l in 0..self.convs.len() {
                let group = self.group(l);
                if (g + 1).is_multiple_of(group) && g + 1 - group < count {
                    self.layer(l, (g + 1 - group) % self.group(l + 1), s);
                }
            }
        }
        let z = self.latent;
        matmul(&mut s.head_out, &s.inputs[self.convs.len()], &self.head, BLOCK, self.flat(), z);
        for (dst, src) in latents.chunks_exact_mut(z).zip(s.head_out.chunks_exact(z)) {
            for ((d, &v), &b) in dst.iter_mut().zip(src).zip(&self.head_bias) {
                *d = v + b;
            }
        }
    }

    /// A grid `[2, S, S]` into the first layer's bordered input `[P, P, 2]`.
    fn load(&self, grid: &[f32], input: &mut [f32]) {
        let (first, s) = (&self.convs[0], self.size);
        let (p, pad) = (first.padded(), first.pad);
        for y in 0..s {
            let at = ((y + pad) * p + pad) * GRID_CHANNELS;
            for (x, cell) in input[at..at + s * GRID_CHANNELS].chunks_exact_mut(GRID_CHANNELS).enumerate() {
                for (c, v) in cell.iter_mut().enumerate() {
                    *v = grid[(c * s + y) * s + x];
                }
            }
        }
    }

    /// Layer `l` over the grids in all its input slots, as one product, into the next
    /// buffer's slots from `at` on.
    fn layer(&self, l: usize, at: usize, s: &mut Scratch) {
        let conv = &self.convs[l];
        let (rows, depth) = (conv.group * conv.cells() / conv.span, conv.depth());
        let (input, next) = (self.slots(l), self.slots(l + 1));
        let (col, product) = (&mut s.col[..rows * depth], &mut s.product[..conv.group * conv.cells() * conv.cout]);
        for (g, grid_rows) in col.chunks_exact_mut(conv.cells() / conv.span * depth).enumerate() {
            conv.im2col(&s.inputs[l][g * input.floats()..(g + 1) * input.floats()], grid_rows);
        }
        matmul(product, col, &conv.weight, rows, depth, conv.span * conv.cout);
        let out = &mut s.inputs[l + 1];
        for (g, values) in product.chunks_exact(conv.cells() * conv.cout).enumerate() {
            let slot = &mut out[(at + g) * next.floats()..(at + g + 1) * next.floats()];
            conv.store(values, slot, (next.pad * next.side + next.pad) * next.channels, next.side * next.channels);
        }
    }
}

/// Buffers of one block of grids, reused from block to block and call to call: nothing writes
/// a border, and a slot's stale contents only reach rows whose results are dropped.
struct Scratch {
    /// Each layer's bordered inputs `[slots, P, P, C]`, whose borders stay zero, then the
    /// features rows `[BLOCK, flat]`.
    inputs: Vec<Vec<f32>>,
    /// The largest im2col matrix.
    col: Vec<f32>,
    /// The largest product `[rows, cout]`.
    product: Vec<f32>,
    /// `[BLOCK, z]`
    head_out: Vec<f32>,
}

impl Scratch {
    /// No buffers: what a [`Lent`] leaves behind.
    fn empty() -> Self {
        Self { inputs: Vec::new(), col: Vec::new(), product: Vec::new(), head_out: Vec::new() }
    }

    fn new(e: &CpuEncoder) -> Self {
        let layers = e.convs.len();
        let cells = |l: usize| e.group(l) * e.convs[l].cells();
        Self {
            inputs: (0..=layers).map(|l| vec![0.0; e.group(l) * e.slots(l).floats()]).collect(),
            col: vec![0.0; (0..layers).map(|l| cells(l) / e.convs[l].span * e.convs[l].depth()).max().unwrap_or(0)],
            product: vec![0.0; (0..layers).map(|l| cells(l) * e.convs[l].cout).max().unwrap_or(0)],
            head_out: vec![0.0; BLOCK * e.latent],
        }
    }
}

/// A [`Scratch`] taken from an encoder's spares (or made), given back when dropped.
struct Lent<'a> {
    encoder: &'a CpuEncoder,
    scratch: Scratch,
}

impl<'a> Lent<'a> {
    fn new(encoder: &'a CpuEncoder) -> Self {
        let spare = encoder.spare.lock().unwrap_or_else(|e| e.into_inner()).pop();
        Self { encoder, scratch: spare.unwrap_or_else(|| Scratch::new(encoder)) }
    }
}

impl Drop for Lent<'_> {
    fn drop(&mut self) {
        let scratch = std::mem::replace(&mut self.scratch, Scratch::empty());
        self.encoder.spare.lock().unwrap_or_else(|e| e.into_inner()).push(scratch);
    }
}

/// `dst[m, n] = lhs[m, k] · rhs[k, n]`, all row-major, on the calling thread.
fn matmul(dst: &mut [f32], lhs: &[f32], rhs: &[f32], m: usize, k: usize, n: usize) {
    assert!(dst.len() >= m * n && lhs.len() >= m * k && rhs.len() >= k * n, "matmul operands too short");
    // SAFETY: the three buffers hold the extents asserted above, `dst` does not alias the
    // operands (it is borrowed mutably), and the strides describe those row-major extents.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            false,
            lhs.as_ptr(),
            1,
            k as isize,
            rhs.as_ptr(),
            1,
            n as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// `dst.copy_from_slice(src)` for the short runs of im2col (12 to 128 floats in the shipped
/// encoders, multiples of 4), in pieces of one SSE register where a `memmove` call would cost
/// more than the copy.
fn copy(dst: &mut [f32], src: &[f32]) {
    let mut d = dst.chunks_exact_mut(4);
    let mut s = src.chunks_exact(4);
    for (d, s) in (&mut d).zip(&mut s) {
        d.copy_from_slice(s);
    }
    for (d, s) in d.into_remainder().iter_mut().zip(s.remainder()) {
        *d = *s;
    }
}

fn floats<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().expect("f32 weights")
}
