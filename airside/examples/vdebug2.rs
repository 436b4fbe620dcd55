use airside::sensors::camera::*;
use airside::sim::PlatformTruth;
use airside::vision::*;
use airside::vision::eval::look_down;
use nalgebra::*;
fn main() {
    let pat = Pattern::default_pattern().unwrap();
    let cam = CameraModel::default_camera().unwrap();
    for (noise, bright) in [(0.0, 1.0), (0.0, 0.4), (8.0, 1.0), (8.0, 0.4)] {
        let look = ImageLook { noise_sigma: noise, brightness: bright, blur_px: std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(0.5), ..ImageLook::default() };
        let mut r = Renderer::new(cam, pat.clone(), look, 1);
        let plat = PlatformTruth { pos_in_world_m: Vector3::zeros(), heading_rad: 0.0, size_m: Vector2::new(1.2, 1.2) };
        let (mut sp, mut sa, mut srms) = (0.0, 0.0, 0.0);
        let n = 20;
        for k in 0..n {
            let pose = Isometry3::from_parts(Translation3::new(0.05 * k as f64 / 20.0, 0.1, 5.8), UnitQuaternion::from_euler_angles(0.1, 0.05, 0.0) * look_down(0.3 + k as f64 * 0.2));
            let mut img = r.blank_image();
            r.render(&pose, Some(&plat), &[], None, &mut airside::rng::from_seed(k), &mut img);
            let mut v = Vision::new(pat.clone(), cam, VisionParams::default());
            let o = v.process(&img, Some(&pose)).unwrap();
            let f = o.fix.unwrap();
            let e = pose.inverse() * f.platform_from_camera;
            sp += (f.platform_from_camera.translation.vector - pose.translation.vector).norm() / 5.8 * 100.0;
            sa += e.rotation.angle().to_degrees();
            srms += f.reprojection_rms_px;
        }
        let n = n as f64;
        println!("noise {noise} bright {bright}: pos {:.3}% att {:.3} deg rms {:.3}", sp / n, sa / n, srms / n);
    }
}
