//! The pilot path and take-off over the QUIC link on loopback: a whole mission (take-off, go-to,
//! landing) with no hand on the sticks; stale pilot samples centre the sticks; reordered ones
//! are dropped; only the commander flies; losing the pilot's link hands control back.

// Helpers in this test file panic on failure like the tests they serve.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use heliland_tests::link::{raw_connect, serve, serve_adjusted, station};
use protocol::client::{Client, Notice};
use protocol::codec::{encode, encode_frame};
use protocol::msg::{
    Command, CommandRequest, ControlWire, Event, EventKind, Hello, Message, ModeWire, PilotSticks,
    RejectCode, Telemetry,
};

const T: Duration = Duration::from_secs(20);

/// Waits for a telemetry sample that satisfies `f`.
async fn telemetry_until(
    c: &Client,
    within: Duration,
    f: impl Fn(&Telemetry) -> bool,
) -> Arc<Telemetry> {
    heliland_tests::link::telemetry_until(c, within, f)
        .await
        .expect("telemetry condition not met in time (or telemetry ended)")
}

/// Take-off from the ground, a go-to near the platform and a landing on it, all from
/// `gcs headless --takeoff 5 --goto ... --land --until landed`: no manual input at all. The
/// camera and vision are in the loop (each landing step needs the target in view).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn take_off_go_to_and_land_over_the_link_with_no_hand_on_the_sticks() {
    let (server, dir) = serve_adjusted("mission", 10.0, 21, |c| {
        // Standing on the ground 3 m from the platform (at 12, 6).
        c.initial.position_m = [9.5, 4.5, 0.22];
    })
    .unwrap();
    let watcher = station(server.local_addr(), &dir, "judge").unwrap();
    watcher.wait_connected(T).await.unwrap();
    let start = telemetry_until(&watcher, T, |_| true).await;
    assert_eq!(start.mode, ModeWire::Idle, "standing on the ground, motor idle");
    assert_eq!(start.control, ControlWire::Computer);
    // The samples are read as they come: a mission is more telemetry than the channel holds, and
    // a receiver read only at the end would have lagged past the take-off.
    let mut samples = watcher.subscribe_telemetry();
    let mut notices = watcher.subscribe();
    let (stop, mut stopped) = tokio::sync::oneshot::channel::<()>();
    let watch = tokio::spawn(async move {
        let (mut took_off, mut max_z, mut sticks_untouched) = (false, 0.0f64, true);
        let mut events = Vec::new();
        loop {
            tokio::select! {
                _ = &mut stopped => break,
                r = samples.recv() => match r {
                    Ok(t) => {
                        sticks_untouched &= t.control == ControlWire::Computer;
                        took_off |= t.mode == ModeWire::TakingOff;
                        max_z = max_z.max(t.truth.as_ref().unwrap().pos_in_world_m[2]);
                    }
                    // Skipped samples on a busy machine: the take-off lasts many of them.
                    Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                    Err(tokio::sync::broadcast::error::RecvError::Closed) => break,
                },
                n = notices.recv() => match n {
                    Ok(Notice::Event(e)) => events.push(e),
                    Ok(_) | Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                    Err(tokio::sync::broadcast::error::RecvError::Closed) => break,
                },
            }
        }
        (took_off, max_z, sticks_untouched, events)
    });

    let args = gcs::headless::HeadlessArgs {
        connect: server.local_addr(),
        auth_dir: dir.clone(),
        goals: vec![gcs::headless::Goal::GoTo([11.5, 5.5, 5.2]), gcs::headless::Goal::Land],
        platform_prior: Some(([12.5, 6.4, 0.0], 0.5)),
        takeoff_m: Some(5.0),
        until: gcs::headless::Until::Landed,
        timeout: Duration::from_secs(150),
        tolerance_m: 0.5,
        print_every: 0,
        station_name: "mission".into(),
        observe: false,
    };
    gcs::headless::run(&args, std::io::sink()).await.unwrap();

    let _ = stop.send(());
    let (took_off, max_z, sticks_untouched, events) = watch.await.unwrap();
    assert!(sticks_untouched, "nobody touched the sticks");
    assert!(took_off, "telemetry showed the take-off");
    assert!(max_z > 4.5, "climbed to {max_z:.2} m");
    assert_eq!(server.stats.pilot_used.load(Ordering::Relaxed), 0);
    let t = telemetry_until(&watcher, T, |t| t.landed).await;
    let truth = t.truth.clone().unwrap();
    assert!(truth.on_platform, "landed on the platform");
    check_mission_events(&events, truth.touchdown_at_s);
    let e = heliland_tests::link::landing_error_m(&truth);
    assert!(e < 0.3, "landing error {e:.3} m");
    watcher.close().await;
    server.shutdown().await;
}

/// The events a station heard during the mission: each at the vehicle time it happened, in
/// order: the modes one after the other from the ground to the landing's end, the target found
/// before the first step, one touchdown after the take-off, on the platform, at the moment the
/// skids touched (`touchdown_at_s`, the truth's of the landing). (The skids settling at the
/// start, from 0.22 m, is a touchdown too, before the station connected or not.)
fn check_mission_events(events: &[Event], touchdown_at_s: Option<f64>) {
    assert!(events.windows(2).all(|w| w[0].seq < w[1].seq), "seq increases");
    assert!(events.windows(2).all(|w| w[0].time_s <= w[1].time_s), "in the order they happened");
    let modes: Vec<(ModeWire, ModeWire, &str)> = events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::ModeChanged { from, to, reason } => Some((*from, *to, reason.as_str())),
            _ => None,
        })
        .collect();
    assert!(modes.windows(2).all(|w| w[0].1 == w[1].0), "one mode after the other: {modes:?}");
    assert_eq!(modes.first().map(|m| (m.0, m.1)), Some((ModeWire::Idle, ModeWire::TakingOff)));
    assert!(modes.contains(&(ModeWire::Assisted, ModeWire::Landing, "")), "{modes:?}");
    assert_eq!(modes.last(), Some(&(ModeWire::Landing, ModeWire::Idle, "landed")));
    let at = |f: fn(&EventKind) -> bool| events.iter().find(|e| f(&e.kind)).map(|e| e.time_s);
    let found = at(|k| matches!(k, EventKind::TargetFound)).expect("the target found");
    let step = at(|k| matches!(k, EventKind::StepChanged { .. })).expect("a step");
    assert!(found <= step, "a step needs the target in view: found {found}, step {step}");
    let took_off = at(|k| matches!(k, EventKind::ModeChanged { to: ModeWire::TakingOff, .. }));
    let touchdowns: Vec<&Event> = events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Touchdown { .. }) && Some(e.time_s) > took_off)
        .collect();
    assert_eq!(touchdowns.len(), 1, "{touchdowns:?}");
    assert!(matches!(touchdowns[0].kind, EventKind::Touchdown { on_platform: true, .. }));
    assert_eq!(Some(touchdowns[0].time_s), touchdown_at_s, "the tick the skids touched");
}

/// A take-off is refused in the air (wrong mode) and for a bad height (invalid argument).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn take_off_is_refused_in_the_air_and_for_bad_heights() {
    let (server, dir) = serve("takeoff-refused", 5.0, 3).unwrap();
    let a = station(server.local_addr(), &dir, "a").unwrap();
    a.wait_connected(T).await.unwrap();
    assert!(a.command(Command::TakeCommand).await.unwrap().is_accepted());
    let r = a.command(Command::TakeOff { height_m: 5.0 }).await.unwrap();
    assert_eq!(r.code, Some(RejectCode::WrongMode), "hovering already: {r:?}");
    for h in [-1.0, f64::NAN, 1e6] {
        let r = a.command(Command::TakeOff { height_m: h }).await.unwrap();
        assert_eq!(r.code, Some(RejectCode::InvalidArgument), "{h}: {r:?}");
    }
    a.close().await;
    server.shutdown().await;
}

/// The commander flies by the sticks; when its samples stop, the sticks centre (the stabiliser
/// levels the helicopter) although the switch stays in manual; when its link ends, the
/// computer takes over and holds. Real time (x1): staleness is judged in vehicle time.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stale_pilot_samples_centre_the_sticks() {
    let (server, dir) = serve("pilot-stale", 1.0, 4).unwrap();
    let pilot = station(server.local_addr(), &dir, "pilot").unwrap();
    let watcher = station(server.local_addr(), &dir, "watcher").unwrap();
    pilot.wait_connected(T).await.unwrap();
    watcher.wait_connected(T).await.unwrap();
    assert!(pilot.command(Command::TakeCommand).await.unwrap().is_accepted());
    let roll = |t: &Telemetry| t.truth.as_ref().unwrap().euler_rad[0].to_degrees();

    // 1 s of a right roll stick at 50 Hz.
    for _ in 0..50 {
        pilot.pilot([0.3, 0.0, 0.0, 0.0], true).unwrap();
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let t = telemetry_until(&watcher, T, |_| true).await;
    assert_eq!(t.control, ControlWire::Pilot);
    assert_eq!(t.mode, ModeWire::Manual);
    assert!(t.pilot_age_s.is_some_and(|a| a < 0.2), "fresh sticks: {:?}", t.pilot_age_s);
    assert!(roll(&t) > 3.0, "the roll stick banks right: {:.1} deg", roll(&t));

    // Silence: the sticks centre and the stabiliser levels; the pilot keeps control.
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let t = telemetry_until(&watcher, T, |_| true).await;
    assert_eq!(t.control, ControlWire::Pilot, "the switch stays where it was");
    assert!(t.pilot_age_s.is_some_and(|a| a > 1.0), "{:?}", t.pilot_age_s);
    assert!(roll(&t).abs() < 1.0, "centred sticks level the helicopter: {:.2} deg", roll(&t));
    // The switch wins over commands: a landing is refused while the pilot has control.
    let land = Command::SetMode { mode: protocol::msg::ModeRequest::Landing };
    let r = pilot.command(land).await.unwrap();
    assert_eq!(r.code, Some(RejectCode::WrongMode), "{r:?}");

    // The pilot's link ends: nobody can fly the sticks, the computer holds.
    pilot.close().await;
    let t = telemetry_until(&watcher, T, |t| t.control == ControlWire::Computer).await;
    assert_eq!(t.mode, ModeWire::Assisted);
    watcher.close().await;
    server.shutdown().await;
}

/// Reordered pilot datagrams are dropped (the switch does not flip back on an old sample), and
/// an observer's samples are ignored.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reordered_and_observer_pilot_samples_are_dropped() {
    let (server, dir) = serve("pilot-order", 2.0, 5).unwrap();
    let watcher = station(server.local_addr(), &dir, "watcher").unwrap();
    watcher.wait_connected(T).await.unwrap();
    let (ep, conn) = raw_connect(server.local_addr(), &dir).await.unwrap();
    let (mut send, _recv) = conn.open_bi().await.unwrap();
    let hello =
        Hello { version: protocol::PROTOCOL_VERSION, station_id: 77, station_name: "raw".into() };
    send.write_all(&encode_frame(&Message::Hello(hello)).unwrap()).await.unwrap();
    let sample = |seq, manual| {
        let p = PilotSticks { seq, sticks: [0.0, 0.0, 0.0, 0.0], manual, sent_ms: seq };
        bytes::Bytes::from(encode(&Message::Pilot(p)).unwrap())
    };
    tokio::time::sleep(Duration::from_millis(300)).await;
    // Not the commander yet: ignored.
    conn.send_datagram(sample(1, true)).unwrap();
    tokio::time::sleep(Duration::from_millis(200)).await;
    let take = CommandRequest { id: 1, command: Command::TakeCommand };
    send.write_all(&encode_frame(&Message::Command(take)).unwrap()).await.unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    conn.send_datagram(sample(10, true)).unwrap();
    tokio::time::sleep(Duration::from_millis(50)).await;
    // Older than the last used: an "auto" that must not count.
    conn.send_datagram(sample(5, false)).unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let s = &server.stats;
    let counts = |s: &airside::link::Stats| {
        [&s.pilot_used, &s.pilot_out_of_order, &s.pilot_not_commander]
            .map(|c| c.load(Ordering::Relaxed))
    };
    eprintln!("pilot samples used, out of order, not from the commander: {:?}", counts(s));
    assert_eq!(s.pilot_not_commander.load(Ordering::Relaxed), 1);
    assert_eq!(s.pilot_used.load(Ordering::Relaxed), 1);
    assert_eq!(s.pilot_out_of_order.load(Ordering::Relaxed), 1);
    let t = telemetry_until(&watcher, T, |_| true).await;
    assert_eq!(t.control, ControlWire::Pilot, "the reordered `auto` was dropped");
    // A newer sample does count.
    conn.send_datagram(sample(11, false)).unwrap();
    let t = telemetry_until(&watcher, T, |t| t.control == ControlWire::Computer).await;
    assert_eq!(t.mode, ModeWire::Assisted, "back to autonomous: a hold");
    ep.close(quinn::VarInt::from_u32(0), b"");
    watcher.close().await;
    server.shutdown().await;
}
