use airside::vision::eval::*;
use airside::vision::*;
fn main() {
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(200);
    let cam = CameraModel::default_camera().unwrap();
    let pat = Pattern::default_pattern().unwrap();
    for (mode, seed) in [(PriorMode::Search, 1), (PriorMode::Tracking, 2)] {
        let mut r = accuracy_records(&cam, &pat, n, seed, mode);
        let und: Vec<_> = r.iter().filter(|x| !x.detected).map(|x| (x.index, (x.height_m * 100.0).round() / 100.0)).collect();
        println!("{mode:?} undetected {:?}", und);
        r.retain(|x| x.detected);
        r.sort_by(|a, b| b.attitude_error_deg.total_cmp(&a.attitude_error_deg));
        for x in r.iter().take(8) { println!("  {:?}", x); }
        println!("{:?}", accuracy_campaign(&cam, &pat, n, seed, mode));
    }
}
