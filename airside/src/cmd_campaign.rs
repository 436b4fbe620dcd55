//! `airside campaign`: a Monte Carlo set of landings; `--rrd DIR` records each run into
//! `DIR/seed-<SEED>.rrd`. Results are written as runs finish (a row of `runs.csv` each,
//! `summary.json` rewritten), so an interrupted campaign keeps what it did.
//!
//! `runs.csv` and `summary.json` hold only what the seeds decide: at the end `runs.csv` is
//! rewritten in seed order, so the same campaign gives the same bytes whatever `--jobs` and the
//! machine's speed. How long the runs took goes to `timing.csv` and `timing.json`.

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;

use airside::campaign::{Conditions, Profile, draw_run, scatter_png, summarise};
use airside::config::AirsideConfig;
use airside::mission::{LandingReport, run_landing};
use anyhow::Context;
use clap::Args;

#[derive(Debug, Args)]
pub struct CampaignArgs {
    /// Number of landings.
    #[arg(long, default_value_t = 100)]
    runs: u64,
    /// Seed of the first run; run k has seed S + k.
    #[arg(long, default_value_t = 1000)]
    seed_base: u64,
    #[arg(long, value_enum, default_value_t = Profile::Default)]
    profile: Profile,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Configuration overlaying the defaults of assets/airside.toml.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Folder for runs.csv, summary.json and scatter.png.
    #[arg(long, default_value = "campaign-out")]
    out: PathBuf,
    /// Record every run for the Rerun viewer: one file per run, DIR/seed-<SEED>.rrd (the folder
    /// is created).
    #[arg(long, value_name = "DIR")]
    rrd: Option<PathBuf>,
    /// With --rrd: log one camera frame in N (10: 3 Hz, enough to review a landing by, and what
    /// keeps recording within 20 % of the landing's own time).
    #[arg(long, default_value_t = 10, requires = "rrd")]
    rrd_camera_every: u64,
    /// With --rrd: log the camera frames reduced by K (1: full resolution).
    #[arg(long, default_value_t = 1, requires = "rrd")]
    rrd_camera_downscale: u32,
}

/// The recording of run `seed` in the folder `dir` (`--rrd DIR`).
pub fn rrd_path(dir: &std::path::Path, seed: u64) -> PathBuf {
    dir.join(format!("seed-{seed}.rrd"))
}

const CSV_HEADER: &str = "seed,outcome,error_m,offset_east_m,offset_north_m,time_s,touchdown_speed_mps,max_tilt_deg,steps,wind_mps,wind_from_deg,gust_sigma_mps,gps_noise_m,gps_bias_sigma_m,gps_jump_m,gps_jump_at_s,compass_noise_deg,prior_error_m,platform_estimate_error_m,start_distance_m,brightness,image_noise";

fn csv_row(r: &LandingReport, c: &Conditions) -> String {
    let outcome = serde_json::to_value(r.outcome)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default();
    format!(
        "{},{},{:.4},{:.4},{:.4},{:.2},{:.3},{:.2},{},{:.2},{:.1},{:.2},{:.2},{:.2},{:.2},{:.1},{:.2},{:.2},{:.3},{:.2},{:.2},{:.1}",
        r.seed,
        outcome,
        r.error_m,
        r.offset_m[0],
        r.offset_m[1],
        r.time_s,
        r.touchdown_speed_mps,
        r.max_tilt_deg,
        r.steps.len(),
        c.wind_mps,
        c.wind_from_deg,
        c.gust_sigma_mps,
        c.gps_noise_m,
        c.gps_bias_sigma_m,
        c.gps_jump_m,
        c.gps_jump_at_s,
        c.compass_noise_deg,
        c.prior_error_m,
        r.platform_estimate_error_m,
        c.start_distance_m,
        c.brightness,
        c.image_noise,
    )
}

pub fn run(a: &CampaignArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.runs > 0 && a.runs <= 100_000,
        "--runs {}: must be between 1 and 100000",
        a.runs
    );
    let jobs =
        a.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    anyhow::ensure!((1..=256).contains(&jobs), "--jobs {jobs}: must be between 1 and 256");
    let base = AirsideConfig::load(a.config.as_deref()).context("loading the configuration")?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    if let Some(dir) = &a.rrd {
        // A `--rrd` that cannot be a folder is a bad argument, as a `--rrd` file that cannot be
        // written is (README: exit 2).
        std::fs::create_dir_all(dir).with_context(|| {
            airside::exit::Failure::new(
                airside::exit::Status::BadInput,
                format!("--rrd {}: cannot create the folder", dir.display()),
            )
        })?;
        // Fail before flying when the folder cannot take files.
        airside::record::Sink::Save(rrd_path(dir, a.seed_base)).check()?;
    }
    let csv_path = a.out.join("runs.csv");
    let mut csv = std::fs::File::create(&csv_path)
        .with_context(|| format!("creating {}", csv_path.display()))?;
    writeln!(csv, "{CSV_HEADER}")?;
    let timing_path = a.out.join("timing.csv");
    let mut timing = std::fs::File::create(&timing_path)
        .with_context(|| format!("creating {}", timing_path.display()))?;
    writeln!(timing, "seed,wall_ms,sim_s")?;

    let bar = indicatif::ProgressBar::new(a.runs);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} landings  {msg}  [{elapsed_precise}, eta {eta}]",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let started = std::time::Instant::now();
    let next = AtomicU64::new(0);
    let (tx, rx) = mpsc::channel::<anyhow::Result<(LandingReport, Conditions, f64)>>();
    let mut reports = Vec::new();
    let mut rows = Vec::new();
    // Simulated and wall seconds summed over the runs: the speed of one job (one core).
    let (mut sim_s, mut run_wall_s) = (0.0, 0.0);
    std::thread::scope(|scope| -> anyhow::Result<()> {
        for _ in 0..jobs {
            let tx = tx.clone();
            let next = &next;
            let base = &base;
            scope.spawn(move || {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= a.runs {
                        break;
                    }
                    let t0 = std::time::Instant::now();
                    let (run, cond) = draw_run(base, a.profile, a.seed_base + k);
                    let report = match &a.rrd {
                        None => Ok(run_landing(&run, |_| {})),
                        Some(dir) => crate::cmd_land::record_landing(
                            &run,
                            &rrd_path(dir, run.seed),
                            a.rrd_camera_every,
                            a.rrd_camera_downscale,
                        ),
                    };
                    let item = report.map(|r| (r, cond, t0.elapsed().as_secs_f64() * 1e3));
                    if tx.send(item).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        for item in rx {
            let (report, cond, wall_ms) = item?;
            let row = csv_row(&report, &cond);
            writeln!(csv, "{row}")?;
            csv.flush()?;
            writeln!(timing, "{},{wall_ms:.0},{:.3}", report.seed, report.sim_time_s)?;
            timing.flush()?;
            rows.push((report.seed, row));
            sim_s += report.sim_time_s;
            run_wall_s += wall_ms / 1e3;
            reports.push(report);
            let s = summarise(&reports);
            write_summary(&a.out, &s, a)?;
            write_timing(&a.out, started.elapsed().as_secs_f64(), sim_s, run_wall_s, jobs)?;
            bar.set_message(format!(
                "landed {}/{}  mean {:.3} m  max {:.3} m",
                s.landed, s.runs, s.mean_error_m, s.max_error_m
            ));
            bar.inc(1);
        }
        Ok(())
    })?;
    bar.finish();
    reports.sort_by_key(|r| r.seed);
    rows.sort_by_key(|(seed, _)| *seed);
    let mut sorted = format!("{CSV_HEADER}\n");
    for (_, row) in &rows {
        sorted.push_str(row);
        sorted.push('\n');
    }
    write_atomically(&csv_path, &sorted)?;
    let s = summarise(&reports);
    let wall = started.elapsed().as_secs_f64();
    let speed = sim_s / run_wall_s;
    write_summary(&a.out, &s, a)?;
    write_timing(&a.out, wall, sim_s, run_wall_s, jobs)?;
    let png = a.out.join("scatter.png");
    scatter_png(&reports, 600)
        .save(&png)
        .map_err(|e| airside::exit::Failure::io(format!("writing {}: {e}", png.display())))?;

    println!();
    println!(
        "{} landings, profile {:?}, seeds {}..{}, {:.1} s on {} jobs",
        s.runs,
        a.profile,
        a.seed_base,
        a.seed_base + a.runs - 1,
        wall,
        jobs
    );
    println!(
        "  outcome      landed {}  aborted {}  crashed {}  timed out {}",
        s.landed, s.aborted, s.crashed, s.timed_out
    );
    println!(
        "  error        mean {:.3} m  median {:.3} m  p95 {:.3} m  max {:.3} m",
        s.mean_error_m, s.median_error_m, s.p95_error_m, s.max_error_m
    );
    println!("  within 0.5 m {}/{}", s.within_0_5m, s.runs);
    println!(
        "  touchdown    mean {:.2} m/s  max {:.2} m/s",
        s.mean_touchdown_speed_mps, s.max_touchdown_speed_mps
    );
    println!("  time to land mean {:.1} s", s.mean_time_s);
    println!("  speed        {speed:.1}x real time per job (simulated s / wall s of its runs)");
    println!(
        "  platform estimate (world frame, at the end) mean {:.3} m  max {:.3} m",
        s.mean_platform_estimate_error_m, s.max_platform_estimate_error_m
    );
    println!("  paper (Hermansson et al.): mean 0.34 m over 15 landings, 14 within 0.5 m");
    println!(
        "  written: {}, {}, {} (timing: {}, {})",
        csv_path.display(),
        a.out.join("summary.json").display(),
        png.display(),
        timing_path.display(),
        a.out.join("timing.json").display()
    );
    if let Some(dir) = &a.rrd {
        println!(
            "  recordings: {}",
            rrd_path(dir, a.seed_base).with_file_name("seed-*.rrd").display()
        );
    }
    Ok(())
}

fn write_summary(
    dir: &std::path::Path,
    s: &airside::campaign::Summary,
    a: &CampaignArgs,
) -> anyhow::Result<()> {
    let mut v = serde_json::to_value(s)?;
    if let Some(m) = v.as_object_mut() {
        m.insert("profile".into(), serde_json::to_value(a.profile)?);
        m.insert("seed_base".into(), a.seed_base.into());
    }
    write_atomically(&dir.join("summary.json"), &serde_json::to_string_pretty(&v)?)
}

/// `timing.json`: the campaign's wall time and the speed of one job (simulated seconds over the
/// wall seconds of its runs), apart from the results because they depend on the machine.
fn write_timing(
    dir: &std::path::Path,
    wall_s: f64,
    sim_s: f64,
    run_wall_s: f64,
    jobs: usize,
) -> anyhow::Result<()> {
    let v = serde_json::json!({
        "wall_s": wall_s,
        "jobs": jobs,
        "simulated_s": sim_s,
        "run_wall_s": run_wall_s,
        "realtime_per_job": sim_s / run_wall_s,
    });
    write_atomically(&dir.join("timing.json"), &serde_json::to_string_pretty(&v)?)
}

/// Write then rename, so a reader never sees half a file.
fn write_atomically(path: &std::path::Path, text: &str) -> anyhow::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use airside::mission::Outcome;

    fn report(outcome: Outcome, error_m: f64) -> LandingReport {
        LandingReport {
            seed: 7,
            outcome,
            error_m,
            time_s: 31.5,
            touchdown_speed_mps: f64::NAN,
            max_tilt_deg: 4.0,
            steps: Vec::new(),
            offset_m: [0.1, -0.2],
            prior_error_m: 1.5,
            platform_estimate_error_m: 0.3,
            sim_time_s: 40.0,
        }
    }

    /// Every row of `runs.csv` has as many fields as its header, whatever the outcome (NaN
    /// fields included), and the header names each column once.
    #[test]
    fn rows_have_as_many_fields_as_the_header() {
        let header: Vec<&str> = CSV_HEADER.split(',').collect();
        let unique: std::collections::BTreeSet<&str> = header.iter().copied().collect();
        assert_eq!(unique.len(), header.len(), "a column named twice");
        let base = AirsideConfig::defaults().unwrap();
        for (profile, seed) in [(Profile::Default, 1), (Profile::Windy, 2), (Profile::Calm, 3)] {
            let (_, cond) = draw_run(&base, profile, seed);
            for (outcome, e) in [
                (Outcome::Landed, 0.05),
                (Outcome::Crashed, 1.2),
                (Outcome::Aborted, f64::NAN),
                (Outcome::TimedOut, f64::NAN),
            ] {
                let row = csv_row(&report(outcome, e), &cond);
                assert_eq!(row.split(',').count(), header.len(), "{profile:?} {outcome:?}: {row}");
            }
        }
    }
}
