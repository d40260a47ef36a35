//! Never driving blind: whether the inputs are good enough to act on, and one log line each
//! time the answer changes (Nav2's Collision Monitor and controller watchdogs: stop on stale
//! or bad data, say why once, resume by themselves).

use std::time::{Duration, Instant};

/// The inputs watched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    Scan,
    Odom,
}

impl Input {
    fn topic(self) -> &'static str {
        match self {
            Self::Scan => "/scan",
            Self::Odom => "/odom",
        }
    }
}

/// The last good message of each input and the last bad one's reason.
#[derive(Debug)]
pub struct Watchdog {
    timeout: Duration,
    last_good: [Option<Instant>; 2],
    fault: [Option<String>; 2],
    /// The reason last logged; `None` while driving.
    logged: Option<String>,
}

impl Watchdog {
    /// Inputs are stale after `timeout` without a good message.
    pub fn new(timeout: Duration) -> Self {
        Self { timeout, last_good: [None, None], fault: [None, None], logged: None }
    }

    /// A good message of `input` arrived at `now`: it clears that input's fault.
    pub fn good(&mut self, input: Input, now: Instant) {
        self.last_good[input as usize] = Some(now);
        self.fault[input as usize] = None;
    }

    /// A bad message of `input`: the robot stops until a good one arrives.
    pub fn bad(&mut self, input: Input, reason: String) {
        self.fault[input as usize] = Some(reason);
    }

    /// Why the robot must not drive at `now`, if it must not.
    pub fn reason(&self, now: Instant) -> Option<String> {
        for input in [Input::Scan, Input::Odom] {
            if let Some(f) = &self.fault[input as usize] {
                return Some(format!("{}: {f}", input.topic()));
            }
            match self.last_good[input as usize] {
                None => return Some(format!("no message on {} yet", input.topic())),
                Some(t) if now.duration_since(t) > self.timeout => {
                    return Some(format!("{} silent for more than {:.1} s", input.topic(), self.timeout.as_secs_f64()));
                }
                Some(_) => {}
            }
        }
        None
    }

    /// The line to log for the state at `now`, where it differs from the last one logged.
    pub fn transition(&mut self, now: Instant) -> Option<String> {
        let reason = self.reason(now);
        if reason == self.logged {
            return None;
        }
        let line = match &reason {
            Some(r) => format!("stopping: {r}"),
            None => "resuming: /scan and /odom are good".to_string(),
        };
        self.logged = reason;
        Some(line)
    }
}
