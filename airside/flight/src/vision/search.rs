//! The whole-image search, for when there is no prior (first sight, after a loss): a global
//! threshold (Otsu), connected components of the bright pixels (run-length union-find), the
//! components that are filled quadrilaterals, their corners refined to sub-pixel, and a match to
//! the pattern's layout.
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
//! Frames: image pixels (u right, v down); normalised camera coordinates; platform frame.

use nalgebra::{Isometry3, Point2, Point3};

use super::camera_model::CameraModel;
use super::pattern::Pattern;
use super::pose::{self, Correspondence, PoseParams};
use super::refine::{Img, is_convex, refine_quad, signed_area};
use super::track::{FoundRectangle, otsu};

/// A bright quadrilateral found in the image.
#[derive(Debug, Clone, Copy)]
pub struct Quad {
    /// Corners in pixels, with a negative shoelace area (the pattern's order seen from above).
    pub corners_px: [Point2<f64>; 4],
    /// The same corners undistorted to normalised coordinates.
    pub corners_n: [Point2<f64>; 4],
    pub centre_px: Point2<f64>,
    pub area_px: f64,
}

/// Working memory of the search, reused frame to frame.
#[derive(Debug, Default)]
pub struct SearchBuffers {
    /// The image averaged over 2 x 2 pixels.
    half: Vec<u8>,
    coarse: Labels,
    fine: Labels,
    /// Per candidate blob: its area (half resolution), its full-resolution window (x0, y0, x1,
    /// y1) and its box (half resolution).
    windows: Vec<(u64, [usize; 8])>,
    pub quads: Vec<Quad>,
}

#[derive(Debug, Clone, Copy)]
struct Run {
    y: u32,
    x0: u32,
    /// One past the last bright pixel.
    x1: u32,
}

#[derive(Debug, Clone, Copy, Default)]
struct Comp {
    area: u64,
    /// Sums over the pixels of 2 x and of y (integers: exact and cheap).
    sx2: u64,
    sy: u64,
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
    /// Runs filed so far (while gathering boundary points).
    first_run: u32,
    runs: u32,
    /// Whether it can be a rectangle of the pattern (size, not touching the image border).
    candidate: bool,
}

/// Diagnostics of one search.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SearchReport {
    pub threshold: Option<f64>,
    pub components: usize,
    pub quads: usize,
    pub hypotheses: usize,
}

/// Tuning of the search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchParams {
    pub min_rectangles: usize,
    pub min_side_px: f64,
    pub max_rms_px: f64,
    /// Fraction of the predicted dark-board points that must be dark.
    pub min_dark_fraction: f64,
    /// Fraction of the rectangles predicted in view at twice `min_side_px` that must be found.
    pub min_found_fraction: f64,
    /// The largest blobs of the half-resolution image looked at again at full resolution. A
    /// textured ground gives about 200 candidates, the pattern 13; a threshold that falls in the
    /// noise (the bare board filling the view just before touchdown) gives thousands of specks,
    /// and looking at each would cost ten times a normal frame.
    pub max_blobs: usize,
}

impl Default for SearchParams {
    fn default() -> Self {
        Self {
            min_rectangles: 3,
            min_side_px: 4.0,
            max_rms_px: 1.0,
            min_dark_fraction: 0.85,
            min_found_fraction: 0.6,
            max_blobs: 160,
        }
    }
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[parent[i as usize] as usize];
        parent[i as usize] = p;
        i = p;
    }
    i
}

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

/// Appends the runs of pixels at or above `t` of image row `y` to `runs`. The row is compared
/// into `bright` (0 or 1 per pixel, a loop the compiler vectorises) and packed into a bit mask
/// eight pixels per multiply; the runs are then read off the mask's bit transitions, so the cost
/// is per run rather than per pixel. `bright` is zero past the row, a multiple of 64 long.
fn row_runs(row: &[u8], y: u32, t: u8, bright: &mut [u8], runs: &mut Vec<Run>) {
    for (b, &p) in bright.iter_mut().zip(row) {
        *b = u8::from(p >= t);
    }
    let w = row.len() as u32;
    let mut open: Option<u32> = None;
    for (k, block) in bright.chunks_exact(64).enumerate() {
        let mut m = 0u64;
        for (j, bytes) in block.chunks_exact(8).enumerate() {
            let mut b = [0u8; 8];
            b.copy_from_slice(bytes);
            // Byte i's low bit lands on bit 56 + i (no two partial products meet below bit 56).
            let packed = u64::from_le_bytes(b).wrapping_mul(0x0102_0408_1020_4080) >> 56;
            m |= packed << (8 * j);
        }
        let base = 64 * k as u32;
        let mut at = 0u32;
        while at < 64 {
            let rest = m >> at;
            match open {
                None => {
                    if rest == 0 {
                        break;
                    }
                    at += rest.trailing_zeros();
                    open = Some(base + at);
                }
                Some(x0) => {
                    at += (!rest).trailing_zeros().min(64 - at);
                    if at < 64 {
                        runs.push(Run { y, x0, x1: (base + at).min(w) });
                        open = None;
                    }
                }
            }
        }
    }
    if let Some(x0) = open {
        runs.push(Run { y, x0, x1: w });
    }
}

/// Connected components of the bright pixels of a window of an image, with the boundary points
/// (run ends) of those that can be rectangles. Working memory reused frame to frame.
#[derive(Debug, Default)]
struct Labels {
    runs: Vec<Run>,
    /// One row's pixels compared with the threshold (0 or 1), padded to a multiple of 64.
    bright: Vec<u8>,
    parent: Vec<u32>,
    row_start: Vec<usize>,
    comps: Vec<Comp>,
    /// Per run, its component; per component, where its boundary points start.
    comp_of: Vec<u32>,
    first_point: Vec<u32>,
    points: Vec<Point2<f64>>,
}

impl Labels {
    /// Labels the pixels at or above `t` in the window `[x0, x1) x [y0, y1)` of `img` (image
    /// coordinates throughout). A component is a candidate when it has at least `min_area`
    /// pixels, spans at least `min_extent` + 1 pixels each way, is at most a third of the image
    /// and does not touch the window's border.
    fn label(&mut self, img: &Img<'_>, win: [usize; 4], t: u8, min_area: u64, min_extent: u32) {
        let [x0, y0, x1, y1] = win;
        let w = img.width;
        self.runs.clear();
        self.row_start.clear();
        self.bright.clear();
        self.bright.resize((x1 - x0).div_ceil(64) * 64, 0);
        for y in y0..y1 {
            self.row_start.push(self.runs.len());
            let start = self.runs.len();
            row_runs(
                &img.data[y * w + x0..y * w + x1],
                y as u32,
                t,
                &mut self.bright,
                &mut self.runs,
            );
            for r in &mut self.runs[start..] {
                r.x0 += x0 as u32;
                r.x1 += x0 as u32;
            }
        }
        self.row_start.push(self.runs.len());
        let n = self.runs.len();
        self.parent.clear();
        self.parent.extend(0..n as u32);
        for k in 1..y1 - y0 {
            let (mut i, i_end) = (self.row_start[k], self.row_start[k + 1]);
            let (mut j, j_end) = (self.row_start[k - 1], self.row_start[k]);
            while i < i_end && j < j_end {
                let (a, b) = (self.runs[i], self.runs[j]);
                if a.x0 < b.x1 && b.x0 < a.x1 {
                    let ra = find(&mut self.parent, i as u32);
                    let rb = find(&mut self.parent, j as u32);
                    if ra != rb {
                        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
                        self.parent[hi as usize] = lo;
                    }
                }
                if a.x1 < b.x1 {
                    i += 1;
                } else {
                    j += 1;
                }
            }
        }
        // Statistics per component in one pass. A set's root is its smallest run and path
        // halving only moves parents further back, so every run's parent comes before it and
        // is labelled already: one forward pass labels all, without finding roots.
        self.comps.clear();
        self.comp_of.clear();
        self.comp_of.resize(n, 0);
        for i in 0..n {
            let p = self.parent[i] as usize;
            let ci = if p == i {
                self.comps.push(Comp { x0: u32::MAX, y0: u32::MAX, ..Comp::default() });
                self.comps.len() - 1
            } else {
                self.comp_of[p] as usize
            };
            self.comp_of[i] = ci as u32;
            let r = self.runs[i];
            let c = &mut self.comps[ci];
            let len = u64::from(r.x1 - r.x0);
            c.area += len;
            c.sx2 += u64::from(r.x0 + r.x1 - 1) * len;
            c.sy += u64::from(r.y) * len;
            c.x0 = c.x0.min(r.x0);
            c.x1 = c.x1.max(r.x1 - 1);
            c.y0 = c.y0.min(r.y);
            c.y1 = c.y1.max(r.y);
            c.runs += 1;
        }
        let max_area = (img.width * img.height / 3) as u64;
        // Boundary points (run ends) of the candidates, grouped by component.
        self.first_point.clear();
        let mut total = 0u32;
        for c in &mut self.comps {
            c.candidate = c.area >= min_area
                && c.area <= max_area
                && c.x0 as usize > x0
                && c.y0 as usize > y0
                && (c.x1 as usize) < x1 - 1
                && (c.y1 as usize) < y1 - 1
                && c.x1 - c.x0 >= min_extent
                && c.y1 - c.y0 >= min_extent;
            self.first_point.push(total);
            if c.candidate {
                total += 2 * c.runs;
            }
            c.first_run = 0;
        }
        self.points.clear();
        self.points.resize(total as usize, Point2::origin());
        for i in 0..n {
            let ci = self.comp_of[i] as usize;
            let c = &mut self.comps[ci];
            if !c.candidate {
                continue;
            }
            let r = self.runs[i];
            let at = (self.first_point[ci] + 2 * c.first_run) as usize;
            self.points[at] = Point2::new(f64::from(r.x0), f64::from(r.y));
            self.points[at + 1] = Point2::new(f64::from(r.x1 - 1), f64::from(r.y));
            c.first_run += 1;
        }
    }

    /// The candidates' statistics, boundary points and centroids.
    fn candidates(&self) -> impl Iterator<Item = (&Comp, &[Point2<f64>], Point2<f64>)> {
        self.comps.iter().enumerate().filter(|(_, c)| c.candidate).map(|(ci, c)| {
            let start = self.first_point[ci] as usize;
            let centroid =
                Point2::new(0.5 * c.sx2 as f64 / c.area as f64, c.sy as f64 / c.area as f64);
            (c, &self.points[start..start + 2 * c.runs as usize], centroid)
        })
    }
}

/// The blob's four extreme points if it is about a filled quadrilateral: it covers about the
/// area of the quad through its extreme pixels (grown by half a pixel all round), within `tol`.
fn blob_quad(
    c: &Comp,
    points: &[Point2<f64>],
    centroid: &Point2<f64>,
    tol: f64,
) -> Option<[Point2<f64>; 4]> {
    let q = quad_corners(points, centroid)?;
    let quad_area = -signed_area(&q);
    let perimeter: f64 = (0..4).map(|k| (q[(k + 1) % 4] - q[k]).norm()).sum();
    let ratio = c.area as f64 / (quad_area + 0.5 * perimeter + 1.0);
    ((1.0 - tol..=1.0 + tol).contains(&ratio)).then_some(q)
}

/// Bright quadrilaterals at `threshold`, into `buf.quads`. Returns the number of components of
/// the half-resolution image.
///
/// Two levels: the components of a 2 x 2 averaged image (a quarter of the pixels, and the noise
/// halved, so far fewer specks to label) say where rectangle-like blobs are; each such blob is
/// then labelled again at full resolution in a window around it, and the full-resolution blobs
/// are what the quadrilaterals are made of.
fn find_quads(
    img: &Img<'_>,
    cam: &CameraModel,
    threshold: f64,
    max_blobs: usize,
    buf: &mut SearchBuffers,
) -> usize {
    let t = threshold.ceil().clamp(0.0, 255.0) as u8;
    let (w, h) = (img.width, img.height);
    let (hw, hh) = (w / 2, h / 2);
    buf.half.clear();
    buf.half.resize(hw * hh, 0);
    for y in 0..hh {
        let (r0, r1) = (&img.data[2 * y * w..][..2 * hw], &img.data[(2 * y + 1) * w..][..2 * hw]);
        for (x, out) in buf.half[y * hw..(y + 1) * hw].iter_mut().enumerate() {
            let sum = u16::from(r0[2 * x])
                + u16::from(r0[2 * x + 1])
                + u16::from(r1[2 * x])
                + u16::from(r1[2 * x + 1]);
            *out = ((sum + 2) / 4) as u8;
        }
    }
    let half = Img { width: hw, height: hh, data: &buf.half };
    buf.coarse.label(&half, [0, 0, hw, hh], t, 3, 1);
    let ncomp = buf.coarse.comps.len();
    buf.windows.clear();
    for (c, points, centroid) in buf.coarse.candidates() {
        // Small blobs are too coarse at half resolution to judge their shape: look at them all.
        let small = c.x1 - c.x0 < 6 || c.y1 - c.y0 < 6;
        if !small && blob_quad(c, points, &centroid, 0.35).is_none() {
            continue;
        }
        // The blob's full-resolution window, with a margin for pixels whose 2 x 2 mean fell
        // below the threshold.
        let m = 3;
        buf.windows.push((
            c.area,
            [
                (2 * c.x0 as usize).saturating_sub(m),
                (2 * c.y0 as usize).saturating_sub(m),
                (2 * c.x1 as usize + 2 + m).min(w),
                (2 * c.y1 as usize + 2 + m).min(h),
                c.x0 as usize,
                c.y0 as usize,
                c.x1 as usize,
                c.y1 as usize,
            ],
        ));
    }
    if buf.windows.len() > max_blobs {
        buf.windows.select_nth_unstable_by(max_blobs, |a, b| b.0.cmp(&a.0));
        buf.windows.truncate(max_blobs);
        // Back to image order, so that the result does not depend on the selection's order.
        buf.windows.sort_unstable_by_key(|(_, win)| (win[1], win[0]));
    }
    buf.quads.clear();
    let windows = std::mem::take(&mut buf.windows);
    for (_, win) in &windows {
        buf.fine.label(img, [win[0], win[1], win[2], win[3]], t, 12, 3);
        for (c, points, centroid) in buf.fine.candidates() {
            // The window may hold parts of neighbours: keep the blob whose centre is in the
            // coarse blob's box (each full-resolution blob belongs to one coarse blob).
            let (hx, hy) = (0.5 * centroid.x, 0.5 * centroid.y);
            if hx < win[4] as f64 - 1.0
                || hy < win[5] as f64 - 1.0
                || hx > win[6] as f64 + 1.0
                || hy > win[7] as f64 + 1.0
                || c.x0 == 0
                || c.y0 == 0
                || c.x1 as usize >= w - 1
                || c.y1 as usize >= h - 1
            {
                continue;
            }
            let Some(q) = blob_quad(c, points, &centroid, 0.18) else {
                continue;
            };
            let Some(corners_px) = refine_quad(img, cam, &q) else {
                continue;
            };
            let centre = Point2::from(
                (corners_px[0].coords
                    + corners_px[1].coords
                    + corners_px[2].coords
                    + corners_px[3].coords)
                    / 4.0,
            );
            // Windows of neighbouring coarse blobs can overlap: one quad per place.
            if buf.quads.iter().any(|q| (q.centre_px - centre).norm() < 1.0) {
                continue;
            }
            let corners_n = corners_px.map(|p| cam.pixel_to_normalised(&p));
            buf.quads.push(Quad {
                corners_px,
                corners_n,
                centre_px: centre,
                area_px: -signed_area(&corners_px),
            });
        }
    }
    buf.windows = windows;
    buf.quads.sort_by(|a, b| b.area_px.total_cmp(&a.area_px));
    ncomp
}

/// The four extreme points of a blob's boundary points, ordered with a negative shoelace area.
fn quad_corners(points: &[Point2<f64>], centroid: &Point2<f64>) -> Option<[Point2<f64>; 4]> {
    // Plain loops, ties resolved as `max_by` (last) and `min_by` (first) would: this runs over
    // every candidate blob's boundary.
    let far = |from: &Point2<f64>| {
        let mut best: Option<(f64, Point2<f64>)> = None;
        for p in points {
            let d = (p - from).norm_squared();
            if best.is_none_or(|(b, _)| d >= b) {
                best = Some((d, *p));
            }
        }
        best.map(|(_, p)| p)
    };
    let a = far(centroid)?;
    let c = far(&a)?;
    let ac = c - a;
    let len = ac.norm();
    if len < 3.0 {
        return None;
    }
    let side = |p: &Point2<f64>| (ac.x * (p.y - a.y) - ac.y * (p.x - a.x)) / len;
    let (mut b, mut sb) = (points[0], f64::MIN);
    let (mut d, mut sd) = (points[0], f64::MAX);
    for p in points {
        let sp = side(p);
        if sp >= sb {
            (b, sb) = (*p, sp);
        }
        if sp < sd {
            (d, sd) = (*p, sp);
        }
    }
    if sb < 1.5 || sd > -1.5 {
        return None;
    }
    let mut q = [a, b, c, d];
    if signed_area(&q) > 0.0 {
        q = [a, d, c, b];
    }
    is_convex(&q).then_some(q)
}

/// One match of the pattern.
#[derive(Debug, Clone)]
struct Hypothesis {
    found: Vec<FoundRectangle>,
    pose: Isometry3<f64>,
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

/// The rectangles the search found and the pose they give, if it found the pattern.
pub type SearchResult = Option<(Vec<FoundRectangle>, Isometry3<f64>)>;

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
        report.components = find_quads(img, cam, threshold, params.max_blobs, buf);
        report.quads = buf.quads.len();
        if let Some(h) = match_pattern(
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

#[allow(clippy::too_many_arguments)]
fn match_pattern(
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
#[allow(clippy::too_many_arguments)]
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
