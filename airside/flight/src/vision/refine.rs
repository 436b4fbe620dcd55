//! Image access and the sub-pixel refinement of a rectangle's corners (which the paper lacks).
//!
//! Frames: image pixels (u right, v down, integer values at pixel centres). The four edges of a
//! white quadrilateral are located to sub-pixel precision where the intensity profile across each
//! edge crosses the midpoint of its local dark and white levels; the edge points are undistorted
//! to normalised coordinates, where the edges are straight lines, fitted by total least squares,
//! and intersected; the corners are then distorted back to pixels.

use image::GrayImage;
use nalgebra::{Point2, Vector2};

use super::camera_model::CameraModel;

/// A borrowed 8-bit grayscale image.
#[derive(Debug, Clone, Copy)]
pub struct Img<'a> {
    pub width: usize,
    pub height: usize,
    pub data: &'a [u8],
}

impl<'a> Img<'a> {
    pub fn new(image: &'a GrayImage) -> Self {
        Self {
            width: image.width() as usize,
            height: image.height() as usize,
            data: image.as_raw(),
        }
    }

    /// The pixel nearest `p`, or `None` outside the image.
    pub fn nearest(&self, p: &Point2<f64>) -> Option<u8> {
        // floor(p + 0.5) by truncation (non-negative here): `f64::round` is a libm call on
        // baseline x86-64, and this runs at every step of the corner walk.
        let x = p.x + 0.5;
        let y = p.y + 0.5;
        if !(x >= 0.0 && y >= 0.0 && x < self.width as f64 && y < self.height as f64) {
            return None;
        }
        Some(self.data[y as usize * self.width + x as usize])
    }

    /// Whether bilinear interpolation can read at `p` (it needs the pixel to the right and
    /// below).
    #[inline]
    fn can_interpolate(&self, x: f64, y: f64) -> bool {
        x >= 0.0 && y >= 0.0 && x < (self.width - 1) as f64 && y < (self.height - 1) as f64
    }

    /// Bilinear interpolation at `p`, or `None` outside the image.
    pub fn bilinear(&self, p: &Point2<f64>) -> Option<f64> {
        self.can_interpolate(p.x, p.y).then(|| self.bilinear_inside(p.x, p.y))
    }

    /// Bilinear interpolation at (x, y), which `can_interpolate`.
    #[inline]
    fn bilinear_inside(&self, x: f64, y: f64) -> f64 {
        // The cell's corner without `f64::floor` (a libm call on baseline x86-64) or a
        // saturating cast: adding 1.5 * 2^52 leaves round(v - 0.5) in the low mantissa bits. At
        // a tie it may give the cell to the left, with weight 1 on its right column: the same
        // value.
        let cell = |v: f64| ((v - 0.5 + 6_755_399_441_055_744.0).to_bits() & 0xffff_ffff) as usize;
        let (xi, yi) = (cell(x), cell(y));
        let fx = x - xi as f64;
        let fy = y - yi as f64;
        // The four pixels through one slice (one bounds check), their grey levels looked up as
        // f64 (exactly the conversion's values, for fewer instructions).
        let w = self.width;
        let q = &self.data[yi * w + xi..][..w + 2];
        let a = GREY_F64[usize::from(q[0])];
        let b = GREY_F64[usize::from(q[1])];
        let c = GREY_F64[usize::from(q[w])];
        let d = GREY_F64[usize::from(q[w + 1])];
        (a * (1.0 - fx) + b * fx) * (1.0 - fy) + (c * (1.0 - fx) + d * fx) * fy
    }
}

/// Every grey level as an f64.
static GREY_F64: [f64; 256] = {
    let mut t = [0.0; 256];
    let mut i = 0;
    while i < 256 {
        t[i] = i as f64;
        i += 1;
    }
    t
};

/// Shoelace area of a quadrilateral in pixel coordinates (negative for the pattern's corner order
/// seen from above).
pub fn signed_area(q: &[Point2<f64>; 4]) -> f64 {
    let mut a = 0.0;
    for k in 0..4 {
        let (p, n) = (q[k], q[(k + 1) % 4]);
        a += p.x * n.y - n.x * p.y;
    }
    0.5 * a
}

/// Whether the quadrilateral is strictly convex with every interior angle in (25°, 155°).
pub fn is_convex(q: &[Point2<f64>; 4]) -> bool {
    let sign = signed_area(q).signum();
    if sign == 0.0 {
        return false;
    }
    let min_sin = 25f64.to_radians().sin();
    (0..4).all(|k| {
        let a = q[(k + 3) % 4] - q[k];
        let b = q[(k + 1) % 4] - q[k];
        let (la, lb) = (a.norm(), b.norm());
        if la < 1e-9 || lb < 1e-9 {
            return false;
        }
        let cross = (b.x * a.y - b.y * a.x) / (la * lb);
        cross * sign > min_sin
    })
}

/// A line `p + s d` in normalised coordinates (`d` unit length).
#[derive(Debug, Clone, Copy)]
struct Line {
    p: Vector2<f64>,
    d: Vector2<f64>,
}

fn fit_line(points: &[Vector2<f64>]) -> Option<(Line, f64)> {
    let n = points.len();
    if n < 2 {
        return None;
    }
    let c = points.iter().sum::<Vector2<f64>>() / n as f64;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for q in points {
        let r = q - c;
        sxx += r.x * r.x;
        sxy += r.x * r.y;
        syy += r.y * r.y;
    }
    // Principal direction of the 2x2 scatter matrix.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let d = Vector2::new(theta.cos(), theta.sin());
    let normal = Vector2::new(-d.y, d.x);
    let rms = (points.iter().map(|q| (q - c).dot(&normal).powi(2)).sum::<f64>() / n as f64).sqrt();
    Some((Line { p: c, d }, rms))
}

fn intersect(a: &Line, b: &Line) -> Option<Vector2<f64>> {
    let den = a.d.x * b.d.y - a.d.y * b.d.x;
    if den.abs() < 0.2 {
        return None;
    }
    let w = b.p - a.p;
    let s = (w.x * b.d.y - w.y * b.d.x) / den;
    Some(a.p + a.d * s)
}

/// Sub-pixel corners of the white quadrilateral whose approximate corners (within a pixel or two)
/// are `approx`, in the pattern's order. `None` if an edge cannot be found or the result moves
/// implausibly far.
pub fn refine_quad(
    img: &Img<'_>,
    cam: &CameraModel,
    approx: &[Point2<f64>; 4],
) -> Option<[Point2<f64>; 4]> {
    let mut corners = *approx;
    // The first pass looks further across the edges: a walked corner may have stopped a few
    // pixels short along an edge, which leaves the quad's side off the true edge near it.
    PROFILES.with_borrow_mut(|profiles| {
        for wide in [true, false] {
            corners = refine_once(img, profiles, cam, &corners, wide)?;
        }
        Some(())
    })?;
    let moved = (0..4).map(|k| (corners[k] - approx[k]).norm()).fold(0.0, f64::max);
    let min_side =
        (0..4).map(|k| (approx[(k + 1) % 4] - approx[k]).norm()).fold(f64::MAX, f64::min);
    if moved > (0.35 * min_side).max(3.0) || !is_convex(&corners) {
        return None;
    }
    Some(corners)
}

/// The most profiles across one edge (the narrow pass's) and the most samples in one profile
/// (the wide pass's reach of 8 px at 1 px steps: 17).
const MAX_PROFILES: usize = 32;
const MAX_SAMPLES: usize = 17;

/// The profiles across one edge, their samples read on demand: each profile's ends give the
/// edge's levels, and only the samples around its crossing nearest the middle are needed
/// after that (a sample is the same value whenever it is read).
#[derive(Debug)]
struct Profiles {
    reach: f64,
    step: f64,
    count: usize,
    len: usize,
    /// Per sample i, `n` times its offset `-reach + step i` (the same for every profile).
    offsets: [Vector2<f64>; MAX_SAMPLES],
    /// The pairs of neighbouring samples from the middle outwards, and each one's least
    /// distance from the middle (see [`Profiles::crossing`]).
    pairs: [usize; MAX_SAMPLES],
    bounds: [f64; MAX_SAMPLES],
    bases: [Vector2<f64>; MAX_PROFILES],
    samples: [[f64; MAX_SAMPLES]; MAX_PROFILES],
    /// Per profile, bit i: sample i is read.
    read: [u32; MAX_PROFILES],
}

thread_local! {
    /// The refinement's profiles, kept from call to call: they are 5 kB, which zeroing for
    /// every call would cost more than reading the few samples it needs.
    static PROFILES: std::cell::RefCell<Profiles> = std::cell::RefCell::new(Profiles {
        reach: 0.0,
        step: 0.0,
        count: 0,
        len: 0,
        offsets: [Vector2::zeros(); MAX_SAMPLES],
        pairs: [0; MAX_SAMPLES],
        bounds: [0.0; MAX_SAMPLES],
        bases: [Vector2::zeros(); MAX_PROFILES],
        samples: [[0.0; MAX_SAMPLES]; MAX_PROFILES],
        read: [0; MAX_PROFILES],
    });
}

impl Profiles {
    /// Starts the profiles of another edge: `count` samples `step` pixels apart along `n`
    /// from `-reach`.
    fn start(&mut self, n: Vector2<f64>, reach: f64, step: f64, count: usize) {
        (self.reach, self.step, self.count, self.len) = (reach, step, count, 0);
        for (i, o) in self.offsets[..count].iter_mut().enumerate() {
            let d = -reach + step * i as f64;
            *o = Vector2::new(n.x * d, n.y * d);
        }
        // Pair i's crossing lies in [i, i + 1] (also after rounding), so its distance from the
        // middle is at least max(0, i - mid, mid - i - 1): the pairs right of the middle from
        // `right` up and left of it from `left` down, merged by that bound.
        let mid = (count - 1) as f64 / 2.0;
        let bound = |i: usize| (i as f64 - mid).max(mid - (i + 1) as f64).max(0.0);
        let mut right = mid as usize;
        let mut left = right.checked_sub(1);
        for j in 0..count - 1 {
            let i = match left {
                Some(l) if right + 1 >= count || bound(l) <= bound(right) => {
                    left = l.checked_sub(1);
                    l
                }
                _ => {
                    right += 1;
                    right - 1
                }
            };
            self.pairs[j] = i;
            self.bounds[j] = bound(i);
        }
    }

    /// Adds the profile through `base` if it stays inside the image (the profile is a segment
    /// and the readable area a rectangle: both ends inside means every sample is).
    fn push(&mut self, img: &Img<'_>, n: &Vector2<f64>, base: Vector2<f64>) {
        let (reach, step) = (self.reach, self.step);
        let first = base - n * reach;
        let last = base + n * (-reach + step * (self.count - 1) as f64);
        if img.can_interpolate(first.x, first.y) && img.can_interpolate(last.x, last.y) {
            self.bases[self.len] = base;
            self.read[self.len] = 0;
            self.len += 1;
        }
    }

    /// Sample `i` of profile `p`: the image at `-reach + step i` pixels along `n` from its base.
    #[inline]
    fn sample(&mut self, img: &Img<'_>, p: usize, i: usize) -> f64 {
        if self.read[p] & (1 << i) == 0 {
            let (base, o) = (&self.bases[p], &self.offsets[i]);
            self.samples[p][i] = img.bilinear_inside(base.x + o.x, base.y + o.y);
            self.read[p] |= 1 << i;
        }
        self.samples[p][i]
    }

    /// Offset of profile `p`'s downward crossing of `level` nearest its middle (samples `step`
    /// pixels apart from `-reach`); ties go to the first along the profile. The pairs of
    /// samples are visited from the middle outwards, and the walk stops where no pair left can
    /// come as near.
    fn crossing(&mut self, img: &Img<'_>, p: usize, level: f64) -> Option<f64> {
        let mid = (self.count - 1) as f64 / 2.0;
        let mut best: Option<(f64, f64, usize)> = None;
        for j in 0..self.count - 1 {
            let i = self.pairs[j];
            if best.is_some_and(|(_, bd, _)| self.bounds[j] > bd) {
                break;
            }
            let (f0, f1) = (self.sample(img, p, i), self.sample(img, p, i + 1));
            if f0 >= level && f1 < level {
                let idx = i as f64 + (f0 - level) / (f0 - f1);
                let dist = (idx - mid).abs();
                // The first along the profile of those equally near, as a forward scan keeps.
                let nearer = |(_, bd, bi): (f64, f64, usize)| match dist.total_cmp(&bd) {
                    std::cmp::Ordering::Less => true,
                    std::cmp::Ordering::Equal => i < bi,
                    std::cmp::Ordering::Greater => false,
                };
                if best.is_none_or(nearer) {
                    best = Some((-self.reach + self.step * idx, dist, i));
                }
            }
        }
        best.map(|(d, _, _)| d)
    }
}

/// Up to [`MAX_PROFILES`] values kept on the stack (the refinement's working memory, per edge,
/// without an allocation per call).
struct Few<T> {
    len: usize,
    items: [T; MAX_PROFILES],
}

impl<T: Copy> Few<T> {
    fn new(zero: T) -> Self {
        Self { len: 0, items: [zero; MAX_PROFILES] }
    }

    fn push(&mut self, v: T) {
        self.items[self.len] = v;
        self.len += 1;
    }

    fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.items[..self.len]
    }

    fn as_slice(&self) -> &[T] {
        &self.items[..self.len]
    }
}

fn refine_once(
    img: &Img<'_>,
    profiles: &mut Profiles,
    cam: &CameraModel,
    c: &[Point2<f64>; 4],
    wide: bool,
) -> Option<[Point2<f64>; 4]> {
    let centre = (c[0].coords + c[1].coords + c[2].coords + c[3].coords) / 4.0;
    let min_side = (0..4).map(|k| (c[(k + 1) % 4] - c[k]).norm()).fold(f64::MAX, f64::min);
    if min_side < 3.0 {
        return None;
    }
    let reach =
        if wide { (0.15 * min_side).clamp(2.0, 8.0) } else { (0.25 * min_side).clamp(2.0, 3.5) };
    let mut lines = [Line { p: Vector2::zeros(), d: Vector2::zeros() }; 4];
    let mut pts = Few::new(Vector2::zeros());
    let (mut his, mut los) = (Few::new(0.0), Few::new(0.0));
    for k in 0..4 {
        let a = c[k].coords;
        let b = c[(k + 1) % 4].coords;
        let len = (b - a).norm();
        let t = (b - a) / len;
        let mut n = Vector2::new(-t.y, t.x);
        if (0.5 * (a + b) - centre).dot(&n) < 0.0 {
            n = -n;
        }
        // The wide pass only has to bring the edges within the narrow pass's reach: a third of
        // the profiles do. 32 profiles put an edge's line within a few hundredths of a pixel
        // at noise sigma 8; more only cost time.
        let samples = (len.round() as usize).clamp(3, if wide { 12 } else { MAX_PROFILES });
        pts.len = 0;
        // Every profile across the edge first, then one white and one dark level for the edge
        // (medians over its profiles' ends), then each profile's crossing of their midpoint.
        // The wide pass samples every pixel: it only has to land within the narrow pass's
        // reach, and its profiles are the longer ones.
        let step = if wide { 1.0 } else { PROFILE_STEP_PX };
        let count = (2.0 * reach / step).round() as usize + 1;
        profiles.start(n, reach, step, count);
        for i in 0..samples {
            let s = 0.12 + 0.76 * (i as f64 + 0.5) / samples as f64;
            profiles.push(img, &n, a + (b - a) * s);
        }
        if profiles.len < 3 {
            return None;
        }
        his.len = 0;
        los.len = 0;
        for p in 0..profiles.len {
            let h = (0..3).map(|i| profiles.sample(img, p, i)).fold(f64::MIN, f64::max);
            let l = (count - 3..count).map(|i| profiles.sample(img, p, i)).fold(f64::MAX, f64::min);
            // Only profiles that cross an edge say what its levels are.
            if h - l >= MIN_CONTRAST {
                his.push(h);
                los.push(l);
            }
        }
        if his.len < 3 {
            return None;
        }
        let hi = median(his.as_mut_slice());
        let lo = median(los.as_mut_slice());
        let level = 0.5 * (hi + lo);
        for p in 0..profiles.len {
            if let Some(d) = profiles.crossing(img, p, level) {
                let e = profiles.bases[p] + n * d;
                let q = cam.pixel_to_normalised(&Point2::new(e.x, e.y));
                pts.push(q.coords);
            }
        }
        if pts.len < 3 {
            return None;
        }
        let (mut line, rms) = fit_line(pts.as_slice())?;
        // One round of rejecting stray edge points (noise, a neighbour's edge), then refit.
        let nrm = Vector2::new(-line.d.y, line.d.x);
        let limit = (3.0 * rms).max(0.4 / cam.fx_px);
        let before = pts.len;
        let mut kept = 0;
        for j in 0..pts.len {
            let q = pts.items[j];
            if (q - line.p).dot(&nrm).abs() <= limit {
                pts.items[kept] = q;
                kept += 1;
            }
        }
        pts.len = kept;
        if pts.len < 3 {
            return None;
        }
        if pts.len < before {
            line = fit_line(pts.as_slice())?.0;
        }
        lines[k] = line;
    }
    let mut out = *c;
    for k in 0..4 {
        // Corner k joins edge k-1 (into it) and edge k (out of it).
        let q = intersect(&lines[(k + 3) % 4], &lines[k])?;
        out[k] = cam.distort_to_pixel(&Point2::new(q.x, q.y));
        if !out[k].x.is_finite() || !out[k].y.is_finite() {
            return None;
        }
    }
    Some(out)
}

const PROFILE_STEP_PX: f64 = 0.5;
/// Grey levels between white and dark below which there is no edge to find.
const MIN_CONTRAST: f64 = 12.0;

fn median(v: &mut [f64]) -> f64 {
    let mid = v.len() / 2;
    *v.select_nth_unstable_by(mid, f64::total_cmp).1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convexity_and_orientation() {
        let q = [
            Point2::new(10.0, 0.0),
            Point2::new(0.0, 0.0),
            Point2::new(0.0, 10.0),
            Point2::new(10.0, 10.0),
        ];
        assert!(signed_area(&q) < 0.0);
        assert!(is_convex(&q));
        let bow = [q[0], q[2], q[1], q[3]];
        assert!(!is_convex(&bow));
    }

    #[test]
    fn refines_an_antialiased_square() {
        // A white square with edges at x = 20.3 .. 40.6 and y = 15.2 .. 33.9 (area coverage).
        let (w, h) = (64u32, 48u32);
        let mut img = GrayImage::new(w, h);
        let (x0, x1, y0, y1) = (20.3, 40.6, 15.2, 33.9);
        for y in 0..h {
            for x in 0..w {
                let cov = |lo: f64, hi: f64, p: f64| {
                    ((p + 0.5).min(hi) - (p - 0.5).max(lo)).clamp(0.0, 1.0)
                };
                let c = cov(x0, x1, f64::from(x)) * cov(y0, y1, f64::from(y));
                img.put_pixel(x, y, image::Luma([(30.0 + 200.0 * c).round() as u8]));
            }
        }
        let cam = CameraModel {
            width_px: w,
            height_px: h,
            fx_px: 50.0,
            fy_px: 50.0,
            cx_px: 32.0,
            cy_px: 24.0,
            k1: 0.0,
            k2: 0.0,
        };
        let approx = [
            Point2::new(40.0, 16.0),
            Point2::new(21.0, 16.0),
            Point2::new(21.0, 33.0),
            Point2::new(40.0, 33.0),
        ];
        let r = refine_quad(&Img::new(&img), &cam, &approx).unwrap();
        // Pixel centres are integers, so a pixel spans [x - 0.5, x + 0.5]. A box edge one pixel
        // wide (no optical blur) interpolates with a phase-dependent bias of up to about 0.09 px.
        let truth = [(x1, y0), (x0, y0), (x0, y1), (x1, y1)];
        for (p, t) in r.iter().zip(truth) {
            assert!((p.x - t.0).abs() < 0.1 && (p.y - t.1).abs() < 0.1, "{p} vs {t:?}");
        }
    }
}
