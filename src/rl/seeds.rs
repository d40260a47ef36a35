//! One run seed, many random streams. A run's envs take seeds `seed + i` (env `i`); every other
//! stream starts at `seed + k·2³²` ([`stream`]), so that no env count reaches the next stream;
//! a resumed session's envs start from `seed + r·2⁴⁰ + i` ([`resumed`], `r` the resumes so
//! far), past the first 256 streams.

/// Distance between two streams of one run.
pub const STREAM_STRIDE: u64 = 1 << 32;
/// Distance between the env seeds of two sessions of one run.
pub const RESUME_STRIDE: u64 = 1 << 40;

/// The networks' initialisation, then their minibatches and target smoothing noise.
pub const LEARNER: u64 = 1;
/// Warm-up actions, exploration noise (and a hierarchy's tests and `p3` batches).
pub const EXPLORATION: u64 = 2;
/// Evaluation envs (the Pendulum trainer's).
pub const EVALUATION: u64 = 3;

/// The first seed of stream `k` of `seed`.
pub fn stream(seed: u64, k: u64) -> u64 {
    seed.wrapping_add(k * STREAM_STRIDE)
}

/// The first env seed of a session after `resumes` resumes of a run seeded `seed`.
pub fn resumed(seed: u64, resumes: u64) -> u64 {
    seed.wrapping_add(resumes * RESUME_STRIDE)
}
