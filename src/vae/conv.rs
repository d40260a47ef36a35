//! The frozen encoders' forward pass on the CPU (`grids → μ`), as im2col into the `gemm`
//! crate's matrix product, the one burn-flex itself calls.
//!
//! Why not Burn's conv: on the encoders' shapes, flex runs one matrix product per grid and
//! output tile with the few output channels (8 to 64) as the product's rows, converts each
//! layer's input to channels-last and its output back, and allocates per call; the shipped far
//! encoder runs near 8 GFLOP/s there. Here every layer stays channels-last, the output cells
//! are the product's rows and the output channels its columns, and the buffers live as long as
//! a block of grids.
//!
//! Layout, per grid: a layer's input is `[P, P, C]` floats, `P = side + 2·pad`, with a zero
//! border `pad` cells wide, so that the patch of output cell `(oy, ox)` is `kernel` runs of
//! `kernel · C` contiguous floats. The im2col matrix has one row per output cell (row-major)
//! and columns `(ky, kx, ci)`; the weights are `[(ky, kx, ci), co]`; the product is the next
//! layer's `[side/2, side/2, C']` interior. The last layer's output is the features row in
//! `(y, x, c)` order, and the μ head's rows are Burn's `(c, y, x)` rows permuted to match.
//!
//! Same floats whatever the batch and the thread count: every product has a fixed shape (one
//! grid's layer; [`BLOCK`] grids for the head, with zero rows standing in for missing grids)
//! and runs on one thread, and gemm's order of summation depends on the shape alone. So a
//! latent depends on its own grid only, as [`super::GridEncoder::encode_tensor`] promises.

use burn::nn::Linear;
use burn::nn::conv::Conv2d;
use burn::tensor::Tensor;
use rayon::prelude::*;

use super::VaeConfig;
use crate::sim::sensor::GRID_CHANNELS;

/// Grids per head product, and per unit of parallel work.
const BLOCK: usize = 8;

/// One stride-2 convolution with its ReLU.
struct Conv {
    cin: usize,
    cout: usize,
    kernel: usize,
    pad: usize,
    /// Input side in cells, without the border.
    side: usize,
    /// `[(ky, kx, ci), co]`
    weight: Vec<f32>,
    /// `[co]`
    bias: Vec<f32>,
}

impl Conv {
    fn new(conv: &Conv2d, side: usize, cfg: &VaeConfig) -> Self {
        let [cout, cin, kh, kw] = conv.weight.val().dims();
        assert!(kh == cfg.kernel && kw == cfg.kernel && conv.stride == [2, 2], "the encoder's convolutions are stride-2 {0}×{0}", cfg.kernel);
        let burn = floats(conv.weight.val());
        let k2 = kh * kw;
        // Burn's `[co, ci, ky, kx]` → `[(ky, kx, ci), co]`.
        let mut weight = vec![0.0; burn.len()];
        for co in 0..cout {
            for ci in 0..cin {
                for s in 0..k2 {
                    weight[(s * cin + ci) * cout + co] = burn[(co * cin + ci) * k2 + s];
                }
            }
        }
        let bias = conv.bias.as_ref().map_or(vec![0.0; cout], |b| floats(b.val()));
        Self { cin, cout, kernel: kh, pad: (kh - 2) / 2, side, weight, bias }
    }

    /// Side of the input with its border.
    fn padded(&self) -> usize {
        self.side + 2 * self.pad
    }

    fn out_side(&self) -> usize {
        (self.padded() - self.kernel) / 2 + 1
    }

    /// Columns of the im2col matrix.
    fn depth(&self) -> usize {
        self.kernel * self.kernel * self.cin
    }

    /// `input: [P, P, cin]` (bordered) → `col: [out², depth]`.
    fn im2col(&self, input: &[f32], col: &mut [f32]) {
        let (o, p, run) = (self.out_side(), self.padded(), self.kernel * self.cin);
        for (cell, row) in col.chunks_exact_mut(self.depth()).enumerate() {
            let (oy, ox) = (cell / o, cell % o);
            for (ky, dst) in row.chunks_exact_mut(run).enumerate() {
                let src = ((2 * oy + ky) * p + 2 * ox) * self.cin;
                dst.copy_from_slice(&input[src..src + run]);
            }
        }
    }

    /// `relu(product + bias)` of one grid's `[cells, cout]` into its slot: cell `(oy, ox)`
    /// at `offset + oy · row_stride + ox · cout` (the bordered input of the next layer, or
    /// the features row).
    fn store(&self, product: &[f32], slot: &mut [f32], offset: usize, row_stride: usize) {
        let o = self.out_side();
        for (cell, values) in product.chunks_exact(self.cout).enumerate() {
            let at = offset + (cell / o) * row_stride + (cell % o) * self.cout;
            for ((dst, &v), &b) in slot[at..at + self.cout].iter_mut().zip(values).zip(&self.bias) {
                *dst = (v + b).max(0.0);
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
    /// Layers `..per_grid` run one grid at a time; the later ones, whose maps have fewer cells
    /// than a matrix-product tile has rows, run over a whole block of grids at once.
    per_grid: usize,
    /// `[(y, x, c), z]`
    head: Vec<f32>,
    /// `[z]`
    head_bias: Vec<f32>,
    latent: usize,
}

/// Rows of gemm's AVX-512 f32 tile: a map of fewer cells would leave most of it empty.
const TILE_ROWS: usize = 64;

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
        let per_grid = convs.iter().take_while(|c| c.out_side().pow(2) >= TILE_ROWS).count();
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
        Self { size: cfg.size, convs, per_grid, head, head_bias, latent }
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

    /// How many grids the input buffer of layer `l` holds.
    fn slot_count(&self, l: usize) -> usize {
        if l < self.per_grid { 1 } else { BLOCK }
    }

    /// `grids: [N, 2, S, S]` flat → `μ: [N, z]` flat, blocks of grids in parallel.
    pub(crate) fn encode(&self, grids: &[f32]) -> Vec<f32> {
        let g = self.grid_floats();
        assert_eq!(grids.len() % g, 0, "grids are [N, 2, {0}, {0}]", self.size);
        let mut latents = vec![0.0; grids.len() / g * self.latent];
        latents
            .par_chunks_mut(BLOCK * self.latent)
            .zip(grids.par_chunks(BLOCK * g))
            .for_each_init(|| Scratch::new(self), |scratch, (out, block)| self.encode_block(block, out, scratch));
        latents
    }

    /// Up to [`BLOCK`] grids → their latents. The block-wide products always run over
    /// [`BLOCK`] rows of grids; the rows of missing grids hold whatever an earlier block left,
    /// and a product's row depends on its own input row only.
    fn encode_block(&self, grids: &[f32], latents: &mut [f32], s: &mut Scratch) {
        for (g, grid) in grids.chunks_exact(self.grid_floats()).enumerate() {
            let slot = if self.per_grid == 0 { g } else { 0 };
            let floats = self.slots(0).floats();
            self.load(grid, &mut s.inputs[0][slot * floats..(slot + 1) * floats]);
            for l in 0..self.per_grid {
                let at = if l + 1 < self.per_grid { 0 } else { g };
                self.layer(l, 1, at, s);
            }
        }
        for l in self.per_grid..self.convs.len() {
            self.layer(l, BLOCK, 0, s);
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
        for c in 0..GRID_CHANNELS {
            for y in 0..s {
                for x in 0..s {
                    input[((y + pad) * p + x + pad) * GRID_CHANNELS + c] = grid[(c * s + y) * s + x];
                }
            }
        }
    }

    /// Layer `l` over the `count` grids in its input slots `0..count`, into the next buffer's
    /// slots `at..at + count`, as one matrix product.
    fn layer(&self, l: usize, count: usize, at: usize, s: &mut Scratch) {
        let conv = &self.convs[l];
        let (cells, depth) = (conv.out_side().pow(2), conv.depth());
        let (input, next) = (self.slots(l), self.slots(l + 1));
        let (col, product) = (&mut s.col[..count * cells * depth], &mut s.product[..count * cells * conv.cout]);
        for (g, rows) in col.chunks_exact_mut(cells * depth).enumerate() {
            conv.im2col(&s.inputs[l][g * input.floats()..(g + 1) * input.floats()], rows);
        }
        matmul(product, col, &conv.weight, count * cells, depth, conv.cout);
        let out = &mut s.inputs[l + 1];
        for (g, values) in product.chunks_exact(cells * conv.cout).enumerate() {
            let slot = &mut out[(at + g) * next.floats()..(at + g + 1) * next.floats()];
            conv.store(values, slot, (next.pad * next.side + next.pad) * next.channels, next.side * next.channels);
        }
    }
}

/// Buffers of one block of grids.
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
    fn new(e: &CpuEncoder) -> Self {
        let layers = e.convs.len();
        let rows = |l: usize| e.slot_count(l) * e.convs[l].out_side().pow(2);
        Self {
            inputs: (0..=layers).map(|l| vec![0.0; e.slot_count(l) * e.slots(l).floats()]).collect(),
            col: vec![0.0; (0..layers).map(|l| rows(l) * e.convs[l].depth()).max().unwrap_or(0)],
            product: vec![0.0; (0..layers).map(|l| rows(l) * e.convs[l].cout).max().unwrap_or(0)],
            head_out: vec![0.0; BLOCK * e.latent],
        }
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

fn floats<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().expect("f32 weights")
}
