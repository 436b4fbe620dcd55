//! The bright quadrilaterals of an image at a threshold: the components of the 2 x 2 averaged
//! image say where rectangle-like blobs are, each is labelled again at full resolution in a
//! window around it, and a full-resolution blob that covers about the area of the quadrilateral
//! through its extreme points gives a quad, its corners refined to sub-pixel. Also the search's
//! working memory, reused frame to frame.
//!
//! Frames: image pixels (u right, v down; the averaged image's pixels are two of them each way);
//! the quads' corners also in normalised camera coordinates (undistorted).

use nalgebra::Point2;

use super::components::{Comp, Labels};
use crate::vision::camera_model::CameraModel;
use crate::vision::refine::{Img, is_convex, refine_quad, signed_area};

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
pub(super) fn find_quads(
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
