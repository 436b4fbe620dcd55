use airside::vision::*;
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let img = image::open(path).unwrap().to_luma8();
    let mut v = Vision::new(Pattern::default_pattern().unwrap(), CameraModel::default_camera().unwrap(), VisionParams::default());
    let o = v.process(&img, None).unwrap();
    println!("{:?}", o.diagnostics);
    println!("{:?}", o.fix.map(|f| f.platform_from_camera));
}
