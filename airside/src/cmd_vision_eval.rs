//! `airside vision-eval`: the vision system's synthetic campaigns (issue 3's "Done when"): the
//! accuracy over random views without and with a prior, and the false detections over
//! platform-free cluttered ground. Prints one JSON object; errors in percent of range and degrees.

use std::path::PathBuf;

use airside::vision::{CameraModel, Pattern};
use airside::vision_eval::{PriorMode, accuracy_campaign, false_detection_campaign};
use anyhow::Context;
use clap::Args;
use serde::Serialize;

#[derive(Debug, Args)]
pub struct VisionEvalArgs {
    /// Images per campaign.
    #[arg(long, default_value_t = 1000)]
    images: usize,
    /// Seed of the campaigns.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Camera intrinsics (default: assets/camera.toml).
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Platform pattern (default: assets/platform.toml).
    #[arg(long)]
    platform: Option<PathBuf>,
}

#[derive(Debug, Serialize)]
struct Report {
    search: airside::vision_eval::AccuracyReport,
    tracking: airside::vision_eval::AccuracyReport,
    false_detections: airside::vision_eval::FalseDetectionReport,
    /// Whether the figures meet issue 3.
    meets_issue: bool,
}

pub fn run(a: &VisionEvalArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        (1..=100_000).contains(&a.images),
        "--images {}: must be in [1, 100000]",
        a.images
    );
    let camera = CameraModel::load(a.camera.as_deref()).context("loading the camera")?;
    let pattern = Pattern::load(a.platform.as_deref()).context("loading the platform pattern")?;
    let search = accuracy_campaign(&camera, &pattern, a.images, a.seed, PriorMode::Search);
    let tracking =
        accuracy_campaign(&camera, &pattern, a.images, a.seed.wrapping_add(1), PriorMode::Tracking);
    let false_detections =
        false_detection_campaign(&camera, &pattern, a.images, a.seed.wrapping_add(2));
    let ok = |r: &airside::vision_eval::AccuracyReport| {
        r.position_error_pct_median < 1.0
            && r.attitude_error_deg_median < 0.3
            && r.attitude_error_deg_p95 < 1.0
    };
    let meets_issue = ok(&search) && ok(&tracking) && false_detections.false_detections == 0;
    println!(
        "{}",
        serde_json::to_string_pretty(&Report { search, tracking, false_detections, meets_issue })?
    );
    if !meets_issue {
        return Err(airside::exit::Failure::not_reached(
            "the vision system missed its accuracy or false-detection bounds (see meets_issue)",
        )
        .into());
    }
    Ok(())
}
