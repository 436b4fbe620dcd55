//! The `airside` command's interface: JSON output and errors on bad input.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

fn airside() -> Command {
    Command::new(env!("CARGO_BIN_EXE_airside"))
}

#[test]
fn fly_json_has_the_documented_keys() {
    let out = airside()
        .args(["fly", "--seed", "3", "--duration", "8", "--goto", "2,1,5,90", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for k in [
        "seed",
        "duration_s",
        "final_error_m",
        "hover_rms_horizontal_m",
        "hover_rms_vertical_m",
        "max_tilt_deg",
    ] {
        assert!(v.get(k).is_some(), "missing {k} in {v}");
    }
    assert_eq!(v["seed"], 3);
}

fn fails_with(args: &[&str], config: Option<&str>, needle: &str) {
    let dir =
        std::env::temp_dir().join(format!("airside-cli-{}-{}", std::process::id(), needle.len()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut cmd = airside();
    cmd.args(args);
    if let Some(text) = config {
        let p = dir.join(format!("bad-{}.toml", needle.replace(['.', ' ', '`'], "_")));
        std::fs::write(&p, text).unwrap();
        cmd.arg("--config").arg(&p);
    }
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: expected `{needle}` in: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_config_values_exit_2_naming_the_key() {
    fails_with(&["fly"], Some("[heli]\nmass_kg = -5.0\n"), "heli.mass_kg");
    fails_with(&["fly"], Some("[control.roll]\nkp = nan\n"), "control.roll.kp");
    fails_with(&["fly"], Some("[wind]\nspeed = 3.0\n"), "speed");
    fails_with(&["fly"], Some("[heli\nmass_kg = 1\n"), "config");
    fails_with(&["fly", "--config", "/nonexistent/x.toml"], None, "/nonexistent/x.toml");
}

#[test]
fn bad_arguments_exit_2() {
    fails_with(&["fly", "--goto", "1,2"], None, "expected x,y,z");
    fails_with(&["fly", "--duration=-1"], None, "--duration");
    fails_with(&["fly", "--seed", "abc"], None, "abc");
}
