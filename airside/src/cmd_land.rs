//! `airside land`: one whole landing, headless, with everything in the loop; `--rrd F` records it
//! for the Rerun viewer (see `airside::record` and the `recorder` crate).

use std::path::{Path, PathBuf};

use airside::campaign::{Profile, draw_run};
use airside::config::AirsideConfig;
use airside::mission::{LandingReport, LandingRun, Outcome, run_landing};
use airside::record::VehicleFeed;
use anyhow::Context;
use clap::Args;
use recorder::{Recorder, Sink};

#[derive(Debug, Args)]
pub struct LandArgs {
    /// Seed of the run: conditions and noise follow from it.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Configuration overlaying the defaults of assets/airside.toml.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The conditions to draw from.
    #[arg(long, value_enum, default_value_t = Profile::Default)]
    profile: Profile,
    /// Print one JSON object instead of the text report.
    #[arg(long)]
    json: bool,
    /// Record the landing for the Rerun viewer into this .rrd file (written as the run goes;
    /// finished on exit and on Ctrl-C).
    #[arg(long)]
    rrd: Option<PathBuf>,
    /// With --rrd: log one camera frame in N (10: 3 Hz, enough to review a landing by, and what
    /// keeps recording within 20 % of the landing's own time).
    #[arg(long, default_value_t = 10, requires = "rrd")]
    rrd_camera_every: u64,
    /// With --rrd: log the camera frames reduced by K (1: full resolution; 2: the station's
    /// 320 x 240, a quarter of the bytes).
    #[arg(long, default_value_t = 1, requires = "rrd")]
    rrd_camera_downscale: u32,
    /// Fly a helicopter whose parameters are drawn within this fraction around the configured
    /// ones, as `airside campaign --model-spread` does for this seed.
    #[arg(long, default_value_t = 0.0, value_name = "FRACTION",
          value_parser = airside::campaign::parse_model_spread)]
    model_spread: f64,
}

pub fn run(a: &LandArgs) -> anyhow::Result<()> {
    let base = AirsideConfig::load(a.config.as_deref()).context("loading the configuration")?;
    let (run, _conditions) = draw_run(&base, a.profile, a.seed, a.model_spread);
    let report = match &a.rrd {
        None => run_landing(&run, |_, _| {}),
        Some(path) => record_landing(&run, path, a.rrd_camera_every, a.rrd_camera_downscale)?,
    };
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print_report(&report);
    }
    // The report is printed either way; the status says whether the goal was reached.
    if report.outcome != Outcome::Landed {
        return Err(airside::exit::Failure::not_reached(format!(
            "seed {}: the landing did not end on the platform ({:?})",
            report.seed, report.outcome
        ))
        .into());
    }
    Ok(())
}

/// Flies the landing while recording it into `path`: one camera frame in `camera_every`,
/// reduced by `downscale`.
pub fn record_landing(
    run: &LandingRun,
    path: &Path,
    camera_every: u64,
    downscale: u32,
) -> anyhow::Result<LandingReport> {
    anyhow::ensure!(
        (1..=1000).contains(&camera_every),
        "--rrd-camera-every {camera_every}: must be between 1 and 1000"
    );
    anyhow::ensure!(
        (1..=8).contains(&downscale),
        "--rrd-camera-downscale {downscale}: must be between 1 and 8"
    );
    let sink = Sink::Save(path.to_path_buf());
    sink.check()?;
    recorder::sink::finish_on_interrupt()?;
    let scene = airside::describe::scene(&run.cfg).context("setting up the recording")?;
    let name = format!("landing seed {}", run.seed);
    let recorder = Recorder::open(&sink, &name, scene)?;
    let mut feed = VehicleFeed::new(recorder, downscale);
    // The recording develops and logs one frame in `camera_every` on its own thread.
    let run = LandingRun { camera_tap_every: camera_every, ..run.clone() };
    let report = run_landing(&run, |v, events| feed.observe(v, events, wall_clock_us()));
    let note = format!(
        "seed {}: {:?}, error {:.3} m, {:.1} s",
        report.seed, report.outcome, report.error_m, report.time_s
    );
    let mut recorder = feed.into_recorder();
    recorder.log_note(report.sim_time_s, &note);
    recorder.finish().with_context(|| format!("finishing {}", path.display()))?;
    Ok(report)
}

/// Microseconds since the Unix epoch (the recording's wall-time timeline).
pub fn wall_clock_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

fn print_report(r: &LandingReport) {
    println!("seed {}: {:?}", r.seed, r.outcome);
    println!(
        "  landing error       {:.3} m (east {:+.3}, north {:+.3})",
        r.error_m, r.offset_m[0], r.offset_m[1]
    );
    println!("  time to land        {:.1} s", r.time_s);
    println!("  touchdown speed     {:.2} m/s", r.touchdown_speed_mps);
    println!("  max tilt            {:.1} deg", r.max_tilt_deg);
    println!("  prior error         {:.2} m", r.prior_error_m);
    println!("  go-arounds          {}", r.go_arounds);
    let b = &r.budget;
    println!(
        "  error budget        final push began {:.3} m off, contact {:.3} m: estimate {:.3}, \
         reference {:.3}, tracking {:.3}; slid {:.3} m",
        b.final_start_m,
        b.contact_m,
        b.estimate_error_m,
        b.reference_offset_m,
        b.tracking_m,
        b.slide_m
    );
    println!("  steps:");
    for s in &r.steps {
        println!(
            "    t={:6.1} s  rule {}  rh {:+.1} -> {:+.1} m",
            s.time_s,
            s.rule + 1,
            s.rh_from_m,
            s.rh_to_m
        );
    }
}
