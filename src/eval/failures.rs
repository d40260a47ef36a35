//! Failed trials sorted by kind (`hrlnav eval --failures DIR`), so that a change to an agent
//! can be judged by which failures it removes:
//!
//! - a **collision** is laid at the layer whose action was impossible: L3's goal within the
//!   robot's radius of a wall (inside it, for the robot), else L2's subgoal within the radius
//!   of a wall, else L1, which hit a wall driving to a subgoal it could reach (an agent without
//!   goals, the flat one, has its collisions counted apart);
//! - a **time-out** is *stuck* where the robot stayed within [`STUCK_RADIUS`] over the
//!   episode's last [`STUCK_STEPS`] steps, *looping* where it drove more than
//!   [`LOOP_RATIO`] times the length of the ground it covered (cells of [`COVER_CELL`]
//!   visited), else *never saw the target* where no beam of any scan returned from it, else
//!   *saw the target*.
//!
//! The first trial of each kind is drawn as `DIR/<kind>-trial<k>.png`; `DIR/failures.json` holds the
//! counts and every failed trial's kind.

use std::collections::{BTreeMap, HashSet};
use std::path::Path;

use anyhow::{Context, Result};
use glam::Vec2;
use serde::Serialize;

use super::trials::RecordedEpisode;
use crate::sim::VecEnv;

/// A time-out is stuck where the robot stayed this close (m) to where it stood this many
/// steps before the end.
pub const STUCK_RADIUS: f32 = 0.5;
pub const STUCK_STEPS: usize = 100;
/// A time-out loops where the path driven is this many times the length of the ground covered.
pub const LOOP_RATIO: f32 = 3.0;
/// Side of the cells whose count measures the ground covered, m.
pub const COVER_CELL: f32 = 0.5;

/// Why a trial failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureKind {
    CollisionGoalInWall,
    CollisionSubgoalAtWall,
    CollisionClearSubgoal,
    /// The agent issues no goals (the flat agent, the random walker).
    CollisionNoGoals,
    TimeoutStuck,
    TimeoutLooping,
    TimeoutNeverSawTarget,
    TimeoutSawTarget,
}

impl FailureKind {
    pub fn name(self) -> String {
        serde_json::to_value(self).ok().and_then(|v| v.as_str().map(String::from)).expect("a unit variant")
    }
}

/// The kind of `ep`'s failure, for a robot of `radius` m; `None` where it succeeded.
pub fn classify(ep: &RecordedEpisode, radius: f32) -> Option<FailureKind> {
    let info = &ep.info;
    if info.success {
        return None;
    }
    if info.collision {
        let last = |goal: bool| ep.markers.iter().rev().find(|m| m.goal == goal).map(|m| m.position);
        let at_wall = |p: Vec2| ep.world.wall_distance_within(p, radius) < radius;
        return Some(match (last(true), last(false)) {
            (None, None) => FailureKind::CollisionNoGoals,
            (Some(goal), _) if at_wall(goal) => FailureKind::CollisionGoalInWall,
            (_, Some(subgoal)) if at_wall(subgoal) => FailureKind::CollisionSubgoalAtWall,
            _ => FailureKind::CollisionClearSubgoal,
        });
    }
    let t = &ep.trajectory;
    let tail = &t[t.len().saturating_sub(STUCK_STEPS + 1)..];
    if tail.iter().all(|p| p.distance(tail[0]) < STUCK_RADIUS) {
        return Some(FailureKind::TimeoutStuck);
    }
    let cells: HashSet<(i32, i32)> = t.iter().map(|p| ((p.x / COVER_CELL).floor() as i32, (p.y / COVER_CELL).floor() as i32)).collect();
    Some(if info.path_length > LOOP_RATIO * cells.len() as f32 * COVER_CELL {
        FailureKind::TimeoutLooping
    } else if !ep.saw_target {
        FailureKind::TimeoutNeverSawTarget
    } else {
        FailureKind::TimeoutSawTarget
    })
}

/// One failed trial.
#[derive(Debug, Clone, Serialize)]
pub struct Failure {
    pub trial: usize,
    pub kind: FailureKind,
}

/// The failures of an evaluation, by kind, with the first trial of each kind kept to draw.
#[derive(Default)]
pub struct Failures {
    pub failures: Vec<Failure>,
    samples: BTreeMap<FailureKind, (usize, RecordedEpisode)>,
}

#[derive(Serialize)]
struct FailuresJson<'a> {
    trials: usize,
    failed: usize,
    counts: BTreeMap<String, usize>,
    failures: &'a [Failure],
}

impl Failures {
    /// Trial `trial`, played as `ep` by a robot of `radius` m.
    pub fn add(&mut self, trial: usize, ep: &RecordedEpisode, radius: f32) {
        if let Some(kind) = classify(ep, radius) {
            self.failures.push(Failure { trial, kind });
            self.samples.entry(kind).or_insert_with(|| (trial, ep.clone()));
        }
    }

    /// Failed trials per kind, every kind listed.
    pub fn counts(&self) -> BTreeMap<String, usize> {
        let mut counts = BTreeMap::new();
        for f in &self.failures {
            *counts.entry(f.kind.name()).or_insert(0) += 1;
        }
        counts
    }

    /// Writes `dir/failures.json` (of `trials` trials) and `dir/<kind>.png`, the first trial
    /// of each kind drawn as it was played in `env`.
    pub fn write(&mut self, dir: &Path, trials: usize, env: &VecEnv) -> Result<()> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        self.failures.sort_by_key(|f| f.trial);
        let json = FailuresJson { trials, failed: self.failures.len(), counts: self.counts(), failures: &self.failures };
        crate::fsutil::write_atomic(&dir.join("failures.json"), format!("{}\n", serde_json::to_string_pretty(&json)?).as_bytes())?;
        for (kind, (trial, ep)) in &self.samples {
            ep.save_png(env, false, &dir.join(format!("{}-trial{trial}.png", kind.name())))?;
        }
        Ok(())
    }
}
