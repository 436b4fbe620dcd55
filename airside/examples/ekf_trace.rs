//! Traces the estimate against the truth through one landing (a tuning aid, not a test):
//! `cargo run --release -p airside --example ekf_trace -- SEED [CONFIG] [PROFILE]`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use airside::campaign::{Profile, draw_run};
use airside::config::AirsideConfig;
use airside::frames::euler_of;
use airside::mission::run_landing;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(1);
    let cfg = args.get(2).filter(|s| !s.is_empty()).map(std::path::PathBuf::from);
    let profile = match args.get(3).map(String::as_str) {
        Some("calm") => Profile::Calm,
        Some("windy") => Profile::Windy,
        _ => Profile::Default,
    };
    let base = AirsideConfig::load(cfg.as_deref()).unwrap();
    let (run, _) = draw_run(&base, profile, seed, 0.0);
    let mut next = 0.0;
    let report = run_landing(&run, |v, _| {
        let t = v.time_s();
        if t + 1e-9 < next {
            return;
        }
        let fine = std::env::var("FINE").ok().and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
        let fine_win = fine > 0.0 && t > fine && t < fine + 5.0;
        next += if fine_win { 0.05 } else { 0.25 };
        let n = v.estimate();
        let tr = v.truth();
        let rel_true = tr.heli.pos_in_world_m - tr.platform.pos_in_world_m;
        let rel_est = n.pos_in_world_m - n.platform.pos_in_world_m;
        let e = rel_est - rel_true;
        let ev = n.vel_in_world_mps - tr.heli.vel_in_world_mps;
        let eul = euler_of(&tr.heli.world_from_body);
        let ea = (n.euler_rad - eul).map(|x| x.to_degrees());
        let rh = v.landing_status().map(|s| s.rh_m).unwrap_or(f64::NAN);
        let d = &n.diagnostics;
        println!(
            "t {t:6.2} rh {rh:5.2} rel_true [{:6.2} {:6.2} {:5.2}] err [{:6.3} {:6.3} {:6.3}] verr [{:6.3} {:6.3} {:6.3}] aerr [{:5.1} {:5.1} {:5.1}] vis {}/{} gps {}/{} c {}",
            rel_true.x,
            rel_true.y,
            rel_true.z,
            e.x,
            e.y,
            e.z,
            ev.x,
            ev.y,
            ev.z,
            ea.x,
            ea.y,
            ea.z,
            d.vision.fused,
            d.vision.rejected_gate,
            d.gps.fused,
            d.gps.rejected_gate,
            tr.contact.touchdowns,
        );
        if fine_win {
            let s = v.sticks();
            println!(
                "   z {:.2} est {:.2} ref {:.2} vz {:.2} est {:.2} az {:.2} est {:.2} sticks [{:.2} {:.2} {:.2}] ready {} mode {:?}",
                tr.heli.pos_in_world_m.z,
                n.pos_in_world_m.z,
                v.reference().pos_in_world_m.z,
                tr.heli.vel_in_world_mps.z,
                n.vel_in_world_mps.z,
                tr.heli.acc_in_world_mps2.z,
                n.acc_in_world_mps2.z,
                s.roll,
                s.elevate,
                s.collective,
                n.pos_std_m.z,
                v.mode()
            );
        }
    });
    println!("{}", serde_json::to_string(&report).unwrap());
}
