use airside::vision::eval::*;
use airside::vision::*;
use airside::sensors::camera::*;
use airside::sim::PlatformTruth;
use nalgebra::*;
fn main() {
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(200);
    let mode: usize = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(0);
    let cam = CameraModel::default_camera().unwrap();
    let pat = Pattern::default_pattern().unwrap();
    let mut r = Renderer::new(cam, pat.clone(), ImageLook { noise_sigma: 8.0, ..ImageLook::default() }, 1);
    let plat = PlatformTruth { pos_in_world_m: Vector3::zeros(), heading_rad: 0.0, size_m: Vector2::new(1.2, 1.2) };
    let z = if mode == 2 { 0.6 } else { 3.0 };
    let pose = Isometry3::from_parts(Translation3::new(0.1, 0.0, z), look_down(0.3));
    let mut img = r.blank_image();
    let mut rng = airside::rng::from_seed(1);
    let t = std::time::Instant::now();
    for _ in 0..n { r.render(&pose, if mode == 1 { None } else { Some(&plat) }, &[], None, &mut rng, &mut img); }
    println!("{} {:?}", img.get_pixel(3,3)[0], t.elapsed() / n as u32);
}
