//! The dark-board check: a pose is believed only if the pattern's dark board is dark where the
//! pose puts it, judged against the white level of the rectangles found (so it follows the
//! scene's brightness, not where a threshold fell). Both the search and the vision's own checks
//! of a tracked pose use it.
//!
//! Frames: image pixels (u right, v down); platform frame (the dark check points, z = 0 on the
//! board); the pose is `platform_from_camera`.

use nalgebra::{Isometry3, Point2, Point3};

use crate::vision::camera_model::CameraModel;
use crate::vision::pattern::Pattern;
use crate::vision::refine::Img;
use crate::vision::track::FoundRectangle;

/// The grey level below which the board counts as dark: a fraction of the median intensity at
/// the found rectangles' centres (the white level), so it follows brightness and does not depend
/// on where a threshold fell between board, ground and white.
pub fn dark_limit(img: &Img<'_>, found: &[FoundRectangle]) -> Option<f64> {
    let mut whites: Vec<f64> = found
        .iter()
        .filter_map(|f| {
            let c = (f.corners_px[0].coords
                + f.corners_px[1].coords
                + f.corners_px[2].coords
                + f.corners_px[3].coords)
                / 4.0;
            img.nearest(&Point2::from(c)).map(f64::from)
        })
        .collect();
    if whites.is_empty() {
        return None;
    }
    whites.sort_by(f64::total_cmp);
    Some(DARK_FRACTION_OF_WHITE * whites[whites.len() / 2])
}

/// The board is darker than this fraction of the white rectangles.
pub const DARK_FRACTION_OF_WHITE: f64 = 0.45;

/// Whether the pattern's dark-board check points that fall in the image are below `limit`.
pub fn board_is_dark(
    img: &Img<'_>,
    cam: &CameraModel,
    pattern: &Pattern,
    pose: &Isometry3<f64>,
    limit: f64,
    min_fraction: f64,
) -> bool {
    let (mut seen, mut dark) = (0usize, 0usize);
    for p in &pattern.dark_points_m {
        let q = pose.inverse_transform_point(&Point3::new(p.x, p.y, 0.0));
        let Some(uv) = cam.project(&q.coords) else {
            continue;
        };
        if let Some(v) = img.nearest(&uv) {
            seen += 1;
            if f64::from(v) < limit {
                dark += 1;
            }
        }
    }
    seen >= 4 && dark as f64 >= min_fraction * seen as f64
}
