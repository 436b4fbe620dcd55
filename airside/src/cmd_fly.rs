//! `airside fly`: a headless assisted flight through a list of go-tos, scored on the truth.

use std::path::PathBuf;

use airside::config::AirsideConfig;
use airside::flight_plan::{FlightPlan, fly};
use anyhow::Context;
use clap::Args;

#[derive(Debug, Args)]
pub struct FlyArgs {
    /// Seed of the run: the same seed gives the same flight.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Configuration overlaying the defaults of assets/airside.toml.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Simulated seconds to fly.
    #[arg(long, default_value_t = 60.0)]
    duration: f64,
    /// A go-to `x,y,z[,heading_deg]` in the world frame (ENU metres); repeat for a sequence.
    #[arg(long = "goto", value_parser = parse_goto)]
    gotos: Vec<[f64; 4]>,
    /// Print one JSON line instead of the text summary.
    #[arg(long)]
    json: bool,
}

fn parse_goto(s: &str) -> Result<[f64; 4], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if !(parts.len() == 3 || parts.len() == 4) {
        return Err(format!("`{s}`: expected x,y,z or x,y,z,heading_deg"));
    }
    let mut v = [f64::NAN; 4];
    for (i, p) in parts.iter().enumerate() {
        let x: f64 = p.parse().map_err(|_| format!("`{p}` in `{s}` is not a number"))?;
        if !x.is_finite() {
            return Err(format!("`{p}` in `{s}` is not finite"));
        }
        v[i] = x;
    }
    Ok(v)
}

pub fn run(a: &FlyArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.duration.is_finite() && a.duration > 0.0 && a.duration <= 86_400.0,
        "--duration {}: must be a number of seconds in (0, 86400]",
        a.duration
    );
    let cfg = AirsideConfig::load(a.config.as_deref()).context("loading the configuration")?;
    let plan = FlightPlan {
        gotos: a
            .gotos
            .iter()
            .map(|g| {
                (
                    nalgebra::Vector3::new(g[0], g[1], g[2]),
                    g[3].is_finite().then(|| g[3].to_radians()),
                )
            })
            .collect(),
        duration_s: a.duration,
    };
    let s = fly(&cfg, a.seed, &plan);
    if a.json {
        println!("{}", serde_json::to_string(&s)?);
    } else {
        println!("seed {}: flew {:.1} s", s.seed, s.duration_s);
        println!("  final error          {:.3} m", s.final_error_m);
        println!("  hover RMS horizontal {:.3} m", s.hover_rms_horizontal_m);
        println!("  hover RMS vertical   {:.3} m", s.hover_rms_vertical_m);
        println!("  max tilt             {:.1} deg", s.max_tilt_deg);
        println!("  estimator            {:?}", s.estimator);
        println!("  estimate RMS horiz.  {:.3} m", s.estimate_rms_horizontal_m);
        println!("  plan completed       {}", s.plan_completed);
    }
    if !s.plan_completed {
        return Err(airside::exit::Failure::not_reached(format!(
            "seed {}: the go-tos were not all flown within {} s",
            s.seed, a.duration
        ))
        .into());
    }
    Ok(())
}
