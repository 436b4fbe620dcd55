//! `gcs headless` as a process: exit codes and JSON lines, against an in-process vehicle.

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
fn a_missing_identity_exits_4_with_the_path() {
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
    assert_eq!(out.status.code(), Some(4));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/auth"));
}

#[test]
fn a_go_to_over_the_link_exits_0_and_prints_json_lines() {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let dir = std::env::temp_dir().join(format!("heliland-gcs-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    protocol::tls::ensure_auth_dir(&dir).unwrap();
    let server = rt.block_on(async {
        let tls = protocol::tls::server_config_from_dir(&dir).unwrap();
        let mut o = ServeOptions::new(SocketAddr::from(([127, 0, 0, 1], 0)), tls);
        o.speed = 10.0;
        let mut cfg = AirsideConfig::defaults().unwrap();
        // A test of the link, not of vision: no rendered frames, so x10 holds on loaded cores.
        cfg.sim.camera_in_loop = false;
        let v = Vehicle::new(&cfg, 9);
        link::start(v, VehicleHooks::default(), o).unwrap()
    });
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

    // The same station against a vehicle that does not know this operator: exit 4.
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
    assert_eq!(out.status.code(), Some(4), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("refused"));
    rt.block_on(server.shutdown());
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&other);
}
