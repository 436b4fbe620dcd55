//! The match of the quads to the pattern's layout: each large quad as each rectangle in each
//! corner rotation gives a homography, which (if it is a plausible rigid view) predicts the other
//! rectangles; a hypothesis that enough of them agree with is refitted as a pose, matched again
//! under it, and kept only if the fit is tight and the dark board is where it predicts.
//!
//! Frames: image pixels (u right, v down); normalised camera coordinates (the homographies map
//! the board plane to them); platform frame (the pattern's corners, z = 0 on the board); poses
//! are `platform_from_camera`.

use nalgebra::{Isometry3, Point2, Point3};

use super::dark::{board_is_dark, dark_limit};
use super::params::{SearchParams, SearchReport};
use super::quads::Quad;
use crate::vision::camera_model::CameraModel;
use crate::vision::pattern::Pattern;
use crate::vision::pose::{self, Correspondence, PoseParams};
use crate::vision::refine::Img;
use crate::vision::track::FoundRectangle;

/// One match of the pattern.
#[derive(Debug, Clone)]
pub(super) struct Hypothesis {
    pub(super) found: Vec<FoundRectangle>,
    pub(super) pose: Isometry3<f64>,
    rms: f64,
}

/// Corner correspondences of found rectangles, four per rectangle in the pattern's corner order.
pub fn correspondences(pattern: &Pattern, found: &[FoundRectangle]) -> Vec<Correspondence> {
    let mut v = Vec::with_capacity(found.len() * 4);
    for f in found {
        let c3 = pattern.rectangles[f.rectangle].corners_3d();
        for (p, px) in c3.iter().zip(&f.corners_px) {
            v.push(Correspondence { pattern_m: *p, pixel: *px });
        }
    }
    v
}

/// The quads that the pose (given as a board-to-normalised homography or a pose) predicts as the
/// pattern's rectangles, each quad used once. `tol` is the fraction of a rectangle's predicted
/// smallest side within which every corner must fall.
fn collect_matches(
    cam: &CameraModel,
    pattern: &Pattern,
    quads: &[Quad],
    predict: &dyn Fn(&Point2<f64>) -> Option<Point2<f64>>,
    tol: f64,
    min_side_px: f64,
    out: &mut Vec<FoundRectangle>,
) -> usize {
    out.clear();
    let mut in_view = 0;
    let mut used = vec![false; quads.len()];
    for (ri, r) in pattern.rectangles.iter().enumerate() {
        let mut pc = [Point2::origin(); 4];
        let mut ok = true;
        for (k, c) in r.corners().iter().enumerate() {
            match predict(c) {
                Some(p) if cam.in_image(&p, 1.0) => pc[k] = p,
                _ => ok = false,
            }
        }
        if !ok {
            continue;
        }
        let min_side = (0..4).map(|k| (pc[(k + 1) % 4] - pc[k]).norm()).fold(f64::MAX, f64::min);
        if min_side < min_side_px {
            continue;
        }
        in_view += 1;
        let centre =
            Point2::from((pc[0].coords + pc[1].coords + pc[2].coords + pc[3].coords) / 4.0);
        let limit = tol * min_side + 1.0;
        let mut best: Option<(usize, usize, f64)> = None;
        for (qi, q) in quads.iter().enumerate() {
            if used[qi] || (q.centre_px - centre).norm() > limit {
                continue;
            }
            for shift in 0..4 {
                let worst = (0..4)
                    .map(|k| (q.corners_px[(k + shift) % 4] - pc[k]).norm())
                    .fold(0.0, f64::max);
                if worst <= limit && best.is_none_or(|(_, _, b)| worst < b) {
                    best = Some((qi, shift, worst));
                }
            }
        }
        if let Some((qi, shift, _)) = best {
            used[qi] = true;
            let q = &quads[qi].corners_px;
            let corners_px =
                [q[shift % 4], q[(shift + 1) % 4], q[(shift + 2) % 4], q[(shift + 3) % 4]];
            out.push(FoundRectangle { rectangle: ri, corners_px });
        }
    }
    in_view
}

#[expect(
    clippy::too_many_arguments,
    reason = "the search's buffers and tuning, borrowed for one call"
)]
pub(super) fn match_pattern(
    img: &Img<'_>,
    cam: &CameraModel,
    pattern: &Pattern,
    params: &SearchParams,
    pose_params: &PoseParams,
    quads: &[Quad],
    threshold: f64,
    report: &mut SearchReport,
) -> Option<Hypothesis> {
    if quads.len() < params.min_rectangles {
        return None;
    }
    let mut best: Option<Hypothesis> = None;
    let mut matches = Vec::new();
    let max_seeds = quads.len().min(24);
    for q in &quads[..max_seeds] {
        for (ri, r) in pattern.rectangles.iter().enumerate() {
            let src = r.corners();
            for shift in 0..4 {
                let dst: Vec<Point2<f64>> = (0..4).map(|k| q.corners_n[(k + shift) % 4]).collect();
                let Some(h) = pose::homography(&src, &dst) else {
                    continue;
                };
                let Some((p, ratio, cos)) = pose::pose_from_homography(&h) else {
                    continue;
                };
                if !(0.7..=1.43).contains(&ratio)
                    || cos.abs() > 0.3
                    || p.translation.vector.z < 0.05
                {
                    continue;
                }
                report.hypotheses += 1;
                let predict_h =
                    |b: &Point2<f64>| pose::apply(&h, b).map(|n| cam.distort_to_pixel(&n));
                collect_matches(
                    cam,
                    pattern,
                    quads,
                    &predict_h,
                    0.45,
                    params.min_side_px,
                    &mut matches,
                );
                if matches.len() < params.min_rectangles
                    || !matches.iter().any(|m| m.rectangle == ri)
                {
                    continue;
                }
                if best.as_ref().is_some_and(|b| b.found.len() >= matches.len()) {
                    continue;
                }
                let Some(hyp) =
                    verify(img, cam, pattern, params, pose_params, quads, &matches, threshold)
                else {
                    continue;
                };
                let done = hyp.found.len() >= params.min_rectangles + 3;
                best = match best {
                    Some(b)
                        if b.found.len() > hyp.found.len()
                            || (b.found.len() == hyp.found.len() && b.rms <= hyp.rms) =>
                    {
                        Some(b)
                    }
                    _ => Some(hyp),
                };
                if done {
                    return best;
                }
            }
        }
    }
    best
}

/// Refits a hypothesis with all its matches, re-matches under the fitted pose, and checks the fit
/// and the dark board.
#[expect(
    clippy::too_many_arguments,
    reason = "the search's buffers and tuning, borrowed for one call"
)]
fn verify(
    img: &Img<'_>,
    cam: &CameraModel,
    pattern: &Pattern,
    params: &SearchParams,
    pose_params: &PoseParams,
    quads: &[Quad],
    matches: &[FoundRectangle],
    threshold: f64,
) -> Option<Hypothesis> {
    let corr = correspondences(pattern, matches);
    let sol = pose::solve(cam, &corr, None, 4 * params.min_rectangles, pose_params)?;
    let pose0 = sol.platform_from_camera;
    let predict = |b: &Point2<f64>| {
        let q = pose0.inverse_transform_point(&Point3::new(b.x, b.y, 0.0));
        cam.project(&q.coords)
    };
    let mut found = Vec::new();
    collect_matches(cam, pattern, quads, &predict, 0.2, params.min_side_px, &mut found);
    if found.len() < params.min_rectangles {
        return None;
    }
    // Most of the clearly visible rectangles must be there: a wrong match (a rotated or shifted
    // pattern, clutter) predicts rectangles where there are none.
    let mut clear = Vec::new();
    let in_view =
        collect_matches(cam, pattern, quads, &predict, 0.2, 2.0 * params.min_side_px, &mut clear);
    if (clear.len() as f64) < params.min_found_fraction * in_view as f64 {
        return None;
    }
    let corr = correspondences(pattern, &found);
    let sol = pose::solve(cam, &corr, Some(&pose0), 4 * params.min_rectangles, pose_params)?;
    if sol.rms_px > params.max_rms_px
        || sol.inliers.iter().filter(|a| !**a).count() > corr.len() / 4
    {
        return None;
    }
    let pose = sol.platform_from_camera;
    let limit = dark_limit(img, &found)?.min(threshold);
    if !board_is_dark(img, cam, pattern, &pose, limit, params.min_dark_fraction) {
        return None;
    }
    Some(Hypothesis { found, pose, rms: sol.rms_px })
}
