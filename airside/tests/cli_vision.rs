//! The `vision`, `render` and `pattern` commands of the `airside` binary: the JSON they print and
//! the clear errors (exit status 2) on bad input.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers, like tests, may panic

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn airside(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_airside")).args(args).output().unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("airside-cli-vision-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn write(path: &Path, text: &str) -> String {
    std::fs::write(path, text).unwrap();
    path.display().to_string()
}

const POSE: &str = r#"{"t_platform_camera": [0.1, -0.05, 2.5],
  "R_platform_camera": [[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]}"#;

/// A rendered frame of `POSE`; `tag` keeps the files of tests running in parallel apart.
fn rendered(tag: &str) -> String {
    let pose = write(&tmp(&format!("pose-{tag}.json")), POSE);
    let out = tmp(&format!("frame-{tag}.png")).display().to_string();
    let o = airside(&["render", "--pose", &pose, "--seed", "3", "--out", &out]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

fn json(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn render_then_vision_finds_the_pose_with_and_without_prior() {
    let img = rendered("found");
    let pose = write(&tmp("prior.json"), POSE);
    for extra in [vec![], vec!["--prior", pose.as_str()]] {
        let mut args = vec!["vision", "--image", img.as_str()];
        args.extend(extra.iter().copied());
        let v = json(&airside(&args));
        assert_eq!(v["detected"], true, "{v}");
        let t: Vec<f64> = v["t_platform_camera"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(
            (t[0] - 0.1).abs() < 0.01 && (t[1] + 0.05).abs() < 0.01 && (t[2] - 2.5).abs() < 0.01,
            "{v}"
        );
        let r = v["R_platform_camera"].as_array().unwrap();
        assert_eq!(r.len(), 3);
        assert!((r[2][2].as_f64().unwrap() + 1.0).abs() < 1e-3, "{v}");
        assert!(v["corners"].as_u64().unwrap() >= 16);
        assert!(v["reprojection_rms_px"].as_f64().unwrap() < 0.6);
        assert!(v["time_us"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn vision_on_an_empty_image_says_not_detected() {
    let path = tmp("empty.png");
    image::GrayImage::from_pixel(640, 480, image::Luma([90])).save(&path).unwrap();
    // Exit 1: it ran, but found no platform; the JSON says so all the same.
    let o = airside(&["vision", "--image", &path.display().to_string()]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["detected"], false);
    assert!(v["t_platform_camera"].is_null());
    assert_eq!(v["corners"], 0);
}

fn fails_with(args: &[&str], needle: &str) {
    let o = airside(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: expected `{needle}` in: {err}");
}

#[test]
fn bad_input_is_a_clear_error_with_status_2() {
    let img = rendered("errors");
    // A colour image.
    let rgb = tmp("rgb.png");
    image::RgbImage::new(640, 480).save(&rgb).unwrap();
    fails_with(&["vision", "--image", &rgb.display().to_string()], "not 8-bit grayscale");
    // The wrong size.
    let small = tmp("small.png");
    image::GrayImage::new(320, 240).save(&small).unwrap();
    fails_with(&["vision", "--image", &small.display().to_string()], "320 x 240");
    // Not an image, or no file.
    let junk = write(&tmp("junk.png"), "not a png");
    fails_with(&["vision", "--image", &junk], "junk.png");
    fails_with(&["vision", "--image", "/nonexistent/x.png"], "x.png");
    // A platform file with overlapping rectangles, or none.
    let overlap = write(
        &tmp("overlap.toml"),
        "board_size_m = [1.0, 1.0]\n[[rectangle]]\ncenter_m = [0.0, 0.0]\nsize_m = [0.3, 0.3]\n\
         [[rectangle]]\ncenter_m = [0.1, 0.1]\nsize_m = [0.3, 0.3]\n",
    );
    fails_with(&["vision", "--image", &img, "--platform", &overlap], "rectangles 1 and 2 overlap");
    let none = write(&tmp("none.toml"), "board_size_m = [1.0, 1.0]\n");
    fails_with(&["vision", "--image", &img, "--platform", &none], "no [[rectangle]]");
    fails_with(
        &["pattern", "--platform", &none, "--out", &tmp("x.svg").display().to_string()],
        "no [[rectangle]]",
    );
    // A camera file with a bad value.
    let cam = write(
        &tmp("cam.toml"),
        &airside::vision::camera_model::DEFAULT_TOML.replace("fy_px = 457.0", "fy_px = 0.0"),
    );
    fails_with(&["vision", "--image", &img, "--camera", &cam], "fy_px");
    // A pose that is not a rotation, or not JSON.
    let bad_pose = write(
        &tmp("bad_pose.json"),
        r#"{"t_platform_camera": [0, 0, 2], "R_platform_camera": [[1, 0, 0], [0, 2, 0], [0, 0, 1]]}"#,
    );
    fails_with(&["vision", "--image", &img, "--prior", &bad_pose], "not a rotation");
    let out = tmp("never.png").display().to_string();
    fails_with(&["render", "--pose", &bad_pose, "--out", &out], "not a rotation");
    let not_json = write(&tmp("pose.txt"), "t = 1");
    fails_with(&["render", "--pose", &not_json, "--out", &out], "t_platform_camera");
}

#[test]
fn pattern_writes_a_printable_svg() {
    let out = tmp("pattern.svg");
    let o = airside(&["pattern", "--out", &out.display().to_string()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(svg.starts_with("<svg"));
    assert!(svg.contains(r#"width="1260mm""#), "{}", &svg[..200]);
    let pattern = airside::vision::Pattern::default_pattern().unwrap();
    // The board, the page and one white rect per rectangle.
    assert_eq!(svg.matches(r#"fill="white""#).count(), pattern.rectangles.len() + 1);
}

/// An image without the platform: the JSON says so and the status is 1 (ran, nothing found).
#[test]
fn no_platform_in_the_image_exits_1() {
    let away = r#"{"t_platform_camera": [30.0, 30.0, 2.5],
  "R_platform_camera": [[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]}"#;
    let pose = write(&tmp("pose-away.json"), away);
    let img = tmp("frame-away.png").display().to_string();
    let o = airside(&["render", "--pose", &pose, "--seed", "3", "--out", &img]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = airside(&["vision", "--image", &img]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["detected"], false, "{v}");
}
