//! The mapping from the link's messages to Rerun archetypes, as pure functions: poses, the
//! helicopter's and the platform's boxes, the pinhole, images and corners, event text.
//!
//! Frames: world ENU metres (z up); body FLU; platform frame (board centre, z up, rotated by the
//! heading about world z); camera OpenCV axes (Rerun's `RDF`). Image coordinates are Rerun's:
//! the first pixel spans 0..1, so an OpenCV pixel centre `u` is at `u + 0.5`.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use protocol::msg::{CameraFrame, SourceCountsWire, Vec3};
use re_sdk_types::archetypes::{Boxes3D, Image, Pinhole, Transform3D};
use re_sdk_types::components::FillMode;
use re_sdk_types::datatypes::Quaternion;

use crate::config::AirsideConfig;
use crate::frames::world_from_body_euler;
use crate::vision::{CameraModel, CameraModelError, Pattern, PatternError};

/// Colours (RGBA) of the recording's entities.
pub const GPS_COLOR: u32 = 0xE0_40_40_FF;
pub const VISION_COLOR: u32 = 0x40_C0_40_FF;
pub const ESTIMATE_COLOR: u32 = 0x40_80_F0_FF;
pub const REFERENCE_COLOR: u32 = 0xF0_C0_30_FF;
pub const TRUTH_COLOR: u32 = 0xC0_C0_C0_FF;
pub const CORNER_COLOR: u32 = 0xFF_30_30_FF;
const BOARD_COLOR: u32 = 0x20_20_20_FF;
const WHITE_COLOR: u32 = 0xF0_F0_F0_FF;
const BODY_COLOR: u32 = 0x30_70_D0_FF;
const TRUE_BODY_COLOR: u32 = 0xB0_B0_B0_80;
/// Radii of track points and lines, metres.
pub const POINT_RADIUS_M: f32 = 0.03;
pub const LINE_RADIUS_M: f32 = 0.015;
/// The white rectangles stand this far above the board so they are never hidden in it.
const PAINT_M: f32 = 0.002;
const BOARD_THICKNESS_M: f32 = 0.02;

/// What the static part of a recording is drawn from.
#[derive(Debug, Clone)]
pub struct Scene {
    pub pattern: Pattern,
    pub camera: CameraModel,
    /// The camera mount: `p_body = body_from_camera * p_camera`.
    pub body_from_camera: Isometry3<f64>,
    /// Skids: half length (x), half width (y), drop below the centre of mass (m).
    pub skid_half_length_m: f64,
    pub skid_half_width_m: f64,
    pub skid_drop_m: f64,
    pub rotor_radius_m: f64,
    pub rotor_hub_above_com_m: f64,
}

/// Why the scene could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error(transparent)]
    Pattern(#[from] PatternError),
    #[error(transparent)]
    Camera(#[from] CameraModelError),
}

impl Scene {
    /// The compiled-in pattern and camera with the configuration's mount and helicopter sizes.
    pub fn from_config(cfg: &AirsideConfig) -> Result<Self, SceneError> {
        Ok(Self {
            pattern: Pattern::default_pattern()?,
            camera: CameraModel::default_camera()?,
            body_from_camera: cfg.camera.body_from_camera(),
            skid_half_length_m: cfg.heli.skid_half_length_m,
            skid_half_width_m: cfg.heli.skid_half_width_m,
            skid_drop_m: cfg.heli.skid_drop_m,
            rotor_radius_m: cfg.heli.rotor_radius_m,
            rotor_hub_above_com_m: cfg.heli.rotor_hub_above_com_m,
        })
    }
}

fn f3(v: Vec3) -> [f32; 3] {
    v.map(|x| x as f32)
}

fn quat(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32])
}

/// `world_from_body` from a position and ZYX Euler angles `[roll, pitch, yaw]`.
pub fn pose(pos_in_world_m: Vec3, euler_rad: Vec3) -> Transform3D {
    let (t, q) = pose_parts(pos_in_world_m, euler_rad);
    Transform3D::from_translation_rotation(t, q)
}

/// [`pose`] as translation and rotation, for columns of poses.
pub fn pose_parts(pos_in_world_m: Vec3, euler_rad: Vec3) -> ([f32; 3], Quaternion) {
    let q = world_from_body_euler(euler_rad[0], euler_rad[1], euler_rad[2]);
    (f3(pos_in_world_m), quat(&q))
}

/// `world_from_platform`: the board centre, rotated by the heading about world z.
pub fn platform_pose(pos_in_world_m: Vec3, heading_rad: f64) -> Transform3D {
    let (t, q) = platform_pose_parts(pos_in_world_m, heading_rad);
    Transform3D::from_translation_rotation(t, q)
}

/// [`platform_pose`] as translation and rotation, for columns of poses.
pub fn platform_pose_parts(pos_in_world_m: Vec3, heading_rad: f64) -> ([f32; 3], Quaternion) {
    let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading_rad);
    (f3(pos_in_world_m), quat(&q))
}

/// An isometry as a transform (the camera mount).
pub fn isometry(iso: &Isometry3<f64>) -> Transform3D {
    let t = iso.translation.vector;
    Transform3D::from_translation_rotation(
        [t.x as f32, t.y as f32, t.z as f32],
        quat(&iso.rotation),
    )
}

/// The helicopter in its body frame: fuselage, tail boom, two skids and the rotor disc.
pub fn helicopter_boxes(s: &Scene, truth: bool) -> Boxes3D {
    let (l, w, drop) =
        (s.skid_half_length_m as f32, s.skid_half_width_m as f32, s.skid_drop_m as f32);
    let r = s.rotor_radius_m as f32;
    let hub = s.rotor_hub_above_com_m as f32;
    let centers =
        [[0.05, 0.0, 0.0], [-0.45, 0.0, 0.05], [0.0, w, -drop], [0.0, -w, -drop], [0.0, 0.0, hub]];
    let sizes = [
        [0.55, 0.16, 0.22],
        [0.6, 0.04, 0.04],
        [2.0 * l, 0.02, 0.02],
        [2.0 * l, 0.02, 0.02],
        [2.0 * r, 2.0 * r, 0.005],
    ];
    let color = if truth { TRUE_BODY_COLOR } else { BODY_COLOR };
    let b = Boxes3D::from_centers_and_sizes(centers, sizes).with_colors([color]);
    if truth { b } else { b.with_fill_mode(FillMode::Solid) }
}

/// One box: centre, full size, colour.
pub type BoxSpec = ([f32; 3], [f32; 3], u32);

/// The board (dark) and its white rectangles, in the platform frame (top of the board at z = 0).
pub fn pattern_box_specs(p: &Pattern) -> Vec<BoxSpec> {
    let [bw, bh] = p.board_size_m.map(|x| x as f32);
    let mut boxes =
        vec![([0.0, 0.0, -BOARD_THICKNESS_M / 2.0], [bw, bh, BOARD_THICKNESS_M], BOARD_COLOR)];
    for r in &p.rectangles {
        boxes.push((
            [r.center_m.x as f32, r.center_m.y as f32, PAINT_M / 2.0],
            [r.size_m[0] as f32, r.size_m[1] as f32, PAINT_M],
            WHITE_COLOR,
        ));
    }
    boxes
}

/// [`pattern_box_specs`] as solid boxes.
pub fn pattern_boxes(p: &Pattern) -> Boxes3D {
    let specs = pattern_box_specs(p);
    Boxes3D::from_centers_and_sizes(specs.iter().map(|b| b.0), specs.iter().map(|b| b.1))
        .with_colors(specs.iter().map(|b| b.2))
        .with_fill_mode(FillMode::Solid)
}

/// The true board as a wireframe, so it shows through the estimated one where they differ.
pub fn board_outline(p: &Pattern) -> Boxes3D {
    let [bw, bh] = p.board_size_m.map(|x| x as f32);
    Boxes3D::from_centers_and_sizes([[0.0, 0.0, 0.0]], [[bw, bh, BOARD_THICKNESS_M]])
        .with_colors([TRUTH_COLOR])
}

/// The pinhole of an image reduced by `downscale` (1: full resolution).
pub fn pinhole(c: &CameraModel, downscale: u32) -> Pinhole {
    let k = f64::from(downscale.max(1));
    let (fx, fy) = ((c.fx_px / k) as f32, (c.fy_px / k) as f32);
    let (cx, cy) = (((c.cx_px + 0.5) / k) as f32, ((c.cy_px + 0.5) / k) as f32);
    let (w, h) = (c.width_px / downscale.max(1), c.height_px / downscale.max(1));
    Pinhole::new([[fx, 0.0, 0.0], [0.0, fy, 0.0], [cx, cy, 1.0]])
        .with_resolution([w as f32, h as f32])
        .with_image_plane_distance(0.5f32)
}

/// The frame's image, or `None` when its buffer does not match its size.
pub fn image(f: &CameraFrame) -> Option<Image> {
    image_of(f.gray8.clone(), f.width_px, f.height_px)
}

/// [`image`] of pixels taken over (no copy).
pub fn image_of(gray8: Vec<u8>, width_px: u32, height_px: u32) -> Option<Image> {
    let n = (width_px as usize).checked_mul(height_px as usize)?;
    (n > 0 && gray8.len() == n).then(|| Image::from_l8(gray8, [width_px, height_px]))
}

/// The frame's corners in Rerun image coordinates. The wire carries full-resolution OpenCV
/// pixels divided by the downscale; the pixel-centre shift is half a full pixel, scaled.
pub fn corners(f: &CameraFrame) -> Vec<[f32; 2]> {
    let half = 0.5 / f64::from(f.downscale.max(1));
    f.corners_px.iter().map(|p| [(p[0] + half) as f32, (p[1] + half) as f32]).collect()
}

/// `a - b`.
pub fn minus(a: Vec3, b: Vec3) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Rejection counts of one source: gate, invalid, stale.
pub fn rejections(c: &SourceCountsWire) -> [f64; 3] {
    [c.rejected_gate as f64, c.rejected_invalid as f64, c.rejected_stale as f64]
}

/// The helicopter's position (centre of mass) in the world from one vision pose, through the
/// estimated platform pose and the camera mount.
pub fn vision_in_world(
    camera_in_platform_m: Vec3,
    platform_from_camera_wxyz: [f64; 4],
    platform_pos_in_world_m: Vec3,
    platform_heading_rad: f64,
    body_from_camera: &Isometry3<f64>,
) -> [f64; 3] {
    let [w, x, y, z] = platform_from_camera_wxyz;
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
    let platform_from_camera =
        Isometry3::from_parts(Translation3::from(Vector3::from(camera_in_platform_m)), q);
    let world_from_platform = Isometry3::from_parts(
        Translation3::from(Vector3::from(platform_pos_in_world_m)),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), platform_heading_rad),
    );
    let world_from_body = world_from_platform * platform_from_camera * body_from_camera.inverse();
    let p = world_from_body.translation.vector;
    [p.x, p.y, p.z]
}

/// The station's and the recordings' one event-text table (`protocol::msg::event_text`).
pub use protocol::msg::event_text;

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> AirsideConfig {
        AirsideConfig::defaults().expect("defaults")
    }

    #[test]
    fn vision_of_a_camera_straight_above_the_centre_is_the_helicopter_above_it() {
        let cfg = cfg();
        let body_from_camera = cfg.camera.body_from_camera();
        // Level helicopter at yaw 0 over the platform centre, 3 m up: the camera is at the
        // mount below the centre of mass, with platform_from_camera = world_from_body * mount.
        let heli = Vector3::new(0.0, 0.0, 3.0);
        let world_from_body =
            Isometry3::from_parts(Translation3::from(heli), UnitQuaternion::identity());
        let platform_from_camera = world_from_body * body_from_camera;
        let t = platform_from_camera.translation.vector;
        let q = platform_from_camera.rotation;
        let p = vision_in_world(
            [t.x, t.y, t.z],
            [q.w, q.i, q.j, q.k],
            [0.0; 3],
            0.0,
            &body_from_camera,
        );
        for k in 0..3 {
            assert!((p[k] - heli[k]).abs() < 1e-9, "{p:?}");
        }
        // A platform moved and turned moves the answer with it.
        let p2 = vision_in_world(
            [t.x, t.y, t.z],
            [q.w, q.i, q.j, q.k],
            [10.0, 5.0, 0.5],
            std::f64::consts::FRAC_PI_2,
            &body_from_camera,
        );
        assert!((p2[0] - 10.0).abs() < 1e-9 && (p2[1] - 5.0).abs() < 1e-9, "{p2:?}");
        assert!((p2[2] - 3.5).abs() < 1e-9);
    }

    #[test]
    fn corners_shift_by_half_a_full_pixel() {
        let f = CameraFrame {
            seq: 1,
            time_s: 0.0,
            width_px: 2,
            height_px: 1,
            gray8: vec![0, 255],
            downscale: 2,
            corners_px: vec![[10.0, 20.0]],
        };
        assert_eq!(corners(&f), vec![[10.25, 20.25]]);
        assert!(image(&f).is_some());
        let bad = CameraFrame { gray8: vec![0], ..f };
        assert!(image(&bad).is_none(), "a short buffer is refused");
    }

    #[test]
    fn the_pattern_is_one_board_and_its_rectangles() {
        let p = Pattern::default_pattern().expect("pattern");
        let b = pattern_box_specs(&p);
        assert_eq!(b.len(), 1 + p.rectangles.len());
        // The board is dark and under z = 0; the rectangles white and on top of it.
        assert_eq!(b[0].2, BOARD_COLOR);
        assert!(b[0].0[2] < 0.0 && b[1..].iter().all(|r| r.0[2] > 0.0 && r.2 == WHITE_COLOR));
        let _ = pattern_boxes(&p);
    }

    #[test]
    fn events_have_text() {
        use protocol::msg::{Event, EventKind};
        let e = Event { seq: 1, time_s: 2.0, kind: EventKind::TargetLost };
        assert_eq!(event_text(&e), ("vision lost the platform".into(), "WARN"));
    }
}
