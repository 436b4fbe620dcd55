//! The `airside` command: fly, land and serve the simulated vehicle.

use std::process::ExitCode;

use airside::exit::{Failure, Status};
use clap::{Parser, Subcommand};

mod cmd_campaign;
mod cmd_campaign_merge;
mod cmd_campaign_output;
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
#[command(name = "airside", version, about, after_help = airside::exit::HELP)]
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

/// The exit status of a failed command: what a [`Failure`] in the chain says, else bad input
/// for what reads the user's input (configuration, pattern, camera, images, JSON), else an I/O
/// failure for an error of the operating system, else bad input (the argument checks).
fn status_of(e: &anyhow::Error) -> Status {
    use airside::config::ConfigError;
    use airside::vision::{CameraModelError, PatternError};
    use recorder::RecordError;
    // A `Failure` given as context (`with_context(|| Failure::..)`) or returned.
    if let Some(f) =
        e.downcast_ref::<Failure>().or_else(|| e.chain().find_map(|c| c.downcast_ref::<Failure>()))
    {
        return f.status;
    }
    // A recording that cannot start or be flushed failed at I/O; a bad `--rrd` is bad input.
    if let Some(RecordError::Open { .. } | RecordError::Flush(_)) =
        e.chain().find_map(|c| c.downcast_ref::<RecordError>())
    {
        return Status::Failed;
    }
    let input = e.chain().any(|c| {
        c.is::<ConfigError>()
            || c.is::<PatternError>()
            || c.is::<CameraModelError>()
            || c.is::<serde_json::Error>()
            || c.is::<image::ImageError>()
            || c.is::<RecordError>()
            || c.is::<protocol::tls::TlsError>()
    });
    if !input && e.chain().any(|c| c.is::<std::io::Error>()) {
        Status::Failed
    } else {
        Status::BadInput
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(Status::BadInput.code())
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    // Ctrl-C ends every command with 130 (recordings finished first); `serve` stops by itself.
    if let Err(e) = airside::exit::install_interrupt_handler() {
        eprintln!("airside: cannot install the Ctrl-C handler: {e}");
    }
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
            ExitCode::from(status_of(&e).code())
        }
    }
}
