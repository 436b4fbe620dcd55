//! The QUIC link end to end on loopback: access control, observers and command authority, bad
//! bytes, the link-loss failsafe and a reconnect, a go-to flown only through the protocol, and
//! (once the landing mode is wired) a whole landing.

// Helpers in this test file panic on failure like the tests they serve.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use heliland_tests::link::{
    Relay, close_code, raw_connect, serve, serve_full_stack, serve_with, station,
};
use protocol::client::{Client, ClientError, ClientOptions, Notice};
use protocol::codec::{ErrorCode, encode, encode_frame};
use protocol::msg::{Command, EventKind, Hello, Message, RejectCode, Telemetry};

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

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_station_without_the_operator_certificate_is_refused() {
    let (server, dir) = serve("refuse", 1.0, 1).unwrap();
    let addr = server.local_addr();
    let vehicle = protocol::tls::load_cert(&dir.join(protocol::tls::VEHICLE_CERT)).unwrap();
    let pin = protocol::tls::fingerprint(&vehicle);

    // An impostor's own identity, the right pin: the vehicle refuses it at the handshake.
    let impostor = protocol::tls::generate_identity("impostor").unwrap();
    let c = Client::start(ClientOptions::new(
        addr,
        protocol::tls::client_config(impostor, pin).unwrap(),
    ))
    .unwrap();
    assert!(matches!(c.wait_connected(T).await, Err(ClientError::AuthRefused(_))));
    c.close().await;

    // The operator identity, but pinned to another vehicle: the station refuses the vehicle.
    let other = protocol::tls::generate_identity("other").unwrap();
    let op = protocol::tls::operator_identity(&dir).unwrap();
    let c = Client::start(ClientOptions::new(
        addr,
        protocol::tls::client_config(op, protocol::tls::fingerprint(&other.cert)).unwrap(),
    ))
    .unwrap();
    assert!(matches!(c.wait_connected(T).await, Err(ClientError::AuthRefused(_))));
    c.close().await;

    assert!(server.stats.refused_handshakes.load(Ordering::Relaxed) >= 1);
    // The real operator gets in.
    let ok = station(addr, &dir, "operator").unwrap();
    ok.wait_connected(T).await.unwrap();
    ok.close().await;
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_observer_watches_while_a_commander_flies_a_go_to_over_the_link() {
    let (server, dir) = serve("goto", 10.0, 2).unwrap();
    let addr = server.local_addr();
    let a = station(addr, &dir, "commander").unwrap();
    let b = station(addr, &dir, "observer").unwrap();
    a.wait_connected(T).await.unwrap();
    b.wait_connected(T).await.unwrap();
    let mut b_notices = b.subscribe();

    assert!(a.command(Command::TakeCommand).await.unwrap().is_accepted());
    let r = b.command(Command::TakeCommand).await.unwrap();
    assert_eq!(r.code, Some(RejectCode::NotCommander), "{r:?}");
    let target = [4.0, -3.0, 7.0];
    let r = b.command(Command::GoTo { pos_in_world_m: target, yaw_rad: None }).await.unwrap();
    assert_eq!(r.code, Some(RejectCode::NotCommander));
    let r = a
        .command(Command::GoTo { pos_in_world_m: [f64::NAN, 0.0, 5.0], yaw_rad: None })
        .await
        .unwrap();
    assert_eq!(r.code, Some(RejectCode::InvalidArgument));
    let r = a.command(Command::GoTo { pos_in_world_m: target, yaw_rad: None }).await.unwrap();
    assert!(r.is_accepted(), "{r:?}");

    // Both stations see the flight; the simulated truth reaches the target.
    let t = telemetry_until(&b, Duration::from_secs(40), |t| {
        t.truth.as_ref().is_some_and(|x| dist(&x.pos_in_world_m, &target) < 0.3)
            && t.state.vel_in_world_mps.iter().all(|v| v.abs() < 0.2)
    })
    .await;
    assert_eq!(t.stations, 2);
    assert_eq!(t.commander, Some(a.station_id()));
    assert!(!t.gps.is_empty() || a.latest_telemetry().is_some_and(|t| t.seq > 0));
    assert!(a.latest_telemetry().unwrap().seq > 10);

    // The observer heard the authority change; then command is handed over explicitly.
    let mut heard = false;
    while let Ok(n) = b_notices.try_recv() {
        if let Notice::Event(e) = n {
            heard |= matches!(e.kind, EventKind::CommanderChanged { commander: Some(c) } if c == a.station_id());
        }
    }
    assert!(heard, "the observer was told who commands");
    assert!(a.command(Command::ReleaseCommand).await.unwrap().is_accepted());
    assert!(b.command(Command::TakeCommand).await.unwrap().is_accepted());
    assert_eq!(a.command(Command::Hold).await.unwrap().code, Some(RejectCode::NotCommander));
    assert!(b.command(Command::Hold).await.unwrap().is_accepted());

    let applied = server.stats.applied();
    assert_eq!(applied.len(), 2, "only the valid go-to and the hold were applied: {applied:?}");
    a.close().await;
    b.close().await;
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_bytes_close_only_that_connection_and_the_vehicle_flies_on() {
    let (server, dir) = serve("garbage", 5.0, 3).unwrap();
    let addr = server.local_addr();
    let watcher = station(addr, &dir, "watcher").unwrap();
    watcher.wait_connected(T).await.unwrap();
    telemetry_until(&watcher, T, |_| true).await;

    let hello = |version| {
        encode_frame(&Message::Hello(Hello { version, station_id: 99, station_name: "raw".into() }))
            .unwrap()
    };
    let unknown = {
        let v = ciborium::value::Value::Map(vec![(
            ciborium::value::Value::Text("type".into()),
            ciborium::value::Value::Text("teleport".into()),
        )]);
        let mut body = Vec::new();
        ciborium::into_writer(&v, &mut body).unwrap();
        let mut f = (body.len() as u32).to_be_bytes().to_vec();
        f.extend(body);
        f
    };
    enum Bad {
        Datagram(Vec<u8>),
        Stream(Vec<u8>, bool),
    }
    let cases: Vec<(&str, Bad, ErrorCode)> = vec![
        ("garbage datagram", Bad::Datagram(vec![0xde, 0xad, 0xbe, 0xef]), ErrorCode::Malformed),
        (
            "command in a datagram",
            Bad::Datagram(
                encode(&Message::Command(protocol::msg::CommandRequest {
                    id: 1,
                    command: Command::Hold,
                }))
                .unwrap(),
            ),
            ErrorCode::ProtocolViolation,
        ),
        (
            "garbage stream bytes",
            Bad::Stream(vec![0, 0, 0, 6, 0xff, 0x13, 0x37, 0, 1, 2], false),
            ErrorCode::Malformed,
        ),
        (
            "oversized frame",
            Bad::Stream(vec![0x00, 0x20, 0x00, 0x00, 1, 2, 3], false),
            ErrorCode::FrameTooLarge,
        ),
        (
            "truncated frame",
            Bad::Stream(vec![0, 0, 0, 100, 1, 2, 3, 4, 5], true),
            ErrorCode::TruncatedFrame,
        ),
        ("unknown message type", Bad::Stream(unknown, false), ErrorCode::UnknownMessageType),
        (
            "wrong version",
            Bad::Stream(hello(protocol::PROTOCOL_VERSION + 1), false),
            ErrorCode::UnsupportedVersion,
        ),
    ];
    for (name, bad, want) in cases {
        let before = watcher.latest_telemetry().unwrap();
        let (ep, conn) = raw_connect(addr, &dir).await.unwrap();
        let (mut send, _recv) = conn.open_bi().await.unwrap();
        match bad {
            Bad::Datagram(d) => {
                send.write_all(&hello(protocol::PROTOCOL_VERSION)).await.unwrap();
                tokio::time::sleep(Duration::from_millis(100)).await;
                conn.send_datagram(bytes::Bytes::from(d)).unwrap();
            }
            Bad::Stream(b, finish) => {
                if want != ErrorCode::UnsupportedVersion && want != ErrorCode::TruncatedFrame {
                    send.write_all(&hello(protocol::PROTOCOL_VERSION)).await.unwrap();
                }
                send.write_all(&b).await.unwrap();
                if finish {
                    send.finish().unwrap();
                }
            }
        }
        let code = close_code(&conn, Duration::from_secs(5)).await;
        assert_eq!(code, Some(want.as_u32()), "{name}: closed with {code:?}, want {}", want.name());
        ep.close(quinn::VarInt::from_u32(0), b"");
        // The vehicle flies on and keeps serving the watcher.
        let after =
            telemetry_until(&watcher, Duration::from_secs(5), |t| t.seq > before.seq + 5).await;
        assert!(after.time_s > before.time_s, "{name}: the simulation kept running");
    }
    assert!(matches!(watcher.status(), protocol::client::LinkStatus::Connected(_)));
    watcher.close().await;
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dropped_link_triggers_the_failsafe_and_a_reconnect_applies_nothing_twice() {
    let (server, dir) = serve("failsafe", 5.0, 4).unwrap();
    let addr = server.local_addr();
    let relay = Relay::start(addr).await.unwrap();
    let a = station(relay.addr, &dir, "commander-over-relay").unwrap();
    let watcher = station(addr, &dir, "watcher").unwrap();
    a.wait_connected(T).await.unwrap();
    watcher.wait_connected(T).await.unwrap();
    let mut notices = watcher.subscribe();
    assert!(a.command(Command::TakeCommand).await.unwrap().is_accepted());
    let far = [30.0, 0.0, 6.0];
    assert!(
        a.command(Command::GoTo { pos_in_world_m: far, yaw_rad: None })
            .await
            .unwrap()
            .is_accepted()
    );

    // Cut the vehicle-to-station direction, then command: the vehicle applies it, the result is
    // lost, the station times out and reconnects, retrying the same id.
    relay.down.store(false, Ordering::Relaxed);
    let second = [30.0, 5.0, 6.0];
    let a = Arc::new(a);
    let pending = {
        let a = a.clone();
        tokio::spawn(async move {
            a.command(Command::GoTo { pos_in_world_m: second, yaw_rad: None }).await
        })
    };
    // The failsafe fires once the vehicle loses the commander's connection.
    let failsafe = tokio::time::timeout(Duration::from_secs(10), async {
        loop {
            if let Ok(Notice::Event(e)) = notices.recv().await
                && let EventKind::Failsafe { action } = e.kind
            {
                return action;
            }
        }
    })
    .await
    .expect("a failsafe event");
    assert_eq!(failsafe, "holding position");
    assert_eq!(server.stats.failsafes.load(Ordering::Relaxed), 1);
    // Holding: the reference stops short of the go-to targets.
    let t = watcher.latest_telemetry().unwrap();
    assert!(dist(&t.reference.pos_in_world_m, &second) > 5.0, "holding, not flying on");

    relay.down.store(true, Ordering::Relaxed);
    let r = tokio::time::timeout(Duration::from_secs(15), pending).await.unwrap().unwrap().unwrap();
    assert!(
        r.is_accepted() && r.duplicate,
        "the retried id was answered, not applied again: {r:?}"
    );
    let applied = server.stats.applied();
    let ids: Vec<u64> = applied.iter().map(|x| x.id).collect();
    let mut dedup = ids.clone();
    dedup.dedup();
    assert_eq!(ids, dedup, "no command id applied twice: {applied:?}");
    assert_eq!(applied.len(), 2);
    // The reconnected station still commands.
    assert!(matches!(a.status(), protocol::client::LinkStatus::Connected(_)));
    assert!(a.command(Command::Hold).await.unwrap().is_accepted());
    watcher.close().await;
    server.shutdown().await;
}

/// Stand-in hooks: a "landing" that only sets a flag, and a tiny camera image. They check that
/// the server routes landing commands, landing state and camera frames through the hooks.
#[derive(Debug, Default)]
struct FakeLanding {
    landing: bool,
    prior: Option<[f64; 4]>,
}

impl airside::link::LandingHooks for FakeLanding {
    fn land(&mut self, _v: &mut airside::runtime::Vehicle) -> Result<(), airside::link::Refusal> {
        self.landing = true;
        Ok(())
    }
    fn set_platform_prior(
        &mut self,
        _v: &mut airside::runtime::Vehicle,
        p: nalgebra::Vector3<f64>,
        heading_rad: f64,
    ) -> Result<(), airside::link::Refusal> {
        self.prior = Some([p.x, p.y, p.z, heading_rad]);
        Ok(())
    }
    fn is_landing(&self, _v: &airside::runtime::Vehicle) -> bool {
        self.landing
    }
    fn landing_step(&self, _v: &airside::runtime::Vehicle) -> Option<protocol::msg::LandingStep> {
        self.landing.then(|| protocol::msg::LandingStep {
            rh_m: 5.0,
            d_m: 1.0,
            s_mps: 0.1,
            a_m: 0.05,
            d_max_m: Some(0.7),
            s_max_mps: Some(0.2),
            a_max_m: Some(0.2),
            blocked_by: "d".into(),
        })
    }
    fn camera_frame(
        &mut self,
        v: &airside::runtime::Vehicle,
    ) -> Option<protocol::msg::CameraFrame> {
        Some(protocol::msg::CameraFrame {
            seq: 1,
            time_s: v.time_s(),
            width_px: 16,
            height_px: 12,
            gray8: vec![128; 16 * 12],
            downscale: 4,
            corners_px: vec![[1.0, 2.0], [3.0, 4.0]],
        })
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn landing_commands_state_and_camera_frames_go_through_the_hooks() {
    let (server, dir) = serve_with("hooks", 5.0, 6, FakeLanding::default()).unwrap();
    let addr = server.local_addr();
    let relay = Relay::start(addr).await.unwrap();
    let a = station(relay.addr, &dir, "lander").unwrap();
    let watcher = station(addr, &dir, "watcher").unwrap();
    a.wait_connected(T).await.unwrap();
    watcher.wait_connected(T).await.unwrap();
    let mut notices = watcher.subscribe();
    assert!(a.command(Command::TakeCommand).await.unwrap().is_accepted());
    let prior = Command::SetPlatformPrior { pos_in_world_m: [12.0, 6.0, 0.0], heading_rad: 0.5 };
    assert!(a.command(prior).await.unwrap().is_accepted());
    let land = Command::SetMode { mode: protocol::msg::ModeRequest::Landing };
    assert!(a.command(land).await.unwrap().is_accepted());
    let t = telemetry_until(&watcher, T, |t| t.mode == protocol::msg::ModeWire::Landing).await;
    assert_eq!(t.landing.as_ref().map(|l| l.rh_m), Some(5.0));

    // A landing carries on when the commander's link drops (the default policy).
    relay.up.store(false, Ordering::Relaxed);
    relay.down.store(false, Ordering::Relaxed);
    let (mut camera, mut mode_changed, mut action) = (false, false, None);
    let _ = tokio::time::timeout(Duration::from_secs(10), async {
        while action.is_none() || !camera {
            match notices.recv().await {
                Ok(Notice::Camera(f)) => {
                    camera |= f.gray8.len() == 16 * 12 && f.corners_px.len() == 2
                }
                Ok(Notice::Event(e)) => match e.kind {
                    EventKind::ModeChanged { .. } => mode_changed = true,
                    EventKind::Failsafe { action: a } => action = Some(a),
                    _ => {}
                },
                _ => {}
            }
        }
    })
    .await;
    assert!(camera, "camera frames reach the stations");
    assert_eq!(action.as_deref(), Some("landing continues"));
    // The events are the vehicle's own (its autopilot's): a landing the hooks stand in for
    // shows in telemetry's mode, but the vehicle never changed mode, so no event says it did.
    assert!(!mode_changed, "a mode_changed event the vehicle did not make");
    a.close().await;
    watcher.close().await;
    server.shutdown().await;
}

/// The whole landing over the link, driven by `gcs headless --land --until landed`, with the
/// camera, vision and the EKF in the loop (the simulation runs as fast as rendering allows, up
/// to x10), from a platform prior 1.4 m off the true board (at 12, 6, heading 30 degrees).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_whole_landing_over_the_link() {
    let (server, dir) = serve_full_stack("landing", 10.0, 5).unwrap();
    let args = gcs::headless::HeadlessArgs {
        connect: server.local_addr(),
        auth_dir: dir.clone(),
        goals: vec![gcs::headless::Goal::Land],
        platform_prior: Some(([13.0, 5.0, 0.0], 30f64.to_radians())),
        takeoff_m: None,
        until: gcs::headless::Until::Landed,
        timeout: Duration::from_secs(120),
        tolerance_m: 0.5,
        print_every: 0,
        station_name: "lander".into(),
        observe: false,
    };
    gcs::headless::run(&args, std::io::sink()).await.unwrap();
    let watcher = station(server.local_addr(), &dir, "judge").unwrap();
    watcher.wait_connected(T).await.unwrap();
    let t = telemetry_until(&watcher, T, |t| t.landed).await;
    let truth = t.truth.clone().unwrap();
    let e = heliland_tests::link::landing_error_m(&truth);
    assert!(e < 0.3, "landing error {e:.3} m");
    watcher.close().await;
    server.shutdown().await;
}

/// Real camera frames (downscaled, with the detected corners) reach a station on their own
/// stream while telemetry keeps flowing.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_camera_frames_reach_the_station() {
    let (server, dir) = serve_full_stack("camera", 1.0, 7).unwrap();
    let watcher = station(server.local_addr(), &dir, "watcher").unwrap();
    watcher.wait_connected(T).await.unwrap();
    let mut notices = watcher.subscribe();
    let frame = tokio::time::timeout(Duration::from_secs(10), async {
        loop {
            if let Ok(Notice::Camera(f)) = notices.recv().await {
                return f;
            }
        }
    })
    .await
    .expect("a camera frame within 10 s");
    assert_eq!((frame.width_px, frame.height_px, frame.downscale), (320, 240, 2));
    assert_eq!(frame.gray8.len(), 320 * 240);
    // The ground texture is not flat grey.
    let (lo, hi) = frame.gray8.iter().fold((255u8, 0u8), |(l, h), &p| (l.min(p), h.max(p)));
    assert!(hi - lo > 40, "grey levels {lo}..{hi}");
    let t = telemetry_until(&watcher, T, |_| true).await;
    assert!(t.time_s > 0.0);
    watcher.close().await;
    server.shutdown().await;
}

fn raw_hello(station_id: u64) -> Vec<u8> {
    encode_frame(&Message::Hello(Hello { version: 1, station_id, station_name: "raw".into() }))
        .unwrap()
}

/// Not CBOR inside a well-formed frame: `malformed`.
const GARBAGE_FRAME: [u8; 10] = [0, 0, 0, 6, 0xff, 0x13, 0x37, 0, 1, 2];

/// §7: the error close reaches the station with its code even when the vehicle's packets are
/// lost for a while right after the error (a lost CONNECTION_CLOSE is otherwise answered with
/// stateless resets once the vehicle has forgotten the connection, and the station learns no
/// code).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_error_close_reaches_the_station_through_lost_packets() {
    let (server, dir) = serve("lost-close", 1.0, 4).unwrap();
    let relay = Relay::start(server.local_addr()).await.unwrap();
    let (ep, conn) = raw_connect(relay.addr, &dir).await.unwrap();
    let (mut send, _recv) = conn.open_bi().await.unwrap();
    send.write_all(&raw_hello(41)).await.unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    // The vehicle's answers to the bad frame are lost for 400 ms.
    relay.down.store(false, Ordering::Relaxed);
    send.write_all(&GARBAGE_FRAME).await.unwrap();
    tokio::time::sleep(Duration::from_millis(400)).await;
    relay.down.store(true, Ordering::Relaxed);
    let code = close_code(&conn, Duration::from_secs(5)).await;
    assert_eq!(code, Some(ErrorCode::Malformed.as_u32()), "closed with {code:?}");
    ep.close(quinn::VarInt::from_u32(0), b"");
    server.shutdown().await;
}

/// §7 under concurrency: many stations closed for bad bytes at once each learn their code.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_error_closes_each_reach_their_station() {
    let (server, dir) = serve("many-closes", 1.0, 4).unwrap();
    let addr = server.local_addr();
    let mut tasks = Vec::new();
    for i in 0..40u64 {
        let dir = dir.clone();
        tasks.push(tokio::spawn(async move {
            let (ep, conn) = raw_connect(addr, &dir).await.unwrap();
            let (mut send, _recv) = conn.open_bi().await.unwrap();
            send.write_all(&raw_hello(100 + i)).await.unwrap();
            tokio::time::sleep(Duration::from_millis(100 + 37 * (i % 9))).await;
            let bad = if i % 2 == 0 { GARBAGE_FRAME.to_vec() } else { raw_hello(100 + i) };
            send.write_all(&bad).await.unwrap();
            let code = close_code(&conn, Duration::from_secs(10)).await;
            ep.close(quinn::VarInt::from_u32(0), b"");
            (i, code)
        }));
    }
    for t in tasks {
        let (i, code) = t.await.unwrap();
        let want = if i % 2 == 0 { ErrorCode::Malformed } else { ErrorCode::ProtocolViolation };
        assert_eq!(code, Some(want.as_u32()), "station {i}: closed with {code:?}");
    }
    server.shutdown().await;
}
