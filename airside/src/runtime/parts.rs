//! The vehicle's working parts that are not the vehicle: the camera rig and the landing in
//! progress. A leaf below the vehicle loop (it imports nothing of it).
//!
//! Frames: world ENU; the landing's reference relative to the estimated platform.

use nalgebra::{Isometry3, Vector3};

use crate::control::assisted::ReferenceShaper;
use crate::control::landing::Landing;
use crate::rng::SimRng;
use crate::sensors::DelayLine;
use crate::sensors::camera::{CameraFrame, CameraSensor};
use crate::vision::Vision;

/// The camera, its delay line and the vision system that reads its frames.
pub(super) struct CameraRig {
    pub(super) sensor: CameraSensor,
    pub(super) line: DelayLine<CameraFrame>,
    pub(super) vision: Vision,
    pub(super) body_from_camera: Isometry3<f64>,
    pub(super) rng: SimRng,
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
pub(super) struct RotorGeometry {
    pub(super) radius_m: f64,
    pub(super) hub_above_com_m: f64,
    pub(super) min_height_over_radius: f64,
    pub(super) ground_effect: bool,
}
