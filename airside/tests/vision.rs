//! The vision system on images from the camera simulation: issue 3's "Done when" figures, partial
//! views, false detections, robustness to any image, and the camera as a sensor of the runtime.
//!
//! The default tests run a few hundred images; the full campaigns (1000 images each) are
//! `#[ignore]`d: `cargo test --release -p airside --test vision -- --ignored --nocapture`, or
//! `airside vision-eval --images 1000`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers, like tests, may panic

use airside::config::AirsideConfig;
use airside::rng;
use airside::sensors::Sensor;
use airside::sensors::camera::{CameraSensor, Developing, ImageLook, Renderer};
use airside::sim::{PlatformTruth, WorldTruth};
use airside::vision::{CameraModel, Method, Pattern, Vision, VisionParams};
use airside::vision_eval::{
    AccuracyReport, PriorMode, accuracy_campaign, false_detection_campaign, look_down,
};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector2, Vector3};
use rand::Rng;

fn setup() -> (CameraModel, Pattern) {
    (CameraModel::default_camera().unwrap(), Pattern::default_pattern().unwrap())
}

fn check_accuracy(r: &AccuracyReport) {
    println!("{}", serde_json::to_string_pretty(r).unwrap());
    assert!(r.detected as f64 >= 0.97 * r.images as f64, "detected {} of {}", r.detected, r.images);
    assert!(r.position_error_pct_median < 1.0, "{r:?}");
    assert!(r.attitude_error_deg_median < 0.3, "{r:?}");
    assert!(r.attitude_error_deg_p95 < 1.0, "{r:?}");
}

#[test]
fn accuracy_without_prior_meets_the_issue() {
    let (cam, pat) = setup();
    check_accuracy(&accuracy_campaign(&cam, &pat, 120, 11, PriorMode::Search));
}

#[test]
fn accuracy_with_prior_meets_the_issue() {
    let (cam, pat) = setup();
    check_accuracy(&accuracy_campaign(&cam, &pat, 120, 12, PriorMode::Tracking));
}

#[test]
fn no_false_detections_on_cluttered_ground() {
    let (cam, pat) = setup();
    let r = false_detection_campaign(&cam, &pat, 150, 13);
    println!("{}", serde_json::to_string_pretty(&r).unwrap());
    assert_eq!(r.false_detections, 0, "{r:?}");
    assert!(r.white_rectangles > 300);
}

#[test]
#[ignore = "1000 images per campaign: run in release"]
fn full_campaigns_1000_images() {
    let (cam, pat) = setup();
    check_accuracy(&accuracy_campaign(&cam, &pat, 1000, 1, PriorMode::Search));
    check_accuracy(&accuracy_campaign(&cam, &pat, 1000, 2, PriorMode::Tracking));
    let r = false_detection_campaign(&cam, &pat, 1000, 3);
    println!("{}", serde_json::to_string_pretty(&r).unwrap());
    assert_eq!(r.false_detections, 0);
}

fn platform_at_origin(pat: &Pattern) -> PlatformTruth {
    PlatformTruth {
        pos_in_world_m: Vector3::zeros(),
        heading_rad: 0.0,
        size_m: Vector2::from(pat.board_size_m),
        ..PlatformTruth::default()
    }
}

fn render(
    pat: &Pattern,
    cam: &CameraModel,
    pose: &Isometry3<f64>,
    look: ImageLook,
) -> image::GrayImage {
    let mut r = Renderer::new(*cam, pat.clone(), look, 4);
    let mut img = r.blank_image();
    r.render(pose, Some(&platform_at_origin(pat)), &[], None, &mut rng::from_seed(4), &mut img);
    img
}

fn errors(truth: &Isometry3<f64>, est: &Isometry3<f64>) -> (f64, f64) {
    (
        (truth.translation.vector - est.translation.vector).norm(),
        (truth.rotation.inverse() * est.rotation).angle().to_degrees(),
    )
}

#[test]
fn a_single_rectangle_in_view_gives_a_pose_with_a_prior() {
    let (cam, pat) = setup();
    // 0.4 m above the large rectangle at the (+x, -y) corner: nothing else is in view.
    let r = pat
        .rectangles
        .iter()
        .min_by(|a, b| (a.center_m.y - a.center_m.x).total_cmp(&(b.center_m.y - b.center_m.x)))
        .unwrap();
    let truth = Isometry3::from_parts(
        Translation3::new(r.center_m.x, r.center_m.y, 0.45),
        UnitQuaternion::from_euler_angles(0.05, -0.03, 0.0) * look_down(0.4),
    );
    let img = render(&pat, &cam, &truth, ImageLook { noise_sigma: 8.0, ..ImageLook::default() });
    let prior = Isometry3::from_parts(
        Translation3::from(truth.translation.vector + Vector3::new(0.01, -0.008, 0.01)),
        UnitQuaternion::from_euler_angles(0.01, 0.01, 0.02) * truth.rotation,
    );
    let mut v = Vision::new(pat.clone(), cam, VisionParams::default());
    let out = v.process(&img, Some(&prior)).unwrap();
    let fix = out.fix.unwrap_or_else(|| panic!("a fix from one rectangle: {:?}", out.diagnostics));
    assert_eq!(fix.corners, 4);
    assert_eq!(out.corners_px.len(), 4);
    let (dp, da) = errors(&truth, &fix.platform_from_camera);
    println!("one rectangle: position error {dp:.4} m, attitude error {da:.3} deg");
    assert!(dp < 0.01 && da < 1.0, "{dp} {da}");
    // Without a prior one rectangle cannot vouch for its identity: no fix, and no false one.
    let out = v.process(&img, None).unwrap();
    assert!(out.fix.is_none());
}

#[test]
fn a_partial_view_of_the_board_gives_a_pose() {
    let (cam, pat) = setup();
    // Over the board's edge at 1.2 m: half the board is out of the image.
    let truth = Isometry3::from_parts(Translation3::new(0.55, 0.1, 1.2), look_down(0.0));
    let img = render(
        &pat,
        &cam,
        &truth,
        ImageLook { noise_sigma: 8.0, brightness: 0.6, ..ImageLook::default() },
    );
    let mut v = Vision::new(pat.clone(), cam, VisionParams::default());
    for prior in [None, Some(truth)] {
        let out = v.process(&img, prior.as_ref()).unwrap();
        let fix = out.fix.expect("a fix from a partial view");
        let (dp, da) = errors(&truth, &fix.platform_from_camera);
        println!(
            "partial view, prior {}: {} corners, {dp:.4} m, {da:.3} deg",
            prior.is_some(),
            fix.corners
        );
        assert!(fix.corners >= 4 && fix.corners < 4 * pat.rectangles.len());
        assert!(dp < 0.012 && da < 0.5, "{dp} {da}");
    }
}

#[test]
fn at_least_four_rectangles_in_view_from_6_m_to_0_4_m_over_the_centre() {
    let (cam, pat) = setup();
    for i in 0..=28 {
        let h = 0.4 + 0.2 * f64::from(i);
        for k in 0..12 {
            let pose = Isometry3::from_parts(
                Translation3::new(0.0, 0.0, h),
                look_down(f64::from(k) * std::f64::consts::FRAC_PI_6),
            );
            let visible = pat
                .rectangles
                .iter()
                .filter(|r| {
                    let px: Vec<_> = r
                        .corners_3d()
                        .iter()
                        .filter_map(|c| cam.project(&pose.inverse_transform_point(c).coords))
                        .collect();
                    px.len() == 4
                        && px.iter().all(|p| cam.in_image(p, 2.0))
                        && (0..4).all(|j| (px[(j + 1) % 4] - px[j]).norm() >= 5.0)
                })
                .count();
            assert!(visible >= 4, "{visible} rectangles wholly in view at {h:.1} m, heading {k}");
        }
    }
}

#[test]
fn the_pattern_is_far_from_its_own_rotations() {
    // Rotated by 90, 180 or 270 degrees, the pattern's rectangles land at least 2 cm (a corner)
    // away from any of the pattern's own, for all but three (one is the centre square): the heading
    // is unambiguous.
    let (_, pat) = setup();
    for k in 1..4 {
        let a = f64::from(k) * std::f64::consts::FRAC_PI_2;
        let rot = nalgebra::Rotation2::new(a);
        let far = pat
            .rectangles
            .iter()
            .filter(|r| {
                let rc: Vec<_> = r.corners().iter().map(|c| rot * c).collect();
                pat.rectangles.iter().all(|o| {
                    let oc = o.corners();
                    // Best match of the rotated corners with the other's, any cyclic order.
                    (0..4)
                        .map(|s| {
                            (0..4).map(|j| (rc[j] - oc[(j + s) % 4]).norm()).fold(0.0, f64::max)
                        })
                        .fold(f64::MAX, f64::min)
                        > 0.02
                })
            })
            .count();
        assert!(far >= pat.rectangles.len() - 3, "rotation {k}: only {far} rectangles differ");
    }
}

#[test]
fn any_image_and_any_prior_give_a_result_not_a_panic() {
    let (cam, pat) = setup();
    let mut v = Vision::new(pat.clone(), cam, VisionParams::default());
    let mut r = rng::from_seed(99);
    let (w, h) = (cam.width_px, cam.height_px);
    let priors = [
        None,
        Some(Isometry3::identity()),
        Some(Isometry3::translation(0.0, 0.0, -3.0)),
        Some(Isometry3::from_parts(
            Translation3::new(f64::NAN, 0.0, 1.0),
            UnitQuaternion::identity(),
        )),
        Some(Isometry3::from_parts(Translation3::new(0.0, 0.0, 1e-9), look_down(0.0))),
        Some(Isometry3::from_parts(Translation3::new(0.0, 0.0, 1e6), look_down(0.0))),
        Some(Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.05), look_down(1.0))),
    ];
    let mut images = vec![
        image::GrayImage::new(w, h),
        image::GrayImage::from_pixel(w, h, image::Luma([255])),
        image::GrayImage::from_fn(w, h, |x, y| {
            image::Luma([if (x / 7 + y / 7) % 2 == 0 { 250 } else { 5 }])
        }),
        image::GrayImage::from_fn(w, h, |x, _| image::Luma([(x % 256) as u8])),
    ];
    for _ in 0..4 {
        images.push(image::GrayImage::from_fn(w, h, |_, _| image::Luma([r.random::<u8>()])));
    }
    for img in &images {
        for p in &priors {
            let out = v.process(img, p.as_ref()).unwrap();
            assert!(out.fix.is_none() || out.fix.as_ref().is_some_and(|f| f.corners >= 4));
        }
    }
    // A wrong size is the one error.
    assert!(v.process(&image::GrayImage::new(w + 1, h), None).is_err());
}

#[test]
fn the_camera_sensor_renders_what_the_vision_reads() {
    let cfg = AirsideConfig::defaults().unwrap();
    let (cam, pat) = setup();
    let mut sensor = CameraSensor::new(&cfg.camera, cam, pat.clone(), 7);
    let mut truth = WorldTruth {
        platform: PlatformTruth {
            pos_in_world_m: Vector3::new(12.0, 6.0, 0.0),
            heading_rad: 0.5,
            size_m: Vector2::from(pat.board_size_m),
            ..PlatformTruth::default()
        },
        ..WorldTruth::default()
    };
    truth.heli.pos_in_world_m = Vector3::new(12.3, 5.8, 3.0);
    truth.heli.world_from_body = UnitQuaternion::from_euler_angles(0.05, -0.08, 1.2);
    let mut r = rng::stream(7, "sensors");
    let mut frame = sensor.sample(&truth, 0.0, &mut r);
    assert!(!frame.is_complete(), "a frame is developed when read");
    assert!((sensor.rate_hz() - 30.0).abs() < 1e-12);
    let (world_from_camera, _) = sensor.camera_truth(&truth);
    let world_from_platform = Isometry3::from_parts(
        Translation3::from(truth.platform.pos_in_world_m),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), truth.platform.heading_rad),
    );
    let platform_from_camera = world_from_platform.inverse() * world_from_camera;
    let mut v = Vision::new(pat, cam, VisionParams::default());
    // Tracking reads windows around the rectangles: most of the frame is never rendered, and
    // the fix is the one the whole frame gives.
    let prior = Some(platform_from_camera);
    let tracked = v
        .process_frame(
            &mut Developing { renderer: sensor.renderer_mut(), frame: &mut frame },
            prior.as_ref(),
            true,
        )
        .unwrap();
    assert_eq!(tracked.diagnostics.method, Some(Method::Tracking));
    assert!(!frame.is_complete());
    let developed = frame.image().pixels().filter(|p| p[0] != 0).count();
    assert!(developed < 640 * 480 / 4, "{developed} pixels developed for tracking at 3 m");
    sensor.renderer_mut().develop(&mut frame, None);
    let full = v.process(frame.image(), prior.as_ref()).unwrap();
    assert_eq!(tracked.fix, full.fix);
    for prior in [None, prior] {
        let fix =
            v.process(frame.image(), prior.as_ref()).unwrap().fix.expect("the platform is in view");
        let (dp, da) = errors(&platform_from_camera, &fix.platform_from_camera);
        assert!(dp < 0.02 && da < 0.3, "{dp} {da}");
        // The pose solve's covariance is positive definite.
        assert!(fix.covariance.cholesky().is_some());
    }
    // The board centre projects near where the mount says it should.
    let p = world_from_camera.inverse_transform_point(&Point3::from(truth.platform.pos_in_world_m));
    assert!(p.z > 2.0);
    // Frames are drawn into recycled buffers once the consumer hands them back.
    sensor.recycle(frame.into_image());
    let again = sensor.sample(&truth, 1.0 / 30.0, &mut r);
    assert_eq!(again.image().dimensions(), (640, 480));
    assert!(!again.is_complete(), "a new frame starts undeveloped");
}

/// The camera and frame of `truth`, and the true `platform_from_camera`.
fn sense(
    sensor: &mut CameraSensor,
    truth: &WorldTruth,
) -> (airside::sensors::camera::CameraFrame, Isometry3<f64>) {
    let frame = sensor.sample(truth, 0.0, &mut rng::stream(11, "sensors"));
    let (world_from_camera, _) = sensor.camera_truth(truth);
    let world_from_platform = Isometry3::from_parts(
        Translation3::from(truth.platform.pos_in_world_m),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), truth.platform.heading_rad),
    );
    (frame, world_from_platform.inverse() * world_from_camera)
}

#[test]
fn a_prior_a_few_degrees_off_is_recovered_by_searching_around_the_board() {
    let cfg = AirsideConfig::defaults().unwrap();
    let (cam, pat) = setup();
    let mut sensor = CameraSensor::new(&cfg.camera, cam, pat.clone(), 7);
    let mut truth = WorldTruth { platform: platform_at_origin(&pat), ..WorldTruth::default() };
    truth.heli.pos_in_world_m = Vector3::new(0.2, -0.1, 5.0);
    truth.heli.world_from_body = UnitQuaternion::from_euler_angles(0.03, -0.02, 0.7);
    let (mut frame, platform_from_camera) = sense(&mut sensor, &truth);
    // The estimate's attitude 5° off (as in gusts): the rectangles, 7-20 pixels across at 5 m,
    // are expected some 40 pixels from where they are, and the walks start off them.
    let prior =
        platform_from_camera * UnitQuaternion::from_euler_angles(5f64.to_radians(), 0.0, 0.0);
    let mut v = Vision::new(pat, cam, VisionParams::default());
    let out = v
        .process_frame(
            &mut Developing { renderer: sensor.renderer_mut(), frame: &mut frame },
            Some(&prior),
            true,
        )
        .unwrap();
    assert_eq!(out.diagnostics.method, Some(Method::LocalSearch), "{:?}", out.diagnostics);
    assert!(out.diagnostics.tracking_lost);
    let fix = out.fix.expect("the search around the board finds it");
    let (dp, da) = errors(&platform_from_camera, &fix.platform_from_camera);
    assert!(dp < 0.03 && da < 0.3, "{dp} m {da} deg");
    // Only the board's surroundings were read, not the whole frame.
    assert!(!frame.is_complete());
    let developed = frame.image().pixels().filter(|p| p[0] != 0).count();
    assert!(developed < 640 * 480 / 2, "{developed} pixels developed");
}

#[test]
fn the_search_is_not_run_closer_than_it_can_see() {
    let (cam, pat) = setup();
    let min = airside::vision::search_min_range_m(&pat, &cam, 3);
    assert!(min > 0.04 && min < 0.2, "{min}");
    // A bound: from that height looking straight down, wherever over the board and whatever the
    // heading, no view holds three whole rectangles.
    let mut most = 0;
    for i in 0..=24 {
        for j in 0..=24 {
            for k in 0..8 {
                let (x, y) = (-0.6 + 0.05 * f64::from(i), -0.6 + 0.05 * f64::from(j));
                let pose = Isometry3::from_parts(
                    Translation3::new(x, y, min),
                    look_down(f64::from(k) * 0.4),
                );
                let whole = pat
                    .rectangles
                    .iter()
                    .filter(|r| {
                        r.corners_3d().iter().all(|c| {
                            let q = pose.inverse_transform_point(c);
                            cam.project(&q.coords).is_some_and(|uv| cam.in_image(&uv, 0.0))
                        })
                    })
                    .count();
                most = most.max(whole);
            }
        }
    }
    assert!(most < 3, "{most} whole rectangles in view from {min} m");
    // Resting on the board (the camera 4 cm over it) a failed track is not followed by a search.
    let cfg = AirsideConfig::defaults().unwrap();
    let mut sensor = CameraSensor::new(&cfg.camera, cam, pat.clone(), 7);
    let mut truth = WorldTruth { platform: platform_at_origin(&pat), ..WorldTruth::default() };
    truth.heli.pos_in_world_m = Vector3::new(0.0, 0.0, 0.22);
    let (mut frame, platform_from_camera) = sense(&mut sensor, &truth);
    assert!((platform_from_camera.translation.vector.z - 0.04).abs() < 1e-9);
    let mut v = Vision::new(pat, cam, VisionParams::default());
    let out = v
        .process_frame(
            &mut Developing { renderer: sensor.renderer_mut(), frame: &mut frame },
            Some(&platform_from_camera),
            true,
        )
        .unwrap();
    assert_eq!(out.diagnostics.method, Some(Method::Tracking));
    assert!(out.fix.is_none());
    assert!(!frame.is_complete(), "nothing but tracking's windows read");
}

#[test]
fn a_tilted_moving_deck_is_rendered_at_its_whole_pose() {
    // A truck's deck: raised, turned, rolled 4 deg and pitched -3 deg. The vision system's pose
    // of the camera in the platform frame must come out as the truth; a renderer drawing the
    // board level would be off by the tilt (5 deg).
    let (cam, pat) = setup();
    let deck = PlatformTruth {
        pos_in_world_m: Vector3::new(2.0, -1.0, 1.5),
        heading_rad: 0.6,
        size_m: Vector2::from(pat.board_size_m),
        roll_rad: 4f64.to_radians(),
        pitch_rad: -3f64.to_radians(),
        vel_in_world_mps: Vector3::new(8.0, 5.0, 0.0),
        ..PlatformTruth::default()
    };
    let world_from_platform = Isometry3::from_parts(
        Translation3::from(deck.pos_in_world_m),
        UnitQuaternion::from_rotation_matrix(&deck.world_from_deck()),
    );
    let mut v = Vision::new(pat.clone(), cam, VisionParams::default());
    for (x, y, h, yaw) in [(0.1, -0.05, 2.0, 0.3), (-0.2, 0.15, 1.0, -1.2), (0.0, 0.0, 4.0, 2.5)] {
        let truth = Isometry3::from_parts(Translation3::new(x, y, h), look_down(yaw));
        let mut r = Renderer::new(
            cam,
            pat.clone(),
            ImageLook { noise_sigma: 6.0, ..ImageLook::default() },
            4,
        );
        let mut img = r.blank_image();
        r.render(
            &(world_from_platform * truth),
            Some(&deck),
            &[],
            None,
            &mut rng::from_seed(4),
            &mut img,
        );
        let out = v.process(&img, None).unwrap();
        let fix =
            out.fix.unwrap_or_else(|| panic!("no fix over the tilted deck: {:?}", out.diagnostics));
        let (dp, da) = errors(&truth, &fix.platform_from_camera);
        println!("tilted deck, camera {h} m above: {dp:.4} m, {da:.3} deg");
        assert!(dp < 0.02 * h && da < 0.5, "{dp} {da}");
    }
}
