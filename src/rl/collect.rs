//! `[collect]`: how one TD3 learner's experience is gathered (the flat agent's, Pendulum's),
//! apart from what [`Td3::update`](super::td3::Td3::update) reads (`[td3]`). The hierarchy's
//! layers each set their own (`[hrl.l1]`, …), so a hierarchy run has no `[collect]`.
//!
//! Configs from before the split spell these fields in `[td3]`;
//! [`accept_td3_spelling`] moves them into place before parsing.

use serde::{Deserialize, Serialize};

/// Defaults are Fujimoto et al.'s (the paper's reference code).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CollectConfig {
    /// Replay buffer capacity, transitions. Default `1_000_000`.
    pub buffer_size: usize,
    /// Env transitions collected with uniformly random actions before the first update.
    /// Default `25_000`.
    pub learning_starts: usize,
    /// Gradient updates per collected env transition once learning has started (SB3's
    /// `gradient_steps / train_freq`). Default `1`.
    pub updates_per_step: usize,
    /// Std of the Gaussian exploration noise, as a fraction of each action dimension's
    /// half-range. Default `0.1`.
    pub exploration_noise: f32,
}

impl Default for CollectConfig {
    fn default() -> Self {
        Self { buffer_size: 1_000_000, learning_starts: 25_000, updates_per_step: 1, exploration_noise: 0.1 }
    }
}

impl CollectConfig {
    /// Field names, as `[td3]` spelt them before the split.
    const FIELDS: [&str; 4] = ["buffer_size", "learning_starts", "updates_per_step", "exploration_noise"];

    /// Checks what serde cannot; errors name the field.
    pub fn validate(&self) -> anyhow::Result<()> {
        anyhow::ensure!(self.buffer_size > 0, "field `collect.buffer_size` must be >= 1");
        anyhow::ensure!(self.exploration_noise >= 0.0, "field `collect.exploration_noise` must be >= 0");
        Ok(())
    }
}

/// Moves the collection fields a file spells in `[td3]` (as before the split) to
/// `[collect]`, where that file does not already set them; `table` is the file's top level,
/// as read (before the defaults).
pub fn accept_td3_spelling(table: &mut toml::Table) {
    let Some(toml::Value::Table(td3)) = table.get_mut("td3") else { return };
    let moved: toml::Table = CollectConfig::FIELDS.iter().filter_map(|&k| td3.remove_entry(k)).collect();
    if moved.is_empty() {
        return;
    }
    crate::config::move_into(table, "collect", moved);
}
