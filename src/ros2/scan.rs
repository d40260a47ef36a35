//! Any `sensor_msgs/LaserScan` onto the trained lidar: the beams the policy was trained on,
//! with the simulator's ranges and hit classes.
//!
//! Each trained beam takes the nearest return among the scan's beams within half a trained
//! beam spacing of its direction (the conservative choice for a denser lidar: a thin leg
//! seen by one fine beam stays in the coarse scan), else the scan's nearest beam. REP 117's
//! NaN, ±inf, values below `range_min` and above `range_max` are no return: the trained
//! lidar's `range_max` with [`HitClass::None`]. A return whose intensity reaches the target
//! threshold is the target ([`HitClass::Target`]: the simulator's pole, a retro-reflective
//! pole on a real robot); every other return is a wall.

use std::f32::consts::TAU;

use super::msg::LaserScan;
use crate::sim::sensor::{HitClass, LidarSpec};

/// Why a scan cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScanError {
    /// Bad in itself: the driver stops the robot and waits for a good one.
    #[error("malformed scan: {0}")]
    Malformed(String),
    /// Well formed, but its field of view does not cover the trained lidar's.
    #[error("the scan covers {scan}, the policy was trained on {trained}: it cannot see all the trained beams")]
    FieldOfView { scan: String, trained: String },
}

/// The trained beams' directions and range limits, and the target threshold.
pub struct ScanAdapter {
    trained: LidarSpec,
    target_intensity: f32,
}

/// A scan's beams as a sorted fan: `angle_min + k · increment`, increment > 0.
struct Fan {
    angle_min: f32,
    increment: f32,
    beams: usize,
    full_circle: bool,
    /// The message's beam order runs clockwise (negative increment).
    reversed: bool,
}

impl Fan {
    fn of(scan: &LaserScan) -> Result<Self, ScanError> {
        let n = scan.ranges.len();
        if n == 0 {
            return Err(ScanError::Malformed("no ranges".into()));
        }
        if scan.intensities.len() != n {
            return Err(ScanError::Malformed(format!("{} intensities for {n} ranges (the target is recognised by its intensity)", scan.intensities.len())));
        }
        let (a, inc) = (scan.angle_min, scan.angle_increment);
        if !(a.is_finite() && inc.is_finite() && inc != 0.0 && scan.range_max.is_finite() && scan.range_max > 0.0) {
            return Err(ScanError::Malformed(format!(
                "angle_min {a}, angle_increment {inc}, range_max {}: needs finite angles, a non-zero increment and range_max > 0",
                scan.range_max
            )));
        }
        let reversed = inc < 0.0;
        let (angle_min, increment) = if reversed { (a + inc * (n - 1) as f32, -inc) } else { (a, inc) };
        let full_circle = increment * n as f32 >= TAU - 0.5 * increment;
        Ok(Self { angle_min, increment, beams: n, full_circle, reversed })
    }

    fn describe(&self) -> String {
        let last = self.angle_min + self.increment * (self.beams - 1) as f32;
        format!("[{:.4}, {:.4}] rad in {} beams", self.angle_min, last, self.beams)
    }

    /// The message index of sorted beam `k` (which wraps on a full circle).
    fn index(&self, k: i64) -> Option<usize> {
        let n = self.beams as i64;
        let k = if self.full_circle { k.rem_euclid(n) } else { k };
        (0..n).contains(&k).then(|| if self.reversed { (n - 1 - k) as usize } else { k as usize })
    }

    /// Fractional sorted-beam position of direction `phi`, near `[0, beams)`.
    fn position(&self, phi: f32) -> f32 {
        let rel = phi - self.angle_min;
        let rel = if self.full_circle { rel.rem_euclid(TAU) } else { rel };
        rel / self.increment
    }
}

impl ScanAdapter {
    pub fn new(trained: LidarSpec, target_intensity: f32) -> Self {
        Self { trained, target_intensity }
    }

    pub fn beams(&self) -> usize {
        self.trained.beams as usize
    }

    /// `scan` as the trained lidar's `ranges` and `hits` ([`HitClass`] as `u32`), one per
    /// trained beam.
    pub fn adapt(&self, scan: &LaserScan, ranges: &mut [f32], hits: &mut [u32]) -> Result<(), ScanError> {
        let fan = Fan::of(scan)?;
        self.check_coverage(&fan)?;
        let half = 0.5 * self.trained.angle_increment / fan.increment;
        for k in 0..self.beams() {
            let c = fan.position(self.trained.beam_angle(k as u32));
            let (lo, hi) = ((c - half).ceil() as i64, (c + half).ceil() as i64 - 1);
            let window = (lo..=hi).filter_map(|j| fan.index(j));
            let nearest = window.filter_map(|i| self.valid(scan, i).map(|r| (r, i))).min_by(|a, b| a.0.total_cmp(&b.0));
            let fallback = || fan.index(c.round() as i64).and_then(|i| self.valid(scan, i).map(|r| (r, i)));
            (ranges[k], hits[k]) = match nearest.or_else(fallback) {
                Some((r, i)) => (r, if scan.intensities[i] >= self.target_intensity { HitClass::Target } else { HitClass::Wall } as u32),
                None => (self.trained.range_max, HitClass::None as u32),
            };
        }
        Ok(())
    }

    /// Beam `i`'s range as the trained lidar reads it, if it is a return.
    fn valid(&self, scan: &LaserScan, i: usize) -> Option<f32> {
        let r = scan.ranges[i];
        let ok = r.is_finite() && r >= scan.range_min && r <= scan.range_max;
        // A return beyond the trained range is what the trained lidar would not have seen.
        (ok && r <= self.trained.range_max).then(|| r.max(self.trained.range_min))
    }

    /// Every trained beam lies within the scan's fan (half a scan beam beyond its ends).
    fn check_coverage(&self, fan: &Fan) -> Result<(), ScanError> {
        if fan.full_circle {
            return Ok(());
        }
        let covered = (0..self.trained.beams).all(|k| {
            let c = fan.position(self.trained.beam_angle(k));
            c >= -0.5 && c <= fan.beams as f32 - 0.5
        });
        if covered {
            return Ok(());
        }
        let t = &self.trained;
        let trained = format!("[{:.4}, {:.4}] rad in {} beams", t.angle_min, t.beam_angle(t.beams - 1), t.beams);
        Err(ScanError::FieldOfView { scan: fan.describe(), trained })
    }
}
