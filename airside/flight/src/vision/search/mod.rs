//! The whole-image search, for when there is no prior (first sight, after a loss): a global
//! threshold (Otsu), connected components of the bright pixels (run-length union-find,
//! `components`), the components that are filled quadrilaterals, their corners refined to
//! sub-pixel (`quads`), and a match to the pattern's layout (`layout`) that must show the
//! pattern's dark board where it predicts it (`dark`).
//!
//! The components are found on two levels: first on the image averaged over 2 x 2 pixels (a
//! quarter of the pixels and half the noise, so far fewer specks of textured ground to label),
//! then again at full resolution only in a window around each coarse blob that may be a
//! rectangle; the quadrilaterals come from the full-resolution blobs.
//!
//! Matching: every quadrilateral (largest first) is tried as every rectangle of the pattern in each
//! of its four corner rotations; the homography of that one correspondence must be a plausible
//! rigid view (equal column norms, orthogonal columns, camera above the board), and it predicts
//! where the other rectangles are. A hypothesis is accepted only when at least
//! `min_rectangles` rectangles agree, the pose fits them all within a pixel and the pattern's dark
//! board is dark where predicted: white clutter of other sizes does not line up that way.
//!
//! This module holds the search's top level (threshold, then quads, then the match, at two
//! thresholds); the steps are its children, which import each other but never this module, so
//! the re-exports below are the one way in from outside.
//!
//! Frames: image pixels (u right, v down); normalised camera coordinates; platform frame.

mod components;
mod dark;
mod layout;
mod params;
mod quads;

use nalgebra::Isometry3;

use crate::vision::camera_model::CameraModel;
use crate::vision::pattern::Pattern;
use crate::vision::pose::PoseParams;
use crate::vision::refine::Img;
use crate::vision::track::{FoundRectangle, otsu};

pub use dark::{DARK_FRACTION_OF_WHITE, board_is_dark, dark_limit};
pub use layout::correspondences;
pub use params::{SearchParams, SearchReport};
pub use quads::{Quad, SearchBuffers};

/// The rectangles the search found and the pose they give, if it found the pattern.
pub type SearchResult = Option<(Vec<FoundRectangle>, Isometry3<f64>)>;

/// The global threshold: Otsu over a subsample of the image.
fn image_threshold(img: &Img<'_>) -> Option<(f64, f64)> {
    let mut hist = [0u32; 256];
    for y in (0..img.height).step_by(2) {
        for &v in img.data[y * img.width..(y + 1) * img.width].iter().step_by(2) {
            hist[usize::from(v)] += 1;
        }
    }
    otsu(&hist)
}

/// Searches the whole image for the pattern; the rectangles found and the pose.
pub fn search(
    img: &Img<'_>,
    cam: &CameraModel,
    pattern: &Pattern,
    params: &SearchParams,
    pose_params: &PoseParams,
    buf: &mut SearchBuffers,
) -> (SearchResult, SearchReport) {
    let mut report = SearchReport::default();
    let Some((t, low_mean)) = image_threshold(img) else {
        return (None, report);
    };
    // Otsu may split the ground from the board rather than the white from both: try a threshold
    // nearer the dark class too.
    for threshold in [t, 0.5 * (t + low_mean)] {
        report.threshold = Some(threshold);
        report.components = quads::find_quads(img, cam, threshold, params.max_blobs, buf);
        report.quads = buf.quads.len();
        if let Some(h) = layout::match_pattern(
            img,
            cam,
            pattern,
            params,
            pose_params,
            &buf.quads,
            threshold,
            &mut report,
        ) {
            return (Some((h.found, h.pose)), report);
        }
    }
    (None, report)
}
