//! `airside vision`: runs the vision system on one image file and prints the pose as JSON
//! (`t_platform_camera`, `R_platform_camera` rows: the camera in the platform frame, OpenCV
//! camera axes) with the corner count, the RMS reprojection error and the processing time.

use std::path::PathBuf;
use std::time::Instant;

use airside::vision::{CameraModel, Pattern, PoseJson, Vision, VisionParams};
use anyhow::Context;
use clap::Args;
use serde::Serialize;

#[derive(Debug, Args)]
pub struct VisionArgs {
    /// An 8-bit grayscale PNG of the camera's size.
    #[arg(long)]
    image: PathBuf,
    /// Camera intrinsics (default: assets/camera.toml).
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Platform pattern (default: assets/platform.toml).
    #[arg(long)]
    platform: Option<PathBuf>,
    /// A prior pose (same JSON as the output's pose): track with Algorithm 1 instead of searching.
    #[arg(long)]
    prior: Option<PathBuf>,
}

#[derive(Debug, Serialize)]
struct Output {
    detected: bool,
    t_platform_camera: Option<[f64; 3]>,
    #[serde(rename = "R_platform_camera")]
    r_platform_camera: Option<[[f64; 3]; 3]>,
    corners: usize,
    reprojection_rms_px: Option<f64>,
    time_us: f64,
}

pub fn run(a: &VisionArgs) -> anyhow::Result<()> {
    let camera = CameraModel::load(a.camera.as_deref()).context("loading the camera")?;
    let pattern = Pattern::load(a.platform.as_deref()).context("loading the platform pattern")?;
    let prior = a.prior.as_deref().map(crate::cmd_render::read_pose).transpose()?;
    let img = read_gray(&a.image)?;
    let mut vision = Vision::new(pattern, camera, VisionParams::default());
    let start = Instant::now();
    let out =
        vision.process(&img, prior.as_ref()).with_context(|| format!("{}", a.image.display()))?;
    let time_us = start.elapsed().as_secs_f64() * 1e6;
    let pose = out.fix.as_ref().map(|f| PoseJson::from_isometry(&f.platform_from_camera));
    let o = Output {
        detected: out.fix.is_some(),
        t_platform_camera: pose.map(|p| p.t_platform_camera),
        r_platform_camera: pose.map(|p| p.r_platform_camera),
        corners: out.fix.as_ref().map_or(0, |f| f.corners),
        reprojection_rms_px: out.fix.as_ref().map(|f| f.reprojection_rms_px),
        time_us,
    };
    println!("{}", serde_json::to_string(&o)?);
    if !o.detected {
        return Err(airside::exit::Failure::not_reached(format!(
            "{}: no platform found",
            a.image.display()
        ))
        .into());
    }
    Ok(())
}

/// Reads an 8-bit grayscale image; anything else is an error.
pub fn read_gray(path: &std::path::Path) -> anyhow::Result<image::GrayImage> {
    let dynimg = image::ImageReader::open(path)
        .with_context(|| {
            airside::exit::Failure::new(
                airside::exit::Status::BadInput,
                format!("opening {}", path.display()),
            )
        })?
        .with_guessed_format()
        .with_context(|| format!("reading {}", path.display()))?
        .decode()
        .with_context(|| {
            format!("decoding {} (expected an 8-bit grayscale PNG)", path.display())
        })?;
    match dynimg {
        image::DynamicImage::ImageLuma8(g) => Ok(g),
        other => anyhow::bail!(
            "{}: the image is {:?}, not 8-bit grayscale (L8)",
            path.display(),
            other.color()
        ),
    }
}
