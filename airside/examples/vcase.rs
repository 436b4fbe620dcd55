use airside::vision::eval::*;
use airside::vision::*;
use airside::sensors::camera::*;
fn main() {
    let seed: u64 = std::env::args().nth(1).unwrap().parse().unwrap();
    let index: usize = std::env::args().nth(2).unwrap().parse().unwrap();
    let cam = CameraModel::default_camera().unwrap();
    let pat = Pattern::default_pattern().unwrap();
    let mut r = Renderer::new(cam, pat.clone(), ImageLook::default(), seed);
    let mut img = r.blank_image();
    let c = accuracy_case(&mut r, seed, index, PriorMode::Search, &mut img);
    img.save("/tmp/vis/case.png").unwrap();
    let mut v = Vision::new(pat.clone(), cam, VisionParams::default());
    let o = v.process(&img, None).unwrap();
    println!("truth {:?}\n{:?}\nfix {:?}", c.truth.translation.vector.as_slice(), o.diagnostics, o.fix.map(|f| f.corners));
    let o = v.process(&img, Some(&c.truth)).unwrap();
    println!("with true prior: {:?}\nfix {:?}", o.diagnostics, o.fix.map(|f| f.corners));
}
