//! Tests of the camera: the mount's axes and validation, development in windows against a
//! whole render, determinism, clutter edges, motion blur.
//!
//! Frames: body FLU, camera OpenCV axes, world ENU, platform frame, image pixels (as in the
//! parent's doc).

use image::GrayImage;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::{CameraMotion, GroundPatch, ImageLook, Renderer};
use crate::config::AirsideConfig;
use crate::sim::PlatformTruth;
use crate::vision::{CameraModel, Pattern, PixelRect};

#[test]
fn nominal_mount_looks_down_with_image_top_forward() {
    let cfg = AirsideConfig::defaults().unwrap();
    let mut c = cfg.camera.clone();
    c.mount_rpy_deg = [0.0; 3];
    let b = c.body_from_camera();
    assert!((b.rotation * Vector3::z() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    assert!((b.rotation * Vector3::x() - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
    assert!((b.rotation * Vector3::y() - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
}

#[test]
fn bad_mount_is_named() {
    let e = AirsideConfig::from_overlay_str(Some((
        "t",
        "[camera]\nmount_rpy_deg = [0.0, 45.0, 0.0]\n",
    )))
    .unwrap_err();
    assert!(e.to_string().contains("camera.mount_rpy_deg"), "{e}");
}

#[test]
fn developing_in_windows_gives_the_pixels_of_a_whole_render() {
    let cam = CameraModel::default_camera().unwrap();
    let pat = Pattern::default_pattern().unwrap();
    let look = ImageLook { noise_sigma: 8.0, brightness_jitter: 0.1, ..ImageLook::default() };
    let mut r = Renderer::new(cam, pat, look, 5);
    let platform = PlatformTruth {
        pos_in_world_m: Vector3::new(0.3, -0.2, 0.0),
        heading_rad: 0.7,
        size_m: nalgebra::Vector2::new(1.2, 1.2),
        ..PlatformTruth::default()
    };
    let pose = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 1.8),
        UnitQuaternion::from_euler_angles(std::f64::consts::PI + 0.1, 0.05, 0.3),
    );
    let mut whole = r.blank_image();
    r.render(&pose, Some(&platform), &[], None, &mut crate::rng::from_seed(9), &mut whole);
    let e = r.expose(&pose, Some(&platform), &[], None, &mut crate::rng::from_seed(9));
    let mut frame = r.start_frame(e, r.blank_image());
    // Odd, overlapping windows, not on block boundaries.
    let a = PixelRect { u0: 13, v0: 7, u1: 200, v1: 101 };
    let b = PixelRect { u0: 150, v0: 90, u1: 455, v1: 333 };
    r.develop(&mut frame, Some(&[a, b]));
    assert!(!frame.is_complete());
    for (u, v, p) in frame.image().enumerate_pixels() {
        let inside = |r: &PixelRect| u >= r.u0 && u < r.u1 && v >= r.v0 && v < r.v1;
        if inside(&a) || inside(&b) {
            assert_eq!(p[0], whole.get_pixel(u, v)[0], "pixel ({u}, {v})");
        }
    }
    // Far from both windows nothing is computed yet.
    assert_eq!(frame.image().get_pixel(600, 450)[0], 0);
    r.develop(&mut frame, None);
    assert!(frame.is_complete());
    assert_eq!(frame.image(), &whole);
}

#[test]
fn render_is_deterministic_and_shows_the_board() {
    let cam = CameraModel::default_camera().unwrap();
    let pat = Pattern::default_pattern().unwrap();
    let mut r = Renderer::new(cam, pat, ImageLook::default(), 5);
    let platform = PlatformTruth {
        pos_in_world_m: Vector3::new(1.0, 2.0, 0.0),
        heading_rad: 0.4,
        size_m: nalgebra::Vector2::new(1.2, 1.2),
        ..PlatformTruth::default()
    };
    let cfg = AirsideConfig::defaults().unwrap();
    let mut c = cfg.camera.clone();
    c.mount_position_m = [0.0; 3];
    c.mount_rpy_deg = [0.0; 3];
    let body = Isometry3::from_parts(Translation3::new(1.0, 2.0, 2.0), UnitQuaternion::identity());
    let pose = body * c.body_from_camera();
    let mut a = r.blank_image();
    let mut b = r.blank_image();
    r.render(&pose, Some(&platform), &[], None, &mut crate::rng::from_seed(3), &mut a);
    r.render(&pose, Some(&platform), &[], None, &mut crate::rng::from_seed(3), &mut b);
    assert_eq!(a, b);
    // The centre of the image is the board's small centre rectangle: white.
    assert!(a.get_pixel(320, 240)[0] > 150);
    // Next to it, between rectangles: dark board.
    let dark = a.get_pixel(320, 240 + 25)[0];
    assert!(dark < 60, "{dark}");
}

#[test]
fn clutter_shows_without_a_platform_with_sharp_edges() {
    // Clutter's anti-aliasing follows its footprint on the ground, also when no board is
    // drawn (it once took the footprint from the board plane, which then lay 1e9 m down,
    // and smeared every patch over the whole image).
    let cam = CameraModel::default_camera().unwrap();
    let pat = Pattern::default_pattern().unwrap();
    let look = ImageLook { noise_sigma: 0.0, vignetting: 0.0, ..ImageLook::default() };
    let mut r = Renderer::new(cam, pat, look, 5);
    let patch = GroundPatch {
        center_in_world_m: [0.0, 0.0],
        size_m: [0.4, 0.4],
        angle_rad: 0.0,
        grey: 250.0,
    };
    let pose =
        Isometry3::from_parts(Translation3::new(0.0, 0.0, 2.0), crate::vision_eval::look_down(0.0));
    let mut img = r.blank_image();
    r.render(&pose, None, &[patch], None, &mut crate::rng::from_seed(1), &mut img);
    assert!(img.get_pixel(320, 240)[0] > 240);
    // 0.2 m from the centre at 2 m is about 46 px: ground at 60 px, one blended pixel at most.
    assert!(img.get_pixel(320 + 60, 240)[0] < 200);
    let blended = (330..400u32).filter(|&x| (200..240).contains(&img.get_pixel(x, 240)[0]));
    assert!(blended.count() <= 2);
}

#[test]
fn motion_blur_smears_along_the_motion_and_the_board_is_still_read() {
    let cam = CameraModel::default_camera().unwrap();
    let pat = Pattern::default_pattern().unwrap();
    let look =
        ImageLook { motion_blur: true, exposure_s: 0.01, noise_sigma: 0.0, ..ImageLook::default() };
    let mut r = Renderer::new(cam, pat.clone(), look, 5);
    let platform = PlatformTruth {
        pos_in_world_m: Vector3::zeros(),
        heading_rad: 0.0,
        size_m: nalgebra::Vector2::new(1.2, 1.2),
        ..PlatformTruth::default()
    };
    let pose =
        Isometry3::from_parts(Translation3::new(0.0, 0.0, 2.0), crate::vision_eval::look_down(0.0));
    let mut still = r.blank_image();
    let mut moving = r.blank_image();
    r.render(&pose, Some(&platform), &[], None, &mut crate::rng::from_seed(1), &mut still);
    // 1 m/s along camera x at 2 m for 10 ms: about 2.3 pixels of smear.
    let m = CameraMotion { vel_mps: Vector3::new(1.0, 0.0, 0.0), rate_radps: Vector3::zeros() };
    r.render(&pose, Some(&platform), &[], Some(&m), &mut crate::rng::from_seed(1), &mut moving);
    assert_ne!(still, moving);
    // Edges across the motion (vertical in the image) soften; the pattern is still found.
    let grad = |img: &GrayImage| {
        (1..639u32)
            .map(|x| {
                (i32::from(img.get_pixel(x + 1, 240)[0]) - i32::from(img.get_pixel(x, 240)[0]))
                    .abs()
            })
            .max()
            .unwrap_or(0)
    };
    assert!(grad(&moving) < grad(&still), "{} {}", grad(&moving), grad(&still));
    let mut v = crate::vision::Vision::new(pat, cam, crate::vision::VisionParams::default());
    assert!(v.process(&moving, Some(&pose)).unwrap().fix.is_some());
}
