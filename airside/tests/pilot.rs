//! The safety pilot's switch and sticks, and autonomous take-off (issue: manual mode and
//! take-off).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use airside::config::AirsideConfig;
use airside::control::Sticks;
use airside::runtime::{Authority, Mode, PilotInput, Vehicle};

/// These check modes and the pilot's path, not fusion: they fly on the simulated truth (GPS alone
/// cannot hold 0.2 m against the ground; the EKF's own tests are in `fusion`).
fn cfg(overlay: &str) -> AirsideConfig {
    let overlay = format!("[sim]\nestimator = \"truth\"\n{overlay}");
    AirsideConfig::from_overlay_str(Some(("test", &overlay))).unwrap()
}

fn manual(sticks: Sticks) -> PilotInput {
    PilotInput { sticks, manual: true }
}

const ON_GROUND: &str = "[initial]\nposition_m = [0.0, 0.0, 0.22]\n";

#[test]
fn takeoff_from_the_ground_reaches_5m_without_touching_twice() {
    let mut v = Vehicle::new(&cfg(ON_GROUND), 3);
    assert_eq!(v.mode(), Mode::Idle);
    v.run_for(1.0);
    let ground = v.truth().heli.pos_in_world_m;
    assert!(
        v.go_to(airside::control::assisted::GoTo { pos_in_world_m: ground, yaw_rad: 0.0 }).is_err()
    );
    v.take_off(5.0).unwrap();
    let touchdowns_before = v.truth().contact.touchdowns;
    let mut left_ground = false;
    let t0 = v.time_s();
    while v.time_s() - t0 < 25.0 {
        v.step();
        left_ground |= v.truth().contact.airborne_for_s > 0.2;
        if left_ground {
            assert_eq!(
                v.truth().contact.points_in_contact,
                0,
                "touched the ground again at {:.2} s",
                v.time_s()
            );
        }
    }
    let p = v.truth().heli.pos_in_world_m;
    eprintln!(
        "after take-off: {:.3} m above the start, {:.3} m off horizontally",
        p.z - ground.z,
        (p - ground).xy().norm()
    );
    assert!(left_ground);
    assert_eq!(v.mode(), Mode::Assisted, "take-off must hand over to an assisted hold");
    assert!((p.z - ground.z - 5.0).abs() < 0.2, "height {}", p.z - ground.z);
    assert!((p - ground).xy().norm() < 0.2);
    assert_eq!(v.truth().contact.touchdowns, touchdowns_before);
}

#[test]
fn manual_switch_wins_at_once_and_the_sticks_fly() {
    let mut v = Vehicle::new(&cfg(""), 1);
    v.run_for(2.0);
    v.land().unwrap();
    v.run_for(1.0);
    assert!(v.is_landing());
    let stick = Sticks { roll: 0.3, elevate: -0.2, collective: 0.1, yaw: 0.0 };
    v.pilot_input(manual(stick));
    assert_eq!(v.authority(), Authority::Manual);
    assert!(!v.is_landing(), "the landing must stop at the switch");
    v.step();
    assert_eq!(v.sticks(), stick);
    // Commands are refused while the pilot has control.
    assert!(v.land().is_err());
    // The pilot's roll stick banks right: the helicopter moves to its right (-y body, yaw 0).
    let vy0 = v.truth().heli.vel_in_world_mps.y;
    for _ in 0..1000 {
        v.pilot_input(manual(stick));
        v.step();
    }
    let dvy = v.truth().heli.vel_in_world_mps.y - vy0;
    assert!(dvy < -0.3, "the sticks fly the helicopter: velocity change {dvy} m/s");
}

#[test]
fn back_to_autonomous_holds_where_it_is() {
    let mut v = Vehicle::new(&cfg(""), 2);
    v.run_for(1.0);
    let push = Sticks { elevate: 0.4, ..Sticks::CENTRED };
    for _ in 0..1500 {
        v.pilot_input(manual(push));
        v.step();
    }
    v.pilot_input(PilotInput { sticks: Sticks::CENTRED, manual: false });
    assert_eq!(v.authority(), Authority::Autonomous);
    assert_eq!(v.mode(), Mode::Assisted);
    let at_switch = v.truth().heli.pos_in_world_m;
    v.run_for(15.0);
    let p = v.truth().heli.pos_in_world_m;
    // It brakes from its speed and comes back to where it was switched.
    assert!(
        (p - at_switch).norm() < 0.3,
        "held {:.2} m from the switch point",
        (p - at_switch).norm()
    );
    assert!(v.truth().heli.vel_in_world_mps.norm() < 0.2);
}

#[test]
fn stale_pilot_sticks_centre() {
    let c = cfg("");
    let mut v = Vehicle::new(&c, 4);
    v.run_for(0.5);
    let stick = Sticks { roll: 0.5, elevate: 0.5, collective: 0.2, yaw: 0.3 };
    v.pilot_input(manual(stick));
    v.step();
    assert_eq!(v.sticks(), stick);
    let ticks = (c.pilot.stale_after_s / 0.001) as usize + 2;
    for _ in 0..ticks {
        v.step();
    }
    assert_eq!(
        v.sticks(),
        Sticks::CENTRED,
        "stale sticks must centre, never hold their last value"
    );
    // Centred sticks: the stabiliser levels the helicopter.
    v.run_for(2.0);
    let tilt = airside::frames::tilt_of(&v.truth().heli.world_from_body).to_degrees();
    assert!(tilt < 2.0, "tilt {tilt}");
}

/// Flies a landing (camera and vision in the loop: each step needs the target in view) until
/// the reference height reaches `rh_m`, then flips the switch to manual. The landing must stop
/// within one control tick, the pilot's sticks must reach the stabiliser, the roll stick must
/// bank the helicopter, and the switch back to autonomous must hold where it is.
fn switch_during_step(rh_m: f64, seed: u64) {
    // Frames at 10 Hz instead of 30: still well inside the 1 s target-in-view window, and the
    // seven landings stay affordable on two cores.
    let mut v = Vehicle::new(&cfg("[camera]\nrate_hz = 10.0\n"), seed);
    v.run_for(1.0);
    v.land().unwrap();
    let t0 = v.time_s();
    while v.landing_status().is_none_or(|s| (s.rh_m - rh_m).abs() > 1e-9) {
        assert!(v.is_landing(), "the landing ended before step rh={rh_m} (at {:.1} s)", v.time_s());
        assert!(v.time_s() - t0 < 90.0, "step rh={rh_m} not reached in 90 s");
        v.step();
    }
    let stick = Sticks { roll: 0.4, elevate: 0.0, collective: 0.15, yaw: 0.0 };
    v.pilot_input(manual(stick));
    assert_eq!(v.authority(), Authority::Manual);
    // One control tick: 10 physics ticks at 1 kHz / 100 Hz.
    for _ in 0..10 {
        v.step();
    }
    assert!(!v.is_landing(), "rh={rh_m}: the landing must stop at the switch");
    assert_ne!(v.mode(), Mode::Landing);
    assert_eq!(v.sticks(), stick, "rh={rh_m}: the pilot's sticks fly");
    assert!(v.land().is_err(), "commands are refused while the pilot has control");
    // The roll stick banks right and the helicopter moves to its right (-y at yaw 0, give or
    // take the landing's heading): measure along the body's right axis.
    let right = -(v.truth().heli.world_from_body * nalgebra::Vector3::y()).xy();
    let v0 = v.truth().heli.vel_in_world_mps.xy().dot(&right);
    for _ in 0..800 {
        v.pilot_input(manual(stick));
        v.step();
    }
    let dv = v.truth().heli.vel_in_world_mps.xy().dot(&right) - v0;
    assert!(dv > 0.3, "rh={rh_m}: the roll stick must move the helicopter right: {dv:.2} m/s");
    assert_eq!(v.truth().contact.points_in_contact, 0, "rh={rh_m}: still flying");
    // Back to autonomous: an assisted hold where it is, never the landing again.
    v.pilot_input(PilotInput { sticks: Sticks::CENTRED, manual: false });
    assert_eq!(v.authority(), Authority::Autonomous);
    assert_eq!(v.mode(), Mode::Assisted);
    let at_switch = v.truth().heli.pos_in_world_m;
    v.run_for(8.0);
    assert!(!v.is_landing());
    let p = v.truth().heli.pos_in_world_m;
    assert!(
        (p - at_switch).norm() < 0.6,
        "rh={rh_m}: held {:.2} m from the switch point",
        (p - at_switch).norm()
    );
    assert!(v.truth().heli.vel_in_world_mps.norm() < 0.2);
}

#[test]
fn switch_to_manual_at_rh_5() {
    switch_during_step(5.0, 11);
}

#[test]
fn switch_to_manual_at_rh_4() {
    switch_during_step(4.0, 11);
}

#[test]
fn switch_to_manual_at_rh_3() {
    switch_during_step(3.0, 11);
}

#[test]
fn switch_to_manual_at_rh_2() {
    switch_during_step(2.0, 11);
}

#[test]
fn switch_to_manual_at_rh_1_5() {
    switch_during_step(1.5, 11);
}

#[test]
fn switch_to_manual_at_rh_1() {
    switch_during_step(1.0, 11);
}

#[test]
fn switch_to_manual_in_the_final_push() {
    switch_during_step(-3.0, 11);
}
