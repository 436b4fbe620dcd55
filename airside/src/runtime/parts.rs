//! The vehicle's camera rig: the simulated camera, its delay line and its random stream. A leaf
//! below the vehicle loop (it imports nothing of it).
//!
//! Frames: the camera's mount in the body (`[camera]`); see `sensors::camera`.

use crate::rng::SimRng;
use crate::sensors::DelayLine;
use crate::sensors::camera::{CameraFrame, CameraSensor};

/// The camera and its delay line.
pub(super) struct CameraRig {
    pub(super) sensor: CameraSensor,
    pub(super) line: DelayLine<CameraFrame>,
    pub(super) rng: SimRng,
}
