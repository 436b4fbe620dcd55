//! `airside land`: one whole landing, headless, with everything in the loop.

use std::path::PathBuf;

use airside::campaign::{Profile, draw_run};
use airside::config::AirsideConfig;
use airside::mission::{LandingReport, run_landing};
use anyhow::Context;
use clap::Args;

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
}

pub fn run(a: &LandArgs) -> anyhow::Result<()> {
    let base = AirsideConfig::load(a.config.as_deref()).context("loading the configuration")?;
    let (run, _conditions) = draw_run(&base, a.profile, a.seed);
    let report = run_landing(&run, |_| {});
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print_report(&report);
    }
    Ok(())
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
