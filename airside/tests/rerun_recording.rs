//! Rerun recordings of `airside land --rrd F`: the file passes `rerun rrd verify` (the Python
//! rerun-sdk's reader, the viewer's), every entity path the README documents is in it with
//! data, and a run killed midway leaves a readable prefix. These need the `rerun` command of the
//! Python rerun-sdk (scripts/setup.sh installs it) and run when `HELILAND_RERUN_TESTS=1`, which
//! scripts/test.sh sets. The bad-input checks need nothing and always run.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

fn enabled() -> bool {
    if std::env::var("HELILAND_RERUN_TESTS").is_ok_and(|v| v == "1") {
        return true;
    }
    eprintln!("skipped: set HELILAND_RERUN_TESTS=1 (after scripts/setup.sh) to run");
    false
}

fn airside() -> Command {
    Command::new(env!("CARGO_BIN_EXE_airside"))
}

fn rerun() -> Command {
    let mut c = Command::new("rerun");
    // No first-run analytics banner in test logs.
    c.env("RERUN_ANALYTICS", "0");
    c
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("heliland-rrd-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `rerun rrd verify`; `footer: false` accepts a file whose writer never finished (killed).
fn verify(path: &Path, footer: bool) -> std::process::Output {
    let mut c = rerun();
    c.args(["rrd", "verify"]);
    if !footer {
        c.args(["--check-footers", "false"]);
    }
    c.arg(path).output().expect("the rerun command (rerun-sdk)")
}

/// Rows per entity path, from `rerun rrd print`'s summary lines
/// (`Chunk(..) with N rows (..) - /entity/path - data columns: [..]`).
fn rows_per_entity(path: &Path) -> HashMap<String, u64> {
    let out = rerun().args(["rrd", "print"]).arg(path).output().unwrap();
    assert!(out.status.success(), "rrd print: {}", String::from_utf8_lossy(&out.stderr));
    let mut rows = HashMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let Some(rest) = line.strip_prefix("Chunk(") else { continue };
        let Some((_, after)) = rest.split_once(" with ") else { continue };
        let Some((n, after)) = after.split_once(" rows") else { continue };
        let Some((_, after)) = after.split_once(" - /") else { continue };
        let Some((entity, _)) = after.split_once(" - ") else { continue };
        *rows.entry(entity.to_string()).or_default() += n.trim().parse::<u64>().unwrap_or(0);
    }
    rows
}

#[test]
fn a_recorded_landing_verifies_and_has_every_documented_entity() {
    if !enabled() {
        return;
    }
    let dir = temp_dir("land");
    let rrd = dir.join("land.rrd");
    let t0 = std::time::Instant::now();
    let out = airside()
        .args(["land", "--seed", "1", "--profile", "calm", "--json", "--rrd"])
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(out.status.success(), "land: {}", String::from_utf8_lossy(&out.stderr));
    eprintln!("landing with --rrd: {:.1} s wall", t0.elapsed().as_secs_f64());
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["outcome"], "landed", "{report}");

    let v = verify(&rrd, true);
    assert!(v.status.success(), "rrd verify: {}", String::from_utf8_lossy(&v.stderr));

    let rows = rows_per_entity(&rrd);
    let missing: Vec<&str> = recorder::paths::ALL
        .iter()
        .copied()
        .filter(|p| rows.get(*p).copied().unwrap_or(0) == 0)
        .collect();
    assert!(missing.is_empty(), "entities without data: {missing:?}; found {rows:?}");
    // Telemetry at 50 Hz of vehicle time: the pose has a row per sample.
    let time_s = report["sim_time_s"].as_f64().unwrap();
    let poses = rows[recorder::paths::HELI] as f64;
    assert!(poses > 40.0 * time_s, "{poses} poses in {time_s} s");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_killed_landing_leaves_a_readable_prefix() {
    if !enabled() {
        return;
    }
    let dir = temp_dir("killed");
    let rrd = dir.join("killed.rrd");
    let mut child = airside()
        .args(["land", "--seed", "1", "--profile", "calm", "--rrd"])
        .arg(&rrd)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Long enough for several batches to reach the file, short of the landing's end.
    std::thread::sleep(Duration::from_secs(3));
    child.kill().unwrap(); // SIGKILL: no handler runs.
    child.wait().unwrap();
    let size = std::fs::metadata(&rrd).map(|m| m.len()).unwrap_or(0);
    assert!(size > 10_000, "only {size} bytes written before the kill");
    // No footer (nothing ran to write it), but every chunk before the kill is readable.
    let v = verify(&rrd, false);
    assert!(v.status.success(), "rrd verify of the prefix: {}", String::from_utf8_lossy(&v.stderr));
    let rows = rows_per_entity(&rrd);
    assert!(rows.get(recorder::paths::HELI).is_some_and(|n| *n > 0), "{rows:?}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_unwritable_rrd_path_exits_2_naming_it() {
    let out = airside()
        .args(["land", "--seed", "1", "--rrd", "/nonexistent-heliland-dir/x.rrd"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent-heliland-dir/x.rrd"), "{err}");
}

#[test]
fn a_campaign_rrd_folder_that_cannot_be_made_exits_2_naming_it() {
    let dir = temp_dir("campaign-bad");
    let file = dir.join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let out = airside()
        .args(["campaign", "--runs", "1", "--out"])
        .arg(dir.join("out"))
        .arg("--rrd")
        .arg(file.join("sub"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("a-file/sub"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
