//! The safety pilot's switch: what the flight stack does with the pilot's sticks. In manual the
//! pilot's sticks replace the computer's at once; sticks that stop arriving are centred (the
//! stabiliser then holds attitude), never held at their last value.

use serde::Deserialize;

use crate::config::{ConfigError, check};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PilotConfig {
    /// Pilot sticks older than this fall back to centred sticks (the stabiliser holds attitude),
    /// never to the last value.
    pub stale_after_s: f64,
}

impl PilotConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "stale_after_s", self.stale_after_s, 0.01, 10.0)
    }
}
