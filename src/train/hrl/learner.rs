//! One layer's learning beside its TD3 networks (the agent holds those: acting needs them).

use crate::agent::hrl::LayerSettings;
use crate::rl::losses::LossLog;
use crate::rl::replay::ReplayBuffer;
use crate::rl::td3::Td3;
use crate::train::hac::Transition;

/// Weight of the newest transition in a layer's running reward.
const RUNNING_RATE: f32 = 1e-3;

/// One layer's replay, the updates it is owed, its running reward, whether it still collects
/// hindsight transitions, and its share of the metrics window.
#[derive(Debug, Clone)]
pub struct Learner {
    pub settings: LayerSettings,
    pub replay: ReplayBuffer,
    /// Updates owed (fractions of `updates_per_transition` and `updates_per_vec_step`
    /// accumulate).
    pub credit: f32,
    /// Running mean reward per transition of the layer's own interactions, hindsight goals
    /// left out (`None` before the first).
    pub running: Option<f32>,
    /// Transitions that mean followed since this learner was made (a resumed run counts
    /// afresh, its running mean restored): the switch-off waits for the mean to settle.
    pub stored: u64,
    pub hindsight: bool,
    pub window: LayerWindow,
    /// A frozen layer (`hrl.frozen_lower`) stores nothing and learns nothing.
    pub frozen: bool,
}

/// One layer's share of a metrics window.
#[derive(Debug, Clone, Default)]
pub struct LayerWindow {
    pub transitions: u64,
    pub reward_sum: f64,
    pub updates: u64,
    /// Read back when the row is written, so that an update never waits for the device.
    pub losses: LossLog,
}

impl Learner {
    pub fn new(settings: &LayerSettings, td3: &Td3, frozen: bool) -> Self {
        // A frozen layer's replay is never filled.
        let capacity = if frozen { 1 } else { settings.buffer_size };
        Self {
            settings: settings.clone(),
            replay: ReplayBuffer::new(capacity, td3.obs_dim(), td3.act_dim()),
            credit: 0.0,
            running: None,
            stored: 0,
            hindsight: true,
            window: LayerWindow::default(),
            frozen,
        }
    }

    /// The layer acts uniformly at random until its replay holds `learning_starts` transitions.
    pub fn warming_up(&self) -> bool {
        !self.frozen && self.replay.len() < self.settings.learning_starts
    }

    /// Stores `t`, owes its updates, and follows the running reward, which ends hindsight
    /// transitions for good once it passes `hindsight_until` (not before it has settled).
    pub fn store(&mut self, t: &Transition) {
        if self.push(t) {
            self.follow(t.reward);
        }
    }

    pub fn store_all(&mut self, transitions: Vec<Transition>) {
        transitions.iter().for_each(|t| self.store(t));
    }

    /// Stores hindsight goals without following their rewards: they reach their relabelled
    /// goals by construction, so counting them would pass any level early (measured:
    /// results/ablations/search-hrl-paper/rooms, `switchoff`).
    pub fn store_relabelled(&mut self, transitions: Vec<Transition>) {
        transitions.iter().for_each(|t| {
            self.push(t);
        });
    }

    /// Stores `t` in the replay and the window and owes its updates; false for a frozen layer.
    fn push(&mut self, t: &Transition) -> bool {
        if self.frozen {
            return false;
        }
        self.replay.push(&t.obs, &t.action, &[t.reward], &t.next, &[t.terminal]);
        self.credit += self.settings.updates_per_transition;
        self.window.transitions += 1;
        self.window.reward_sum += t.reward as f64;
        true
    }

    /// The running mean of the layer's own interactions' rewards, and the switch-off.
    fn follow(&mut self, reward: f32) {
        self.stored += 1;
        let r = self.running.map_or(reward, |m| m + RUNNING_RATE * (reward - m));
        self.running = Some(r);
        // The running mean starts at the first transition's reward, so it says something only
        // once it has followed about 1 / RUNNING_RATE of them, after the warm-up's random ones.
        let settled = self.stored >= (1.0 / RUNNING_RATE) as u64 && self.replay.len() >= self.settings.learning_starts;
        if let Some(level) = self.settings.hindsight_until.filter(|_| settled) {
            self.hindsight &= r < level;
        }
    }

    /// The updates owed, on `td3`, once the replay holds a batch and the warm-up is over (owed
    /// updates lapse before); how many were made.
    pub fn learn(&mut self, td3: &mut Td3) -> u64 {
        if self.frozen {
            return 0;
        }
        if self.settings.updates_per_vec_step > 0.0 {
            self.credit += self.settings.updates_per_vec_step;
        }
        if self.replay.len() < self.settings.learning_starts.max(td3.config().batch_size) {
            self.credit = 0.0;
            return 0;
        }
        let mut made = 0;
        while self.credit >= 1.0 {
            self.credit -= 1.0;
            self.window.losses.push(td3.update(&self.replay));
            self.window.updates += 1;
            made += 1;
        }
        made
    }
}
