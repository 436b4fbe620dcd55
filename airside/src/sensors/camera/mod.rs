//! The camera: its mounting on the helicopter (`[camera]` of the airside config) and the
//! simulation of the 8-bit grayscale image it sees.
//!
//! Frames: body FLU; camera OpenCV axes (x right, y down, z optical axis); world ENU; platform
//! frame (board centre, z up, rotated by the heading about world z); image pixels (u right, v
//! down, integer values at pixel centres).
//!
//! The nominal mount looks straight down with the top of the image forward: camera x = body -y
//! (right), camera y = body -x (backward), camera z = body -z (down). `mount_rpy_deg` is a small
//! rotation from that, roll/pitch/yaw about the camera's own x/y/z axes (ZYX order).
//!
//! Rendering: every pixel's ray (undistorted once, at construction) meets the board's plane and
//! the ground plane. The board and its rectangles are drawn with analytic area coverage over the
//! pixel's footprint on the board plane (anti-aliased edges, plus a little optical blur), the
//! ground with a procedural texture fixed to the world (tiled, generated once from the seed) and
//! optional clutter patches, anti-aliased over the footprint on the ground. To keep a frame
//! under a millisecond, the image is first split into 8 x 8 pixel blocks whose corners are
//! projected: a block whose grown footprint lies wholly on the dark board or inside one white
//! rectangle is filled with that grey level, one wholly on plain ground reads the texture at
//! ground points interpolated between its corners, and only blocks near an edge (or near the
//! horizon) compute each pixel's own ray and coverage. Then brightness, vignetting, optional
//! motion blur along the image motion over the exposure, and sensor noise: each row adds a
//! slice, at a random offset, of a fixed shuffled table of standard normal draws. Randomness
//! comes only from the generator passed in (one brightness draw and one seed per frame), so the
//! same seed gives the same image bit for bit.
//!
//! Development on demand: the camera as a sensor ([`CameraSensor`]) fixes a frame's
//! [`Exposure`] when it samples and computes pixels only when they are read
//! ([`Renderer::develop`], block by block), as a machine-vision sensor reads out a window. Each
//! row's noise offset is drawn in row order from the frame's seed whatever is developed, so a
//! developed pixel equals the whole-frame render's. Tracking then pays for the windows around
//! the rectangles it expects, not for the frame.
//!
//! The modules, bottom up: `mount` (the `[camera]` config: mount and look), `frame` (what a
//! frame is: its exposure and its developed blocks), `noise` and `texture` (the fixed tables a
//! renderer builds once), `render` (the renderer's state, its construction and the development
//! of a frame), `blocks` (a frame's geometry and the classification of its 8 x 8 blocks),
//! `shade` (the grey levels of the pixels before exposure and noise), `sensor` (the camera as a
//! simulated sensor). `blocks` and `shade` add methods to the renderer of `render`, which calls
//! them without importing them, so the imports point one way.

mod blocks;
mod frame;
mod mount;
mod noise;
mod render;
mod sensor;
mod shade;
mod texture;

pub use frame::{CameraFrame, CameraMotion, Exposure, GroundPatch};
pub use mount::{CameraConfig, ImageLook};
pub use render::{Developing, Renderer};
pub use sensor::CameraSensor;

#[cfg(test)]
mod tests;
