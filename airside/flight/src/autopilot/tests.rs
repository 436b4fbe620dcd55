//! Tests of `autopilot`: the seam alone, with no plant behind it.

use super::*;
use crate::testkit::default_section;

fn autopilot_on_the_ground() -> Autopilot {
    let cfg = AutopilotConfig {
        control: default_section("control"),
        landing: default_section("landing"),
        takeoff: default_section("takeoff"),
        vision: default_section("vision"),
        pilot: default_section("pilot"),
        rotor: RotorGeometry {
            radius_m: 0.9,
            hub_above_com_m: 0.4,
            min_height_over_radius: 0.25,
            ground_effect: true,
        },
        body_from_camera: Isometry3::identity(),
        step_rate_hz: 1000.0,
        control_rate_hz: 100.0,
    };
    let hold = GoTo { pos_in_world_m: Vector3::zeros(), yaw_rad: 0.0 };
    let start = Start { time_s: 0.0, hold, on_ground: true };
    Autopilot::new(&cfg, NavSource::external(NavState::default()), None, start)
}

fn kinds(a: &mut Autopilot) -> Vec<VehicleEventKind> {
    a.drain_events().into_iter().map(|e| e.kind).collect()
}

/// Commands, the pilot's switch and a measured touchdown go in with their times; the modes,
/// sticks and events come out, each event once.
#[test]
fn commands_switch_and_touchdown_make_one_event_each() {
    let mut a = autopilot_on_the_ground();
    assert_eq!(a.sticks(), Sticks { collective: -1.0, ..Sticks::CENTRED }, "idle on the ground");
    assert_eq!(
        a.go_to(GoTo { pos_in_world_m: Vector3::zeros(), yaw_rad: 0.0 }, 0.0),
        Err(CommandError::OnGround)
    );
    assert!(matches!(a.take_off(0.1, 0.0), Err(CommandError::Invalid(_))));
    assert_eq!(a.take_off(3.0, 0.0), Ok(()));
    assert_eq!(
        kinds(&mut a),
        vec![VehicleEventKind::ModeChanged {
            from: Mode::Idle,
            to: Mode::TakingOff,
            reason: String::new()
        }]
    );
    for k in 1..=20 {
        a.step(f64::from(k) * 0.001);
    }
    assert!(kinds(&mut a).is_empty(), "nothing happened");

    let roll_right = Sticks { roll: 0.4, ..Sticks::CENTRED };
    a.pilot_input(PilotInput { sticks: roll_right, manual: true }, 0.02);
    assert_eq!(
        kinds(&mut a),
        vec![
            VehicleEventKind::AuthorityChanged { authority: Authority::Manual },
            VehicleEventKind::ModeChanged {
                from: Mode::TakingOff,
                to: Mode::Manual,
                reason: "the safety pilot took control".into()
            },
        ]
    );
    a.step(0.021);
    assert_eq!(a.sticks(), roll_right, "the pilot flies");
    assert_eq!(a.take_off(3.0, 0.021), Err(CommandError::ManualControl));
    // No sample for longer than `[pilot] stale_after_s`: centred sticks.
    a.step(0.021 + 10.0);
    assert_eq!(a.sticks(), Sticks::CENTRED);

    a.touchdown(&Timestamped {
        valid_at_s: 10.5,
        value: Touchdown { vz_mps: -0.4, on_platform: true },
    });
    let events = a.drain_events();
    assert_eq!(
        events,
        vec![VehicleEvent {
            time_s: 10.5,
            kind: VehicleEventKind::Touchdown { vz_mps: -0.4, on_platform: true }
        }]
    );
    assert!(a.drain_events().is_empty(), "drained once");
}
