//! The MAVLink endpoint seen through the QUIC link: what it drops (unsigned, wrongly signed,
//! replayed, malformed, unknown ids, refused commands) and the ground stations it hears reach
//! every QUIC station's telemetry (`telemetry.mavlink`), as the station's link panel shows them.
//! Real sockets on loopback on both links; the MAVLink frames are built with the endpoint's own
//! codec (pymavlink drives the same endpoint independently in tests/mavlink).

// Helpers in this test file panic on failure like the tests they serve.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use airside::config::AirsideConfig;
use airside::mavlink::codec::Sender;
use airside::mavlink::signing::{Signer, timestamp_now};
use airside::mavlink::{DEFAULT_HEARTBEAT_TIMEOUT, MavlinkOptions, SecretKey};
use heliland_tests::link::{serve, station, telemetry_until};
use mavlink::dialects::common::*;
use mavlink::{MAVLinkV2MessageRaw, MavHeader};
use protocol::msg::{MavlinkDropsWire, Telemetry};

const T: Duration = Duration::from_secs(20);

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn take_off(height_m: f32) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        target_system: 1,
        target_component: 1,
        command: MavCmd::MAV_CMD_NAV_TAKEOFF,
        param7: height_m,
        ..Default::default()
    })
}

/// A MAVLink 2 frame without a signature.
fn unsigned(system_id: u32, component_id: u8, msg: &MavMessage) -> Vec<u8> {
    let mut raw = MAVLinkV2MessageRaw::new();
    raw.serialize_message(MavHeader { system_id, component_id, sequence: 0 }, msg);
    raw.raw_bytes().to_vec()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mavlink_drops_and_peers_reach_the_quic_telemetry() {
    let (server, dir) = serve("mavlink-panel", 1.0, 11).unwrap();
    let key = SecretKey::from_bytes([7; 32]);
    let opts = MavlinkOptions {
        addr: "udpin:127.0.0.1:0".parse().unwrap(),
        system_id: 1,
        key: key.clone(),
        insecure: false,
        heartbeat_timeout: DEFAULT_HEARTBEAT_TIMEOUT,
        cfg: AirsideConfig::defaults().unwrap(),
    };
    let mav = airside::mavlink::start(opts, server.port()).await.unwrap();
    let to = mav.local_addr;
    let quic = station(server.local_addr(), &dir, "watcher").unwrap();
    quic.wait_connected(T).await.unwrap();
    // Before any MAVLink station: the endpoint is there, nothing dropped, nobody heard.
    let t = telemetry_until(&quic, T, |t| t.mavlink.is_some()).await.unwrap();
    let m = t.mavlink.as_ref().unwrap();
    assert_eq!(m.dropped, MavlinkDropsWire::default());
    assert!(m.peers.is_empty(), "{m:?}");

    let gcs = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let mut good = Sender::new(255, 190, Signer::new(key.clone(), 0));
    let mut forger = Sender::new(250, 1, Signer::new(SecretKey::from_bytes([8; 32]), 0));
    let send = |b: Vec<u8>| {
        let gcs = &gcs;
        async move {
            gcs.send_to(&b, to).await.unwrap();
            // Apart, so no two frames share a datagram or race the endpoint's loop.
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    };
    let hb = good.encode(&heartbeat(), timestamp_now());
    send(hb.clone()).await;
    // The same signed frame again: its timestamp is not newer, a replay.
    send(hb).await;
    for _ in 0..2 {
        send(forger.encode(&heartbeat(), timestamp_now())).await;
    }
    for _ in 0..3 {
        send(unsigned(250, 1, &take_off(5.0))).await;
    }
    send(b"not mavlink at all".to_vec()).await;
    let mut unknown = good.encode(&heartbeat(), timestamp_now());
    unknown[7..10].copy_from_slice(&[0xff, 0xff, 0xff]);
    send(unknown).await;
    // Signed, but a take-off to NaN: refused for its value.
    send(good.encode(&take_off(f32::NAN), timestamp_now())).await;

    let want = MavlinkDropsWire {
        unsigned: 3,
        wrongly_signed: 2,
        replayed: 1,
        malformed: 1,
        unknown_id: 1,
        refused: 1,
    };
    let got =
        telemetry_until(&quic, T, |t| t.mavlink.as_ref().is_some_and(|m| m.dropped == want)).await;
    let Some(t) = got else {
        panic!("telemetry never carried {want:?}: last {:?}", quic.latest_telemetry());
    };
    let peers = &t.mavlink.as_ref().unwrap().peers;
    // Only the station whose frames were obeyed is a peer: the forger and the unsigned sender
    // are not.
    assert_eq!(peers.len(), 1, "{peers:?}");
    let p = &peers[0];
    assert_eq!((p.system_id, p.component_id), (255, 190));
    assert_eq!(p.address, gcs.local_addr().unwrap().to_string());
    assert!(p.signed && p.connected && !p.commander, "{p:?}");
    assert!(p.heartbeat_age_s < 2.0, "{p:?}");
    assert_eq!(t.stations, 2, "the QUIC station and the MAVLink one");
    assert_eq!(t.commander, None);

    // A signed hold (the vehicle starts in the air): the MAVLink station takes command, and
    // telemetry says so.
    let hold = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        target_system: 1,
        target_component: 1,
        command: MavCmd::MAV_CMD_NAV_LOITER_UNLIM,
        ..Default::default()
    });
    send(good.encode(&hold, timestamp_now())).await;
    let is_commander =
        |t: &Telemetry| t.mavlink.as_ref().is_some_and(|m| m.peers.iter().any(|p| p.commander));
    let t = telemetry_until(&quic, T, is_commander).await.expect("the MAVLink station commands");
    let p = &t.mavlink.as_ref().unwrap().peers[0];
    assert_eq!(t.commander, Some(p.station_id));
    assert_eq!(t.mavlink.as_ref().unwrap().dropped, want, "nothing more dropped");
    // The heartbeat age grows while no heartbeat comes (the hold is no heartbeat).
    let t = telemetry_until(&quic, T, |t| {
        t.mavlink.as_ref().is_some_and(|m| m.peers.first().is_some_and(|p| p.heartbeat_age_s > 1.0))
    })
    .await
    .expect("the heartbeat age grows");
    assert!(t.mavlink.as_ref().unwrap().peers[0].connected);

    quic.close().await;
    mav.shutdown().await;
    server.shutdown().await;
}

/// One position as each link gave it: vehicle time (ms), world ENU metres.
#[derive(Debug, Clone, Copy)]
struct Fix {
    time_ms: u32,
    pos_in_world_m: [f64; 3],
}

/// Issue 20: MAVLink's positions are the QUIC telemetry's within a sample. One vehicle, both
/// links: a QUIC station flies a go-to while a MAVLink station listens; each GLOBAL_POSITION_INT
/// (through `[geo]`) and LOCAL_POSITION_NED (NED to ENU) is compared with the QUIC sample of
/// the same vehicle time.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mavlink_positions_are_the_quic_telemetrys_within_a_sample() {
    let (server, dir) = serve("mavlink-positions", 2.0, 12).unwrap();
    let key = SecretKey::from_bytes([9; 32]);
    let cfg = AirsideConfig::defaults().unwrap();
    let geo = cfg.geo;
    let opts = MavlinkOptions {
        addr: "udpin:127.0.0.1:0".parse().unwrap(),
        system_id: 1,
        key: key.clone(),
        insecure: false,
        heartbeat_timeout: DEFAULT_HEARTBEAT_TIMEOUT,
        cfg,
    };
    let mav = airside::mavlink::start(opts, server.port()).await.unwrap();
    let to = mav.local_addr;
    let quic = station(server.local_addr(), &dir, "pilot").unwrap();
    quic.wait_connected(T).await.unwrap();
    // The vehicle starts in the air, holding (assisted).
    assert!(quic.command(protocol::msg::Command::TakeCommand).await.unwrap().is_accepted());
    let r = quic
        .command(protocol::msg::Command::GoTo { pos_in_world_m: [14.0, 8.0, 7.0], yaw_rad: None })
        .await
        .unwrap();
    assert!(r.is_accepted(), "{r:?}");

    // Both links for a while of the go-to.
    let listen = Duration::from_secs(6);
    let mut samples = quic.subscribe_telemetry();
    let quic_side = tokio::spawn(async move {
        let mut out: Vec<(Fix, f64)> = Vec::new();
        let _ = tokio::time::timeout(listen, async {
            while let Ok(t) = samples.recv().await {
                let v = t.state.vel_in_world_mps;
                let fix = Fix {
                    time_ms: (t.time_s.max(0.0) * 1000.0) as u32,
                    pos_in_world_m: t.state.pos_in_world_m,
                };
                out.push((fix, v[0].hypot(v[1])));
            }
        })
        .await;
        out
    });
    let gcs = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let mut me = Sender::new(255, 190, Signer::new(key, 0));
    let (mut global, mut local) = (Vec::new(), Vec::new());
    let end = tokio::time::Instant::now() + listen;
    let mut next_beat = tokio::time::Instant::now();
    let mut buf = vec![0u8; 65_536];
    while tokio::time::Instant::now() < end {
        if tokio::time::Instant::now() >= next_beat {
            gcs.send_to(&me.encode(&heartbeat(), timestamp_now()), to).await.unwrap();
            next_beat += Duration::from_secs(1);
        }
        let Ok(Ok((n, _))) =
            tokio::time::timeout(Duration::from_millis(200), gcs.recv_from(&mut buf)).await
        else {
            continue;
        };
        let (frames, _) = airside::mavlink::codec::split_datagram(&buf[..n]);
        for f in &frames {
            match airside::mavlink::codec::decode(f) {
                Some(MavMessage::GLOBAL_POSITION_INT(g)) => {
                    // Through [geo]: latitude, longitude and altitude above mean sea level.
                    let p = geo.to_world(
                        f64::from(g.lat) * 1e-7,
                        f64::from(g.lon) * 1e-7,
                        f64::from(g.alt) * 1e-3 - geo.origin_alt_m,
                    );
                    global.push(Fix { time_ms: g.time_boot_ms, pos_in_world_m: [p.x, p.y, p.z] });
                }
                Some(MavMessage::LOCAL_POSITION_NED(l)) => local.push(Fix {
                    time_ms: l.time_boot_ms,
                    // NED: x north, y east, z down.
                    pos_in_world_m: [f64::from(l.y), f64::from(l.x), -f64::from(l.z)],
                }),
                _ => {}
            }
        }
    }
    let quic_fixes = quic_side.await.unwrap();
    // Default rates: 5 Hz each, 6 s.
    assert!(
        global.len() >= 20 && local.len() >= 20,
        "{} global, {} local",
        global.len(),
        local.len()
    );

    // Tolerances: what each message's encoding allows (1e-7 degrees is 1.1 cm of latitude, the
    // altitude is in millimetres; LOCAL_POSITION_NED is f32, a few micrometres at 20 m). The
    // samples are 20 ms of wall time apart at 2x, so a neighbour is off by the distance flown
    // in 40 ms of vehicle time, checked below to be far more than these.
    let check = |what: &str, fixes: &[Fix], tol_h: f64, tol_v: f64| {
        let mut matched = 0;
        let mut fastest: f64 = 0.0;
        for f in fixes {
            let Some((q, speed)) = quic_fixes.iter().find(|(q, _)| q.time_ms == f.time_ms) else {
                continue;
            };
            matched += 1;
            fastest = fastest.max(*speed);
            let (a, b) = (f.pos_in_world_m, q.pos_in_world_m);
            let dh = (a[0] - b[0]).hypot(a[1] - b[1]);
            let dv = (a[2] - b[2]).abs();
            assert!(
                dh < tol_h && dv < tol_v,
                "{what} at {} ms: {a:?} against the QUIC sample's {b:?} ({dh:.4} m, {dv:.4} m)",
                f.time_ms
            );
        }
        // Nearly all are matched (a QUIC sample lost under load may leave a few unmatched).
        assert!(matched * 10 >= fixes.len() * 8, "{what}: {matched} of {} matched", fixes.len());
        // The go-to was under way: one sample off would be centimetres off.
        assert!(fastest * 0.04 > 2.0 * tol_h, "{what}: fastest {fastest:.2} m/s, too slow to tell");
    };
    check("GLOBAL_POSITION_INT", &global, 0.02, 0.002);
    check("LOCAL_POSITION_NED", &local, 0.001, 0.001);

    quic.close().await;
    mav.shutdown().await;
    server.shutdown().await;
}
