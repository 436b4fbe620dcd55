//! The vision system's per-frame policy (`Vision`): with a prior, track (Algorithm 1) reading
//! only windows around the expected rectangles, widening them while a rectangle reaches their
//! edge; when tracking fails, search in a window around where the prior puts the board; else, or
//! without a prior, search the whole image; then solve the pose and check it (fit, prior gate,
//! dark board). Also the height below which the search cannot succeed.
//!
//! Frames: image pixels (u right, v down); camera = OpenCV axes; platform frame (board centre,
//! z up). Priors and poses are `platform_from_camera`.

use image::GrayImage;
use nalgebra::{Isometry3, Point2};

use crate::measure::VisionFix;
use crate::vision::camera_model::CameraModel;
use crate::vision::frame::{FrameSource, PixelRect, VisionError};
use crate::vision::output::{Method, Rejection, VisionOutput};
use crate::vision::params::VisionParams;
use crate::vision::pattern::{Pattern, Rectangle};
use crate::vision::pose::{self, Correspondence};
use crate::vision::refine;
use crate::vision::search;
use crate::vision::track::{self, FoundRectangle};

/// Tracking's windows around the expected rectangles grow by this fraction of their size first
/// (a prior within a tenth of a rectangle, as it mostly is), then by [`WIDE_GROW`].
pub const TIGHT_GROW: f64 = 0.1;
pub const WIDE_GROW: f64 = 0.25;

/// The vision system: a pattern, a camera and working memory reused from frame to frame.
#[derive(Debug)]
pub struct Vision {
    pattern: Pattern,
    camera: CameraModel,
    params: VisionParams,
    found: Vec<FoundRectangle>,
    search_buf: search::SearchBuffers,
    /// The windows tracking reads in the current frame.
    reads: Vec<PixelRect>,
    /// The pixels of the local search's window.
    crop: Vec<u8>,
    /// Height over the board below which the search cannot succeed ([`search_min_range_m`]).
    search_min_range_m: f64,
}

/// A lower bound on the camera's height over the board (along the board's normal) from which
/// a view can hold `k` whole rectangles, as the search needs. The rectangles must fit in the
/// view's footprint; at height `r` straight down its diagonal is `r` times the image diagonal in
/// normalised units, and a set of `k` rectangles spans at least, from any of them, the farthest
/// corner of its `k - 1` nearest others. A tilted view's footprint is larger (its diagonal by a
/// quarter at 20-25° of tilt for a 70° lens): the bound is taken at three quarters.
pub fn search_min_range_m(pattern: &Pattern, camera: &CameraModel, k: usize) -> f64 {
    let rects = &pattern.rectangles;
    if k < 2 || rects.len() < k {
        return 0.0;
    }
    let span = |a: &Rectangle, b: &Rectangle| {
        let (ca, cb) = (a.corners_3d(), b.corners_3d());
        ca.iter().flat_map(|p| cb.iter().map(move |q| (p - q).norm())).fold(0.0, f64::max)
    };
    let diameter = rects
        .iter()
        .map(|a| {
            let mut d: Vec<f64> =
                rects.iter().filter(|b| !std::ptr::eq(a, *b)).map(|b| span(a, b)).collect();
            d.sort_by(f64::total_cmp);
            d[k - 2]
        })
        .fold(f64::MAX, f64::min);
    let diag = (f64::from(camera.width_px) / camera.fx_px)
        .hypot(f64::from(camera.height_px) / camera.fy_px);
    0.75 * diameter / diag
}

impl Vision {
    pub fn new(pattern: Pattern, camera: CameraModel, params: VisionParams) -> Self {
        Self {
            search_min_range_m: search_min_range_m(&pattern, &camera, params.search.min_rectangles),
            pattern,
            camera,
            params,
            found: Vec::new(),
            search_buf: Default::default(),
            reads: Vec::new(),
            crop: Vec::new(),
        }
    }

    pub fn pattern(&self) -> &Pattern {
        &self.pattern
    }

    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    /// Finds the pattern in `image` and solves the pose. With `prior` (the expected
    /// `platform_from_camera`) it tracks, and if tracking fails searches around the board where
    /// the prior puts it (or the whole image when the board would fill most of it; not at all
    /// when the camera is too close to the board for the search); without, it searches the whole
    /// image. Never panics; the only error is an image of the wrong size.
    pub fn process(
        &mut self,
        image: &GrayImage,
        prior: Option<&Isometry3<f64>>,
    ) -> Result<VisionOutput, VisionError> {
        self.process_frame(&mut &*image, prior, true)
    }

    /// [`Vision::process`] on a frame read on demand: tracking reads only the windows of
    /// [`Vision::add_tracking_reads`], the local search the board's surroundings; the whole frame
    /// is read only if the whole-image search has to run. With a prior, `search_whole` says
    /// whether the whole image is searched when the local search finds nothing (the caller's
    /// throttle: the estimate's attitude can run off by more than the local window while the
    /// pattern is in plain view, and only the whole-image search, which needs no prior, brings
    /// it back; but mostly the pattern has left the view and the search only costs time).
    pub fn process_frame(
        &mut self,
        frame: &mut impl FrameSource,
        prior: Option<&Isometry3<f64>>,
        search_whole: bool,
    ) -> Result<VisionOutput, VisionError> {
        let prior = prior.filter(|p| is_finite_pose(p));
        let mut out = VisionOutput::default();
        let mut tracked: Option<VisionOutput> = None;
        let (w, h) = frame.pixels(Some(&[])).dimensions();
        if w != self.camera.width_px || h != self.camera.height_px {
            return Err(VisionError::ImageSize {
                got_w: w,
                got_h: h,
                want_w: self.camera.width_px,
                want_h: self.camera.height_px,
            });
        }
        if let Some(prior) = prior {
            let rep = self.track_reading_more(frame, prior);
            out.diagnostics.method = Some(Method::Tracking);
            out.diagnostics.threshold = rep.threshold;
            out.diagnostics.expected_rectangles = rep.expected;
            out.diagnostics.rectangles = self.found.len();
            if self.solve_found(frame, Some(prior), &mut out) {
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
            // Closer than this no view holds enough whole rectangles for the search (sitting on
            // the platform): it would only cost time.
            if prior.translation.vector.z < self.search_min_range_m {
                return Ok(tracked.unwrap_or(out));
            }
            // A prior good enough to place the board but not its rectangles (the estimate's
            // attitude off by a few degrees): search around the board first.
            let mut local = out.clone();
            if let Some(found) = self.search_near(frame, prior, &mut local) {
                let weak = tracked.as_ref().and_then(|t| t.fix.as_ref()).map_or(0, |f| f.corners);
                if found && local.fix.as_ref().is_some_and(|f| f.corners >= weak) {
                    return Ok(local);
                }
                if !search_whole {
                    return Ok(tracked.unwrap_or(local));
                }
            }
        }
        let img = refine::Img::new(frame.pixels(None));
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
                WIDE_GROW,
                &mut self.found,
            );
            self.solve_tracked_or_searched(frame, search_found, &mut out);
        }
        let corners = |o: &VisionOutput| o.fix.as_ref().map_or(0, |f| f.corners);
        match tracked {
            Some(t) if corners(&t) >= corners(&out) => Ok(t),
            _ => Ok(out),
        }
    }

    /// The search in the window around the board as `prior` places it, then tracking from the
    /// search's pose; into `out`, whether a fix came of it. Not tried when the window would be
    /// more than 60 % of the frame.
    fn search_near(
        &mut self,
        frame: &mut impl FrameSource,
        prior: &Isometry3<f64>,
        out: &mut VisionOutput,
    ) -> Option<bool> {
        let [hx, hy] = self.pattern.board_size_m.map(|s| 0.5 * s);
        let mut corners = [Point2::origin(); 4];
        for (c, (x, y)) in corners.iter_mut().zip([(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]) {
            let q = prior.inverse_transform_point(&nalgebra::Point3::new(x, y, 0.0));
            match self.camera.project(&q.coords) {
                Some(uv) => *c = uv,
                None => return None,
            }
        }
        // An attitude error moves the whole view by the same angle: a margin in pixels (64 is
        // 8° here), and a quarter of the board for an error in position.
        let win = self.grown_box(&corners, 0.25, 64.0);
        let (w, h) = (self.camera.width_px, self.camera.height_px);
        let (cw, ch) = (win.u1.saturating_sub(win.u0), win.v1.saturating_sub(win.v0));
        if cw < 16 || ch < 16 || 5 * u64::from(cw) * u64::from(ch) > 3 * u64::from(w) * u64::from(h)
        {
            return None;
        }
        // The window as an image of its own, seen by the same camera with its principal point
        // moved by the window's offset: the same rays, so the same pose.
        let image = frame.pixels(Some(&[win]));
        let mut crop = std::mem::take(&mut self.crop);
        crop.clear();
        for v in win.v0..win.v1 {
            let row = v as usize * w as usize;
            crop.extend_from_slice(&image.as_raw()[row + win.u0 as usize..row + win.u1 as usize]);
        }
        let cam = CameraModel {
            width_px: cw,
            height_px: ch,
            cx_px: self.camera.cx_px - f64::from(win.u0),
            cy_px: self.camera.cy_px - f64::from(win.v0),
            ..self.camera
        };
        let img = refine::Img { width: cw as usize, height: ch as usize, data: &crop };
        let (result, rep) = search::search(
            &img,
            &cam,
            &self.pattern,
            &self.params.search,
            &self.params.pose,
            &mut self.search_buf,
        );
        self.crop = crop;
        out.diagnostics.method = Some(Method::LocalSearch);
        out.diagnostics.components = rep.components;
        out.diagnostics.quads = rep.quads;
        out.diagnostics.hypotheses = rep.hypotheses;
        out.fix = None;
        let Some((mut found, pose)) = result else {
            return Some(false);
        };
        let shift = nalgebra::Vector2::new(f64::from(win.u0), f64::from(win.v0));
        for f in &mut found {
            for c in &mut f.corners_px {
                *c += shift;
            }
        }
        // As after the whole-image search: tracking from its pose picks up what it missed.
        self.track_reading_more(frame, &pose);
        Some(self.solve_tracked_or_searched(frame, found, out))
    }

    /// After a search and tracking from its pose (in `self.found`): the pose of what tracking
    /// found if it found at least what the search did and that gives a fix, else of `searched`;
    /// into `out`, whether a fix came of it.
    fn solve_tracked_or_searched(
        &mut self,
        frame: &mut impl FrameSource,
        searched: Vec<FoundRectangle>,
        out: &mut VisionOutput,
    ) -> bool {
        let solved = self.found.len() >= searched.len() && self.solve_found(frame, None, out);
        if !solved {
            self.found = searched;
        }
        let solved = solved || self.solve_found(frame, None, out);
        out.diagnostics.rectangles = self.found.len();
        solved
    }

    /// [`Vision::track_passes`] in the tight windows, and again in wider ones, then on the whole
    /// frame, while a rectangle found reaches the edge of what was read (a prior off by more than
    /// the windows allow, or a blob larger than expected). Pixels already developed are not
    /// developed again, so a wider try costs only the ring it adds.
    fn track_reading_more(
        &mut self,
        frame: &mut impl FrameSource,
        prior: &Isometry3<f64>,
    ) -> track::TrackReport {
        let mut rep = track::TrackReport::default();
        for grow in [Some(TIGHT_GROW), Some(WIDE_GROW), None] {
            rep = self.track_passes(frame, prior, grow);
            if self.found_within_reads() {
                break;
            }
        }
        rep
    }

    /// Algorithm 1 from `prior` into `self.found`, reading the windows of
    /// [`Vision::add_tracking_reads`] grown by `grow` (`None`: the whole frame); a second pass
    /// from the pose of the first looks for the rectangles that a poor prior missed.
    fn track_passes(
        &mut self,
        frame: &mut impl FrameSource,
        prior: &Isometry3<f64>,
        grow: Option<f64>,
    ) -> track::TrackReport {
        let whole = grow.is_none();
        let grow = grow.unwrap_or(WIDE_GROW);
        let mut reads = std::mem::take(&mut self.reads);
        reads.clear();
        self.add_tracking_reads(prior, grow, &mut reads);
        let img = refine::Img::new(frame.pixels((!whole).then_some(&reads[..])));
        let rep = track::track(
            &img,
            &self.camera,
            &self.pattern,
            prior,
            self.params.min_side_px,
            grow,
            &mut self.found,
        );
        if !self.found.is_empty()
            && self.found.len() < rep.expected
            && let Some(p) = self.pose_of_found()
        {
            let n = reads.len();
            self.add_tracking_reads(&p, grow, &mut reads);
            let img = refine::Img::new(frame.pixels((!whole).then_some(&reads[n..])));
            track::track_missing(
                &img,
                &self.camera,
                &self.pattern,
                &p,
                self.params.min_side_px,
                grow,
                &mut self.found,
            );
        }
        if whole {
            reads.clear();
            let (w, h) = (self.camera.width_px, self.camera.height_px);
            reads.push(PixelRect { u0: 0, v0: 0, u1: w, v1: h });
        }
        self.reads = reads;
        rep
    }

    /// The windows tracking from `pose` reads, appended to `reads`: around each rectangle
    /// expected in view, its box grown by `grow` of its larger side and 9 pixels (the
    /// refinement's reach beyond an edge, at most 8 pixels, and one for interpolation). With
    /// [`WIDE_GROW`] that holds every rectangle tracking accepts (its walked area at most twice
    /// the expected one, so at most 1.41 times as wide); a rectangle found within 9 pixels of a
    /// window's inner side is tracked again in wider windows.
    pub fn add_tracking_reads(&self, pose: &Isometry3<f64>, grow: f64, reads: &mut Vec<PixelRect>) {
        for b in track::expected_blobs(&self.camera, &self.pattern, pose, 2.0) {
            if b.min_side_px < self.params.min_side_px {
                continue;
            }
            reads.push(self.grown_box(&b.corners, grow, 9.0));
        }
    }

    /// The box of `pts` grown by `frac` of its larger side plus `px`, clipped to the image.
    fn grown_box(&self, pts: &[Point2<f64>], frac: f64, px: f64) -> PixelRect {
        let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for p in pts {
            u0 = u0.min(p.x);
            v0 = v0.min(p.y);
            u1 = u1.max(p.x);
            v1 = v1.max(p.y);
        }
        let grow = px + frac * (u1 - u0).max(v1 - v0);
        let (w, h) = (f64::from(self.camera.width_px), f64::from(self.camera.height_px));
        let clip = |x: f64, hi: f64| x.clamp(0.0, hi) as u32;
        PixelRect {
            u0: clip((u0 - grow).floor(), w),
            v0: clip((v0 - grow).floor(), h),
            u1: clip((u1 + grow).ceil() + 1.0, w),
            v1: clip((v1 + grow).ceil() + 1.0, h),
        }
    }

    /// Whether every corner found lies well inside the windows read (the refinement's reach
    /// and a pixel more).
    fn found_within_reads(&self) -> bool {
        const MARGIN: f64 = 9.0;
        let (w, h) = (self.camera.width_px, self.camera.height_px);
        // The image's own border limits tracking anyway: only a window's inner sides count.
        let clear = |x: f64, lo: u32, hi: u32, end: u32| {
            (lo == 0 || x >= f64::from(lo) + MARGIN) && (hi == end || x <= f64::from(hi) - MARGIN)
        };
        self.found.iter().flat_map(|f| f.corners_px.iter()).all(|c| {
            self.reads.iter().any(|r| clear(c.x, r.u0, r.u1, w) && clear(c.y, r.v0, r.v1, h))
        })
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
        frame: &mut impl FrameSource,
        prior: Option<&Isometry3<f64>>,
        out: &mut VisionOutput,
    ) -> bool {
        let corr = self.correspondences();
        // Always the robust start (homography consensus), never the prior: a planar target seen
        // tilted has a second, mirrored minimum, and a solve started at a wrong prior can settle
        // in it and confirm the wrong estimate.
        let Some(sol) = pose::solve(&self.camera, &corr, None, 4, &self.params.pose) else {
            out.diagnostics.rejection = Some(Rejection::NoPose);
            return false;
        };
        let dropped = sol.inliers.iter().filter(|a| !**a).count();
        if sol.rms_px > self.params.max_rms_px
            || dropped as f64 > self.params.max_dropped_fraction * corr.len() as f64
        {
            out.diagnostics.rejection = Some(Rejection::PoorFit);
            return false;
        }
        let pose = sol.platform_from_camera;
        if let Some(p) = prior {
            let jump = (pose.translation.vector - p.translation.vector).norm();
            let range = p.translation.vector.norm();
            let turn = (p.rotation.inverse() * pose.rotation).angle();
            if jump > self.params.prior_gate_m.max(self.params.prior_gate_frac * range) {
                out.diagnostics.rejection = Some(Rejection::PriorJump);
                return false;
            }
            if turn > self.params.prior_gate_rad {
                out.diagnostics.rejection = Some(Rejection::PriorTurn);
                return false;
            }
        }
        // The dark check points of this pose, one small window each (their blocks when the
        // frame is developed on demand).
        let mut reads = std::mem::take(&mut self.reads);
        let n = reads.len();
        for p in &self.pattern.dark_points_m {
            let q = pose.inverse_transform_point(&nalgebra::Point3::new(p.x, p.y, 0.0));
            if let Some(uv) = self.camera.project(&q.coords) {
                reads.push(self.grown_box(&[uv], 0.0, 1.0));
            }
        }
        let img = refine::Img::new(frame.pixels(Some(&reads[n..])));
        reads.truncate(n);
        self.reads = reads;
        let min_dark = self.params.search.min_dark_fraction;
        let dark = search::dark_limit(&img, &self.found).is_some_and(|limit| {
            search::board_is_dark(&img, &self.camera, &self.pattern, &pose, limit, min_dark)
        });
        if !dark {
            out.diagnostics.rejection = Some(Rejection::BoardNotDark);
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
