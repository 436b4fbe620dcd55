//! The `airside` command's interface: JSON output and errors on bad input.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

fn airside() -> Command {
    Command::new(env!("CARGO_BIN_EXE_airside"))
}

#[test]
fn fly_json_has_the_documented_keys() {
    let out = airside()
        .args(["fly", "--seed", "3", "--duration", "15", "--goto", "2,1,5,90", "--json"])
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
        "plan_completed",
    ] {
        assert!(v.get(k).is_some(), "missing {k} in {v}");
    }
    assert_eq!(v["seed"], 3);
    assert_eq!(v["plan_completed"], true, "exit 0 only when the go-tos were flown: {v}");
    // Too short a flight for the go-to: the summary is printed, and the status is 1.
    let out = airside()
        .args(["fly", "--seed", "3", "--duration", "3", "--goto", "20,10,5", "--json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["plan_completed"], false, "{v}");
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

/// `--mavlink`: a bad address, the insecure mode off loopback and a system id of 0 are bad input,
/// refused before anything is served; the insecure mode on loopback is not.
#[test]
fn bad_mavlink_options_exit_2() {
    let dir = scratch("mavlink");
    let auth = dir.join("auth");
    let auth = auth.to_str().unwrap();
    let serve = |extra: &[&str]| {
        let mut a =
            vec!["serve", "--listen", "127.0.0.1:0", "--duration", "0.5", "--auth-dir", auth];
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let strs = |v: &[String]| v.iter().map(String::as_str).collect::<Vec<_>>().join(" ");
    for (extra, needle) in [
        (&["--mavlink", "tcp:127.0.0.1:5760"][..], "udpin:HOST:PORT"),
        (&["--mavlink", "udpin:0.0.0.0:0", "--mavlink-insecure"][..], "loopback"),
        (&["--mavlink", "udpin:127.0.0.1:0", "--mavlink-sysid", "0"][..], "--mavlink-sysid"),
        (&["--mavlink-insecure"][..], "--mavlink"),
    ] {
        let args = serve(extra);
        let out = airside().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{}: {err}", strs(&args));
        assert!(err.contains(needle), "{}: expected `{needle}` in {err}", strs(&args));
    }
    let args = serve(&["--mavlink", "udpin:127.0.0.1:0", "--mavlink-insecure"]);
    let out = airside().args(&args).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}: {}", strs(&args), String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("unsigned commands allowed (loopback)"), "{stdout}");
    let key = std::fs::read_to_string(dir.join("auth").join("mavlink.key")).unwrap();
    assert!(!stdout.contains(key.trim()), "the key is printed nowhere");
}

fn scratch(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("airside-status-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// 1 when the command ran but did not reach its goal: a landing that gave up (no camera, so
/// the platform is never found; it gives up after a second of searching).
#[test]
fn a_landing_that_does_not_land_exits_1_after_its_report() {
    let dir = scratch("land");
    let cfg = dir.join("give-up.toml");
    std::fs::write(&cfg, "[sim]\ncamera_in_loop = false\n[landing]\nsearch_give_up_s = 1.0\n")
        .unwrap();
    let out =
        airside().args(["land", "--seed", "2", "--json", "--config"]).arg(&cfg).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["outcome"], "aborted", "the report is printed: {v}");
    assert!(err.contains("did not end on the platform"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// 3 for an I/O failure: an output that cannot be written, an address that cannot be bound.
#[test]
fn io_failures_exit_3() {
    let dir = scratch("io");
    let pose = dir.join("pose.json");
    std::fs::write(
        &pose,
        r#"{"t_platform_camera": [0.0, 0.0, 3.0], "R_platform_camera": [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]}"#,
    )
    .unwrap();
    let out = airside()
        .args(["render", "--pose"])
        .arg(&pose)
        .args(["--out", "/nonexistent/dir/frame.png"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3), "{}", String::from_utf8_lossy(&out.stderr));
    let out = airside().args(["pattern", "--out", "/nonexistent/dir/p.svg"]).output().unwrap();
    assert_eq!(out.status.code(), Some(3), "{}", String::from_utf8_lossy(&out.stderr));
    // A missing input is bad input, not an I/O failure.
    let out = airside()
        .args(["render", "--pose", "/nonexistent/pose.json", "--out"])
        .arg(dir.join("x.png"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    let busy = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = busy.local_addr().unwrap().to_string();
    let out = airside()
        .args(["serve", "--listen", &addr, "--duration", "1", "--auth-dir"])
        .arg(dir.join("auth"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3), "{}", String::from_utf8_lossy(&out.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

/// 130 on Ctrl-C: `serve` closes its connections and ends; 0 when `--duration` ends it; and
/// `--on-ground` starts it standing on the ground for a station's take-off.
#[test]
fn serve_ends_with_0_or_130_on_ctrl_c() {
    use std::io::BufRead;
    let dir = scratch("serve");
    let out = airside()
        .args([
            "serve",
            "--listen",
            "127.0.0.1:0",
            "--duration",
            "0.5",
            "--on-ground",
            "--auth-dir",
        ])
        .arg(dir.join("auth"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let mut child = airside()
        .args(["serve", "--listen", "127.0.0.1:0", "--auth-dir"])
        .arg(dir.join("auth"))
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    assert!(lines.any(|l| l.unwrap().starts_with("listening on")), "serve started");
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    assert_eq!(child.wait().unwrap().code(), Some(130));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_lists_the_exit_statuses() {
    let out = airside().arg("--help").output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("Exit status: 0 done as asked; 1 ran, but the goal was not reached"),
        "{text}"
    );
    assert!(text.contains("130 interrupted"), "{text}");
}
