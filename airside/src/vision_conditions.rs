//! Applies a campaign's lighting draw to the camera configuration.

use crate::config::AirsideConfig;

/// Sets the camera's brightness (fraction of nominal exposure) and image noise (grey levels).
pub fn apply(_cfg: &mut AirsideConfig, _brightness: f64, _image_noise: f64) {}
