//! What a campaign writes: `runs.csv` (one row per run, in seed order), `summary.json`,
//! `timing.csv` / `timing.json`, the scatter plot, and the summary printed at the end. One
//! machine's campaign (`cmd_campaign`) and a merge of shards (`cmd_campaign_merge`) both write
//! through [`write_outputs`], so their files are the same bytes.

use std::path::PathBuf;

use airside::campaign::{Conditions, Summary, scatter_png, summarise};
use airside::mission::LandingReport;
use airside::shard::{CampaignId, Header, REPORTS_FILE, RunRecord, Shard};
use anyhow::Context;

const CSV_HEADER: &str = "seed,outcome,error_m,offset_east_m,offset_north_m,time_s,touchdown_speed_mps,max_tilt_deg,steps,wind_mps,wind_from_deg,gust_sigma_mps,gps_noise_m,gps_bias_sigma_m,gps_jump_m,gps_jump_at_s,compass_noise_deg,prior_error_m,platform_estimate_error_m,start_distance_m,brightness,image_noise,go_arounds,final_start_error_m,contact_error_m,estimate_error_m,reference_offset_m,tracking_error_m,slide_m,mass_scale,inertia_scale,drag_scale,attitude_tau_scale,rotor_lag_scale,servo_delay_scale,camera_rate_scale,camera_latency_scale,deck_error_m,deck_touchdown_vertical_mps,deck_touchdown_horizontal_mps,deck_slide_m,slid,tipped,truck_speed_mps,truck_brake_at_s,deck_height_m,sea_state,significant_height_m,peak_period_s,ship_speed_mps,wave_heading_deg,lock,lock_reason,touchdown_deck_tilt_deg";

pub fn csv_row(r: &LandingReport, c: &Conditions) -> String {
    let outcome = serde_json::to_value(r.outcome)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default();
    let b = &r.budget;
    let m = &c.model;
    format!(
        "{},{},{:.4},{:.4},{:.4},{:.2},{:.3},{:.2},{},{:.2},{:.1},{:.2},{:.2},{:.2},{:.2},{:.1},{:.2},{:.2},{:.3},{:.2},{:.2},{:.1},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{:.4},{:.3},{:.3},{:.4},{},{},{:.2},{:.1},{:.2},{},{:.2},{:.1},{:.2},{:.1},{},{},{:.2}",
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
        r.go_arounds,
        b.final_start_m,
        b.contact_m,
        b.estimate_error_m,
        b.reference_offset_m,
        b.tracking_m,
        b.slide_m,
        m.factors().map(|f| format!("{f:.3}")).join(","),
        // The deck's columns come last, so readers of the older columns keep working.
        r.deck.error_m,
        r.deck.touchdown_vertical_mps,
        r.deck.touchdown_horizontal_mps,
        r.deck.slide_m,
        u8::from(r.deck.slid),
        u8::from(r.deck.tipped),
        c.truck.speed_mps,
        c.truck.brake_at_s,
        c.truck.deck_height_m,
        // The ship's columns after the truck's, for the same reason.
        c.ship.sea_state,
        c.ship.hs_m,
        c.ship.tp_s,
        c.ship.speed_mps,
        c.ship.wave_heading_deg,
        r.deck.lock.words().0,
        r.deck.lock.words().1,
        r.deck.touchdown_tilt_deg,
    )
}

/// The statistics lines of a campaign's report (the one-machine run and the merge print them),
/// with the speed of one job if known.
pub fn print_summary(s: &Summary, speed: Option<f64>) {
    println!(
        "  outcome      landed {}  aborted {}  held {}  crashed {}  timed out {}  go-arounds {} (in {} runs)",
        s.landed, s.aborted, s.held, s.crashed, s.timed_out, s.go_arounds, s.runs_with_go_around
    );
    println!(
        "  error        mean {:.3} m  median {:.3} m  p95 {:.3} m  p99 {:.3} m  max {:.3} m",
        s.mean_error_m, s.median_error_m, s.p95_error_m, s.p99_error_m, s.max_error_m
    );
    println!("  within 0.5 m {}/{}", s.within_0_5m, s.runs);
    println!(
        "  touchdown    mean {:.2} m/s  max {:.2} m/s",
        s.mean_touchdown_speed_mps, s.max_touchdown_speed_mps
    );
    println!("  time to land mean {:.1} s", s.mean_time_s);
    if let Some(speed) = speed {
        println!("  speed        {speed:.1}x real time per job (simulated s / wall s of its runs)");
    }
    println!(
        "  platform estimate (world frame, at the end) mean {:.3} m  max {:.3} m",
        s.mean_platform_estimate_error_m, s.max_platform_estimate_error_m
    );
    println!("  paper (Hermansson et al.): mean 0.34 m over 15 landings, 14 within 0.5 m");
}

/// `runs.csv` of these records, in the order given.
pub fn csv_text(records: &[RunRecord]) -> String {
    let mut text = format!("{CSV_HEADER}\n");
    for r in records {
        text.push_str(&csv_row(&r.report, &r.conditions));
        text.push('\n');
    }
    text
}

/// Writes what the seeds decide of a campaign or shard from its records (in seed order):
/// `runs.csv`, `summary.json`, `scatter.png` and `reports.cbor` (rewritten in seed order). The one
/// function behind a one-machine campaign's files and a merged one's, so both are the same bytes.
pub fn write_outputs(
    dir: &std::path::Path,
    records: &[RunRecord],
    campaign: &CampaignId,
    shard: Shard,
) -> anyhow::Result<Summary> {
    write_atomically(&dir.join("runs.csv"), csv_text(records).as_bytes())?;
    let reports: Vec<LandingReport> = records.iter().map(|r| r.report.clone()).collect();
    let s = summarise(&reports);
    write_summary(dir, &s, campaign, shard)?;
    let png = dir.join("scatter.png");
    scatter_png(&reports, 600)
        .save(&png)
        .map_err(|e| airside::exit::Failure::io(format!("writing {}: {e}", png.display())))?;
    let path = dir.join(REPORTS_FILE);
    let bytes =
        airside::shard::encode_reports(&path, &Header::new(campaign.clone(), shard), records)?;
    write_atomically(&path, &bytes)?;
    Ok(s)
}

pub fn write_summary(
    dir: &std::path::Path,
    s: &Summary,
    campaign: &CampaignId,
    shard: Shard,
) -> anyhow::Result<()> {
    let mut v = serde_json::to_value(s)?;
    if let Some(m) = v.as_object_mut() {
        m.insert("profile".into(), serde_json::to_value(campaign.profile)?);
        m.insert("seed_base".into(), campaign.seed_base.into());
        if !shard.is_whole() {
            m.insert("shard".into(), shard.to_string().into());
        }
    }
    write_atomically(&dir.join("summary.json"), serde_json::to_string_pretty(&v)?.as_bytes())
}

/// `timing.json`: the campaign's wall time and the speed of one job (simulated seconds over the
/// wall seconds of its runs), apart from the results because they depend on the machine. Of this
/// process's runs only (`runs_flown`; a resumed campaign kept the others).
pub fn write_timing(
    dir: &std::path::Path,
    wall_s: f64,
    flown: usize,
    sim_s: f64,
    run_wall_s: f64,
    jobs: usize,
) -> anyhow::Result<()> {
    let v = serde_json::json!({
        "wall_s": wall_s,
        "runs_flown": flown,
        "jobs": jobs,
        "simulated_s": sim_s,
        "run_wall_s": run_wall_s,
        "realtime_per_job": sim_s / run_wall_s,
    });
    write_atomically(&dir.join("timing.json"), serde_json::to_string_pretty(&v)?.as_bytes())
}

/// Write then rename, so a reader never sees half a file.
pub fn write_atomically(path: &std::path::Path, text: &[u8]) -> anyhow::Result<()> {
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
    use airside::campaign::{Profile, draw_run};
    use airside::config::AirsideConfig;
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
            go_arounds: 1,
            budget: airside::mission::ErrorBudget::default(),
            deck: airside::mission::DeckScore::default(),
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
        for (profile, seed) in [
            (Profile::Default, 1),
            (Profile::Windy, 2),
            (Profile::Calm, 3),
            (Profile::Truck, 4),
            (Profile::TruckFast, 5),
            (Profile::Ship, 6),
            (Profile::ShipSs5, 7),
        ] {
            let (_, cond) = draw_run(&base, profile, seed, 0.2);
            for (outcome, e) in [
                (Outcome::Landed, 0.05),
                (Outcome::Crashed, 1.2),
                (Outcome::Aborted, f64::NAN),
                (Outcome::Held, f64::NAN),
                (Outcome::TimedOut, f64::NAN),
            ] {
                let row = csv_row(&report(outcome, e), &cond);
                assert_eq!(row.split(',').count(), header.len(), "{profile:?} {outcome:?}: {row}");
            }
        }
    }
}
