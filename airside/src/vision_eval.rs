//! Synthetic evaluation of the vision system on images from the camera simulation: the accuracy
//! campaign of issue 3's "Done when" and the false-detection campaign over platform-free images.
//! What the tests and `airside vision-eval` run; deterministic from the seed.
//!
//! Frames: the platform lies at a random place and heading in the world (ENU); views are given as
//! `platform_from_camera` (OpenCV camera axes) and turned into `world_from_camera` for the
//! renderer. Errors: position error |t_est − t_true| as a percentage of the range |t_true|
//! (camera to board centre), attitude error the angle of `R_trueᵀ R_est`, in degrees (edge
//! units: this is a report).

use nalgebra::{
    Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector2, Vector3, Vector6,
};
use rand::Rng;
use serde::Serialize;

use crate::rng::{self, SimRng};
use crate::sensors::camera::{GroundPatch, ImageLook, Renderer};
use crate::sim::PlatformTruth;
use crate::stats::percentile;
use crate::vision::{CameraModel, Pattern, Vision, VisionParams};

/// How the accuracy campaign runs the vision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PriorMode {
    /// No prior: the whole-image search.
    Search,
    /// A prior off by a few percent of the range and a couple of degrees: Algorithm 1.
    Tracking,
}

/// The figures of an accuracy campaign.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AccuracyReport {
    pub mode: PriorMode,
    pub images: usize,
    pub detected: usize,
    pub position_error_pct_median: f64,
    pub position_error_pct_p95: f64,
    pub attitude_error_deg_median: f64,
    pub attitude_error_deg_p95: f64,
    pub attitude_error_deg_max: f64,
    /// Worst position error, percent of range.
    pub position_error_pct_max: f64,
    /// How well the fixes' covariance describes their errors: the normalised squared error of
    /// the 6-DOF pose `[δt; δθ]` against the fix's covariance, median and mean (for a covariance
    /// that matches: 5.35 and 6), and the translation's 3-DOF part (2.37 and 3).
    pub pose_nees_median: f64,
    pub pose_nees_mean: f64,
    pub translation_nees_median: f64,
    pub translation_nees_mean: f64,
}

/// The figures of a false-detection campaign.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FalseDetectionReport {
    pub images: usize,
    pub false_detections: usize,
    /// Patches drawn in all images, of which white rectangles.
    pub clutter_patches: usize,
    pub white_rectangles: usize,
}

/// The nominal downward camera: camera x = platform -y, y = platform -x, z = -z, then rotated by
/// `heading_rad` about platform z.
pub fn look_down(heading_rad: f64) -> UnitQuaternion<f64> {
    let base = Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, -1.0, 0.0, //
        -1.0, 0.0, 0.0, //
        0.0, 0.0, -1.0,
    ));
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading_rad)
        * UnitQuaternion::from_rotation_matrix(&base)
}

/// A random view of the board: camera 0.5–6 m above it, tilted up to 25°, any heading, aimed
/// near the centre.
pub fn random_view(rng: &mut SimRng) -> Isometry3<f64> {
    let h = rng.random_range(0.5..6.0);
    let heading = rng.random_range(0.0..std::f64::consts::TAU);
    let tilt = rng.random_range(0.0..25f64.to_radians());
    let tilt_dir = rng.random_range(0.0..std::f64::consts::TAU);
    let axis = Unit::new_normalize(Vector3::new(tilt_dir.cos(), tilt_dir.sin(), 0.0));
    let rot = UnitQuaternion::from_axis_angle(&axis, tilt) * look_down(heading);
    let aim_r = (0.1 + 0.05 * h) * rng.random::<f64>().sqrt();
    let aim_a = rng.random_range(0.0..std::f64::consts::TAU);
    let aim = Vector3::new(aim_r * aim_a.cos(), aim_r * aim_a.sin(), 0.0);
    let optical = rot * Vector3::z();
    // From the aim point back along the optical axis to height h.
    let s = h / (-optical.z).max(0.2);
    Isometry3::from_parts(Translation3::from(aim - optical * s), rot)
}

fn world_platform(rng: &mut SimRng, pattern: &Pattern) -> PlatformTruth {
    PlatformTruth {
        pos_in_world_m: Vector3::new(
            rng.random_range(-50.0..50.0),
            rng.random_range(-50.0..50.0),
            0.0,
        ),
        heading_rad: rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        size_m: Vector2::from(pattern.board_size_m),
        ..PlatformTruth::default()
    }
}

fn world_from_platform(p: &PlatformTruth) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(p.pos_in_world_m),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), p.heading_rad),
    )
}

/// The look of the campaign: noise σ 8, brightness 40–100 %.
pub fn campaign_look(rng: &mut SimRng) -> ImageLook {
    ImageLook {
        noise_sigma: 8.0,
        brightness: rng.random_range(0.4..1.0),
        brightness_jitter: 0.0,
        ..ImageLook::default()
    }
}

/// The truth and prior of one image of an accuracy campaign.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccuracyCase {
    pub truth: Isometry3<f64>,
    pub prior: Option<Isometry3<f64>>,
}

/// Renders image `index` of the accuracy campaign of `seed` into `img` (each image has its own
/// random stream, so any one can be regenerated alone).
pub fn accuracy_case(
    renderer: &mut Renderer,
    seed: u64,
    index: usize,
    mode: PriorMode,
    img: &mut image::GrayImage,
) -> AccuracyCase {
    let mut rng = rng::stream(seed ^ (index as u64).wrapping_mul(0x9E37_79B9), "vision-accuracy");
    let truth = random_view(&mut rng);
    let platform = world_platform(&mut rng, renderer.pattern());
    renderer.set_look(campaign_look(&mut rng));
    let wfc = world_from_platform(&platform) * truth;
    renderer.render(&wfc, Some(&platform), &[], None, &mut rng, img);
    let range = truth.translation.vector.norm();
    let prior = match mode {
        PriorMode::Search => None,
        PriorMode::Tracking => {
            let dp = Vector3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng)) * 0.03 * range;
            let dr = Vector3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng))
                * 1.5f64.to_radians();
            Some(Isometry3::from_parts(
                Translation3::from(truth.translation.vector + dp),
                UnitQuaternion::from_scaled_axis(dr) * truth.rotation,
            ))
        }
    };
    AccuracyCase { truth, prior }
}

/// One image of an accuracy campaign.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AccuracyRecord {
    pub index: usize,
    pub height_m: f64,
    pub range_m: f64,
    pub detected: bool,
    pub corners: usize,
    pub position_error_pct: f64,
    pub attitude_error_deg: f64,
    pub reprojection_rms_px: f64,
    /// Normalised squared errors against the fix's covariance: 6-DOF pose, translation alone.
    pub pose_nees: f64,
    pub translation_nees: f64,
}

/// Renders `images` random views and measures the vision's errors.
pub fn accuracy_campaign(
    camera: &CameraModel,
    pattern: &Pattern,
    images: usize,
    seed: u64,
    mode: PriorMode,
) -> AccuracyReport {
    let records = accuracy_records(camera, pattern, images, seed, mode);
    let (pos, att): (Vec<f64>, Vec<f64>) = records
        .iter()
        .filter(|r| r.detected)
        .map(|r| (r.position_error_pct, r.attitude_error_deg))
        .unzip();
    let nees: Vec<f64> = records.iter().filter(|r| r.detected).map(|r| r.pose_nees).collect();
    let nees_t: Vec<f64> =
        records.iter().filter(|r| r.detected).map(|r| r.translation_nees).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    AccuracyReport {
        mode,
        images,
        detected: pos.len(),
        position_error_pct_median: percentile(&pos, 0.5),
        position_error_pct_p95: percentile(&pos, 0.95),
        position_error_pct_max: percentile(&pos, 1.0),
        attitude_error_deg_median: percentile(&att, 0.5),
        attitude_error_deg_p95: percentile(&att, 0.95),
        attitude_error_deg_max: percentile(&att, 1.0),
        pose_nees_mean: mean(&nees),
        pose_nees_median: percentile(&nees, 0.5),
        translation_nees_mean: mean(&nees_t),
        translation_nees_median: percentile(&nees_t, 0.5),
    }
}

/// The per-image records of an accuracy campaign.
pub fn accuracy_records(
    camera: &CameraModel,
    pattern: &Pattern,
    images: usize,
    seed: u64,
    mode: PriorMode,
) -> Vec<AccuracyRecord> {
    let mut renderer = Renderer::new(*camera, pattern.clone(), ImageLook::default(), seed);
    let mut vision = Vision::new(pattern.clone(), *camera, VisionParams::default());
    let mut img = renderer.blank_image();
    let mut records = Vec::with_capacity(images);
    for index in 0..images {
        let case = accuracy_case(&mut renderer, seed, index, mode, &mut img);
        let (truth, prior) = (case.truth, case.prior);
        let range = truth.translation.vector.norm();
        let fix = vision.process(&img, prior.as_ref()).ok().and_then(|o| o.fix);
        let mut rec = AccuracyRecord {
            index,
            height_m: truth.translation.vector.z,
            range_m: range,
            detected: fix.is_some(),
            corners: 0,
            position_error_pct: f64::NAN,
            attitude_error_deg: f64::NAN,
            reprojection_rms_px: f64::NAN,
            pose_nees: f64::NAN,
            translation_nees: f64::NAN,
        };
        if let Some(f) = fix {
            let e = (f.platform_from_camera.translation.vector - truth.translation.vector).norm();
            rec.corners = f.corners;
            rec.position_error_pct = 100.0 * e / range;
            rec.attitude_error_deg =
                (truth.rotation.inverse() * f.platform_from_camera.rotation).angle().to_degrees();
            rec.reprojection_rms_px = f.reprojection_rms_px;
            // The VisionFix convention: t_true = t + δt, R_true = exp([δθ]×) R.
            let dt = truth.translation.vector - f.platform_from_camera.translation.vector;
            let dth = (truth.rotation * f.platform_from_camera.rotation.inverse()).scaled_axis();
            let e = Vector6::new(dt.x, dt.y, dt.z, dth.x, dth.y, dth.z);
            rec.pose_nees = f.covariance.try_inverse().map_or(f64::NAN, |ci| e.dot(&(ci * e)));
            rec.translation_nees = f
                .covariance
                .fixed_view::<3, 3>(0, 0)
                .into_owned()
                .try_inverse()
                .map_or(f64::NAN, |ci| dt.dot(&(ci * dt)));
        }
        records.push(rec);
    }
    records
}

fn gauss(rng: &mut SimRng) -> f64 {
    rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, rng)
}

/// Random clutter around `centre` (world x/y): white rectangles of other sizes and shapes, grey and
/// dark patches, some in tidy rows like a pattern.
pub fn random_clutter(
    rng: &mut SimRng,
    centre: Vector2<f64>,
    spread_m: f64,
    out: &mut Vec<GroundPatch>,
) {
    out.clear();
    let n = rng.random_range(0..16);
    for _ in 0..n {
        let kind = rng.random_range(0..10);
        let size = rng.random_range(0.05..1.2);
        let aspect = rng.random_range(0.3..3.0);
        let grey = match kind {
            0..=5 => rng.random_range(200.0..255.0),
            6..=7 => rng.random_range(0.0..40.0),
            _ => rng.random_range(60.0..200.0),
        };
        out.push(GroundPatch {
            center_in_world_m: [
                centre.x + rng.random_range(-spread_m..spread_m),
                centre.y + rng.random_range(-spread_m..spread_m),
            ],
            size_m: [size, size * aspect],
            angle_rad: rng.random_range(0.0..std::f64::consts::PI),
            grey,
        });
    }
    // Sometimes a dark board-like square with white rectangles of its own (not the pattern).
    if rng.random_bool(0.3) {
        let c = [centre.x + rng.random_range(-2.0..2.0), centre.y + rng.random_range(-2.0..2.0)];
        let a = rng.random_range(0.0..std::f64::consts::PI);
        let side = rng.random_range(0.6..1.5);
        out.push(GroundPatch {
            center_in_world_m: c,
            size_m: [side, side],
            angle_rad: a,
            grey: 25.0,
        });
        let (s, co) = a.sin_cos();
        for _ in 0..rng.random_range(2..7) {
            let lx = rng.random_range(-0.35..0.35) * side;
            let ly = rng.random_range(-0.35..0.35) * side;
            let w = rng.random_range(0.04..0.25) * side;
            let h = rng.random_range(0.04..0.25) * side;
            out.push(GroundPatch {
                center_in_world_m: [c[0] + co * lx - s * ly, c[1] + s * lx + co * ly],
                size_m: [w, h],
                angle_rad: a,
                grey: 235.0,
            });
        }
    }
}

/// Renders `images` platform-free views of textured, cluttered ground and counts detections.
pub fn false_detection_campaign(
    camera: &CameraModel,
    pattern: &Pattern,
    images: usize,
    seed: u64,
) -> FalseDetectionReport {
    let mut rng = rng::stream(seed, "vision-false-detections");
    let mut renderer = Renderer::new(*camera, pattern.clone(), ImageLook::default(), seed);
    let mut vision = Vision::new(pattern.clone(), *camera, VisionParams::default());
    let mut img = renderer.blank_image();
    let mut clutter = Vec::new();
    let mut report = FalseDetectionReport {
        images,
        false_detections: 0,
        clutter_patches: 0,
        white_rectangles: 0,
    };
    for _ in 0..images {
        let mut view = random_view(&mut rng);
        // Heights up to 15 m: more ground, more clutter in view.
        view.translation.vector *= rng.random_range(0.5..2.5);
        let centre = Vector2::new(rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0));
        let wfc = Isometry3::from_parts(
            Translation3::new(centre.x, centre.y, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rng.random_range(0.0..6.3)),
        ) * view;
        random_clutter(&mut rng, centre, 0.6 * wfc.translation.vector.z.max(1.0), &mut clutter);
        report.clutter_patches += clutter.len();
        report.white_rectangles += clutter.iter().filter(|p| p.grey >= 200.0).count();
        renderer.set_look(campaign_look(&mut rng));
        renderer.render(&wfc, None, &clutter, None, &mut rng, &mut img);
        let prior = rng.random_bool(0.5).then(|| random_view(&mut rng));
        if let Ok(out) = vision.process(&img, prior.as_ref())
            && out.fix.is_some()
        {
            report.false_detections += 1;
        }
    }
    report
}
