//! The vision system (paper, Section II.B): finds the platform's pattern in the camera image and
//! turns corner correspondences into the camera's pose in the platform frame, with a covariance.
//!
//! With a prior pose it tracks (Algorithm 1, [`track`]); when tracking loses the pattern it
//! searches ([`search`]) around where the prior puts the board, and without a prior the whole
//! image. The corners then give the pose ([`pose`]).
//!
//! Frames: image pixels (u right, v down, integer values at pixel centres); camera = OpenCV axes
//! (x right, y down, z optical axis); platform frame (board centre, x/y on the board, z up). The
//! pose is `platform_from_camera`: `p_platform = R p_camera + t`, which the JSON of the commands
//! writes as `R_platform_camera` (rows) and `t_platform_camera` (metres).
//!
//! The per-frame policy (track, else search around the board, else the whole image, and the
//! checks a fix must pass) is `Vision` (`system`); its tuning and the closed loop's throttle are
//! in `params`, what it reads and returns in `frame` and `output`, the commands' pose JSON in
//! `pose_json`. Those are private and re-exported here, so their items keep their paths
//! (`flight::vision::Vision`, ...); they import one another and the public sub-modules, never
//! this module.

pub mod camera_model;
pub mod pattern;
pub mod pose;
pub mod refine;
pub mod search;
pub mod track;

mod frame;
mod output;
mod params;
mod pose_json;
mod system;

pub use camera_model::{CameraModel, CameraModelError};
pub use frame::{FrameSource, PixelRect, VisionError};
pub use output::{Method, Rejection, VisionDiagnostics, VisionOutput};
pub use params::{VisionLoopConfig, VisionParams};
pub use pattern::{Pattern, PatternError, Rectangle};
pub use pose::{Correspondence, PoseParams};
pub use pose_json::PoseJson;
pub use search::SearchParams;
pub use system::{TIGHT_GROW, Vision, WIDE_GROW, search_min_range_m};
pub use track::FoundRectangle;

#[cfg(test)]
mod tests;
