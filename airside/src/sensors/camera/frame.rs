//! What a camera frame is: the [`Exposure`] fixed when the camera samples (pose, scene, the
//! frame's random draws) and the [`CameraFrame`] whose 8 x 8 blocks are developed on demand by
//! the renderer ([`Renderer::develop`](super::Renderer::develop)); the scene's parts that are
//! not the board: clutter on the ground ([`GroundPatch`]) and the camera's motion
//! ([`CameraMotion`]).
//!
//! Frames: `world_from_camera` maps camera OpenCV axes (x right, y down, z optical axis) to the
//! world (ENU); clutter lies in world x/y; the motion is in camera axes.

use image::GrayImage;
use nalgebra::{Isometry3, Vector3};

use crate::sim::PlatformTruth;

/// What a frame's pixels depend on, fixed at the moment of exposure: the camera's true pose, the
/// scene, and the frame's own random draws.
#[derive(Debug, Clone)]
pub struct Exposure {
    pub world_from_camera: Isometry3<f64>,
    pub platform: Option<PlatformTruth>,
    pub clutter: Vec<GroundPatch>,
    pub motion: Option<CameraMotion>,
    pub(super) gain: f64,
    pub(super) seed: u64,
}

/// A camera frame whose pixels are computed when first read
/// ([`Renderer::develop`](super::Renderer::develop)), like a sensor's windowed readout:
/// tracking reads only the window around the expected pattern, the search and the station the
/// whole frame. Developed pixels are exactly those of a whole-frame render of the same exposure;
/// the others are not part of the frame (a delivery says whether it is complete).
#[derive(Debug, Clone)]
pub struct CameraFrame {
    pub(super) exposure: Exposure,
    pub(super) image: GrayImage,
    /// Per 8 x 8 block, row-major: whether its pixels are computed.
    pub(super) developed: Vec<bool>,
    pub(super) pending: usize,
    /// Unique in the process for each exposure (copies of a frame share it): what the
    /// renderer's per-frame corner points are kept for.
    pub(super) id: u64,
}

impl CameraFrame {
    pub fn exposure(&self) -> &Exposure {
        &self.exposure
    }

    /// The pixels so far (undeveloped blocks hold stale values: see
    /// [`Renderer::start_frame`](super::Renderer::start_frame)).
    pub fn image(&self) -> &GrayImage {
        &self.image
    }

    /// Whether every pixel is developed.
    pub fn is_complete(&self) -> bool {
        self.pending == 0
    }

    pub fn into_image(self) -> GrayImage {
        self.image
    }
}

/// A flat patch lying on the ground (clutter for tests): a rotated rectangle of one grey level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundPatch {
    pub center_in_world_m: [f64; 2],
    pub size_m: [f64; 2],
    pub angle_rad: f64,
    pub grey: f64,
}

/// The camera's motion during the exposure, camera axes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CameraMotion {
    pub vel_mps: Vector3<f64>,
    pub rate_radps: Vector3<f64>,
}
