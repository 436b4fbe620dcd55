//! The mapping from the link's messages to Rerun archetypes, as pure functions: poses, the
//! helicopter's and the platform's boxes, the pinhole, images and corners, event text; and the
//! scene's static part ([`Scene`], what the vehicle says about itself in its `welcome`).
//!
//! Frames: world ENU metres (z up); body FLU; platform frame (board centre, z up, rotated by the
//! heading about world z); camera OpenCV axes (Rerun's `RDF`). Image coordinates are Rerun's:
//! the first pixel spans 0..1, so an OpenCV pixel centre `u` is at `u + 0.5`. Rotations are
//! read from the wire by `protocol::msg::pose`, the one reading every side uses.

use protocol::msg::{
    AirframeInfo, CameraFrame, CameraInfo, PlatformInfo, SourceCountsWire, StateEstimate, Vec3,
    Welcome, Wxyz, body_in_world_from_vision, world_from_body_wxyz, world_from_platform_wxyz,
};
use re_sdk_types::archetypes::{Arrows3D, Boxes3D, Image, Pinhole, Transform3D, ViewCoordinates};
use re_sdk_types::components::FillMode;
use re_sdk_types::datatypes::Quaternion;

use crate::paths;

/// Colours (RGBA) of the recording's entities.
pub const GPS_COLOR: u32 = 0xE0_40_40_FF;
pub const VISION_COLOR: u32 = 0x40_C0_40_FF;
pub const ESTIMATE_COLOR: u32 = 0x40_80_F0_FF;
pub const REFERENCE_COLOR: u32 = 0xF0_C0_30_FF;
pub const TRUTH_COLOR: u32 = 0xC0_C0_C0_FF;
pub const PLATFORM_COLOR: u32 = 0xD0_60_F0_FF;
pub const BROADCAST_COLOR: u32 = 0xF0_D0_40_FF;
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

/// What the static part of a recording is drawn from: the vehicle's description of itself, as
/// its `welcome` gives it (a recording made beside the vehicle builds the same from its
/// configuration). A part the vehicle did not describe is not drawn.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    /// The camera's pinhole and its mount on the body.
    pub camera: Option<CameraInfo>,
    /// The platform's pattern.
    pub platform: Option<PlatformInfo>,
    /// The helicopter's size.
    pub airframe: Option<AirframeInfo>,
}

impl Scene {
    /// The scene of the vehicle that sent `w`.
    pub fn from_welcome(w: &Welcome) -> Self {
        Self {
            camera: w.camera.clone(),
            platform: w.platform.clone(),
            airframe: w.airframe.clone(),
        }
    }

    /// The static entities of this scene: where each goes and what it is. What the vehicle did
    /// not describe is left out.
    pub fn static_entities(&self) -> Vec<(&'static str, Static)> {
        let mut out = vec![(paths::WORLD, Static::View(ViewCoordinates::RIGHT_HAND_Z_UP()))];
        if let Some(a) = &self.airframe {
            out.push((paths::HELI_BODY, Static::Boxes(helicopter_boxes(a, false))));
            out.push((paths::TRUE_HELI_BODY, Static::Boxes(helicopter_boxes(a, true))));
        }
        if let Some(c) = &self.camera {
            out.push((paths::CAMERA, Static::Transform(mount(c))));
        }
        if let Some(p) = &self.platform {
            out.push((paths::PLATFORM_PATTERN, Static::Boxes(pattern_boxes(p))));
            out.push((paths::TRUE_PLATFORM_BOARD, Static::Boxes(board_outline(p))));
        }
        out
    }

    /// The helicopter's position (the body origin) in the world from one vision pose, through
    /// the estimated platform pose and the camera's mount; without a described camera, the
    /// camera's own position.
    pub fn vision_in_world(
        &self,
        camera_in_platform_m: Vec3,
        platform_from_camera_wxyz: Wxyz,
        platform_pos_in_world_m: Vec3,
        platform_heading_rad: f64,
    ) -> Vec3 {
        let (t, q) = self.camera.as_ref().map_or(([0.0; 3], [1.0, 0.0, 0.0, 0.0]), |c| {
            (c.camera_in_body_m, c.body_from_camera_wxyz)
        });
        body_in_world_from_vision(
            camera_in_platform_m,
            platform_from_camera_wxyz,
            platform_pos_in_world_m,
            platform_heading_rad,
            t,
            q,
        )
    }
}

/// One static entity of a scene.
#[derive(Debug, Clone, PartialEq)]
pub enum Static {
    View(ViewCoordinates),
    Boxes(Boxes3D),
    Transform(Transform3D),
}

fn f3(v: Vec3) -> [f32; 3] {
    v.map(|x| x as f32)
}

fn quat(q: Wxyz) -> Quaternion {
    let [w, x, y, z] = q.map(|v| v as f32);
    Quaternion::from_xyzw([x, y, z, w])
}

/// `world_from_body` from a position and ZYX Euler angles `[roll, pitch, yaw]`.
pub fn pose(pos_in_world_m: Vec3, euler_rad: Vec3) -> Transform3D {
    let (t, q) = pose_parts(pos_in_world_m, euler_rad);
    Transform3D::from_translation_rotation(t, q)
}

/// [`pose`] as translation and rotation, for columns of poses.
pub fn pose_parts(pos_in_world_m: Vec3, euler_rad: Vec3) -> ([f32; 3], Quaternion) {
    (f3(pos_in_world_m), quat(world_from_body_wxyz(euler_rad)))
}

/// `world_from_platform`: the board centre, rotated by the heading about world z.
pub fn platform_pose(pos_in_world_m: Vec3, heading_rad: f64) -> Transform3D {
    let (t, q) = platform_pose_parts(pos_in_world_m, heading_rad);
    Transform3D::from_translation_rotation(t, q)
}

/// [`platform_pose`] as translation and rotation, for columns of poses.
pub fn platform_pose_parts(pos_in_world_m: Vec3, heading_rad: f64) -> ([f32; 3], Quaternion) {
    (f3(pos_in_world_m), quat(world_from_platform_wxyz(heading_rad)))
}

/// The camera's mount as a transform, `body_from_camera`.
pub fn mount(c: &CameraInfo) -> Transform3D {
    Transform3D::from_translation_rotation(f3(c.camera_in_body_m), quat(c.body_from_camera_wxyz))
}

/// The helicopter in its body frame: fuselage, tail boom, two skids and the rotor disc.
pub fn helicopter_boxes(s: &AirframeInfo, truth: bool) -> Boxes3D {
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
pub fn pattern_box_specs(p: &PlatformInfo) -> Vec<BoxSpec> {
    let [bw, bh] = p.board_size_m.map(|x| x as f32);
    let mut boxes =
        vec![([0.0, 0.0, -BOARD_THICKNESS_M / 2.0], [bw, bh, BOARD_THICKNESS_M], BOARD_COLOR)];
    for r in &p.rectangles {
        boxes.push((
            [r.center_m[0] as f32, r.center_m[1] as f32, PAINT_M / 2.0],
            [r.size_m[0] as f32, r.size_m[1] as f32, PAINT_M],
            WHITE_COLOR,
        ));
    }
    boxes
}

/// [`pattern_box_specs`] as solid boxes.
pub fn pattern_boxes(p: &PlatformInfo) -> Boxes3D {
    let specs = pattern_box_specs(p);
    Boxes3D::from_centers_and_sizes(specs.iter().map(|b| b.0), specs.iter().map(|b| b.1))
        .with_colors(specs.iter().map(|b| b.2))
        .with_fill_mode(FillMode::Solid)
}

/// The true board as a wireframe, so it shows through the estimated one where they differ.
pub fn board_outline(p: &PlatformInfo) -> Boxes3D {
    let [bw, bh] = p.board_size_m.map(|x| x as f32);
    Boxes3D::from_centers_and_sizes([[0.0, 0.0, 0.0]], [[bw, bh, BOARD_THICKNESS_M]])
        .with_colors([TRUTH_COLOR])
}

/// The pinhole of an image reduced by `downscale` (1: full resolution).
pub fn pinhole(c: &CameraInfo, downscale: u32) -> Pinhole {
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

/// The station's and the recordings' one event-text table (`protocol::msg::event_text`).
pub use protocol::msg::event_text;

/// The platform's estimated velocity as an arrow: its origin (the platform's centre) and its
/// vector (one second of motion), world frame; `None` until the vehicle knows a platform. A
/// still platform's vector is zero.
pub fn platform_velocity_parts(s: &StateEstimate) -> Option<([f32; 3], [f32; 3])> {
    s.platform_known.then(|| (f3(s.platform_pos_in_world_m), f3(s.platform_velocity())))
}

/// [`platform_velocity_parts`] as the recording's arrow.
pub fn platform_velocity_arrow(s: &StateEstimate) -> Option<Arrows3D> {
    let (origin, vector) = platform_velocity_parts(s)?;
    Some(
        Arrows3D::from_vectors([vector])
            .with_origins([origin])
            .with_colors([PLATFORM_COLOR])
            .with_radii([LINE_RADIUS_M]),
    )
}

/// The helicopter relative to the platform, as the recording's scalars: (horizontal distance,
/// height) in metres and (horizontal, vertical) speed in m/s. `None` until the vehicle knows a
/// platform.
pub fn relative_to_platform(s: &StateEstimate) -> Option<([f64; 2], [f64; 2])> {
    s.platform_known.then(|| {
        let r = s.relative_to_platform();
        ([r.distance_m, r.height_m], [r.horizontal_speed_mps, r.vertical_speed_mps])
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::fixtures;

    #[test]
    fn vision_of_a_camera_straight_above_the_centre_is_the_helicopter_above_it() {
        let scene = Scene { camera: Some(fixtures::camera()), ..Scene::default() };
        // Level helicopter at yaw 0 over the platform centre, 3 m up: the camera is at the
        // mount below it, turned as the mount turns it (world = platform = body axes here).
        let c = fixtures::camera();
        let t = c.camera_in_body_m;
        let camera = [t[0], t[1], 3.0 + t[2]];
        let p = scene.vision_in_world(camera, c.body_from_camera_wxyz, [0.0; 3], 0.0);
        for (k, want) in [0.0, 0.0, 3.0].iter().enumerate() {
            assert!((p[k] - want).abs() < 1e-9, "{p:?}");
        }
        // A platform moved moves the answer with it.
        let p2 = scene.vision_in_world(camera, c.body_from_camera_wxyz, [10.0, 5.0, 0.5], 0.0);
        for (k, want) in [10.0, 5.0, 3.5].iter().enumerate() {
            assert!((p2[k] - want).abs() < 1e-9, "{p2:?}");
        }
        // Without a described camera, the camera's own position.
        let bare = Scene::default().vision_in_world(camera, c.body_from_camera_wxyz, [0.0; 3], 0.0);
        assert_eq!(bare.map(f64::to_bits), camera.map(f64::to_bits));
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
        let p = fixtures::platform();
        let b = pattern_box_specs(&p);
        assert_eq!(b.len(), 1 + p.rectangles.len());
        // The board is dark and under z = 0; the rectangles white and on top of it.
        assert_eq!(b[0].2, BOARD_COLOR);
        assert!(b[0].0[2] < 0.0 && b[1..].iter().all(|r| r.0[2] > 0.0 && r.2 == WHITE_COLOR));
        let _ = pattern_boxes(&p);
    }

    /// The scene is the welcome's: a vehicle whose camera sits elsewhere gets another mount
    /// (the frustum hangs from it), one with another pattern other boxes; what a welcome leaves
    /// out is not drawn.
    #[test]
    fn the_scene_follows_the_welcome() {
        let w = fixtures::welcome_full();
        let scene = Scene::from_welcome(&w);
        let entity = |s: &Scene, path: &str| {
            s.static_entities().into_iter().find(|(p, _)| *p == path).map(|(_, e)| e)
        };
        let mut moved = w.clone();
        if let Some(c) = &mut moved.camera {
            c.camera_in_body_m = [0.2, 0.0, -0.3];
        }
        let moved = Scene::from_welcome(&moved);
        assert!(entity(&scene, paths::CAMERA).is_some());
        assert_ne!(entity(&scene, paths::CAMERA), entity(&moved, paths::CAMERA));
        assert_eq!(
            entity(&scene, paths::PLATFORM_PATTERN),
            entity(&moved, paths::PLATFORM_PATTERN)
        );
        let mut other = w.clone();
        if let Some(p) = &mut other.platform {
            p.board_size_m = [2.0, 2.0];
        }
        let other = Scene::from_welcome(&other);
        assert_ne!(
            entity(&scene, paths::PLATFORM_PATTERN),
            entity(&other, paths::PLATFORM_PATTERN)
        );
        let bare =
            Scene::from_welcome(&Welcome { camera: None, platform: None, airframe: None, ..w });
        let paths: Vec<&str> = bare.static_entities().iter().map(|(p, _)| *p).collect();
        assert_eq!(paths, [paths::WORLD]);
    }

    #[test]
    fn events_have_text() {
        use protocol::msg::{Event, EventKind};
        let e = Event { seq: 1, time_s: 2.0, kind: EventKind::TargetLost };
        assert_eq!(event_text(&e), ("vision lost the platform".into(), "WARN"));
    }

    /// A platform on a moving truck: the arrow is its velocity from its centre, the relative
    /// motion is the helicopter's minus the platform's; a still platform (an older vehicle)
    /// gives a zero arrow and the helicopter's own speed; no platform known, neither.
    #[test]
    fn a_moving_platform_gives_its_velocity_and_the_relative_motion() {
        let mut s = fixtures::state();
        s.pos_in_world_m = [14.0, 9.0, 4.0];
        s.vel_in_world_mps = [8.0, 0.5, -0.3];
        s.platform_pos_in_world_m = [10.0, 6.0, 1.5];
        s.platform_vel_in_world_mps = Some([7.5, 0.5, 0.0]);
        let (origin, vector) = platform_velocity_parts(&s).expect("a platform is known");
        assert_eq!((origin, vector), ([10.0, 6.0, 1.5], [7.5, 0.5, 0.0]));
        assert!(platform_velocity_arrow(&s).is_some());
        let (pos, speed) = relative_to_platform(&s).unwrap();
        assert!((pos[0] - 5.0).abs() < 1e-12 && (pos[1] - 2.5).abs() < 1e-12, "{pos:?}");
        assert!((speed[0] - 0.5).abs() < 1e-12 && (speed[1] + 0.3).abs() < 1e-12, "{speed:?}");
        s.platform_vel_in_world_mps = None;
        assert_eq!(platform_velocity_parts(&s).unwrap().1.map(f32::to_bits), [0f32.to_bits(); 3]);
        let (_, speed) = relative_to_platform(&s).unwrap();
        assert!((speed[0] - 8.0f64.hypot(0.5)).abs() < 1e-12, "{speed:?}");
        s.platform_known = false;
        assert!(platform_velocity_arrow(&s).is_none() && relative_to_platform(&s).is_none());
    }
}
