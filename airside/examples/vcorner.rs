use airside::sensors::camera::*;
use airside::sim::PlatformTruth;
use airside::vision::*;
use airside::vision::eval::look_down;
use nalgebra::*;
fn main() {
    let pat = Pattern::default_pattern().unwrap();
    let cam = CameraModel::default_camera().unwrap();
    let blur: f64 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(0.5);
    let z: f64 = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(5.8);
    let look = ImageLook { noise_sigma: 0.0, blur_px: blur, vignetting: 0.0, ..ImageLook::default() };
    let mut r = Renderer::new(cam, pat.clone(), look, 1);
    let plat = PlatformTruth { pos_in_world_m: Vector3::zeros(), heading_rad: 0.0, size_m: Vector2::new(1.2, 1.2) };
    let pose = Isometry3::from_parts(Translation3::new(0.0, 0.1, z), UnitQuaternion::from_euler_angles(0.1, 0.05, 0.0) * look_down(0.5));
    let mut img = r.blank_image();
    r.render(&pose, Some(&plat), &[], None, &mut airside::rng::from_seed(1), &mut img);
    let im = airside::vision::refine::Img::new(&img);
    let mut found = Vec::new();
    airside::vision::track::track(&im, &cam, &pat, &pose, 5.0, &mut found);
    for f in &found {
        let c3 = pat.rectangles[f.rectangle].corners_3d();
        let mut errs = Vec::new();
        let mut size = 0.0;
        let tc: Vec<Point2<f64>> = c3.iter().map(|c| cam.project(&pose.inverse_transform_point(c).coords).unwrap()).collect();
        let centre = tc.iter().fold(Vector2::zeros(), |a, p| a + p.coords) / 4.0;
        for k in 0..4 {
            let d = f.corners_px[k] - tc[k];
            let out = (tc[k].coords - centre).normalize();
            errs.push(format!("({:+.3},{:+.3} out {:+.3})", d.x, d.y, d.dot(&out)));
            size = (tc[1] - tc[0]).norm();
        }
        println!("rect {:2} side {:5.1}px: {}", f.rectangle, size, errs.join(" "));
    }
}
