//! The windowed station's command line (`gcs [OPTIONS]`, flattened into the binary's command
//! beside `gcs headless`): the options, their checks, the exit statuses of what can fail, and
//! the step from options to [`crate::app::run`].

use std::path::PathBuf;
use std::time::Duration;

use recorder::{RecordError, Sink};

use crate::app::{RunError, RunOptions, run};
use crate::link::LinkSetup;
use crate::screenshot::ScreenshotPlan;

/// The windowed station's command-line options (flattened into the `gcs` command).
#[derive(Debug, Clone, clap::Args)]
pub struct StationArgs {
    /// A vehicle elsewhere (`airside serve --listen`); without it an embedded simulated
    /// vehicle is started on loopback (in a station built with the `embedded` feature, the
    /// default).
    #[arg(long, requires = "auth_dir")]
    pub connect: Option<std::net::SocketAddr>,
    /// Directory holding operator.crt, operator.key and the pinned vehicle.crt (with --connect).
    #[arg(long, requires = "connect")]
    pub auth_dir: Option<PathBuf>,
    /// Render the window to this PNG after --after seconds, then exit.
    #[arg(long, requires = "after")]
    pub screenshot: Option<PathBuf>,
    /// Seconds to run before the screenshot.
    #[arg(long)]
    pub after: Option<f64>,
    /// Seed of the embedded simulated vehicle.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Simulated seconds per wall second for the embedded vehicle.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Once connected: send `--platform-prior` and press Land (demos, screenshots of a landing).
    #[arg(long)]
    pub land: bool,
    /// The approximate platform pose `x,y,z,heading_deg` that `--land` sends (world ENU metres,
    /// degrees counter-clockwise from east); the default is about 1.4 m off the embedded
    /// vehicle's platform.
    #[arg(long, default_value = "13,5,0,30", value_parser = crate::headless::parse_prior, allow_hyphen_values = true)]
    pub platform_prior: ([f64; 3], f64),
    /// Window size in logical pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "1600x1000", value_parser = parse_size)]
    pub size: [f32; 2],
    /// Stream everything the station receives to Rerun: `spawn` (start a viewer), `connect
    /// [URL]` (a running viewer, default rerun+http://127.0.0.1:9876/proxy) or `save F.rrd`.
    #[arg(long, num_args = 1..=2, value_names = ["MODE", "ARG"])]
    pub rerun: Option<Vec<String>>,
}

fn parse_size(s: &str) -> Result<[f32; 2], String> {
    let (w, h) = s.split_once('x').ok_or_else(|| format!("`{s}`: expected WIDTHxHEIGHT"))?;
    let p = |v: &str| {
        v.trim().parse::<f32>().ok().filter(|v| v.is_finite() && *v >= 200.0 && *v <= 8000.0)
    };
    match (p(w), p(h)) {
        (Some(w), Some(h)) => Ok([w, h]),
        _ => Err(format!("`{s}`: sizes must be numbers in 200..=8000")),
    }
}

/// Errors in the command line of the windowed station.
#[derive(Debug, thiserror::Error)]
pub enum ArgsError {
    #[error("--after {0}: must be a non-negative number of seconds")]
    After(f64),
    #[error("--speed {0}: must be a number in (0, 1000]")]
    Speed(f64),
    #[error(transparent)]
    Rerun(RecordError),
    #[error(
        "this station was built without the embedded vehicle (feature `embedded`): give --connect and --auth-dir"
    )]
    NoEmbedded,
    #[error(transparent)]
    Run(#[from] RunError),
}

impl ArgsError {
    /// The process exit status ([`recorder::exit`]): 2 for bad input (arguments, an unwritable
    /// recording), 3 when the window, the link thread, the recording or the screenshot failed.
    pub fn exit_code(&self) -> u8 {
        use recorder::exit::Status;
        match self {
            ArgsError::After(_)
            | ArgsError::Speed(_)
            | ArgsError::Rerun(_)
            | ArgsError::NoEmbedded => Status::BadInput,
            ArgsError::Run(RunError::Record(
                RecordError::Unwritable { .. }
                | RecordError::BadUrl { .. }
                | RecordError::UnknownMode(_)
                | RecordError::BadArgs(..),
            )) => Status::BadInput,
            ArgsError::Run(_) => Status::Failed,
        }
        .code()
    }
}

/// Runs the windowed station from its command-line options.
pub fn run_from_args(a: &StationArgs) -> Result<(), ArgsError> {
    if !(a.speed.is_finite() && a.speed > 0.0 && a.speed <= 1000.0) {
        return Err(ArgsError::Speed(a.speed));
    }
    let screenshot = match (&a.screenshot, a.after) {
        (Some(path), Some(after)) => {
            if !(after.is_finite() && after >= 0.0) {
                return Err(ArgsError::After(after));
            }
            Some(ScreenshotPlan { path: path.clone(), after: Duration::from_secs_f64(after) })
        }
        _ => None,
    };
    let setup = match (a.connect, &a.auth_dir) {
        (Some(addr), Some(dir)) => LinkSetup::Remote { addr, auth_dir: dir.clone() },
        _ if cfg!(feature = "embedded") => LinkSetup::Embedded { seed: a.seed, speed: a.speed },
        _ => return Err(ArgsError::NoEmbedded),
    };
    let land_on_connect = a.land.then(|| (a.platform_prior.0, a.platform_prior.1.to_radians()));
    let rerun = match &a.rerun {
        None => None,
        Some(values) => {
            let sink = Sink::parse(values).map_err(ArgsError::Rerun)?;
            sink.check().map_err(ArgsError::Rerun)?;
            Some(sink)
        }
    };
    run(RunOptions { setup, screenshot, window_size: a.size, land_on_connect, rerun })?;
    Ok(())
}
