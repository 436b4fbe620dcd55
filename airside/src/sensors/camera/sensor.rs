//! The camera as a sensor of the simulation ([`Sensor`]): at its rate it fixes a frame's
//! exposure from the truth and leaves the pixels to be developed when read; it pools the image
//! buffers of frames nobody reads any more.
//!
//! Frames: the truth's `world_from_body` (body FLU to world ENU) and the mount's
//! `body_from_camera` give `world_from_camera`; the camera's motion in camera OpenCV axes.

use image::GrayImage;
use nalgebra::{Isometry3, Translation3};

use super::frame::{CameraFrame, CameraMotion};
use super::mount::CameraConfig;
use super::render::Renderer;
use crate::rng::SimRng;
use crate::sensors::Sensor;
use crate::sim::WorldTruth;
use crate::vision::{CameraModel, Pattern};

/// The camera as a sensor of the simulation: exposes a frame at its rate from the truth; the
/// pixels are developed when read.
#[derive(Debug, Clone)]
pub struct CameraSensor {
    renderer: Renderer,
    body_from_camera: Isometry3<f64>,
    rate_hz: f64,
    /// Image buffers of frames no longer read, drawn into again.
    pool: Vec<GrayImage>,
}

impl CameraSensor {
    pub fn new(
        cfg: &CameraConfig,
        camera: CameraModel,
        pattern: Pattern,
        texture_seed: u64,
    ) -> Self {
        Self {
            renderer: Renderer::new(camera, pattern, cfg.look(), texture_seed),
            body_from_camera: cfg.body_from_camera(),
            rate_hz: cfg.rate_hz,
            pool: Vec::new(),
        }
    }

    pub fn body_from_camera(&self) -> &Isometry3<f64> {
        &self.body_from_camera
    }

    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    pub fn renderer_mut(&mut self) -> &mut Renderer {
        &mut self.renderer
    }

    /// Hands back the buffer of a frame nobody reads any more.
    pub fn recycle(&mut self, image: GrayImage) {
        if self.pool.len() < 4 {
            self.pool.push(image);
        }
    }

    /// The true `world_from_camera` and the camera's motion (camera axes) of a truth. The motion
    /// is relative to the platform (the same as to the world while it stands still): the blur is
    /// one shift over the whole image, and the board on a moving truck is what the vision reads,
    /// so the ground beside it is blurred too little there.
    pub fn camera_truth(&self, truth: &WorldTruth) -> (Isometry3<f64>, CameraMotion) {
        let hs = &truth.heli;
        let world_from_body =
            Isometry3::from_parts(Translation3::from(hs.pos_in_world_m), hs.world_from_body);
        let world_from_camera = world_from_body * self.body_from_camera;
        let r_bc = self.body_from_camera.rotation;
        let vel_body = hs.world_from_body.inverse()
            * (hs.vel_in_world_mps - truth.platform.vel_in_world_mps)
            + hs.rate_in_body_radps.cross(&self.body_from_camera.translation.vector);
        let motion = CameraMotion {
            vel_mps: r_bc.inverse() * vel_body,
            rate_radps: r_bc.inverse() * hs.rate_in_body_radps,
        };
        (world_from_camera, motion)
    }
}

impl Sensor for CameraSensor {
    type Output = CameraFrame;

    fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn sample(&mut self, truth: &WorldTruth, _now_s: f64, rng: &mut SimRng) -> CameraFrame {
        let (world_from_camera, motion) = self.camera_truth(truth);
        let exposure = self.renderer.expose(
            &world_from_camera,
            Some(&truth.platform),
            &[],
            Some(&motion),
            rng,
        );
        let buffer = self.pool.pop().unwrap_or_default();
        self.renderer.start_frame(exposure, buffer)
    }
}
