//! `airside campaign status DIR...`: how far a campaign's shards are, read from their files as
//! they grow (`reports.cbor` for what is done, `timing.csv` for when): runs done and their
//! outcomes, per shard and in all, the rate over a recent window and the time left at that rate.
//! It only reads, so it can watch shards that other machines are still writing. Exit status 0
//! when every folder holds a finished shard, 1 when some are not finished (or not started).

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use airside::mission::Outcome;
use airside::shard::{CampaignId, ShardError, ShardReports, read_reports};
use clap::Args;

#[derive(Debug, Args)]
pub struct StatusArgs {
    /// The shards' folders (their --out), or one campaign's.
    #[arg(required = true, value_name = "DIR")]
    dirs: Vec<PathBuf>,
    /// Print nothing: the exit status alone says whether every folder is finished.
    #[arg(long, short)]
    quiet: bool,
    /// The rate is that of the landings finished in the last S seconds.
    #[arg(long, default_value_t = 600.0, value_name = "S")]
    window_s: f64,
}

/// Runs done, by outcome.
#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    done: u64,
    landed: u64,
    aborted: u64,
    held: u64,
    crashed: u64,
    timed_out: u64,
}

impl Tally {
    fn add(&mut self, o: Outcome) {
        self.done += 1;
        match o {
            Outcome::Landed => self.landed += 1,
            Outcome::Aborted => self.aborted += 1,
            Outcome::Held => self.held += 1,
            Outcome::Crashed => self.crashed += 1,
            Outcome::TimedOut => self.timed_out += 1,
        }
    }

    fn outcomes(&self) -> String {
        format!(
            "landed {}  aborted {}  held {}  crashed {}  timed out {}",
            self.landed, self.aborted, self.held, self.crashed, self.timed_out
        )
    }
}

/// One run's timing row: its wall time and when it finished (Unix seconds).
#[derive(Debug, Clone, Copy)]
struct Timing {
    wall_s: f64,
    finished_unix_s: f64,
}

/// `timing.csv` by seed, for the seeds given; rows of other seeds (a run cut off by a kill) and
/// files without the columns are left out.
fn read_timing(dir: &Path, seeds: &BTreeSet<u64>) -> HashMap<u64, Timing> {
    let Ok(text) = std::fs::read_to_string(dir.join("timing.csv")) else {
        return HashMap::new();
    };
    let mut lines = text.lines();
    let cols: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| cols.iter().position(|c| *c == name);
    let (Some(seed_c), Some(wall_c), Some(fin_c)) =
        (col("seed"), col("wall_ms"), col("finished_unix_s"))
    else {
        return HashMap::new();
    };
    let mut out = HashMap::new();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let get = |c: usize| f.get(c).and_then(|v| v.parse::<f64>().ok());
        let seed = f.get(seed_c).and_then(|v| v.parse::<u64>().ok());
        if let (Some(seed), Some(wall_ms), Some(fin)) = (seed, get(wall_c), get(fin_c))
            && seeds.contains(&seed)
        {
            out.insert(seed, Timing { wall_s: wall_ms / 1e3, finished_unix_s: fin });
        }
    }
    out
}

fn duration(s: f64) -> String {
    if !s.is_finite() {
        return "?".into();
    }
    let s = s.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, s % 3600 / 60),
    }
}

/// Prints the status of the folders; `Ok(true)` when every one holds a finished shard.
pub fn run(a: &StatusArgs) -> anyhow::Result<bool> {
    anyhow::ensure!(
        a.window_s.is_finite() && a.window_s > 0.0,
        "--window-s {}: must be a positive number of seconds",
        a.window_s
    );
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(f64::NAN, |d| d.as_secs_f64());
    let mut read: Vec<(&PathBuf, Option<ShardReports>)> = Vec::new();
    for dir in &a.dirs {
        match read_reports(dir) {
            Ok(r) => read.push((dir, Some(r))),
            Err(ShardError::NoHeader { .. }) => read.push((dir, None)),
            Err(ShardError::Io { error, .. }) if error.kind() == std::io::ErrorKind::NotFound => {
                read.push((dir, None));
            }
            Err(e) => return Err(e.into()),
        }
    }
    let headers: Vec<(&PathBuf, &ShardReports)> =
        read.iter().filter_map(|(d, r)| r.as_ref().map(|r| (*d, r))).collect();
    let campaign: Option<&CampaignId> = headers.first().map(|(_, r)| &r.header.campaign);
    if let (Some(c), Some((first, _))) = (campaign, headers.first()) {
        for (dir, r) in &headers[1..] {
            if let Some(what) = c.difference(&r.header.campaign) {
                anyhow::bail!(
                    "{} and {} are not of one campaign: {what}",
                    first.display(),
                    dir.display()
                );
            }
        }
    }
    let all_finished = read.iter().all(|(_, r)| r.as_ref().is_some_and(ShardReports::is_complete));
    if a.quiet {
        return Ok(all_finished);
    }

    let mut total = Tally::default();
    let mut timings: Vec<Timing> = Vec::new();
    let mut finished_shards = 0;
    for (dir, r) in &read {
        let Some(r) = r else {
            println!("{}  no runs recorded yet", dir.display());
            continue;
        };
        let mut t = Tally::default();
        for rec in &r.records {
            t.add(rec.report.outcome);
        }
        let seeds: BTreeSet<u64> = r.records.iter().map(|r| r.report.seed).collect();
        let shard_timing = read_timing(dir, &seeds);
        let last = shard_timing.values().map(|t| t.finished_unix_s).fold(f64::NAN, f64::max);
        let len = r.header.shard.len(r.header.campaign.runs);
        let state = if r.is_complete() {
            finished_shards += 1;
            "finished".to_string()
        } else if r.partial_tail {
            "stopped while writing a run (killed?): resume it".to_string()
        } else if last.is_finite() {
            format!("last run finished {} ago", duration(now - last))
        } else {
            "no run finished yet".to_string()
        };
        println!(
            "{}  shard {}  {}/{len} runs  {}  {state}",
            dir.display(),
            r.header.shard,
            t.done,
            t.outcomes()
        );
        total.done += t.done;
        total.landed += t.landed;
        total.aborted += t.aborted;
        total.held += t.held;
        total.crashed += t.crashed;
        total.timed_out += t.timed_out;
        timings.extend(shard_timing.values());
    }
    let Some(c) = campaign else {
        println!("no shard has recorded a run yet");
        return Ok(false);
    };
    println!(
        "campaign: profile {}, seeds {}..{}, {} runs",
        c.profile,
        c.seed_base,
        c.seed_base + c.runs - 1,
        c.runs
    );
    // Shards no folder has recorded runs of (not started, or not given), when every folder is a
    // cut into the same N.
    let counts: BTreeSet<u64> = headers.iter().map(|(_, r)| r.header.shard.count()).collect();
    if let [n] = counts.iter().copied().collect::<Vec<_>>()[..] {
        let given: BTreeMap<u64, ()> =
            headers.iter().map(|(_, r)| (r.header.shard.index(), ())).collect();
        let absent: Vec<String> =
            (1..=n).filter(|k| !given.contains_key(k)).map(|k| k.to_string()).collect();
        let shown = absent.iter().take(12).cloned().collect::<Vec<_>>().join(", ");
        println!(
            "  shards       {finished_shards} of {n} finished{}",
            if absent.is_empty() {
                String::new()
            } else {
                format!(
                    "; nothing recorded from {} ({shown}{})",
                    if absent.len() > 1 {
                        format!("{} shards", absent.len())
                    } else {
                        "shard".into()
                    },
                    if absent.len() > 12 { ", …" } else { "" }
                )
            }
        );
    }
    println!(
        "  done         {}/{} ({:.1} %)  {}",
        total.done,
        c.runs,
        100.0 * total.done as f64 / c.runs as f64,
        total.outcomes()
    );
    let left = c.runs.saturating_sub(total.done);
    if timings.is_empty() {
        println!("  rate         no timing yet (timing.csv)");
        return Ok(all_finished);
    }
    let start = timings.iter().map(|t| t.finished_unix_s - t.wall_s).fold(f64::INFINITY, f64::min);
    let from = (now - a.window_s).max(start);
    let recent = timings.iter().filter(|t| t.finished_unix_s >= from).count();
    let mean_wall = timings.iter().map(|t| t.wall_s).sum::<f64>() / timings.len() as f64;
    if recent == 0 {
        println!("  rate         no run finished in the last {}", duration(a.window_s));
    } else {
        let rate = recent as f64 / (now - from).max(1e-3);
        let eta = if left == 0 {
            "none left".to_string()
        } else {
            format!("about {} left at this rate", duration(left as f64 / rate))
        };
        println!("  rate         {:.2} runs/s over the last {}; {eta}", rate, duration(now - from));
    }
    println!(
        "  cost         {mean_wall:.2} s of one job per run (mean over {} runs)",
        timings.len()
    );
    Ok(all_finished)
}
