//! Tests of `adapter`.
use super::*;
use crate::config::AirsideConfig;

/// The EKF without the camera, hovering: no platform until a prior.
fn blind(give_up_s: f64) -> Vehicle {
    let mut cfg = AirsideConfig::defaults().unwrap();
    cfg.sim.camera_in_loop = false;
    cfg.landing.search_give_up_s = give_up_s;
    let mut v = Vehicle::new(&cfg, 5);
    v.run_for(2.0);
    v
}

#[test]
fn commands_get_the_codes_of_the_spec() {
    let mut v = blind(90.0);
    let mut a = Adapter::new(Wired::default());
    let code = |r: Result<(), Refusal>| r.err().map(|(c, _)| c);
    let land = Command::SetMode { mode: ModeRequest::Landing };
    // Nothing to land on, nothing to abort: the vehicle's state does not allow them.
    assert_eq!(code(a.apply(&mut v, &land)), Some(RejectCode::WrongMode));
    assert!(!a.telemetry(&v, None, 1, 0).state.platform_known);
    assert_eq!(code(a.apply(&mut v, &Command::Abort)), Some(RejectCode::WrongMode));
    // Numbers out of range, whatever the mode.
    let far = Command::SetPlatformPrior { pos_in_world_m: [1e308, 0.0, 0.0], heading_rad: 0.0 };
    assert_eq!(code(a.apply(&mut v, &far)), Some(RejectCode::InvalidArgument));
    let spin = Command::GoTo { pos_in_world_m: [1.0, 2.0, 6.0], yaw_rad: Some(1e300) };
    assert_eq!(code(a.apply(&mut v, &spin)), Some(RejectCode::InvalidArgument));
    // What the vehicle does not know.
    assert_eq!(code(a.apply(&mut v, &Command::Unknown)), Some(RejectCode::Unsupported));
    let hover = Command::SetMode { mode: ModeRequest::Unknown };
    assert_eq!(code(a.apply(&mut v, &hover)), Some(RejectCode::Unsupported));
    let prior = Command::SetPlatformPrior { pos_in_world_m: [12.0, 6.0, 0.0], heading_rad: 0.5 };
    assert!(a.apply(&mut v, &prior).is_ok());
    assert!(a.telemetry(&v, None, 1, 0).state.platform_known);
    assert!(a.apply(&mut v, &land).is_ok());
}

/// A landing that gives up: its mode change carries the reason, and telemetry's `landing`
/// goes back to null (it is the state while landing, §4.7).
#[test]
fn a_give_up_is_an_event_with_its_reason_and_landing_goes_null() {
    let mut v = blind(1.0);
    let mut a = Adapter::new(Wired::default());
    let _ = a.events(&v);
    let prior = Command::SetPlatformPrior { pos_in_world_m: [40.0, 40.0, 0.0], heading_rad: 0.0 };
    a.apply(&mut v, &prior).unwrap();
    a.apply(&mut v, &Command::SetMode { mode: ModeRequest::Landing }).unwrap();
    let mut events = a.events(&v);
    assert!(a.telemetry(&v, None, 1, 0).landing.is_some(), "landing: the state while landing");
    v.run_for(3.0);
    events.extend(a.events(&v));
    let reason = events.iter().find_map(|e| match &e.kind {
        EventKind::ModeChanged { from: ModeWire::Landing, to: ModeWire::Assisted, reason } => {
            Some(reason.clone())
        }
        _ => None,
    });
    let reason = reason.expect("a mode change out of the landing");
    assert!(reason.starts_with("gave up: the platform was not found within 1 s"), "{reason}");
    assert_eq!(a.telemetry(&v, None, 1, 0).landing, None);
}

#[test]
fn camera_frames_are_downscaled_once_each() {
    let mut v = Vehicle::new(&AirsideConfig::defaults().unwrap(), 3);
    v.run_for(0.5);
    let mut hooks = Wired::default();
    let f = hooks.camera_frame(&v).expect("a frame after half a second");
    assert_eq!((f.width_px, f.height_px), (320, 240));
    assert_eq!(f.gray8.len(), 320 * 240);
    assert!(hooks.camera_frame(&v).is_none(), "the same frame is not sent twice");
    v.run_for(0.1);
    assert_eq!(hooks.camera_frame(&v).map(|f| f.seq), Some(2));
}
