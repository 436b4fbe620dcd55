//! The vision's configuration: `[vision]`, the closed loop's throttle of the whole-image search
//! while frames keep failing, and `VisionParams`, the tuning of one frame's processing (what a
//! fix must pass, and the pose solve's and the search's own tuning).
//!
//! Frames: sizes in image pixels; the prior gates in the platform frame (metres, radians).

use serde::Deserialize;

use crate::vision::pose::PoseParams;
use crate::vision::search::SearchParams;

/// `[vision]`: the vision system in the closed loop.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisionLoopConfig {
    /// While frames keep failing, the whole-image search runs on every frame for this many
    /// frames, then on one frame in `lost_search_every`. Without a prior (no fix within the
    /// landing's target timeout) the frames not searched are not read (in simulation, not
    /// rendered); with one every frame is tracked, and searched around the board when tracking
    /// fails. A search of a frame without the pattern costs several tracking frames, and a lost
    /// pattern is rarely back within one frame: at 30 Hz and 5 the search still runs six times
    /// a second.
    pub lost_search_frames: u32,
    pub lost_search_every: u32,
}

impl VisionLoopConfig {
    pub fn validate(&self, s: &str) -> Result<(), crate::config::ConfigError> {
        use crate::config::check;
        check::in_range(s, "lost_search_frames", f64::from(self.lost_search_frames), 0.0, 1e6)?;
        check::in_range(s, "lost_search_every", f64::from(self.lost_search_every), 1.0, 1000.0)
    }

    /// Whether a frame without a prior is searched, after `failed` frames in a row without a
    /// fix of which the last search was `since_search` frames ago.
    pub fn search_now(&self, failed: u32, since_search: u32) -> bool {
        failed < self.lost_search_frames || since_search + 1 >= self.lost_search_every
    }
}

/// Tuning of the vision system.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisionParams {
    /// A rectangle smaller than this (its smallest projected side) is not tracked.
    pub min_side_px: f64,
    /// A fix is refused if its corners' RMS reprojection error exceeds this, or if the pose solve
    /// dropped more than this fraction of the corners.
    pub max_rms_px: f64,
    pub max_dropped_fraction: f64,
    /// Tracking refuses a pose further from the prior than the larger of `prior_gate_m` and
    /// `prior_gate_frac` of the prior's range, or turned more than `prior_gate_rad`; the search
    /// runs instead.
    pub prior_gate_m: f64,
    pub prior_gate_frac: f64,
    pub prior_gate_rad: f64,
    pub pose: PoseParams,
    pub search: SearchParams,
}

impl Default for VisionParams {
    fn default() -> Self {
        Self {
            min_side_px: 5.0,
            max_rms_px: 0.6,
            max_dropped_fraction: 0.25,
            prior_gate_m: 0.2,
            prior_gate_frac: 0.2,
            prior_gate_rad: 10f64.to_radians(),
            pose: PoseParams::default(),
            search: SearchParams::default(),
        }
    }
}
