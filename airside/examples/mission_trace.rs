//! Take-off, go-to and landing on the vehicle alone, traced once a second (a tuning aid):
//! `cargo run --release -p airside --example mission_trace -- SEED`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use airside::config::AirsideConfig;
use airside::control::assisted::GoTo;
use airside::runtime::Vehicle;
use nalgebra::Vector3;

fn main() {
    let seed: u64 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(21);
    let cfg =
        AirsideConfig::from_overlay_str(Some(("m", "[initial]\nposition_m = [9.5, 4.5, 0.22]\n")))
            .unwrap();
    let mut v = Vehicle::new(&cfg, seed);
    v.run_for(1.0);
    v.take_off(5.0).unwrap();
    let mut phase = 0;
    for i in 0..1500 {
        v.run_for(0.1);
        let n = v.estimate();
        if phase == 0 && v.mode() == airside::runtime::Mode::Assisted {
            v.go_to(GoTo { pos_in_world_m: Vector3::new(11.5, 5.5, 5.2), yaw_rad: 0.0 }).unwrap();
            phase = 1;
        }
        if phase == 1 && (n.pos_in_world_m - Vector3::new(11.5, 5.5, 5.2)).norm() < 0.5 {
            v.set_platform_prior(Vector3::new(12.5, 6.4, 0.0), 0.5).unwrap();
            v.land().unwrap();
            phase = 2;
        }
        if i % 10 == 0 {
            let t = v.truth();
            println!(
                "t {:5.1} mode {:?} takeoff {:?} phase {phase} true {:.2?} est {:.2?} landing {:?}",
                v.time_s(),
                v.mode(),
                v.takeoff_phase(),
                t.heli.pos_in_world_m.as_slice(),
                n.pos_in_world_m.as_slice(),
                v.landing_status().map(|s| (s.phase, s.rh_m, s.blockers.clone()))
            );
        }
        if v.is_landed() {
            println!("landed at {:.1}", v.time_s());
            break;
        }
    }
}
