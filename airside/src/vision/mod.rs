//! The vision system (paper, Section II.B): finds the platform's pattern in the camera image and
//! turns corner correspondences into the camera's pose in the platform frame, with a covariance.
//!
//! With a prior pose it tracks (Algorithm 1, [`track`]); without one, or when tracking loses the
//! pattern, it searches the whole image ([`search`]). The corners then give the pose ([`pose`]).
//!
//! Frames: image pixels (u right, v down, integer values at pixel centres); camera = OpenCV axes
//! (x right, y down, z optical axis); platform frame (board centre, x/y on the board, z up). The
//! pose is `platform_from_camera`: `p_platform = R p_camera + t`, which the JSON of the commands
//! writes as `R_platform_camera` (rows) and `t_platform_camera` (metres).

pub mod camera_model;
pub mod eval;
pub mod pattern;
pub mod pose;
pub mod refine;
pub mod search;
pub mod track;

use image::GrayImage;
use nalgebra::{Isometry3, Matrix3, Point2, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

pub use camera_model::{CameraModel, CameraModelError};
pub use pattern::{Pattern, PatternError, Rectangle};
pub use pose::{Correspondence, PoseParams};
pub use search::SearchParams;
pub use track::FoundRectangle;

use crate::sensors::VisionFix;

/// What the vision refuses to look at.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VisionError {
    #[error("image is {got_w} x {got_h} pixels but the camera is {want_w} x {want_h}")]
    ImageSize { got_w: u32, got_h: u32, want_w: u32, want_h: u32 },
}

/// How the corners of a frame were found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Algorithm 1 from the prior.
    Tracking,
    /// The whole-image search (no prior, or tracking failed).
    Search,
}

/// Diagnostics of one frame (no timing: the caller measures time).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct VisionDiagnostics {
    pub method: Option<Method>,
    /// Whether tracking from the prior was tried and failed, so the search ran.
    pub tracking_lost: bool,
    pub threshold: Option<f64>,
    /// Rectangles expected in view from the prior (tracking).
    pub expected_rectangles: usize,
    /// Rectangles whose corners were found.
    pub rectangles: usize,
    /// Bright components and quadrilaterals seen by the search, and hypotheses it tested.
    pub components: usize,
    pub quads: usize,
    pub hypotheses: usize,
    /// Corners the pose solve dropped as not fitting.
    pub corners_dropped: usize,
}

/// The result of one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VisionOutput {
    pub fix: Option<VisionFix>,
    /// Corners used by the pose (pixels), for drawing.
    pub corners_px: Vec<Point2<f64>>,
    /// Corners found but dropped by the pose solve (pixels).
    pub rejected_px: Vec<Point2<f64>>,
    pub diagnostics: VisionDiagnostics,
}

/// Tuning of the vision system.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisionParams {
    /// A rectangle smaller than this (its smallest projected side) is not tracked.
    pub min_side_px: f64,
    /// A fix is refused if its corners' RMS reprojection error exceeds this, or if the pose solve
    /// dropped more than this fraction of the corners.
    pub max_rms_px: f64,
    pub max_dropped_fraction: f64,
    /// Tracking refuses a pose further from the prior than the larger of `prior_gate_m` and
    /// `prior_gate_frac` of the prior's range, or turned more than `prior_gate_rad`; the search
    /// runs instead.
    pub prior_gate_m: f64,
    pub prior_gate_frac: f64,
    pub prior_gate_rad: f64,
    pub pose: PoseParams,
    pub search: SearchParams,
}

impl Default for VisionParams {
    fn default() -> Self {
        Self {
            min_side_px: 5.0,
            max_rms_px: 0.6,
            max_dropped_fraction: 0.25,
            prior_gate_m: 0.2,
            prior_gate_frac: 0.2,
            prior_gate_rad: 10f64.to_radians(),
            pose: PoseParams::default(),
            search: SearchParams::default(),
        }
    }
}

/// The vision system: a pattern, a camera and working memory reused from frame to frame.
#[derive(Debug)]
pub struct Vision {
    pattern: Pattern,
    camera: CameraModel,
    params: VisionParams,
    found: Vec<FoundRectangle>,
    search_buf: search::SearchBuffers,
}

impl Vision {
    pub fn new(pattern: Pattern, camera: CameraModel, params: VisionParams) -> Self {
        Self { pattern, camera, params, found: Vec::new(), search_buf: Default::default() }
    }

    pub fn pattern(&self) -> &Pattern {
        &self.pattern
    }

    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    /// Finds the pattern in `image` and solves the pose. With `prior` (the expected
    /// `platform_from_camera`) it tracks and falls back to the search if tracking fails; without,
    /// it searches. Never panics; the only error is an image of the wrong size.
    pub fn process(
        &mut self,
        image: &GrayImage,
        prior: Option<&Isometry3<f64>>,
    ) -> Result<VisionOutput, VisionError> {
        let (w, h) = image.dimensions();
        if w != self.camera.width_px || h != self.camera.height_px {
            return Err(VisionError::ImageSize {
                got_w: w,
                got_h: h,
                want_w: self.camera.width_px,
                want_h: self.camera.height_px,
            });
        }
        let img = refine::Img::new(image);
        let mut out = VisionOutput::default();
        let mut tracked: Option<VisionOutput> = None;
        if let Some(prior) = prior.filter(|p| is_finite_pose(p)) {
            let rep = track::track(
                &img,
                &self.camera,
                &self.pattern,
                prior,
                self.params.min_side_px,
                &mut self.found,
            );
            // A second pass from the pose of the first finds the rectangles that a poor prior
            // missed.
            if !self.found.is_empty()
                && self.found.len() < rep.expected
                && let Some(p) = self.pose_of_found()
            {
                let first = std::mem::take(&mut self.found);
                track::track(
                    &img,
                    &self.camera,
                    &self.pattern,
                    &p,
                    self.params.min_side_px,
                    &mut self.found,
                );
                if self.found.len() < first.len() {
                    self.found = first;
                }
            }
            out.diagnostics.method = Some(Method::Tracking);
            out.diagnostics.threshold = rep.threshold;
            out.diagnostics.expected_rectangles = rep.expected;
            out.diagnostics.rectangles = self.found.len();
            if self.solve_found(&img, Some(prior), &mut out) {
                // Few rectangles cannot vouch for their own identities, and dropped corners hint
                // at a mistracked one: let the search (which needs several) overrule such a fix
                // when it finds more corners.
                if self.found.len() >= self.params.search.min_rectangles
                    && out.diagnostics.corners_dropped == 0
                {
                    return Ok(out);
                }
                tracked = Some(out.clone());
            } else {
                out.diagnostics.tracking_lost = true;
            }
        }
        let (result, rep) = search::search(
            &img,
            &self.camera,
            &self.pattern,
            &self.params.search,
            &self.params.pose,
            &mut self.search_buf,
        );
        out.diagnostics.method = Some(Method::Search);
        out.diagnostics.threshold = rep.threshold;
        out.diagnostics.components = rep.components;
        out.diagnostics.quads = rep.quads;
        out.diagnostics.hypotheses = rep.hypotheses;
        out.corners_px.clear();
        out.rejected_px.clear();
        out.fix = None;
        if let Some((found, pose)) = result {
            // Track from the search's pose: Algorithm 1 also picks up rectangles the
            // segmentation merged or missed.
            let search_found = found;
            track::track(
                &img,
                &self.camera,
                &self.pattern,
                &pose,
                self.params.min_side_px,
                &mut self.found,
            );
            let solved =
                self.found.len() >= search_found.len() && self.solve_found(&img, None, &mut out);
            if !solved {
                self.found = search_found;
                self.solve_found(&img, None, &mut out);
            }
            out.diagnostics.rectangles = self.found.len();
        }
        let corners = |o: &VisionOutput| o.fix.as_ref().map_or(0, |f| f.corners);
        match tracked {
            Some(t) if corners(&t) >= corners(&out) => Ok(t),
            _ => Ok(out),
        }
    }

    /// The pose of `self.found` without any checks (for a second tracking pass).
    fn pose_of_found(&self) -> Option<Isometry3<f64>> {
        let corr = self.correspondences();
        pose::solve(&self.camera, &corr, None, 4, &self.params.pose).map(|s| s.platform_from_camera)
    }

    fn correspondences(&self) -> Vec<Correspondence> {
        search::correspondences(&self.pattern, &self.found)
    }

    /// Solves the pose from `self.found` into `out`; whether a fix resulted. A fix must show the
    /// pattern's dark board where it predicts it, and (when tracking) stay near the prior.
    fn solve_found(
        &mut self,
        img: &refine::Img<'_>,
        prior: Option<&Isometry3<f64>>,
        out: &mut VisionOutput,
    ) -> bool {
        let corr = self.correspondences();
        let Some(sol) = pose::solve(&self.camera, &corr, None, 4, &self.params.pose) else {
            return false;
        };
        let dropped = sol.inliers.iter().filter(|a| !**a).count();
        if sol.rms_px > self.params.max_rms_px
            || dropped as f64 > self.params.max_dropped_fraction * corr.len() as f64
        {
            return false;
        }
        let pose = sol.platform_from_camera;
        if let Some(p) = prior {
            let jump = (pose.translation.vector - p.translation.vector).norm();
            let range = p.translation.vector.norm();
            let turn = (p.rotation.inverse() * pose.rotation).angle();
            if jump > self.params.prior_gate_m.max(self.params.prior_gate_frac * range)
                || turn > self.params.prior_gate_rad
            {
                return false;
            }
        }
        let Some(limit) = search::dark_limit(img, &self.found) else {
            return false;
        };
        let min_dark = self.params.search.min_dark_fraction;
        if !search::board_is_dark(img, &self.camera, &self.pattern, &pose, limit, min_dark) {
            return false;
        }
        out.corners_px.clear();
        out.rejected_px.clear();
        for (c, keep) in corr.iter().zip(&sol.inliers) {
            if *keep {
                out.corners_px.push(c.pixel);
            } else {
                out.rejected_px.push(c.pixel);
            }
        }
        out.diagnostics.corners_dropped = out.rejected_px.len();
        out.fix = Some(VisionFix {
            platform_from_camera: sol.platform_from_camera,
            covariance: sol.covariance,
            corners: out.corners_px.len(),
            reprojection_rms_px: sol.rms_px,
        });
        true
    }
}

fn is_finite_pose(p: &Isometry3<f64>) -> bool {
    p.translation.vector.iter().all(|v| v.is_finite())
        && p.rotation.coords.iter().all(|v| v.is_finite())
}

/// The pose as the commands' JSON writes it: `R_platform_camera` (rows) and `t_platform_camera`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseJson {
    #[serde(rename = "t_platform_camera")]
    pub t_platform_camera: [f64; 3],
    #[serde(rename = "R_platform_camera")]
    pub r_platform_camera: [[f64; 3]; 3],
}

impl PoseJson {
    pub fn from_isometry(p: &Isometry3<f64>) -> Self {
        let r = p.rotation.to_rotation_matrix().into_inner();
        let t = p.translation.vector;
        Self {
            t_platform_camera: [t.x, t.y, t.z],
            r_platform_camera: [
                [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
                [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
                [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
            ],
        }
    }

    /// The pose; the rotation must be orthonormal with determinant +1 (to 1e-3) and every value
    /// finite.
    pub fn to_isometry(&self) -> Result<Isometry3<f64>, String> {
        let r = &self.r_platform_camera;
        let m = Matrix3::new(
            r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
        );
        let t = Vector3::from(self.t_platform_camera);
        if !(m.iter().all(|v| v.is_finite()) && t.iter().all(|v| v.is_finite())) {
            return Err("every value of the pose must be finite".into());
        }
        let err = (m.transpose() * m - Matrix3::identity()).abs().max();
        if err > 1e-3 || m.determinant() < 0.0 {
            return Err(format!(
                "R_platform_camera is not a rotation (|RᵀR - I| = {err:.2e}, det = {:.3})",
                m.determinant()
            ));
        }
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&m));
        Ok(Isometry3::from_parts(Translation3::from(t), rot))
    }
}
