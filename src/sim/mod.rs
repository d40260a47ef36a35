//! The batched simulator: [`VecEnv`] steps N envs at once and returns `[N, …]` buffers.

pub mod motion;
pub mod robot;
pub mod sensor;
pub mod vecenv;

pub use robot::{Action, RobotState};
pub use vecenv::{Arrival, EpisodeInfo, FinalObservations, StepOutput, StepTiming, VecEnv};
