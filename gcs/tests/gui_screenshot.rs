//! The real window under Xvfb with Mesa's software Vulkan: `gcs --land --screenshot F --after S`
//! with the embedded simulated vehicle during a landing, and a check that the PNG shows the scene (the
//! helicopter's yellow body and the platform's white pattern in the 3D view, not a blank
//! window).
//!
//! Needs xvfb-run and mesa-vulkan-drivers (scripts/gui-setup.sh installs them); runs only when
//! `HELILAND_GUI_TESTS=1`, which scripts/test.sh sets after the setup succeeds.

// The embedded simulated vehicle (or airside's server) is only in a station built with it.
#![cfg(feature = "embedded")]

use std::path::PathBuf;
use std::process::Command;

fn enabled() -> bool {
    std::env::var("HELILAND_GUI_TESTS").is_ok_and(|v| v == "1")
}

/// Counts of pixels in the central (3D view) region: yellow-ish (helicopter body), near-white
/// (platform rectangles), and how many distinct coarse colours the region has.
fn stats(img: &image::RgbaImage) -> (usize, usize, usize) {
    let (w, h) = img.dimensions();
    // The 3D view sits between the side panels and above the plots.
    let (x0, x1, y0, y1) = (w * 25 / 100, w * 75 / 100, h * 8 / 100, h * 65 / 100);
    let (mut yellow, mut white) = (0, 0);
    let mut colours = std::collections::HashSet::new();
    for y in y0..y1 {
        for x in x0..x1 {
            let [r, g, b, _] = img.get_pixel(x, y).0;
            let (r, g, b) = (i32::from(r), i32::from(g), i32::from(b));
            if r > 140 && g > 100 && b < 80 && r - b > 90 {
                yellow += 1;
            }
            if r > 200 && g > 200 && b > 200 {
                white += 1;
            }
            colours.insert((r / 16, g / 16, b / 16));
        }
    }
    (yellow, white, colours.len())
}

#[test]
fn screenshot_of_the_live_window_shows_helicopter_and_platform() {
    if !enabled() {
        eprintln!("skipped: set HELILAND_GUI_TESTS=1 (after scripts/gui-setup.sh) to run");
        return;
    }
    let out = std::env::temp_dir().join(format!("gcs-shot-{}.png", std::process::id()));
    let _ = std::fs::remove_file(&out);
    let xdg = std::env::var("XDG_RUNTIME_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| std::env::temp_dir().join("gcs-xdg"));
    std::fs::create_dir_all(&xdg).unwrap();
    let status = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1600x1000x24"])
        .arg(env!("CARGO_BIN_EXE_gcs"))
        .args(["--size", "1600x1000", "--screenshot"])
        .arg(&out)
        // During a landing: the station sends the prior and Land once it holds command; by
        // 14 s the helicopter is over the platform, stepping down.
        .args(["--land", "--after", "14"])
        .env("XDG_RUNTIME_DIR", &xdg)
        .status()
        .expect("xvfb-run runs");
    assert!(status.success(), "gcs --screenshot exited with {status}");
    let img = image::open(&out).expect("the screenshot is a PNG").to_rgba8();
    let (yellow, white, colours) = stats(&img);
    eprintln!("screenshot {}: yellow {yellow}, white {white}, colours {colours}", out.display());
    assert!(colours > 12, "the 3D view looks blank ({colours} colours)");
    assert!(yellow > 30, "no helicopter body in the 3D view ({yellow} yellow pixels)");
    assert!(white > 20, "no platform pattern in the 3D view ({white} white pixels)");
}
