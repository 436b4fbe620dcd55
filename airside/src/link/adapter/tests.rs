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
    a.queue_events(&v.drain_events());
    let _ = a.events();
    let prior = Command::SetPlatformPrior { pos_in_world_m: [40.0, 40.0, 0.0], heading_rad: 0.0 };
    a.apply(&mut v, &prior).unwrap();
    a.apply(&mut v, &Command::SetMode { mode: ModeRequest::Landing }).unwrap();
    a.queue_events(&v.drain_events());
    let mut events = a.events();
    assert!(a.telemetry(&v, None, 1, 0).landing.is_some(), "landing: the state while landing");
    v.run_for(3.0);
    a.queue_events(&v.drain_events());
    events.extend(a.events());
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

/// A change of the flight keys during a landing (MAVLink's `PARAM_SET`) applies from the next
/// landing: the one under way flies its speed limit, gives up, and says why, with the values it
/// started with (a reason naming the new value would describe a landing that did not happen).
#[test]
fn a_landing_under_way_keeps_the_configuration_it_started_with() {
    let mut later = AirsideConfig::defaults().unwrap();
    later.landing.search_give_up_s = 60.0;
    later.landing.max_speed_mps = 0.2;
    let landing = |give_up_s: f64| {
        let mut v = blind(give_up_s);
        let mut a = Adapter::new(Wired::default());
        let prior =
            Command::SetPlatformPrior { pos_in_world_m: [40.0, 40.0, 0.0], heading_rad: 0.0 };
        a.apply(&mut v, &prior).unwrap();
        a.apply(&mut v, &Command::SetMode { mode: ModeRequest::Landing }).unwrap();
        a.queue_events(&v.drain_events());
        let _ = a.events();
        v.set_landing_takeoff_config(later.landing.clone(), later.takeoff.clone());
        (v, a)
    };
    // The search flies to the prior, 50 m off, at the landing's own 1.5 m/s, not the 0.2 set.
    let (mut v, mut a) = landing(90.0);
    let mut fastest: f64 = 0.0;
    for _ in 0..40 {
        v.run_for(0.25);
        let r = a.telemetry(&v, None, 1, 0).reference.vel_in_world_mps;
        fastest = fastest.max(r[0].hypot(r[1]));
    }
    assert!(fastest > 1.0, "the reference's fastest {fastest:.2} m/s");
    // It gives up after its own 1 s, and says 1 s.
    let (mut v, mut a) = landing(1.0);
    v.run_for(3.0);
    a.queue_events(&v.drain_events());
    let reason = a.events().into_iter().find_map(|e| match e.kind {
        EventKind::ModeChanged { from: ModeWire::Landing, reason, .. } => Some(reason),
        _ => None,
    });
    let reason = reason.expect("a mode change out of the landing");
    assert!(reason.starts_with("gave up: the platform was not found within 1 s"), "{reason}");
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

/// The link's events of a whole landing are the vehicle's, each at the tick it happened: every
/// step of Algorithm 2 with its time and heights, the target lost the control tick after
/// `[landing] target_timeout_s` (here not the default) went by without a fix, one touchdown
/// at the tick the skids touched, and the landing's end with its reason.
#[test]
fn a_landings_link_events_are_the_vehicles_at_their_ticks() {
    let mut base = AirsideConfig::defaults().unwrap();
    base.landing.target_timeout_s = 0.7;
    let (run, _) = crate::campaign::draw_run(&base, crate::campaign::Profile::Default, 1001, 0.0);
    let timeout_s = run.cfg.landing.target_timeout_s;
    let control_s = 1.0 / run.cfg.sim.control_rate_hz;
    let tick_s = 1.0 / run.cfg.sim.physics_rate_hz;
    let mut a = Adapter::new(Wired::default());
    let mut events = Vec::new();
    let mut touchdown_at_s = None;
    let mut lost_checked = 0;
    let mut steps = Vec::new();
    let report = crate::mission::run_landing(&run, |v, drained| {
        a.after_step(v, drained);
        let t = v.time_s();
        for e in a.events() {
            // This tick's, or a command's between the last step and this one.
            assert!(e.time_s <= t && t - e.time_s <= tick_s + 1e-9, "{t}: {e:?}");
            if e.kind == EventKind::TargetLost {
                let last = v.estimate().diagnostics.last_vision_s.expect("seen before");
                assert!(t - last > timeout_s && t - last <= timeout_s + control_s + 1e-9, "{t}");
                lost_checked += 1;
            }
            events.push(e);
        }
        touchdown_at_s = touchdown_at_s.or(v.truth().contact.touchdown_at_s);
        if let Some(st) = v.landing_status() {
            steps.clone_from(&st.steps);
        }
    });
    assert_eq!(report.outcome, crate::mission::Outcome::Landed, "{report:?}");
    assert!(lost_checked > 0, "the camera loses the board in the final push: {events:?}");
    let changed: Vec<(f64, f64, f64)> = events
        .iter()
        .filter_map(|e| match e.kind {
            EventKind::StepChanged { from_rh_m, to_rh_m } => Some((e.time_s, from_rh_m, to_rh_m)),
            _ => None,
        })
        .collect();
    for s in &steps {
        assert!(changed.contains(&(s.time_s, s.rh_from_m, s.rh_to_m)), "{s:?} in {changed:?}");
    }
    let touchdowns: Vec<&Event> =
        events.iter().filter(|e| matches!(e.kind, EventKind::Touchdown { .. })).collect();
    assert_eq!(touchdowns.len(), 1, "{touchdowns:?}");
    assert_eq!(Some(touchdowns[0].time_s), touchdown_at_s);
    let last_mode = events.iter().rev().find_map(|e| match &e.kind {
        EventKind::ModeChanged { from, to, reason } => Some((*from, *to, reason.clone())),
        _ => None,
    });
    assert_eq!(last_mode, Some((ModeWire::Landing, ModeWire::Idle, "landed".to_string())));
}
