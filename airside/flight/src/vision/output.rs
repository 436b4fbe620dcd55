//! What the vision returns for a frame: the fix (if any), the corners used and dropped for
//! drawing, and the diagnostics (how the corners were found, what the search saw, why a pose was
//! refused).
//!
//! Frames: corners in image pixels (u right, v down); the fix is `platform_from_camera`.

use nalgebra::Point2;
use serde::{Deserialize, Serialize};

use crate::measure::VisionFix;

/// How the corners of a frame were found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Algorithm 1 from the prior.
    Tracking,
    /// The search in a window around where the prior puts the board (tracking failed).
    LocalSearch,
    /// The whole-image search (no prior, or tracking and the local search failed).
    Search,
}

/// Diagnostics of one frame (no timing: the caller measures time).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct VisionDiagnostics {
    pub method: Option<Method>,
    /// Whether tracking from the prior was tried and failed, so the search ran.
    pub tracking_lost: bool,
    pub threshold: Option<f64>,
    /// Rectangles expected in view from the prior (tracking).
    pub expected_rectangles: usize,
    /// Rectangles whose corners were found.
    pub rectangles: usize,
    /// Bright components and quadrilaterals seen by the search, and hypotheses it tested.
    pub components: usize,
    pub quads: usize,
    pub hypotheses: usize,
    /// Corners the pose solve dropped as not fitting.
    pub corners_dropped: usize,
    /// Why the last pose checked was refused, if it was.
    pub rejection: Option<Rejection>,
}

/// Why a set of found rectangles gave no fix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Rejection {
    /// No pose fits the corners.
    NoPose,
    /// The pose fits the corners too loosely, or only after dropping too many.
    PoorFit,
    /// The pose is too far from the prior, or turned too far from it.
    PriorJump,
    PriorTurn,
    /// The pattern's dark board is not where the pose puts it.
    BoardNotDark,
}

/// The result of one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VisionOutput {
    pub fix: Option<VisionFix>,
    /// Corners used by the pose (pixels), for drawing.
    pub corners_px: Vec<Point2<f64>>,
    /// Corners found but dropped by the pose solve (pixels).
    pub rejected_px: Vec<Point2<f64>>,
    pub diagnostics: VisionDiagnostics,
}
