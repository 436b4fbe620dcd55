//! Algorithm 1 of the paper ("Track pattern"), as written, followed by sub-pixel refinement.
//!
//! From a prior pose (`platform_from_camera`), the expected corners and centres of the blobs (the
//! white rectangles) are projected into the image; a threshold separating the dark board from the
//! white rectangles is computed from the image (Otsu's method over the pixels of the board's
//! expected blobs); then for every blob, from its expected middle `m`, each corner is found by
//! walking one pixel at a time along `v` (the unit vector from `m` to the expected corner), or
//! along `v` rotated 45° clockwise or counter-clockwise, while the image is at least the
//! threshold there. The walked corners are then refined to sub-pixel precision
//! ([`super::refine`]).
//!
//! Frames: image pixels (u right, v down); platform frame for the pattern; camera OpenCV axes.

use nalgebra::{Isometry3, Point2, Point3, Vector2};

use super::camera_model::CameraModel;
use super::pattern::Pattern;
use super::refine::{Img, is_convex, refine_quad, signed_area};

/// A rectangle found in the image: its index in the pattern and its four corners (pixels, in the
/// pattern's corner order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoundRectangle {
    pub rectangle: usize,
    pub corners_px: [Point2<f64>; 4],
}

/// The projection of a rectangle under a pose.
#[derive(Debug, Clone, Copy)]
pub struct Expected {
    pub rectangle: usize,
    pub centre: Point2<f64>,
    pub corners: [Point2<f64>; 4],
    pub min_side_px: f64,
}

/// Projects every rectangle of the pattern that lies wholly in the image (`margin` pixels in).
pub fn expected_blobs(
    cam: &CameraModel,
    pattern: &Pattern,
    platform_from_camera: &Isometry3<f64>,
    margin: f64,
) -> Vec<Expected> {
    let project = |p: Point3<f64>| {
        let q = platform_from_camera.inverse_transform_point(&p);
        cam.project(&q.coords).filter(|uv| cam.in_image(uv, margin))
    };
    let mut out = Vec::new();
    for (i, r) in pattern.rectangles.iter().enumerate() {
        let c3 = r.corners_3d();
        let (Some(a), Some(b), Some(c), Some(d)) =
            (project(c3[0]), project(c3[1]), project(c3[2]), project(c3[3]))
        else {
            continue;
        };
        let Some(centre) = project(Point3::new(r.center_m.x, r.center_m.y, 0.0)) else {
            continue;
        };
        let corners = [a, b, c, d];
        let min_side_px =
            (0..4).map(|k| (corners[(k + 1) % 4] - corners[k]).norm()).fold(f64::MAX, f64::min);
        out.push(Expected { rectangle: i, centre, corners, min_side_px });
    }
    out
}

/// Otsu's threshold of a histogram: the level that best separates its two classes. Returns the
/// threshold and the mean of the lower class.
pub fn otsu(hist: &[u32; 256]) -> Option<(f64, f64)> {
    let total: u64 = hist.iter().map(|h| u64::from(*h)).sum();
    if total == 0 {
        return None;
    }
    let sum_all: f64 = hist.iter().enumerate().map(|(i, h)| i as f64 * f64::from(*h)).sum();
    let (mut w0, mut sum0) = (0.0, 0.0);
    let mut best = (-1.0, 0.0, 0.0);
    for (i, h) in hist.iter().enumerate() {
        w0 += f64::from(*h);
        sum0 += i as f64 * f64::from(*h);
        let w1 = total as f64 - w0;
        if w0 == 0.0 || w1 <= 0.0 {
            continue;
        }
        let m0 = sum0 / w0;
        let m1 = (sum_all - sum0) / w1;
        let between = w0 * w1 * (m0 - m1) * (m0 - m1);
        if between > best.0 {
            best = (between, i as f64 + 0.5, m0);
        }
    }
    (best.0 > 0.0).then_some((best.1, best.2))
}

/// The threshold between the dark board and the white rectangles from the pixels around the
/// expected blobs: each blob's box grown by `grow` of its size, which holds the blob and the
/// dark board around it (and stays inside the windows tracking reads with the same `grow`).
fn board_threshold(img: &Img<'_>, blobs: &[Expected], grow: f64) -> Option<f64> {
    let boxes: Vec<[usize; 4]> = blobs
        .iter()
        .filter_map(|b| {
            let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
            for c in &b.corners {
                x0 = x0.min(c.x);
                y0 = y0.min(c.y);
                x1 = x1.max(c.x);
                y1 = y1.max(c.y);
            }
            let (gx, gy) = (grow * (x1 - x0), grow * (y1 - y0));
            let xa = (x0 - gx).max(0.0) as usize;
            let ya = (y0 - gy).max(0.0) as usize;
            let xb = ((x1 + gx).max(0.0) as usize).min(img.width - 1);
            let yb = ((y1 + gy).max(0.0) as usize).min(img.height - 1);
            (xb > xa && yb > ya).then_some([xa, ya, xb, yb])
        })
        .collect();
    let area: usize = boxes.iter().map(|b| (b[2] - b[0] + 1) * (b[3] - b[1] + 1)).sum();
    if area == 0 {
        return None;
    }
    let step = ((area as f64 / 8192.0).sqrt().floor() as usize).max(1);
    let mut hist = [0u32; 256];
    for &[xa, ya, xb, yb] in &boxes {
        for y in (ya..=yb).step_by(step) {
            let row = &img.data[y * img.width..(y + 1) * img.width];
            for &v in row[xa..=xb].iter().step_by(step) {
                hist[usize::from(v)] += 1;
            }
        }
    }
    otsu(&hist).map(|(t, _)| t)
}

/// The paper's corner walk from the blob's middle `m` towards the expected corner `c`. `None`
/// if the walk leaves the image.
pub fn walk_corner(
    img: &Img<'_>,
    m: &Point2<f64>,
    c: &Point2<f64>,
    threshold: f64,
) -> Option<Point2<f64>> {
    let d = c - m;
    let len = d.norm();
    if len < 1e-6 {
        return None;
    }
    let v = d / len;
    let s = std::f64::consts::FRAC_1_SQRT_2;
    // Image axes are u right, v down: a clockwise turn on screen is a positive angle here.
    let v45 = Vector2::new(s * (v.x - v.y), s * (v.x + v.y));
    let v_45 = Vector2::new(s * (v.x + v.y), s * (-v.x + v.y));
    let white = |p: &Point2<f64>| -> Result<bool, ()> {
        match img.nearest(p) {
            Some(i) => Ok(f64::from(i) >= threshold),
            None => Err(()),
        }
    };
    let mut c_new = *m;
    // Every move advances at least cos 45° along v; the cap only guards against huge blobs.
    let max_steps = (4.0 * len) as usize + 64;
    let mut moved = true;
    let mut steps = 0;
    while moved {
        moved = false;
        steps += 1;
        if steps > max_steps {
            return None;
        }
        for dir in [v, v45, v_45] {
            let p = c_new + dir;
            if white(&p).ok()? {
                c_new = p;
                moved = true;
                break;
            }
        }
    }
    Some(c_new)
}

/// Diagnostics of one tracking pass.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackReport {
    pub threshold: Option<f64>,
    pub expected: usize,
    pub walked: usize,
    pub refined: usize,
}

/// Algorithm 1 with refinement: the rectangles found from the prior pose. The threshold is
/// taken around each expected rectangle, its box grown by `grow` of its size.
pub fn track(
    img: &Img<'_>,
    cam: &CameraModel,
    pattern: &Pattern,
    prior: &Isometry3<f64>,
    min_side_px: f64,
    grow: f64,
    found: &mut Vec<FoundRectangle>,
) -> TrackReport {
    found.clear();
    track_missing(img, cam, pattern, prior, min_side_px, grow, found)
}

/// [`track`] for the rectangles not in `found` yet, appended to it (a second pass from a better
/// pose: the rectangles found already are refined to sub-pixel corners and are kept).
pub fn track_missing(
    img: &Img<'_>,
    cam: &CameraModel,
    pattern: &Pattern,
    prior: &Isometry3<f64>,
    min_side_px: f64,
    grow: f64,
    found: &mut Vec<FoundRectangle>,
) -> TrackReport {
    let mut blobs = expected_blobs(cam, pattern, prior, 2.0);
    blobs.retain(|b| b.min_side_px >= min_side_px);
    let mut report = TrackReport { expected: blobs.len(), ..TrackReport::default() };
    if blobs.is_empty() {
        return report;
    }
    let Some(threshold) = board_threshold(img, &blobs, grow) else {
        return report;
    };
    report.threshold = Some(threshold);
    let known = found.len();
    for b in &blobs {
        if found[..known].iter().any(|f| f.rectangle == b.rectangle) {
            continue;
        }
        let m = b.centre;
        match img.nearest(&m) {
            Some(i) if f64::from(i) >= threshold => {}
            _ => continue,
        }
        let mut walked = [Point2::origin(); 4];
        let mut ok = true;
        for (k, c) in b.corners.iter().enumerate() {
            match walk_corner(img, &m, c, threshold) {
                Some(p) => walked[k] = p,
                None => {
                    ok = false;
                    break;
                }
            }
        }
        if !ok || !is_convex(&walked) || signed_area(&walked) >= 0.0 {
            continue;
        }
        let ratio = signed_area(&walked) / signed_area(&b.corners);
        if !(0.5..2.0).contains(&ratio) {
            continue;
        }
        report.walked += 1;
        if let Some(corners_px) = refine_quad(img, cam, &walked) {
            report.refined += 1;
            found.push(FoundRectangle { rectangle: b.rectangle, corners_px });
        }
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walk_finds_the_corner_of_a_tilted_square() {
        // A white diamond-ish quad; the walk from the middle ends on its corner pixel.
        let mut img = image::GrayImage::new(60, 60);
        let q = [(45.0, 20.0), (20.0, 12.0), (14.0, 40.0), (40.0, 47.0)];
        for y in 0..60u32 {
            for x in 0..60u32 {
                let p = (f64::from(x), f64::from(y));
                let inside = (0..4).all(|k| {
                    let a = q[k];
                    let b = q[(k + 1) % 4];
                    (b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0) <= 0.0
                });
                img.put_pixel(x, y, image::Luma([if inside { 220 } else { 20 }]));
            }
        }
        let im = Img::new(&img);
        let m = Point2::new(30.0, 30.0);
        for c in q {
            let guess = Point2::new(c.0 + 2.0, c.1 - 1.5);
            let w = walk_corner(&im, &m, &guess, 120.0).unwrap();
            assert!((w - Point2::new(c.0, c.1)).norm() < 2.5, "{w} vs {c:?}");
        }
    }

    #[test]
    fn otsu_splits_two_modes() {
        let mut h = [0u32; 256];
        h[30] = 1000;
        h[200] = 300;
        let (t, lo) = otsu(&h).unwrap();
        assert!(t > 30.0 && t < 200.0);
        assert!((lo - 30.0).abs() < 1e-9);
    }
}
