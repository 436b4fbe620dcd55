//! The search's tuning (`SearchParams`, set with the vision's parameters) and what one search
//! reports (`SearchReport`, for the frame's diagnostics). A leaf: the search's steps read the
//! tuning and fill in the report.
//!
//! Frames: none; sizes are in image pixels.

/// Diagnostics of one search.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SearchReport {
    pub threshold: Option<f64>,
    pub components: usize,
    pub quads: usize,
    pub hypotheses: usize,
}

/// Tuning of the search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchParams {
    pub min_rectangles: usize,
    pub min_side_px: f64,
    pub max_rms_px: f64,
    /// Fraction of the predicted dark-board points that must be dark.
    pub min_dark_fraction: f64,
    /// Fraction of the rectangles predicted in view at twice `min_side_px` that must be found.
    pub min_found_fraction: f64,
    /// The largest blobs of the half-resolution image looked at again at full resolution. A
    /// textured ground gives about 200 candidates, the pattern 13; a threshold that falls in the
    /// noise (the bare board filling the view just before touchdown) gives thousands of specks,
    /// and looking at each would cost ten times a normal frame.
    pub max_blobs: usize,
}

impl Default for SearchParams {
    fn default() -> Self {
        Self {
            min_rectangles: 3,
            min_side_px: 4.0,
            max_rms_px: 1.0,
            min_dark_fraction: 0.85,
            min_found_fraction: 0.6,
            max_blobs: 160,
        }
    }
}
