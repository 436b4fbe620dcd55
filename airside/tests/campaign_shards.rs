//! Sharded campaigns without a cluster: shards flown apart and merged give the one-machine
//! campaign's files byte for byte, a shard cut off in the middle of a record resumes without
//! flying its finished runs again, and bad shard arguments and bad merges are refused with exit
//! status 2 and a message naming what is wrong. (The same through a real Slurm instance:
//! `slurm_campaign.rs`.)

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn airside(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_airside")).args(args).output().unwrap()
}

fn ok(args: &[&str]) -> String {
    let out = airside(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn refused(args: &[&str], needles: &[&str]) {
    let out = airside(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: expected `{n}` in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("airside-shards-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The files a campaign's seeds decide.
const OUTPUTS: [&str; 4] = ["runs.csv", "summary.json", "scatter.png", "reports.cbor"];

#[test]
fn merged_shards_are_the_one_machine_campaign_byte_for_byte_and_a_cut_shard_resumes() {
    let root = tmp("merge");
    let (one, a, b, merged) = (root.join("one"), root.join("a"), root.join("b"), root.join("m"));
    let common = ["campaign", "--runs", "3", "--seed-base", "1000"];
    fn with<'a>(common: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
        [common, extra].concat()
    }
    ok(&with(&common, &["--jobs", "2", "--out", s(&one)]));
    ok(&with(&common, &["--jobs", "1", "--shard", "1/2", "--out", s(&a)]));
    ok(&with(&common, &["--jobs", "1", "--shard", "2/2", "--out", s(&b)]));

    // Shard 1/2 (seeds 1000 and 1002) killed while writing its second run's record.
    let reports = a.join("reports.cbor");
    let whole = std::fs::read(&reports).unwrap();
    let shard = airside::shard::read_reports(&a).unwrap();
    assert_eq!(shard.records.len(), 2);
    std::fs::write(&reports, &whole[..whole.len() - 25]).unwrap();
    let cut = airside::shard::read_reports(&a).unwrap();
    assert!(cut.partial_tail && cut.records.len() == 1);
    let status = airside(&["campaign", "status", s(&a), s(&b)]);
    assert_eq!(status.status.code(), Some(1), "an unfinished shard: exit 1");
    let text = String::from_utf8_lossy(&status.stdout);
    assert!(text.contains("1/2 runs") && text.contains("killed"), "{text}");
    refused(
        &["campaign", "merge", s(&a), s(&b), "--out", s(&merged)],
        &["1 of 3 runs are missing", "shard 1/2", "has 1 of 2 runs"],
    );
    // Resumed: it flies only the run it lost.
    let log = ok(&with(&common, &["--jobs", "1", "--shard", "1/2", "--resume", "--out", s(&a)]));
    assert!(log.contains("1 of 2 runs already done, 1 to fly"), "{log}");
    assert_eq!(std::fs::read(&reports).unwrap(), whole, "the resumed shard's reports");
    let timing = std::fs::read_to_string(a.join("timing.csv")).unwrap();
    assert_eq!(timing.lines().count(), 1 + 2 + 1, "header, two runs, one again: {timing}");

    let status = airside(&["campaign", "status", s(&b), s(&a)]);
    assert!(status.status.success());
    let text = String::from_utf8_lossy(&status.stdout);
    assert!(text.contains("done         3/3") && text.contains("2 of 2 finished"), "{text}");

    ok(&["campaign", "merge", s(&b), s(&a), "--out", s(&merged)]);
    for f in OUTPUTS {
        let (x, y) = (std::fs::read(one.join(f)).unwrap(), std::fs::read(merged.join(f)).unwrap());
        assert!(x == y, "{f} differs between the one-machine and the merged campaign");
    }
    let csv = std::fs::read_to_string(merged.join("runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");

    // Merging what is not one campaign, or runs twice.
    refused(&["campaign", "merge", s(&a), s(&a), s(&b), "--out", s(&merged)], &["given twice"]);
    refused(&["campaign", "merge", s(&a), s(&one), "--out", s(&merged)], &["overlap"]);
    refused(&["campaign", "merge", s(&a), s(&b), "--out", s(&a)], &["is one of the shards"]);
    refused(
        &["campaign", "merge", s(&root.join("nothing")), "--out", s(&merged)],
        &["nothing", "reports.cbor"],
    );
    let other = root.join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(root.join("o.toml"), "[wind]\ngust_tau_s = 3.5\n").unwrap();
    ok(&[
        "campaign",
        "--runs",
        "3",
        "--seed-base",
        "1000",
        "--shard",
        "2/2",
        "--config",
        s(&root.join("o.toml")),
        "--out",
        s(&other),
    ]);
    refused(
        &["campaign", "merge", s(&a), s(&other), "--out", s(&merged)],
        &["not of one campaign", "configuration line"],
    );
    // A resume of another campaign's folder is refused, and the folder left as it was.
    let before = std::fs::read(other.join("reports.cbor")).unwrap();
    refused(
        &[
            "campaign",
            "--runs",
            "3",
            "--seed-base",
            "1000",
            "--shard",
            "2/2",
            "--resume",
            "--out",
            s(&other),
        ],
        &["holds another campaign", "configuration line"],
    );
    assert_eq!(std::fs::read(other.join("reports.cbor")).unwrap(), before);
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn bad_shard_arguments_exit_2_naming_the_argument() {
    for bad in ["0/3", "4/3", "1/0", "0/0", "x", "1/", "2/3/4", "-1/3", "1/2000000"] {
        let arg = format!("--shard={bad}");
        refused(&["campaign", "--runs", "3", &arg, "--dry-run"], &["--shard", bad]);
    }
    refused(
        &["campaign", "--runs", "3", "--shard", "5/5", "--dry-run"],
        &["--shard 5/5", "3 runs"],
    );
    refused(
        &["campaign", "--runs", "3", "--seed-base", "18446744073709551614", "--dry-run"],
        &["--seed-base"],
    );
    refused(&["campaign", "status", "/nonexistent/x", "--window-s", "0"], &["--window-s"]);
    refused(&["campaign", "merge", "--out", "/tmp/x"], &["<DIR>"]);
    let text =
        ok(&["campaign", "--runs", "10", "--shard", "3/4", "--dry-run", "--out", "/nonexistent/d"]);
    assert!(text.contains("would fly 2 of 10 runs (shard 3/4)"), "{text}");
    assert!(!Path::new("/nonexistent/d").exists());
}
