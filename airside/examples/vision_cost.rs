//! Fixed work for instruction counting (`valgrind --tool=callgrind`), where criterion's
//! time-based iteration counts would vary: `vision_cost WHAT N` renders or processes the
//! benchmark's views N times. WHAT is `render`, `track`, `search` or `render_track`; an optional third argument picks one view. Run it with
//! N and with 0 and take the difference over N for the cost of one frame.

#![allow(clippy::expect_used)] // a measuring tool without its fixtures cannot run

use airside::rng;
use airside::sensors::camera::{ImageLook, Renderer};
use airside::sim::PlatformTruth;
use airside::vision::{CameraModel, Pattern, Vision, VisionParams};
use airside::vision_eval::look_down;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector2, Vector3};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let what = args.get(1).map_or("render", String::as_str).to_owned();
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    // Optional view index (0: 1.5 m, 1: 5 m, 2: no platform); all three by default.
    let only: Option<usize> = args.get(3).and_then(|s| s.parse().ok());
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
    let mut vision = Vision::new(pat, cam, VisionParams::default());
    let mut r = rng::from_seed(1);
    // The benchmark's views: 1.5 m and 5 m over the board, and 5 m without it.
    let tilt = UnitQuaternion::from_euler_angles(0.12, -0.08, 0.0);
    let views: [(Isometry3<f64>, bool); 3] = [
        (Isometry3::from_parts(Translation3::new(0.1, -0.05, 1.5), tilt * look_down(0.7)), true),
        (Isometry3::from_parts(Translation3::new(-0.3, 0.4, 5.0), tilt * look_down(2.1)), true),
        (Isometry3::from_parts(Translation3::new(-0.3, 0.4, 5.0), tilt * look_down(2.1)), false),
    ];
    let mut imgs: Vec<_> = views.iter().map(|_| renderer.blank_image()).collect();
    if what != "render" {
        for ((pose, board), img) in views.iter().zip(imgs.iter_mut()) {
            renderer.render(pose, board.then_some(&platform), &[], None, &mut r, img);
        }
    }
    let mut found = 0usize;
    for _ in 0..n {
        for (i, ((pose, board), img)) in views.iter().zip(imgs.iter_mut()).enumerate() {
            if only.is_some_and(|o| o != i) {
                continue;
            }
            let prior = board.then_some(pose);
            match what.as_str() {
                "render" => {
                    renderer.render(pose, board.then_some(&platform), &[], None, &mut r, img);
                }
                "track" => {
                    if prior.is_some() {
                        found +=
                            usize::from(vision.process(img, prior).expect("image").fix.is_some());
                    }
                }
                "search" => {
                    found += usize::from(vision.process(img, None).expect("image").fix.is_some());
                }
                _ => {
                    renderer.render(pose, board.then_some(&platform), &[], None, &mut r, img);
                    found += usize::from(vision.process(img, prior).expect("image").fix.is_some());
                }
            }
        }
    }
    println!("{what} x{n}: {found} fixes");
}
