use airside::vision::eval::*;
use airside::vision::*;
use airside::sensors::camera::*;
use airside::sim::PlatformTruth;
use nalgebra::*;
fn main() {
    let cam = CameraModel::default_camera().unwrap();
    let pat = Pattern::default_pattern().unwrap();
    let mut r = Renderer::new(cam, pat.clone(), ImageLook { noise_sigma: 8.0, ..ImageLook::default() }, 1);
    let plat = PlatformTruth { pos_in_world_m: Vector3::zeros(), heading_rad: 0.0, size_m: Vector2::new(1.2, 1.2) };
    let pose = Isometry3::from_parts(Translation3::new(0.1, 0.0, 3.0), look_down(0.3));
    let mut img = r.blank_image();
    let mut rng = airside::rng::from_seed(1);
    let t = std::time::Instant::now();
    for _ in 0..100 { r.render(&pose, Some(&plat), &[], None, &mut rng, &mut img); }
    println!("render {:?}", t.elapsed() / 100);
    let mut v = Vision::new(pat.clone(), cam, VisionParams::default());
    let t = std::time::Instant::now();
    for _ in 0..100 { v.process(&img, Some(&pose)).unwrap(); }
    println!("track {:?}", t.elapsed() / 100);
    let t = std::time::Instant::now();
    let mut o = None;
    for _ in 0..100 { o = Some(v.process(&img, None).unwrap()); }
    println!("search {:?} {:?}", t.elapsed() / 100, o.clone().unwrap().diagnostics);
    let mut rng2 = airside::rng::from_seed(5);
    let mut cl = Vec::new();
    random_clutter(&mut rng2, Vector2::new(0.0, 0.0), 3.0, &mut cl);
    let t = std::time::Instant::now();
    for _ in 0..20 { r.render(&pose, None, &cl, None, &mut rng, &mut img); }
    println!("render clutter {} {:?}", cl.len(), t.elapsed() / 20);
    let t = std::time::Instant::now();
    for _ in 0..20 { o = Some(v.process(&img, None).unwrap()); }
    println!("search empty {:?} {:?}", t.elapsed() / 20, o.clone().unwrap().diagnostics);
}
