//! `airside campaign`: a Monte Carlo set of landings; `--rrd DIR` records each run into
//! `DIR/seed-<SEED>.rrd`. Results are written as runs finish (a row of `runs.csv` each,
//! `summary.json` rewritten), so an interrupted campaign keeps what it did.
//!
//! `runs.csv` and `summary.json` hold only what the seeds decide: at the end `runs.csv` is
//! rewritten in seed order, so the same campaign gives the same bytes whatever `--jobs` and the
//! machine's speed. How long the runs took goes to `timing.csv` and `timing.json`.
//!
//! `--shard K/N` flies only shard K's runs (see [`airside::shard`]), and every run's whole report
//! goes to `reports.cbor`, from which `--resume` goes on after a kill and `airside campaign
//! merge` (`cmd_campaign_merge`) writes the merged campaign with [`write_outputs`], the same
//! function that writes one machine's.

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;

use airside::campaign::{Conditions, Profile, draw_run, summarise};
use airside::config::AirsideConfig;
use airside::mission::{LandingReport, run_landing};
use airside::shard::{CampaignId, Header, REPORTS_FILE, ReportsWriter, RunRecord, Shard};
use anyhow::Context;

use crate::cmd_campaign_output::{
    csv_row, csv_text, print_summary, write_outputs, write_summary, write_timing,
};
use clap::{Args, Subcommand};

/// `airside campaign`: fly a campaign (or one shard of it), or merge shards, or follow them.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct CampaignCli {
    #[command(subcommand)]
    pub action: Option<CampaignAction>,
    #[command(flatten)]
    pub fly: CampaignArgs,
}

#[derive(Debug, Subcommand)]
pub enum CampaignAction {
    /// Combine shard folders into the runs.csv, summary.json and scatter.png one machine writes.
    Merge(crate::cmd_campaign_merge::MergeArgs),
    /// Progress of a campaign's shards as they run: landed so far, rate, time left.
    Status(crate::cmd_campaign_status::StatusArgs),
}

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
    /// Fly only shard K of N (K from 1 to N): the runs k (seed S + k) with k mod N = K - 1, the
    /// same runs whichever machine flies them. `airside campaign merge` joins the shards.
    #[arg(long, value_name = "K/N")]
    shard: Option<Shard>,
    /// Keep the runs already in DIR/reports.cbor (same campaign and shard) and fly only the
    /// others: a killed or interrupted campaign goes on where it stopped.
    #[arg(long)]
    resume: bool,
    /// Fly a helicopter whose parameters (mass, inertia, drag, the stabiliser's time constant,
    /// rotor lag, servo delay, the camera's rate and latency) are each drawn uniformly within
    /// this fraction around the configured ones, per run; the flight stack keeps the configured
    /// model. 0.2: +-20 %.
    #[arg(long, default_value_t = 0.0, value_name = "FRACTION",
          value_parser = airside::campaign::parse_model_spread)]
    model_spread: f64,
    /// Check the arguments and the configuration, say what would be flown, and fly nothing.
    #[arg(long)]
    dry_run: bool,
}

/// The recording of run `seed` in the folder `dir` (`--rrd DIR`).
pub fn rrd_path(dir: &std::path::Path, seed: u64) -> PathBuf {
    dir.join(format!("seed-{seed}.rrd"))
}

pub fn run(a: &CampaignArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.runs > 0 && a.runs <= 100_000,
        "--runs {}: must be between 1 and 100000",
        a.runs
    );
    anyhow::ensure!(
        a.seed_base.checked_add(a.runs).is_some(),
        "--seed-base {}: the seeds of {} runs would pass 2^64",
        a.seed_base,
        a.runs
    );
    let shard = a.shard.unwrap_or(Shard::WHOLE);
    anyhow::ensure!(
        shard.len(a.runs) > 0,
        "--shard {shard}: a campaign of {} runs has only {} shards with runs",
        a.runs,
        a.runs
    );
    let jobs =
        a.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    anyhow::ensure!((1..=256).contains(&jobs), "--jobs {jobs}: must be between 1 and 256");
    let (base, config_toml) =
        AirsideConfig::load_resolved(a.config.as_deref()).context("loading the configuration")?;
    let campaign = CampaignId {
        profile: a.profile,
        seed_base: a.seed_base,
        runs: a.runs,
        config_toml,
        airside_version: env!("CARGO_PKG_VERSION").to_string(),
        model_spread: a.model_spread,
    };
    if a.dry_run {
        println!(
            "would fly {} of {} runs (shard {shard}), profile {}, seeds from {}, into {}",
            shard.len(a.runs),
            a.runs,
            a.profile,
            a.seed_base + shard.index() - 1,
            a.out.display()
        );
        return Ok(());
    }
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
        recorder::Sink::Save(rrd_path(dir, a.seed_base)).check()?;
    }
    let (mut reports_file, kept) =
        ReportsWriter::open(&a.out, &Header::new(campaign.clone(), shard), a.resume)?;
    let mut records = kept;
    records.sort_by_key(|r| r.report.seed);
    let done: std::collections::HashSet<u64> = records.iter().map(|r| r.report.seed).collect();
    let todo: Vec<u64> =
        shard.runs(a.runs).map(|k| a.seed_base + k).filter(|s| !done.contains(s)).collect();
    if a.resume && !records.is_empty() {
        println!(
            "resuming {}: {} of {} runs already done, {} to fly",
            a.out.display(),
            records.len(),
            shard.len(a.runs),
            todo.len()
        );
    }

    let csv_path = a.out.join("runs.csv");
    let mut csv = std::fs::File::create(&csv_path)
        .with_context(|| format!("creating {}", csv_path.display()))?;
    write!(csv, "{}", csv_text(&records))?;
    let timing_path = a.out.join("timing.csv");
    // A resumed campaign keeps the timing of the runs it keeps.
    let timing_exists = a.resume && timing_path.exists();
    let mut timing = std::fs::OpenOptions::new()
        .create(true)
        .append(timing_exists)
        .write(true)
        .truncate(!timing_exists)
        .open(&timing_path)
        .with_context(|| format!("creating {}", timing_path.display()))?;
    if !timing_exists {
        writeln!(timing, "seed,wall_ms,sim_s,finished_unix_s")?;
    }

    let bar = indicatif::ProgressBar::new(shard.len(a.runs));
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} landings  {msg}  [{elapsed_precise}, eta {eta}]",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_position(records.len() as u64);
    let started = std::time::Instant::now();
    let next = AtomicU64::new(0);
    let (tx, rx) = mpsc::channel::<anyhow::Result<(LandingReport, Conditions, f64)>>();
    let mut reports: Vec<LandingReport> = records.iter().map(|r| r.report.clone()).collect();
    // Simulated and wall seconds summed over the runs: the speed of one job (one core).
    let (mut sim_s, mut run_wall_s) = (0.0, 0.0);
    std::thread::scope(|scope| -> anyhow::Result<()> {
        for _ in 0..jobs {
            let tx = tx.clone();
            let next = &next;
            let base = &base;
            let todo = &todo;
            scope.spawn(move || {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&seed) = usize::try_from(k).ok().and_then(|k| todo.get(k)) else {
                        break;
                    };
                    let t0 = std::time::Instant::now();
                    let (run, cond) = draw_run(base, a.profile, seed, a.model_spread);
                    let report = match &a.rrd {
                        None => Ok(run_landing(&run, |_, _| {})),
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
            let (report, conditions, wall_ms) = item?;
            let record = RunRecord { report, conditions };
            // The report first: a run whose record is whole is done, whatever follows.
            reports_file.append(&record)?;
            writeln!(csv, "{}", csv_row(&record.report, &record.conditions))?;
            csv.flush()?;
            let finished = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(f64::NAN, |d| d.as_secs_f64());
            writeln!(
                timing,
                "{},{wall_ms:.0},{:.3},{finished:.3}",
                record.report.seed, record.report.sim_time_s
            )?;
            timing.flush()?;
            sim_s += record.report.sim_time_s;
            run_wall_s += wall_ms / 1e3;
            reports.push(record.report.clone());
            records.push(record);
            let s = summarise(&reports);
            write_summary(&a.out, &s, &campaign, shard)?;
            let flown = records.len() - done.len();
            write_timing(&a.out, started.elapsed().as_secs_f64(), flown, sim_s, run_wall_s, jobs)?;
            bar.set_message(format!(
                "landed {}/{}  mean {:.3} m  max {:.3} m",
                s.landed, s.runs, s.mean_error_m, s.max_error_m
            ));
            bar.inc(1);
        }
        Ok(())
    })?;
    bar.finish();
    records.sort_by_key(|r| r.report.seed);
    let s = write_outputs(&a.out, &records, &campaign, shard)?;
    let wall = started.elapsed().as_secs_f64();
    let speed = sim_s / run_wall_s;
    write_timing(&a.out, wall, todo.len(), sim_s, run_wall_s, jobs)?;

    println!();
    let which = if shard.is_whole() {
        String::new()
    } else {
        format!("shard {shard} ({} of {} runs), ", shard.len(a.runs), a.runs)
    };
    println!(
        "{} landings, profile {:?}, {which}seeds {}..{}, {:.1} s on {} jobs",
        s.runs,
        a.profile,
        a.seed_base,
        a.seed_base + a.runs - 1,
        wall,
        jobs
    );
    print_summary(&s, Some(speed));
    println!(
        "  written: {}, {}, {}, {} (timing: {}, {})",
        csv_path.display(),
        a.out.join("summary.json").display(),
        a.out.join("scatter.png").display(),
        a.out.join(REPORTS_FILE).display(),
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
