//! The `airside` command: fly, land and serve the simulated vehicle.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd_campaign;
mod cmd_campaign_merge;
mod cmd_campaign_status;
mod cmd_fly;
mod cmd_land;
mod cmd_pattern;
mod cmd_render;
mod cmd_serve;
mod cmd_vision;
mod cmd_vision_eval;

/// The airside of the autonomous-landing system: simulated helicopter, sensors, vision, EKF and
/// control.
#[derive(Debug, Parser)]
#[command(name = "airside", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Fly headless in assisted mode and print a summary.
    Fly(cmd_fly::FlyArgs),
    /// Run one whole autonomous landing headless and report it.
    Land(cmd_land::LandArgs),
    /// Run a Monte Carlo set of landings and score it (or a shard of it; merge shards; follow
    /// them).
    Campaign(cmd_campaign::CampaignCli),
    /// Serve the simulated vehicle over the QUIC link (real time x --speed).
    Serve(cmd_serve::ServeArgs),
    /// Find the platform in an image file and print the camera's pose as JSON.
    Vision(cmd_vision::VisionArgs),
    /// Run the vision system's synthetic accuracy and false-detection campaigns.
    VisionEval(cmd_vision_eval::VisionEvalArgs),
    /// Render the simulated camera image for a pose given as JSON.
    Render(cmd_render::RenderArgs),
    /// Write a printable drawing (SVG, true size) of the platform's pattern.
    Pattern(cmd_pattern::PatternArgs),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { ExitCode::from(2) } else { ExitCode::SUCCESS };
        }
    };
    let result = match cli.command {
        Command::Fly(a) => cmd_fly::run(&a),
        Command::Land(a) => cmd_land::run(&a),
        Command::Campaign(a) => match a.action {
            None => cmd_campaign::run(&a.fly),
            Some(cmd_campaign::CampaignAction::Merge(m)) => cmd_campaign_merge::run(&m),
            // Exit 1: the shards are readable but not all finished.
            Some(cmd_campaign::CampaignAction::Status(s)) => match cmd_campaign_status::run(&s) {
                Ok(true) => Ok(()),
                Ok(false) => return ExitCode::from(1),
                Err(e) => Err(e),
            },
        },
        Command::Serve(a) => cmd_serve::run(&a),
        Command::Vision(a) => cmd_vision::run(&a),
        Command::VisionEval(a) => cmd_vision_eval::run(&a),
        Command::Render(a) => cmd_render::run(&a),
        Command::Pattern(a) => cmd_pattern::run(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("airside: {e:#}");
            ExitCode::from(2)
        }
    }
}
