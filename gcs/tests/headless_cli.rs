//! `gcs headless` as a process: exit codes and JSON lines, against an in-process vehicle.

// The embedded simulated vehicle (or airside's server) is only in a station built with it.
#![cfg(feature = "embedded")]
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::net::SocketAddr;
use std::process::Command;

use airside::config::AirsideConfig;
use airside::link::{self, ServeOptions, VehicleHooks};
use airside::runtime::Vehicle;

fn gcs() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gcs"))
}

#[test]
fn bad_arguments_exit_2() {
    let out = gcs()
        .args(["headless", "--connect", "127.0.0.1:1", "--auth-dir", "x", "--goto", "1,2"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected x,y,z"));
    let out = gcs().args(["headless", "--connect", "nowhere", "--auth-dir", "x"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn bad_takeoff_heights_exit_2_naming_the_flag() {
    for h in ["-1", "NaN", "1000", "0", "five"] {
        let out = gcs()
            .args(["headless", "--connect", "127.0.0.1:1", "--auth-dir", "x", "--takeoff", h])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "--takeoff {h}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--takeoff"), "--takeoff {h}: {err}");
    }
}

#[test]
fn a_missing_identity_exits_2_with_the_path() {
    let out = gcs()
        .args([
            "headless",
            "--connect",
            "127.0.0.1:9",
            "--auth-dir",
            "/nonexistent/auth",
            "--goto",
            "1,2,3",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/auth"));
}

#[test]
fn a_go_to_over_the_link_exits_0_and_prints_json_lines() {
    let (rt, server, dir) = vehicle("cli", 90.0);
    let addr = server.local_addr().to_string();
    let out = gcs()
        .args(["headless", "--connect", &addr, "--auth-dir"])
        .arg(&dir)
        .args(["--goto", "2,1,6", "--goto", "0,0,5", "--timeout", "60", "--print-every", "5"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<serde_json::Value> =
        stdout.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let results = lines.iter().filter(|l| l["type"] == "command_result").count();
    assert_eq!(results, 4, "take, two go-tos, release");
    let tel = lines.iter().rfind(|l| l["type"] == "telemetry").unwrap();
    let pos = tel["state"]["pos_in_world_m"].as_array().unwrap();
    let d: f64 = [0.0, 0.0, 5.0]
        .iter()
        .zip(pos)
        .map(|(a, b)| (a - b.as_f64().unwrap()).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(d < 1.0, "ended near the last go-to: {pos:?}");
    assert_eq!(
        server.stats.failsafes.load(std::sync::atomic::Ordering::Relaxed),
        0,
        "released, no failsafe"
    );
    rt.block_on(server.shutdown());
    let _ = std::fs::remove_dir_all(&dir);

    // The same station against a vehicle that does not know this operator: exit 2 (the
    // identity is bad input).
    let other = std::env::temp_dir().join(format!("heliland-gcs-cli-other-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&other);
    protocol::tls::ensure_auth_dir(&other).unwrap();
    let server = rt.block_on(async {
        let tls = protocol::tls::server_config_from_dir(&other).unwrap();
        let mut cfg = AirsideConfig::defaults().unwrap();
        // A test of the link, not of vision: no rendered frames, so x10 holds on loaded cores.
        cfg.sim.camera_in_loop = false;
        let v = Vehicle::new(&cfg, 9);
        link::start(
            v,
            VehicleHooks::default(),
            ServeOptions::new(SocketAddr::from(([127, 0, 0, 1], 0)), tls),
        )
        .unwrap()
    });
    protocol::tls::ensure_auth_dir(&dir).unwrap(); // a fresh, different identity set
    std::fs::copy(other.join("vehicle.crt"), dir.join("vehicle.crt")).unwrap(); // right pin
    let out = gcs()
        .args(["headless", "--connect", &server.local_addr().to_string(), "--auth-dir"])
        .arg(&dir)
        .args(["--goto", "1,1,5", "--timeout", "20"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("refused"));
    rt.block_on(server.shutdown());
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&other);
}

/// A vehicle on loopback x10 without the camera (a test of the link, not of vision: no rendered
/// frames, so x10 holds on loaded cores), with a landing that gives up after `give_up_s` of
/// searching; its auth directory.
fn vehicle(
    tag: &str,
    give_up_s: f64,
) -> (tokio::runtime::Runtime, link::ServerHandle, std::path::PathBuf) {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let dir = std::env::temp_dir().join(format!("heliland-gcs-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    protocol::tls::ensure_auth_dir(&dir).unwrap();
    let server = rt.block_on(async {
        let tls = protocol::tls::server_config_from_dir(&dir).unwrap();
        let mut o = ServeOptions::new(SocketAddr::from(([127, 0, 0, 1], 0)), tls);
        o.speed = 10.0;
        let mut cfg = AirsideConfig::defaults().unwrap();
        cfg.sim.camera_in_loop = false;
        cfg.landing.search_give_up_s = give_up_s;
        link::start(Vehicle::new(&cfg, 9), VehicleHooks::default(), o).unwrap()
    });
    (rt, server, dir)
}

/// Exit 1 when the goal is not reached: a landing refused for want of a platform, and a
/// landing that gives up, which ends `--until landed` at once with the vehicle's reason.
#[test]
fn a_refused_or_abandoned_landing_exits_1_with_the_reason() {
    let (rt, server, dir) = vehicle("land", 3.0);
    let addr = server.local_addr().to_string();
    let run = |extra: &[&str]| {
        gcs()
            .args(["headless", "--connect", &addr, "--auth-dir"])
            .arg(&dir)
            .args(["--land", "--until", "landed", "--timeout", "120", "--print-every", "0"])
            .args(extra)
            .output()
            .unwrap()
    };
    let out = run(&[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("no platform to land on"), "{err}");
    // A prior 30 m from the board: without the camera nothing is found, and it gives up.
    let started = std::time::Instant::now();
    let out = run(&["--platform-prior", "40,40,0,0"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("gave up: the platform was not found within 3 s"), "{err}");
    assert!(started.elapsed().as_secs() < 60, "ended with the give-up, not the timeout");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.lines().any(|l| l.contains("\"mode_changed\"") && l.contains("gave up")),
        "the event is printed: {stdout}"
    );
    rt.block_on(server.shutdown());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--observe` watches without taking command: telemetry printed, nobody commanding, exit 0 at
/// `--timeout`; with a goal it is bad input, and with no vehicle to watch it exits 3.
#[test]
fn an_observer_prints_telemetry_without_taking_command() {
    let (rt, server, dir) = vehicle("observe", 90.0);
    let addr = server.local_addr().to_string();
    let observe = |addr: &str, extra: &[&str]| {
        gcs()
            .args(["headless", "--observe", "--connect", addr, "--auth-dir"])
            .arg(&dir)
            .args(extra)
            .output()
            .unwrap()
    };
    let out = observe(&addr, &["--timeout", "3", "--print-every", "5"]);
    assert_eq!(out.status.code(), Some(0), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let tel: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|l| l["type"] == "telemetry")
        .collect();
    assert!(tel.len() >= 10, "{} samples in 3 s at 50 Hz, every 5th", tel.len());
    assert!(tel.iter().all(|t| t["commander"].is_null()), "an observer took command");
    assert!(!stdout.contains("command_result"), "an observer sent a command: {stdout}");
    let out = observe(&addr, &["--goto", "1,2,3", "--timeout", "3"]);
    assert_eq!(out.status.code(), Some(2), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let out = observe("127.0.0.1:9", &["--timeout", "2"]);
    assert_eq!(out.status.code(), Some(3), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    rt.block_on(server.shutdown());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Exit 3 when the vehicle cannot be reached, 130 on Ctrl-C.
#[test]
fn an_unreachable_vehicle_exits_3_and_ctrl_c_130() {
    let dir = std::env::temp_dir().join(format!("heliland-gcs-nobody-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    protocol::tls::ensure_auth_dir(&dir).unwrap();
    let args = |timeout: &str| {
        let mut c = gcs();
        c.args(["headless", "--connect", "127.0.0.1:9", "--auth-dir"]).arg(&dir).args([
            "--goto",
            "1,1,5",
            "--timeout",
            timeout,
        ]);
        c
    };
    let out = args("2").output().unwrap();
    assert_eq!(out.status.code(), Some(3), "{}", String::from_utf8_lossy(&out.stderr));
    let mut child = args("60").spawn().unwrap();
    std::thread::sleep(std::time::Duration::from_millis(800));
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    assert_eq!(child.wait().unwrap().code(), Some(130));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The statuses are in `--help`: the convention in the station's, what each means for a script
/// in `headless`'s.
#[test]
fn help_lists_the_exit_statuses() {
    let help = |args: &[&str]| {
        let out = gcs().args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(0), "{args:?}");
        // clap wraps the text: compare it with the line breaks undone.
        String::from_utf8_lossy(&out.stdout).split_whitespace().collect::<Vec<_>>().join(" ")
    };
    let top = help(&["--help"]);
    for part in
        ["Exit status: 0 done as asked", "; 1 ran, but", "; 2 bad input", "; 3 I/O", "; 130 "]
    {
        assert!(top.contains(part), "gcs --help lacks {part:?}: {top}");
    }
    let headless = help(&["headless", "--help"]);
    for part in [
        "Exit status: 0 the goals reached",
        "; 1 not reached: a command the vehicle rejected, a landing that gave up",
        "; 2 bad arguments",
        "; 3 the vehicle unreachable",
        "; 130 interrupted",
    ] {
        assert!(headless.contains(part), "gcs headless --help lacks {part:?}: {headless}");
    }
}
