use airside::vision::eval::*;
use airside::vision::*;
fn main() {
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(200);
    let cam = CameraModel::default_camera().unwrap();
    let pat = Pattern::default_pattern().unwrap();
    let t = std::time::Instant::now();
    println!("{:?} {:?}", false_detection_campaign(&cam, &pat, n, 3), t.elapsed());
}
