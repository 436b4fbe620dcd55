//! The autopilot's working parts that are not the autopilot: the landing in progress, the
//! rotor the take-off's feed-forward knows, and the vision with its policy's counters. A leaf
//! below the autopilot (it imports nothing of it).
//!
//! Frames: world ENU; the landing's reference relative to the estimated platform.

use nalgebra::{Isometry3, Vector3};

use crate::control::assisted::ReferenceShaper;
use crate::control::landing::Landing;
use crate::vision::Vision;

/// The vision system that reads the camera's frames, the camera's mount, and what the policy
/// of when to search keeps.
pub(super) struct Perception {
    pub(super) vision: Vision,
    pub(super) body_from_camera: Isometry3<f64>,
    /// Frames in a row without a fix, and frames since the last search.
    pub(super) failed: u32,
    pub(super) since_search: u32,
}

/// A landing in progress: the state machine, its reference shaping and the heading it holds.
#[derive(Debug, Clone)]
pub(super) struct ActiveLanding {
    pub(super) landing: Landing,
    /// Shapes the reference *relative to the estimated platform*: a GPS fix moves the estimated
    /// helicopter and platform together, and a reference shaped in the world would lag that
    /// common move and fly the helicopter off the board.
    pub(super) shaper: ReferenceShaper,
    pub(super) yaw_rad: f64,
    /// Platform estimate and helicopter-to-platform estimate at the last control tick.
    pub(super) last: Option<(Vector3<f64>, Vector3<f64>)>,
}

/// What the take-off's ground-effect feed-forward needs to know of the rotor.
#[derive(Debug, Clone, Copy)]
pub struct RotorGeometry {
    pub radius_m: f64,
    pub hub_above_com_m: f64,
    pub min_height_over_radius: f64,
    pub ground_effect: bool,
}
