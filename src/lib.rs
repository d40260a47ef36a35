//! hrlnav: sensor-based navigation with hierarchical reinforcement learning.
//!
//! A batched 2D lidar simulator ([`sim::VecEnv`]) over procedural worlds ([`world`]),
//! evaluation metrics ([`eval`]), agents ([`agent`]), TD3 ([`rl`]), run folders ([`run`]) and
//! their training ([`train`]), the occupancy-grid VAEs ([`vae`]), PNG pictures ([`render`]),
//! Table 1 ([`report`]), the benchmark behind `hrlnav bench` ([`bench`]) and the ROS 2 nodes ([`ros2`]). The command line
//! ([`cli`]) parses and calls one of these per command.

pub mod ablations;
pub mod agent;
pub mod bench;
pub mod cli;
pub mod config;
pub mod eval;
pub mod fig4;
pub mod fsutil;
pub mod gpu;
pub mod progress;
pub mod render;
pub mod report;
pub mod rl;
pub mod ros2;
pub mod run;
pub mod sim;
pub mod train;
pub mod vae;
pub mod world;
