//! `gcs --rerun …` on bad input: exit status 2 with the bad value named, before any window opens
//! (so these need no display).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

fn gcs_fails_with(args: &[&str], needle: &str) {
    let out = Command::new(env!("CARGO_BIN_EXE_gcs")).args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: `{needle}` not in {err}");
}

#[test]
fn an_unknown_mode_is_named() {
    gcs_fails_with(&["--rerun", "stream"], "stream");
}

#[test]
fn a_bad_url_is_named() {
    gcs_fails_with(&["--rerun", "connect", "ftp://example.invalid/x"], "ftp://example.invalid/x");
}

#[test]
fn an_unwritable_file_is_named() {
    gcs_fails_with(
        &["--rerun", "save", "/nonexistent-heliland-dir/s.rrd"],
        "/nonexistent-heliland-dir/s.rrd",
    );
}

#[test]
fn save_without_a_file_is_refused() {
    gcs_fails_with(&["--rerun", "save"], "file name");
}
