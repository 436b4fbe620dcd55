use airside::sensors::camera::*;
use airside::sim::PlatformTruth;
use airside::vision::*;
use nalgebra::*;
fn main() {
    let pat = Pattern::default_pattern().unwrap();
    for (k1, vig, noise) in [(0.0, 0.0, 0.0), (-0.05, 0.0, 0.0), (-0.05, 0.25, 0.0), (-0.05, 0.25, 3.0)] {
        let mut cam = CameraModel::default_camera().unwrap();
        cam.k1 = k1; if k1 == 0.0 { cam.k2 = 0.0; }
        let look = ImageLook { vignetting: vig, noise_sigma: noise, ..ImageLook::default() };
        let mut r = Renderer::new(cam, pat.clone(), look, 1);
        let plat = PlatformTruth { pos_in_world_m: Vector3::zeros(), heading_rad: 0.0, size_m: Vector2::new(1.2, 1.2) };
        let rot = Rotation3::from_matrix_unchecked(Matrix3::new(0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0));
        for (x, y, z) in [(0.1, -0.05, 3.0), (0.0, 0.0, 3.0), (0.0, 0.0, 1.5)] {
            let pose = Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_rotation_matrix(&rot));
            let mut img = r.blank_image();
            r.render(&pose, Some(&plat), &[], None, &mut airside::rng::from_seed(1), &mut img);
            let mut v = Vision::new(pat.clone(), cam, VisionParams::default());
            let o = v.process(&img, Some(&pose)).unwrap();
            let f = o.fix.unwrap();
            let e = pose.inverse() * f.platform_from_camera;
            println!("k1 {k1} vig {vig} noise {noise} at ({x},{y},{z}): dt {:.5?} angle {:.4} deg rms {:.3} n {}", (f.platform_from_camera.translation.vector - pose.translation.vector).as_slice(), e.rotation.angle().to_degrees(), f.reprojection_rms_px, f.corners);
        }
    }
}
