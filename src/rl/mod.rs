//! Reinforcement learning: TD3 over Burn ([`td3`], with what stands before its networks in
//! [`front`] and its losses in [`losses`]), its replay buffer ([`replay`]) and how experience is gathered for it ([`collect`]), the stacked MLPs it
//! is built from ([`mlp`]), exploration noise ([`noise`]), the seeds of a run's random streams
//! ([`seeds`]), Pendulum as a task with a known answer ([`pendulum`]), the training loop
//! ([`train`]) and the entries checkpoints are made of ([`checkpoint`]).

pub mod checkpoint;
pub mod collect;
pub mod front;
pub mod losses;
pub mod mlp;
pub mod noise;
pub mod pendulum;
pub mod replay;
pub mod seeds;
pub mod td3;
pub mod train;

/// Treats subnormal floats as zero (x86 FTZ and DAZ) on this thread and on every thread of
/// rayon's global pool, where flex runs its matmuls. Adam's second moments and small
/// gradients drift into the subnormal range, where each operation costs ~100× more; XLA on
/// the CPU makes the same choice. [`td3::Td3::new`] calls it, so training, tests and benches
/// agree bit for bit. A no-op elsewhere than on x86-64.
pub fn flush_subnormals() {
    #[cfg(target_arch = "x86_64")]
    fn set() {
        // SAFETY: only sets the FTZ (bit 15) and DAZ (bit 6) flags of this thread's MXCSR.
        #[allow(deprecated)]
        unsafe {
            use std::arch::x86_64::{_mm_getcsr, _mm_setcsr};
            _mm_setcsr(_mm_getcsr() | 0x8040);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    fn set() {}
    set();
    rayon::broadcast(|_| set());
}

/// Per-dimension bounds of an env's actions; learners act in `[-1, 1]` per dimension.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionBounds {
    low: Vec<f32>,
    high: Vec<f32>,
}

impl ActionBounds {
    pub fn new(low: Vec<f32>, high: Vec<f32>) -> Self {
        assert!(low.len() == high.len() && low.iter().zip(&high).all(|(l, h)| l < h), "action bounds need low < high per dimension");
        Self { low, high }
    }

    /// Maps `normalized` `[N, d]` in `[-1, 1]` affinely onto `[low, high]` per dimension.
    pub fn to_env(&self, normalized: &[f32], out: &mut [f32]) {
        let d = self.low.len();
        for (k, (x, y)) in normalized.iter().zip(out.iter_mut()).enumerate() {
            let (lo, hi) = (self.low[k % d], self.high[k % d]);
            *y = lo + (x + 1.0) * 0.5 * (hi - lo);
        }
    }

    /// The inverse of [`Self::to_env`]: `env` `[N, d]` back onto `[-1, 1]` per dimension.
    pub fn to_normalized(&self, env: &[f32], out: &mut [f32]) {
        let d = self.low.len();
        for (k, (y, x)) in env.iter().zip(out.iter_mut()).enumerate() {
            let (lo, hi) = (self.low[k % d], self.high[k % d]);
            *x = 2.0 * (y - lo) / (hi - lo) - 1.0;
        }
    }
}
