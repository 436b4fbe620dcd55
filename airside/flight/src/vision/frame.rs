//! What the vision reads: a frame through `FrameSource` (an image in memory, or a camera frame
//! developed on demand in the windows asked for), and the one error of a frame it refuses.
//!
//! Frames: image pixels (u right, v down; a `PixelRect` holds columns `u0..u1`, rows `v0..v1`).

use image::GrayImage;

/// A rectangle of image pixels: columns `u0..u1`, rows `v0..v1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelRect {
    pub u0: u32,
    pub v0: u32,
    pub u1: u32,
    pub v1: u32,
}

/// Where the vision system reads a frame: an image in memory, or a camera frame whose pixels are
/// computed on demand (the simulation's windowed readout, `airside::sensors::camera::CameraFrame`).
pub trait FrameSource {
    /// The frame, with at least the pixels inside `reads` (`None`: all of them) valid.
    fn pixels(&mut self, reads: Option<&[PixelRect]>) -> &GrayImage;
}

impl FrameSource for &GrayImage {
    fn pixels(&mut self, _reads: Option<&[PixelRect]>) -> &GrayImage {
        self
    }
}

/// What the vision refuses to look at.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VisionError {
    #[error("image is {got_w} x {got_h} pixels but the camera is {want_w} x {want_h}")]
    ImageSize { got_w: u32, got_h: u32, want_w: u32, want_h: u32 },
}
