//! `airside render`: the simulated camera image for a pose given as JSON (`t_platform_camera`,
//! `R_platform_camera`: the camera in the platform frame, OpenCV camera axes). The platform lies
//! at the world origin with heading 0, so world = platform frame.

use std::path::PathBuf;

use airside::config::AirsideConfig;
use airside::rng;
use airside::sensors::camera::Renderer;
use airside::sim::PlatformTruth;
use airside::vision::{CameraModel, Pattern, PoseJson};
use anyhow::Context;
use clap::Args;
use nalgebra::{Vector2, Vector3};

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The camera's pose in the platform frame (JSON with t_platform_camera, R_platform_camera).
    #[arg(long)]
    pose: PathBuf,
    /// Camera intrinsics (default: assets/camera.toml).
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Platform pattern (default: assets/platform.toml).
    #[arg(long)]
    platform: Option<PathBuf>,
    /// Airside configuration overlay for the image's look ([camera] noise, brightness, ...).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Seed of the ground texture and the noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The PNG to write (8-bit grayscale).
    #[arg(long)]
    out: PathBuf,
}

pub fn read_pose(path: &std::path::Path) -> anyhow::Result<nalgebra::Isometry3<f64>> {
    let text = std::fs::read_to_string(path).with_context(|| {
        airside::exit::Failure::new(
            airside::exit::Status::BadInput,
            format!("reading {}", path.display()),
        )
    })?;
    let pose: PoseJson = serde_json::from_str(&text)
        .with_context(|| format!("{}: expected {{\"t_platform_camera\": [x, y, z], \"R_platform_camera\": [[..], [..], [..]]}}", path.display()))?;
    pose.to_isometry().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

pub fn run(a: &RenderArgs) -> anyhow::Result<()> {
    let pose = read_pose(&a.pose)?;
    let camera = CameraModel::load(a.camera.as_deref()).context("loading the camera")?;
    let pattern = Pattern::load(a.platform.as_deref()).context("loading the platform pattern")?;
    let cfg = AirsideConfig::load(a.config.as_deref()).context("loading the configuration")?;
    let platform = PlatformTruth {
        pos_in_world_m: Vector3::zeros(),
        heading_rad: 0.0,
        size_m: Vector2::from(pattern.board_size_m),
        ..PlatformTruth::default()
    };
    let mut renderer = Renderer::new(camera, pattern, cfg.camera.look(), a.seed);
    let mut img = renderer.blank_image();
    let mut r = rng::stream(a.seed, "render");
    renderer.render(&pose, Some(&platform), &[], None, &mut r, &mut img);
    img.save_with_format(&a.out, image::ImageFormat::Png)
        .map_err(|e| airside::exit::Failure::io(format!("writing {}: {e}", a.out.display())))?;
    Ok(())
}
