//! The losses of TD3 updates, kept as tensors on the learner's device and read back only when
//! a metrics row is written (as FastTD3 does): reading one back after every update would make
//! each update wait for the device.

use burn::tensor::Tensor;

/// The losses of one update, `[1]` each on the learner's plain device: the twin critics'
/// summed squared TD error per sample, and the actor's `−Q1` when this update stepped the
/// actor.
#[derive(Debug, Clone)]
pub struct Td3Losses {
    pub critic: Tensor<1>,
    pub actor: Option<Tensor<1>>,
}

/// [`Td3Losses`] read back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossValues {
    pub critic: f32,
    pub actor: Option<f32>,
}

impl Td3Losses {
    /// The values; waits for the device.
    pub fn read(&self) -> LossValues {
        LossValues { critic: self.critic.clone().into_scalar::<f32>(), actor: self.actor.clone().map(|a| a.into_scalar::<f32>()) }
    }
}

/// Tensors of one kind of loss, concatenated on the device every [`LossLog::CHUNK`] pushes so
/// that a long window holds a few tensors rather than one per update.
#[derive(Debug, Clone, Default)]
struct LossColumn {
    chunks: Vec<Tensor<1>>,
    pending: Vec<Tensor<1>>,
    n: u64,
}

impl LossColumn {
    fn push(&mut self, loss: Tensor<1>) {
        self.pending.push(loss);
        self.n += 1;
        if self.pending.len() == LossLog::CHUNK {
            self.chunks.push(Tensor::cat(std::mem::take(&mut self.pending), 0));
        }
    }

    /// The sum in f64, in push order (the order an f64 running sum of read-back values takes).
    fn sum(&self) -> f64 {
        let parts: Vec<Tensor<1>> = self.chunks.iter().chain(&self.pending).cloned().collect();
        if parts.is_empty() {
            return 0.0;
        }
        let values = Tensor::cat(parts, 0).into_data().try_to_vec::<f32>().expect("f32 losses");
        values.iter().fold(0.0f64, |sum, &x| sum + x as f64)
    }
}

/// The losses of a window of updates (one metrics row's), read back in one go by
/// [`LossLog::sums`].
#[derive(Debug, Clone, Default)]
pub struct LossLog {
    critic: LossColumn,
    actor: LossColumn,
}

/// A window's loss sums and counts.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LossSums {
    pub critic_sum: f64,
    pub critic_n: u64,
    pub actor_sum: f64,
    pub actor_n: u64,
}

impl LossSums {
    /// Mean critic loss per update, NaN without one.
    pub fn critic_mean(&self) -> f64 {
        per(self.critic_sum, self.critic_n)
    }

    /// Mean actor loss per actor update, NaN without one.
    pub fn actor_mean(&self) -> f64 {
        per(self.actor_sum, self.actor_n)
    }
}

fn per(sum: f64, n: u64) -> f64 {
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

impl LossLog {
    /// Pushes per concatenation; one costs far less than the 256 updates it gathers.
    const CHUNK: usize = 256;

    pub fn push(&mut self, losses: Td3Losses) {
        self.critic.push(losses.critic);
        if let Some(a) = losses.actor {
            self.actor.push(a);
        }
    }

    /// Updates logged.
    pub fn len(&self) -> u64 {
        self.critic.n
    }

    pub fn is_empty(&self) -> bool {
        self.critic.n == 0
    }

    /// The sums and counts; waits for the device.
    pub fn sums(&self) -> LossSums {
        LossSums { critic_sum: self.critic.sum(), critic_n: self.critic.n, actor_sum: self.actor.sum(), actor_n: self.actor.n }
    }
}
