use airside::vision::*;
use nalgebra::*;
fn main() {
    let cam = CameraModel::default_camera().unwrap();
    let pat = Pattern::default_pattern().unwrap();
    let img = image::open("/tmp/vis/one.png").unwrap().to_luma8();
    let r = pat.rectangles[12];
    let truth = Isometry3::from_parts(Translation3::new(r.center_m.x, r.center_m.y, 0.45), UnitQuaternion::from_euler_angles(0.05, -0.03, 0.0) * eval::look_down(0.4));
    let truth = Isometry3::from_parts(
        Translation3::from(truth.translation.vector + Vector3::new(0.01, -0.008, 0.01)),
        UnitQuaternion::from_euler_angles(0.01, 0.01, 0.02) * truth.rotation,
    );
    let im = refine::Img::new(&img);
    let mut found = Vec::new();
    let rep = track::track(&im, &cam, &pat, &truth, 5.0, &mut found);
    println!("{rep:?} {found:?}");
    let mut v = Vision::new(pat.clone(), cam, VisionParams::default());
    let o = v.process(&img, Some(&truth)).unwrap();
    println!("process with truth prior: {:?} {:?}", o.fix.is_some(), o.diagnostics);
    let blobs = track::expected_blobs(&cam, &pat, &truth, 2.0);
    for b in &blobs {
        let walked: Vec<_> = b.corners.iter().map(|c| track::walk_corner(&im, &b.centre, c, rep.threshold.unwrap())).collect();
        println!("exp {:?}\nwalked {:?}", b.corners, walked);
        let w: Vec<Point2<f64>> = walked.into_iter().map(|p| p.unwrap()).collect();
        println!("refined {:?}", refine::refine_quad(&im, &cam, &[w[0], w[1], w[2], w[3]]));
    }
}
#[allow(dead_code)]
fn unused() {}
