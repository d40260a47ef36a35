//! `p3`'s training samples: two rings of input rows (reached, not reached) and its share of
//! the metrics window; each saves and restores itself.

use anyhow::Result;
use burn::store::burn_pack::{Reader, Tensor as PackTensor};
use rand::Rng;
use rand_pcg::Pcg64Mcg;

use crate::agent::hrl::{DetectorCounts, P3};
use crate::rl::checkpoint::{float_entry, floats};

/// Input rows of one class for `p3`, a ring.
#[derive(Debug, Clone, PartialEq)]
pub struct LatentRing {
    width: usize,
    capacity: usize,
    data: Vec<f32>,
    head: usize,
    len: usize,
}

impl LatentRing {
    fn new(capacity: usize, width: usize) -> Self {
        Self { width, capacity, data: vec![0.0; capacity * width], head: 0, len: 0 }
    }

    fn push(&mut self, x: &[f32]) {
        self.data[self.head * self.width..(self.head + 1) * self.width].copy_from_slice(x);
        self.head = (self.head + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    fn sample_into(&self, rng: &mut Pcg64Mcg, out: &mut Vec<f32>) {
        let i = rng.random_range(0..self.len);
        out.extend_from_slice(&self.data[i * self.width..(i + 1) * self.width]);
    }
}

/// Checkpoint entry names of the two rings.
const RING_ENTRIES: [&str; 2] = ["p3.reached", "p3.not_reached"];

/// `p3`'s samples (reached, not reached) and its share of the metrics window: loss sum,
/// updates, and its decisions on the new samples before it learnt from them.
#[derive(Debug, Clone)]
pub struct P3Samples {
    rings: [LatentRing; 2],
    pub loss_sum: f64,
    pub updates: u64,
    pub counts: DetectorCounts,
}

impl P3Samples {
    /// Empty rings of `capacity` rows of `p3`'s inputs each.
    pub fn new(capacity: usize, p3: &P3) -> Self {
        Self { rings: [LatentRing::new(capacity, p3.dim()), LatentRing::new(capacity, p3.dim())], loss_sum: 0.0, updates: 0, counts: DetectorCounts::default() }
    }

    /// New samples `[R, p3.dim()]`, all of one class, each first scored against its label.
    pub fn add(&mut self, p3: &P3, inputs: &[f32], reached: bool) {
        for (x, fired) in inputs.chunks_exact(p3.dim()).zip(p3.fires(inputs)) {
            self.counts.add(fired, reached);
            self.rings[if reached { 0 } else { 1 }].push(x);
        }
    }

    /// One class-balanced update of `p3` (`batch_size / 2` rows of each class drawn with
    /// `rng`), once both classes have samples.
    pub fn train(&mut self, p3: &mut P3, batch_size: usize, rng: &mut Pcg64Mcg) {
        if self.rings.iter().any(|r| r.len == 0) {
            return;
        }
        let half = batch_size / 2;
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for (class, ring) in self.rings.iter().enumerate() {
            for _ in 0..half {
                ring.sample_into(rng, &mut x);
                y.push(if class == 0 { 1.0 } else { 0.0 });
            }
        }
        self.loss_sum += p3.update(&x, &y) as f64;
        self.updates += 1;
    }

    /// The window's columns start again.
    pub fn new_window(&mut self) {
        (self.loss_sum, self.updates, self.counts) = (0.0, 0, DetectorCounts::default());
    }

    /// Each ring's head and length, for the checkpoint's state.
    pub fn positions(&self) -> ([usize; 2], [usize; 2]) {
        (self.rings.each_ref().map(|r| r.head), self.rings.each_ref().map(|r| r.len))
    }

    /// The rings' valid rows, as checkpoint entries.
    pub fn entries(&self) -> Vec<PackTensor> {
        RING_ENTRIES.iter().zip(&self.rings).map(|(name, r)| float_entry(name, &r.data[..r.len * r.width], vec![r.len, r.width])).collect()
    }

    /// Restores what [`Self::entries`] wrote, with the heads and lengths of
    /// [`Self::positions`]; `origin` names the file in errors.
    pub fn restore(&mut self, reader: &Reader, heads: [usize; 2], lens: [usize; 2], origin: &str) -> Result<()> {
        for (j, name) in RING_ENTRIES.into_iter().enumerate() {
            let ring = &mut self.rings[j];
            anyhow::ensure!(lens[j] <= ring.capacity && heads[j] < ring.capacity, "{origin}: p3's samples do not fit `hrl.p3.buffer_size`");
            let values = floats(reader, name, lens[j] * ring.width)?;
            ring.data[..values.len()].copy_from_slice(&values);
            (ring.len, ring.head) = (lens[j], heads[j]);
        }
        Ok(())
    }
}
