//! The ground control station binary, a thin shell over the `gcs` library. `gcs` opens the
//! windowed station (with an embedded simulated vehicle unless `--connect` names one);
//! `gcs headless` drives the link from scripts.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{ArgMatches, CommandFactory, FromArgMatches, Parser, Subcommand};
use gcs::headless::{Goal, HeadlessArgs, Until, parse_point, parse_prior};

#[derive(Debug, Parser)]
#[command(
    name = "gcs",
    version,
    about = "The operator's ground control station",
    after_help = recorder::exit::HELP
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
    #[command(flatten)]
    station: gcs::cli::StationArgs,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Drive the vehicle through the protocol without a window; telemetry as JSON lines.
    #[command(after_help = HEADLESS_EXIT)]
    Headless(Headless),
}

/// `gcs headless`'s statuses, the convention of `recorder::exit` applied to a scripted flight.
const HEADLESS_EXIT: &str = "Exit status: 0 the goals reached (with --until landed: landed; \
    with --observe: --timeout reached, having connected); \
    1 not reached: a command the vehicle rejected, a landing that gave up or was aborted, or \
    --timeout; 2 bad arguments, unreadable or refused identities (--auth-dir); 3 the vehicle \
    unreachable, the link lost, or stdout unwritable; 130 interrupted (Ctrl-C).";

#[derive(Debug, clap::Args)]
struct Headless {
    /// The vehicle's address (`airside serve --listen`).
    #[arg(long)]
    connect: SocketAddr,
    /// Directory holding operator.crt, operator.key and the pinned vehicle.crt.
    #[arg(long)]
    auth_dir: PathBuf,
    /// Take off from the ground to H metres first (then the goals): take-off to landing.
    #[arg(long = "takeoff", value_name = "H", allow_hyphen_values = true)]
    takeoff: Option<f64>,
    /// Fly to x,y,z (world ENU metres); repeat, in order with --land.
    #[arg(long = "goto", value_parser = parse_point, action = clap::ArgAction::Append, allow_hyphen_values = true)]
    gotos: Vec<[f64; 3]>,
    /// Land (in order with --goto).
    #[arg(long, action = clap::ArgAction::Count)]
    land: u8,
    /// The approximate platform pose `x,y,z,heading_deg` (world ENU metres, degrees
    /// counter-clockwise from east), sent before the goals.
    #[arg(long, value_parser = parse_prior, allow_hyphen_values = true)]
    platform_prior: Option<([f64; 3], f64)>,
    /// What ends the run after the goals: `done` (default) or `landed`.
    #[arg(long, default_value = "done", value_parser = ["done", "landed"])]
    until: String,
    /// Give up after this many seconds.
    #[arg(long, default_value_t = 600.0)]
    timeout: f64,
    /// Distance within which a go-to counts as reached, metres.
    #[arg(long, default_value_t = 0.5)]
    tolerance: f64,
    /// Print every n-th telemetry sample (0: none).
    #[arg(long, default_value_t = 1)]
    print_every: u64,
    /// The station's name in the vehicle's logs.
    #[arg(long, default_value = "gcs-headless")]
    name: String,
    /// Only watch, as an observer: never take command nor send a command; print telemetry and
    /// events until --timeout, then exit 0 (for scripts checking what another station does).
    #[arg(long, conflicts_with_all = ["takeoff", "gotos", "land", "platform_prior", "until"])]
    observe: bool,
}

/// The goals in command-line order (clap keeps --goto and --land apart; their indices don't).
fn goals(m: &ArgMatches, h: &Headless) -> Vec<Goal> {
    let mut g: Vec<(usize, Goal)> = Vec::new();
    if let Some(idx) = m.indices_of("gotos") {
        g.extend(idx.zip(h.gotos.iter()).map(|(i, p)| (i, Goal::GoTo(*p))));
    }
    let land_given = m.value_source("land") == Some(clap::parser::ValueSource::CommandLine);
    if let (true, Some(idx)) = (land_given, m.indices_of("land")) {
        g.extend(idx.map(|i| (i, Goal::Land)));
    }
    g.sort_by_key(|(i, _)| *i);
    g.into_iter().map(|(_, g)| g).collect()
}

fn main() -> ExitCode {
    // Ctrl-C ends the station with 130, after finishing a Rerun recording (`--rerun`).
    if let Err(e) = recorder::exit::install_interrupt_handler() {
        eprintln!("gcs: cannot install the Ctrl-C handler: {e}");
    }
    let matches = match Cli::command().try_get_matches() {
        Ok(m) => m,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { ExitCode::from(2) } else { ExitCode::SUCCESS };
        }
    };
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(2);
        }
    };
    let Some(Cmd::Headless(h)) = cli.command else {
        return match gcs::cli::run_from_args(&cli.station) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("gcs: {e}");
                ExitCode::from(e.exit_code())
            }
        };
    };
    let Some(("headless", sub)) = matches.subcommand() else {
        return ExitCode::from(2);
    };
    if let Some(t) = h.takeoff
        && let Err(e) = gcs::headless::check_takeoff(t)
    {
        eprintln!("gcs: {e}");
        return ExitCode::from(2);
    }
    if !(h.timeout.is_finite() && h.timeout > 0.0) {
        eprintln!("gcs: --timeout {}: must be a positive number of seconds", h.timeout);
        return ExitCode::from(2);
    }
    let args = HeadlessArgs {
        connect: h.connect,
        auth_dir: h.auth_dir.clone(),
        goals: goals(sub, &h),
        platform_prior: h.platform_prior,
        takeoff_m: h.takeoff,
        until: if h.until == "landed" { Until::Landed } else { Until::Done },
        timeout: Duration::from_secs_f64(h.timeout),
        tolerance_m: h.tolerance,
        print_every: h.print_every,
        station_name: h.name.clone(),
        observe: h.observe,
    };
    let rt =
        match tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build() {
            Ok(rt) => rt,
            Err(e) => {
                eprintln!("gcs: cannot start the tokio runtime: {e}");
                return ExitCode::from(recorder::exit::Status::Failed.code());
            }
        };
    let stdout = std::io::stdout();
    match rt.block_on(gcs::headless::run(&args, stdout.lock())) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gcs: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
