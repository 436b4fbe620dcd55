//! The camera and the vision system: rendering a 640 x 480 frame, tracking (Algorithm 1 from a
//! prior, refinement and pose), the whole-image search (no prior), the pose solve alone, and a
//! closed-loop frame (render, then track). The views are the default camera at 1.5 m and 5 m
//! over the board, tilted, noise σ 8.

#![allow(clippy::expect_used)] // a benchmark without its fixtures cannot run

use airside::rng;
use airside::sensors::camera::{ImageLook, Renderer};
use airside::sim::PlatformTruth;
use airside::vision::pose::{Correspondence, PoseParams, solve};
use airside::vision::{CameraModel, Pattern, Vision, VisionParams};
use airside::vision_eval::look_down;
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector2, Vector3};

fn views() -> Vec<(&'static str, Isometry3<f64>)> {
    let tilt = UnitQuaternion::from_euler_angles(0.12, -0.08, 0.0);
    vec![
        ("1.5m", Isometry3::from_parts(Translation3::new(0.1, -0.05, 1.5), tilt * look_down(0.7))),
        ("5m", Isometry3::from_parts(Translation3::new(-0.3, 0.4, 5.0), tilt * look_down(2.1))),
    ]
}

fn bench_vision(c: &mut Criterion) {
    let cam = CameraModel::default_camera().expect("camera");
    let pat = Pattern::default_pattern().expect("pattern");
    let platform = PlatformTruth {
        pos_in_world_m: Vector3::zeros(),
        heading_rad: 0.0,
        size_m: Vector2::from(pat.board_size_m),
        ..PlatformTruth::default()
    };
    let look = ImageLook { noise_sigma: 8.0, brightness: 0.7, ..ImageLook::default() };
    let mut renderer = Renderer::new(cam, pat.clone(), look, 1);
    let mut vision = Vision::new(pat.clone(), cam, VisionParams::default());
    let mut r = rng::from_seed(1);
    for (name, pose) in views() {
        let mut img = renderer.blank_image();
        c.bench_function(&format!("render_640x480_{name}"), |b| {
            b.iter(|| renderer.render(&pose, Some(&platform), &[], None, &mut r, &mut img))
        });
        // Rendered once here too, so that a filtered run (no render benchmark) has an image.
        renderer.render(&pose, Some(&platform), &[], None, &mut r, &mut img);
        let fix = vision.process(&img, Some(&pose)).expect("image").fix.expect("fix");
        c.bench_function(&format!("track_{name}"), |b| {
            b.iter(|| vision.process(&img, Some(&pose)).expect("image"))
        });
        c.bench_function(&format!("search_{name}"), |b| {
            b.iter(|| vision.process(&img, None).expect("image"))
        });
        // One closed-loop camera frame: render, then track from the true pose as the prior.
        c.bench_function(&format!("render_track_{name}"), |b| {
            b.iter(|| {
                renderer.render(&pose, Some(&platform), &[], None, &mut r, &mut img);
                vision.process(&img, Some(&pose)).expect("image")
            })
        });
        // The pose solve alone, from the corners tracking found.
        let out = vision.process(&img, Some(&pose)).expect("image");
        let corr: Vec<Correspondence> = out
            .corners_px
            .iter()
            .map(|px| {
                // Match each corner to the pattern corner whose projection is nearest.
                let nearest = pat
                    .rectangles
                    .iter()
                    .flat_map(|rect| rect.corners_3d())
                    .min_by(|a, b| {
                        let pa = cam
                            .project(&fix.platform_from_camera.inverse_transform_point(a).coords);
                        let pb = cam
                            .project(&fix.platform_from_camera.inverse_transform_point(b).coords);
                        let da = pa.map_or(f64::MAX, |p| (p - px).norm());
                        let db = pb.map_or(f64::MAX, |p| (p - px).norm());
                        da.total_cmp(&db)
                    })
                    .expect("corners");
                Correspondence { pattern_m: nearest, pixel: *px }
            })
            .collect();
        c.bench_function(&format!("pose_solve_{name}_{}_corners", corr.len()), |b| {
            b.iter(|| solve(&cam, &corr, None, 4, &PoseParams::default()))
        });
    }
    let mut img = renderer.blank_image();
    renderer.render(&views()[1].1, None, &[], None, &mut r, &mut img);
    c.bench_function("render_640x480_no_platform", |b| {
        b.iter(|| renderer.render(&views()[1].1, None, &[], None, &mut r, &mut img))
    });
    c.bench_function("search_640x480_no_platform", |b| {
        b.iter(|| vision.process(&img, None).expect("image"))
    });
}

criterion_group!(benches, bench_vision);
criterion_main!(benches);
