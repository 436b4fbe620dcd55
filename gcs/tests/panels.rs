//! The station's panels driven through egui_kittest: clicks go in through the accessibility
//! tree, commands come out on the link channel, results and telemetry go back in.

use std::sync::Arc;

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use gcs::app::StationApp;
use gcs::channels::{Inbound, channels};
use gcs::panels::commands::CommandPanel;
use gcs::panels::landing::LandingPanel;
use gcs::panels::link::LinkPanel;
use gcs::scene::pattern::Pattern;
use gcs::station::Station;
use protocol::client::LinkStatus;
use protocol::{Command, CommandResult, LandingStep, ModeRequest, RejectCode};

#[test]
fn pressing_land_sends_the_command_and_the_result_renders() {
    let (handle, mut net) = channels();
    let panel = CommandPanel::new(handle.commands.clone());
    let mut harness = Harness::new_ui_state(|ui, p: &mut CommandPanel| p.ui(ui), panel);
    harness.run();
    harness.get_by_label("Land").click();
    harness.run();

    let out = net.commands.try_recv().expect("a command on the link channel");
    assert_eq!(out.command, Command::SetMode { mode: ModeRequest::Landing });
    harness.get_by_label("pending…");

    let _ = harness.state_mut().on_result(out.ticket, CommandResult::accepted(7));
    harness.run();
    assert!(harness.query_by_label("pending…").is_none());
    harness.get_by_label("accepted");
}

#[test]
fn a_refusal_shows_why() {
    let (handle, mut net) = channels();
    let panel = CommandPanel::new(handle.commands.clone());
    let mut harness = Harness::new_ui_state(|ui, p: &mut CommandPanel| p.ui(ui), panel);
    harness.run();
    harness.get_by_label("Abort").click();
    harness.run();
    let out = net.commands.try_recv().expect("abort sent");
    assert_eq!(out.command, Command::Abort);
    let rtt = harness
        .state_mut()
        .on_result(out.ticket, CommandResult::rejected(3, RejectCode::WrongMode, "not landing"));
    assert!(rtt.is_some(), "a vehicle answer gives a round trip");
    harness.run();
    harness.get_by_label("refused: wrong mode: not landing");
}

#[test]
fn step_panel_lights_the_blocking_condition() {
    let mut station = Station::default();
    let mut t = gcs::fixtures::telemetry(100);
    t.landing = Some(LandingStep {
        rh_m: 4.0,
        d_m: 0.3,
        s_mps: 0.35,
        a_m: 0.1,
        d_max_m: Some(0.7),
        s_max_mps: Some(0.2),
        a_max_m: Some(0.2),
        blocked_by: String::new(),
    });
    station.ingest(Inbound::Telemetry(Arc::new(t)), 0.0, 0);
    let mut harness = Harness::new_ui_state(
        |ui, s: &mut (LandingPanel, Station)| s.0.ui(ui, &s.1),
        (LandingPanel, station),
    );
    harness.run();
    harness.get_by_label("rh = 4.0 m above the platform");
    harness.get_by_label("held back by: s");
    harness.get_by_label("0.35 m/s < 0.20");
    // d and a hold, s blocks.
    assert_eq!(harness.query_all_by_label("ok").count(), 2);
    assert_eq!(harness.query_all_by_label("blocks").count(), 1);
}

#[test]
fn link_panel_explains_a_refused_certificate() {
    let mut station = Station::default();
    station.ingest(
        Inbound::Status(LinkStatus::Lost {
            reason: "handshake: the cryptographic handshake failed".into(),
            code: None,
            auth_refused: true,
        }),
        0.0,
        0,
    );
    let mut harness = Harness::new_ui_state(
        |ui, s: &mut (LinkPanel, Station)| s.0.ui(ui, &s.1, 1.0),
        (LinkPanel, station),
    );
    harness.run();
    harness.get_by_label_contains("certificate refused");
    harness.get_by_label_contains("retrying");
}

#[test]
fn whole_app_shows_telemetry_from_the_inbox() {
    let (handle, net) = channels();
    let app = StationApp::new(handle, Ok(Pattern::fallback()), false);
    net.inbox.send(Inbound::StationId(42)).unwrap();
    net.inbox.send(Inbound::Telemetry(Arc::new(gcs::fixtures::telemetry(500)))).unwrap();
    let mut harness =
        Harness::builder().with_size(eframe::egui::vec2(1400.0, 900.0)).build_ui_state(
            |ui, app: &mut StationApp| {
                app.logic(ui.ctx());
                app.show(ui);
            },
            app,
        );
    harness.run_steps(3);
    assert!(harness.state().station.latest.is_some());
    harness.get_by_label("Telemetry");
    harness.get_by_label("rh = 5.0 m above the platform");
    harness.get_by_label_contains("held back by: d, a");
}

fn welcome() -> protocol::Welcome {
    protocol::Welcome {
        version: protocol::PROTOCOL_VERSION,
        vehicle_name: "sim".into(),
        simulated: true,
        commander: None,
        last_command_id: 0,
        features: Vec::new(),
        camera: None,
        platform: None,
        airframe: None,
    }
}

#[test]
fn loss_and_reconnection_raise_alerts_that_expire() {
    use gcs::station::{ALERT_SECONDS, AlertKind};
    let mut st = Station::default();
    st.ingest(Inbound::Status(LinkStatus::Connecting { attempt: 1 }), 0.0, 0);
    st.ingest(Inbound::Status(LinkStatus::Connected(Box::new(welcome()))), 0.5, 0);
    assert!(st.alerts.is_empty(), "a first connection is no news");
    st.ingest(
        Inbound::Status(LinkStatus::Lost {
            reason: "timed out".into(),
            code: None,
            auth_refused: false,
        }),
        10.0,
        0,
    );
    assert_eq!(st.alerts.last().map(|a| a.kind), Some(AlertKind::LinkLost));
    // Still down long after the alert time: the alert stays, and the loss is timed.
    for attempt in 1..20 {
        st.ingest(
            Inbound::Status(LinkStatus::Connecting { attempt }),
            10.0 + 2.0 * f64::from(attempt),
            0,
        );
    }
    st.expire_alerts(10.0 + 5.0 * ALERT_SECONDS);
    assert_eq!(st.alerts.iter().map(|a| a.kind).collect::<Vec<_>>(), [AlertKind::LinkLost]);
    let lost_for = st.link_lost_for_s(10.0 + 5.0 * ALERT_SECONDS).unwrap();
    assert!((lost_for - 5.0 * ALERT_SECONDS).abs() < 1e-9, "{lost_for}");
    // Back: the loss alert gives way to the reconnection's, which expires as alerts do.
    st.ingest(Inbound::Status(LinkStatus::Connected(Box::new(welcome()))), 60.0, 0);
    assert_eq!(st.alerts.iter().map(|a| a.kind).collect::<Vec<_>>(), [AlertKind::Reconnected]);
    assert!(st.link_lost_for_s(60.0).is_none());
    st.expire_alerts(60.0 + ALERT_SECONDS + 0.1);
    assert!(st.alerts.is_empty());
}

/// The top bar says the link is lost, and for how long, as long as it is.
#[test]
fn the_top_bar_shows_a_link_loss_while_it_lasts() {
    let (handle, net) = channels();
    let app = StationApp::new(handle, Ok(Pattern::fallback()), false);
    net.inbox.send(Inbound::Status(LinkStatus::Connected(Box::new(welcome())))).unwrap();
    net.inbox
        .send(Inbound::Status(LinkStatus::Lost {
            reason: "timed out".into(),
            code: None,
            auth_refused: false,
        }))
        .unwrap();
    let mut harness =
        Harness::builder().with_size(eframe::egui::vec2(1400.0, 900.0)).build_ui_state(
            |ui, app: &mut StationApp| {
                app.logic(ui.ctx());
                app.show(ui);
            },
            app,
        );
    harness.run_steps(3);
    harness.get_by_label_contains("LINK LOST for");
    harness.get_by_label_contains("link lost: timed out");
}

#[test]
fn camera_panel_shows_the_image_and_its_corners() {
    use gcs::panels::camera::CameraPanel;
    let mut station = Station::default();
    station.ingest(
        Inbound::Camera(Arc::new(protocol::CameraFrame {
            seq: 3,
            time_s: 12.5,
            width_px: 8,
            height_px: 6,
            gray8: vec![128; 48],
            downscale: 4,
            corners_px: vec![[1.0, 1.0], [6.0, 1.0], [6.0, 4.0]],
        })),
        0.0,
        0,
    );
    let mut harness = Harness::new_ui_state(
        |ui, s: &mut (CameraPanel, Station)| s.0.ui(ui, &s.1),
        (CameraPanel::default(), station),
    );
    harness.run();
    harness.get_by_label_contains("3 corners");
    harness.get_by_label_contains("8×6 (÷4)");
}

#[test]
fn touchdown_lands_in_the_platform_frame() {
    let mut st = Station::default();
    let mut t = gcs::fixtures::telemetry(10);
    if let Some(truth) = &mut t.truth {
        truth.platform_pos_in_world_m = [10.0, 5.0, 0.0];
        truth.platform_heading_rad = std::f64::consts::FRAC_PI_2;
        truth.pos_in_world_m = [10.0, 5.3, 0.2];
    }
    st.ingest(Inbound::Telemetry(Arc::new(t)), 0.0, 0);
    st.ingest(
        Inbound::Event(protocol::Event {
            seq: 1,
            time_s: 30.0,
            kind: protocol::EventKind::Touchdown { vz_mps: -0.4, on_platform: true },
        }),
        0.0,
        0,
    );
    let td = &st.touchdowns[0];
    // 0.3 m north of the centre is +x of a platform turned 90° counter-clockwise.
    assert!(
        (td.offset_in_platform_m[0] - 0.3).abs() < 1e-9 && td.offset_in_platform_m[1].abs() < 1e-9
    );
}

fn pilot_harness() -> (Harness<'static, gcs::panels::pilot::PilotPanel>, gcs::channels::NetEnds) {
    let (handle, net) = channels();
    let panel = gcs::panels::pilot::PilotPanel::new(handle.pilot.clone());
    let station = Station::default();
    // A 20 ms step: one frame per pilot sample.
    let harness = Harness::builder().with_step_dt(0.02).build_ui_state(
        move |ui, p: &mut gcs::panels::pilot::PilotPanel| {
            // The app's logic step, then its drawing.
            p.sample(ui.ctx());
            p.ui(ui, &station);
        },
        panel,
    );
    (harness, net)
}

#[test]
#[allow(clippy::float_cmp, reason = "key deflections are exact constants")]
fn pilot_keys_fly_the_sticks_and_m_flips_the_switch() {
    use eframe::egui::Key;
    let (mut h, net) = pilot_harness();
    h.step();
    assert!(!h.state().link_on && !h.state().manual);
    assert!(net.pilot.latest.borrow().is_none(), "nothing is sent while the pilot link is off");

    h.key_press(Key::M);
    h.step();
    assert!(h.state().manual, "M switches to manual");
    assert!(h.state().link_on, "manual turns the pilot link on");

    h.key_down(Key::W);
    h.key_down(Key::D);
    h.key_down(Key::ArrowUp);
    h.key_down(Key::Q);
    h.step();
    h.step();
    assert_eq!(h.state().sticks, [0.5, 0.5, 0.5, 0.5]);
    let last = net.pilot.latest.borrow().expect("samples sent while manual");
    assert!(last.manual);
    assert_eq!(last.sticks, [0.5, 0.5, 0.5, 0.5]);

    h.key_up(Key::W);
    h.key_up(Key::D);
    h.key_up(Key::ArrowUp);
    h.key_up(Key::Q);
    h.key_down(Key::S);
    h.key_down(Key::A);
    h.key_down(Key::ArrowDown);
    h.key_down(Key::E);
    h.step();
    assert_eq!(h.state().sticks, [-0.5, -0.5, -0.5, -0.5]);
    h.key_up(Key::S);
    h.key_up(Key::A);
    h.key_up(Key::ArrowDown);
    h.key_up(Key::E);
    h.step();
    assert_eq!(h.state().sticks, [0.0; 4], "released keys spring back to centre");

    // The switch button flips back to auto; samples keep coming so the vehicle hears it.
    h.get_by_label("Switch: MANUAL").click();
    h.step();
    assert!(!h.state().manual);
    let p = net.pilot.latest.borrow().expect("auto is sent too");
    assert!(!p.manual);
    // The pace of the datagrams is the network side's (`gcs::link::pace_pilot`, tested there),
    // not the frames': the panel only hands the latest sample over.
}

#[test]
fn take_off_button_sends_the_height() {
    let (handle, mut net) = channels();
    let panel = CommandPanel::new(handle.commands.clone());
    let mut harness = Harness::new_ui_state(|ui, p: &mut CommandPanel| p.ui(ui), panel);
    harness.run();
    harness.get_by_label("Take off").click();
    harness.run();
    let out = net.commands.try_recv().expect("take-off sent");
    assert_eq!(out.command, Command::TakeOff { height_m: 5.0 });
}

#[test]
fn the_top_bar_says_who_flies() {
    let (handle, net) = channels();
    let app = StationApp::new(handle, Ok(Pattern::fallback()), false);
    let mut t = gcs::fixtures::telemetry(500);
    t.control = protocol::ControlWire::Pilot;
    t.mode = protocol::ModeWire::Manual;
    t.pilot_age_s = Some(0.02);
    net.inbox.send(Inbound::Telemetry(Arc::new(t))).unwrap();
    let mut harness =
        Harness::builder().with_size(eframe::egui::vec2(1400.0, 900.0)).build_ui_state(
            |ui, app: &mut StationApp| {
                app.logic(ui.ctx());
                app.show(ui);
            },
            app,
        );
    harness.run_steps(3);
    assert!(harness.query_all_by_label_contains("CONTROL: PILOT").count() >= 1);
    let mut t = gcs::fixtures::telemetry(501);
    t.mode = protocol::ModeWire::TakingOff;
    net.inbox.send(Inbound::Telemetry(Arc::new(t))).unwrap();
    harness.run_steps(3);
    assert!(harness.query_all_by_label("CONTROL: COMPUTER (taking off)").count() >= 1);
}

/// Until a prior or a vision fix gives the vehicle a platform, the 3D view draws none for the
/// estimate (the filter's placeholder at the origin is not a platform).
#[test]
fn the_3d_view_draws_no_platform_estimate_until_one_exists() {
    use gcs::scene::SceneView;
    use gcs::scene::geometry::{Geometry, platform_pose};
    let build = |known: bool| {
        let mut t = gcs::fixtures::telemetry(10);
        t.truth = None;
        t.state.platform_known = known;
        let mut st = Station::default();
        st.ingest(Inbound::Telemetry(Arc::new(t)), 0.0, 0);
        let mut g = Geometry::default();
        SceneView::new(Ok(Pattern::fallback())).build(&st, &mut g);
        g
    };
    let (known, unknown) = (build(true), build(false));
    let t = gcs::fixtures::telemetry(10);
    let mut board = Geometry::default();
    board.platform(
        &platform_pose(t.state.platform_pos_in_world_m, t.state.platform_heading_rad),
        &Pattern::fallback(),
        false,
    );
    assert!(!board.tris.is_empty());
    assert_eq!(known.tris.len() - unknown.tris.len(), board.tris.len());
}

/// Land is not offered without a platform to land on; the panel says what is missing.
#[test]
fn land_says_what_is_missing_without_a_platform() {
    let (handle, _net) = channels();
    let mut panel = CommandPanel::new(handle.commands.clone());
    panel.platform_known = Some(false);
    let mut harness = Harness::new_ui_state(|ui, p: &mut CommandPanel| p.ui(ui), panel);
    harness.run();
    harness.get_by_label_contains("no platform to land on");
    harness.get_by_label("Set prior");
}

/// The station's Rerun scene is the connected vehicle's: its `welcome` sets it (not airside's
/// defaults), and a vehicle whose camera sits elsewhere gets its own mount (the frustum hangs
/// from it) when it answers instead. Its pattern is what the 3D view draws too.
#[test]
fn the_recording_and_the_view_follow_the_vehicles_welcome() {
    use recorder::{Recorder, Scene, paths};
    let (handle, net) = channels();
    let (rec, _storage) = recorder::sink::memory("station").unwrap();
    let mut app = StationApp::new(handle, Err(gcs::scene::pattern::NOT_DESCRIBED.into()), false)
        .with_recorder(Some(Recorder::new(rec, Scene::default())));
    assert_eq!(app.recording_scene(), Some(&Scene::default()));

    let first = protocol::fixtures::welcome_full();
    net.inbox.send(Inbound::Status(LinkStatus::Connected(Box::new(first.clone())))).unwrap();
    app.drain_inbox();
    assert_eq!(app.recording_scene(), Some(&Scene::from_welcome(&first)));
    let mount = |app: &StationApp| {
        let scene = app.recording_scene().unwrap();
        scene.static_entities().into_iter().find(|(p, _)| *p == paths::CAMERA).map(|(_, e)| e)
    };
    let first_mount = mount(&app);
    assert!(first_mount.is_some());

    let mut second = first.clone();
    if let Some(c) = &mut second.camera {
        c.camera_in_body_m = [0.25, 0.05, -0.3];
    }
    net.inbox.send(Inbound::Status(LinkStatus::Connected(Box::new(second.clone())))).unwrap();
    app.drain_inbox();
    assert_eq!(app.recording_scene(), Some(&Scene::from_welcome(&second)));
    assert_ne!(mount(&app), first_mount);

    // The 3D view draws the welcome's pattern instead of the stand-in.
    let mut view = gcs::scene::SceneView::new(Err(gcs::scene::pattern::NOT_DESCRIBED.into()));
    let mut st = Station::default();
    st.ingest(Inbound::Status(LinkStatus::Connected(Box::new(second.clone()))), 0.0, 0);
    st.ingest(Inbound::Telemetry(Arc::new(gcs::fixtures::telemetry(500))), 0.1, 0);
    let mut g = gcs::scene::geometry::Geometry::default();
    view.build(&st, &mut g);
    assert_eq!(view.pattern(), &Pattern::from_platform(second.platform.as_ref().unwrap()));
}

#[test]
fn link_panel_lists_mavlink_peers_and_drops() {
    let mut station = Station::default();
    station.ingest(Inbound::StationId(42), 0.0, 0);
    let mut t = protocol::fixtures::telemetry_full();
    let m = t.mavlink.as_mut().unwrap();
    let mut observer = m.peers[0].clone();
    observer.system_id = 254;
    observer.component_id = 1;
    observer.address = "192.168.1.9:14550".into();
    observer.signed = false;
    observer.commander = false;
    observer.connected = false;
    observer.heartbeat_age_s = 7.3;
    m.peers.push(observer);
    t.commander = Some(m.peers[0].station_id);
    t.stations = 2;
    station.ingest(Inbound::Telemetry(Arc::new(t)), 0.0, 0);
    let mut harness = Harness::new_ui_state(
        |ui, s: &mut (LinkPanel, Station)| s.0.ui(ui, &s.1, 0.5),
        (LinkPanel, station),
    );
    harness.run();
    harness.get_by_label(
        "3 unsigned, 1 wrongly signed, 0 replayed, 2 malformed, 1 unknown ids, 1 refused",
    );
    harness
        .get_by_label("MAVLink 255/190 at 127.0.0.1:14550, signed, commander, heartbeat 0.4 s ago");
    harness.get_by_label(
        "MAVLink 254/1 at 192.168.1.9:14550, UNSIGNED, observer, heartbeat 7.3 s ago (lost)",
    );
    harness.get_by_label("MAVLink station 255/190");
    harness.get_by_label("2 connected (1 on MAVLink)");
}

#[test]
fn link_panel_without_a_mavlink_endpoint_says_nothing_of_it() {
    let mut station = Station::default();
    station.ingest(Inbound::Telemetry(Arc::new(gcs::fixtures::telemetry(3))), 0.0, 0);
    let mut harness = Harness::new_ui_state(
        |ui, s: &mut (LinkPanel, Station)| s.0.ui(ui, &s.1, 0.5),
        (LinkPanel, station),
    );
    harness.run();
    assert!(harness.query_by_label("MAVLink dropped").is_none());
    harness.get_by_label("1 connected (0 on MAVLink)");
}

/// A platform on a moving truck: the station keeps its track and the truck's broadcast, the
/// landing-step panel shows the helicopter relative to it, and the 3D view draws its velocity.
fn moving_platform_telemetry(k: u64) -> protocol::Telemetry {
    let mut t = gcs::fixtures::telemetry(k);
    let time = t.time_s;
    // The truck drives east at 5 m/s; the helicopter 3 m behind and 2 m above it, 0.4 m/s
    // faster and sinking at 0.2 m/s.
    let truck = [5.0 * time, 6.0, 1.5];
    t.state.platform_pos_in_world_m = truck;
    t.state.platform_heading_rad = 0.0;
    t.state.platform_vel_in_world_mps = Some([5.0, 0.0, 0.0]);
    t.state.pos_in_world_m = [truck[0] - 3.0, truck[1], truck[2] + 2.0];
    t.state.vel_in_world_mps = [5.4, 0.0, -0.2];
    t.truth = None;
    t.platform_broadcast = vec![protocol::msg::PlatformBroadcastSample {
        valid_at_s: time - 0.1,
        pos_in_world_m: [truck[0] - 0.5 + 0.3, truck[1] + 0.2, truck[2]],
        vel_in_world_mps: [5.1, 0.1, 0.0],
    }];
    t
}

#[test]
fn a_moving_platform_has_its_track_its_broadcast_and_the_relative_motion() {
    let mut station = Station::default();
    for k in 1..=50 {
        station.ingest(Inbound::Telemetry(Arc::new(moving_platform_telemetry(k))), 0.0, 0);
    }
    let track = &station.tracks.platform;
    assert_eq!(track.len(), 50);
    let (first, last) = (track.points().get(0).unwrap(), track.last().unwrap());
    let v =
        (last.pos_in_world_m[0] - first.pos_in_world_m[0]) as f64 / (last.time_s - first.time_s);
    assert!((v - 5.0).abs() < 1e-3, "the platform's track moves with the truck: {v} m/s");
    assert_eq!(station.tracks.broadcast.len(), 50);

    let mut harness = Harness::new_ui_state(
        |ui, s: &mut (LandingPanel, Station)| s.0.ui(ui, &s.1),
        (LandingPanel, station),
    );
    harness.run();
    harness.get_by_label(
        "relative to the platform: 3.00 m away, 2.00 m above; speed 0.40 m/s horizontal, -0.20 m/s vertical",
    );
    harness.get_by_label("platform moving at 5.00 m/s (18.0 km/h)");
}

#[test]
fn the_3d_view_draws_the_platforms_velocity_and_tracks() {
    use gcs::scene::SceneView;
    use gcs::scene::geometry::Geometry;
    let build = |moving: bool| {
        let mut st = Station::default();
        for k in 1..=20 {
            let mut t = moving_platform_telemetry(k);
            if !moving {
                t.state.platform_vel_in_world_mps = None;
                t.state.platform_pos_in_world_m = [12.0, 6.0, 1.5];
                t.platform_broadcast.clear();
            }
            st.ingest(Inbound::Telemetry(Arc::new(t)), 0.0, 0);
        }
        let mut g = Geometry::default();
        SceneView::new(Ok(Pattern::fallback())).build(&st, &mut g);
        g
    };
    let (moving, still) = (build(true), build(false));
    // The arrow: a shaft and two barbs (6 vertices), from the platform's centre 5 m along x.
    // Colours are exact constants: compared bit for bit.
    let same = |a: [f32; 4], b: [f32; 4]| a.map(f32::to_bits) == b.map(f32::to_bits);
    let color = gcs::tracks::TrackKind::Platform.rgba();
    let arrow: Vec<[f32; 3]> =
        moving.lines.iter().filter(|v| same(v.color, color)).map(|v| v.pos).collect();
    let truck = moving_platform_telemetry(20).state.platform_pos_in_world_m.map(|x| x as f32);
    let tip = [truck[0] + 5.0, truck[1], truck[2]];
    let has = |p: [f32; 3]| arrow.iter().any(|q| (0..3).all(|i| (q[i] - p[i]).abs() < 1e-4));
    assert!(has(truck) && has(tip), "no arrow from {truck:?} to {tip:?} in {arrow:?}");
    // The still platform: no arrow, and its track is one place (segments of zero length).
    let still_arrow = still.lines.iter().filter(|v| same(v.color, color)).count();
    assert!(still_arrow < arrow.len(), "{still_arrow} {}", arrow.len());
    // The broadcast as crosses (three segments each).
    let b = gcs::tracks::TrackKind::Broadcast.rgba();
    assert_eq!(moving.lines.iter().filter(|v| same(v.color, b)).count(), 20 * 6);
    assert_eq!(still.lines.iter().filter(|v| same(v.color, b)).count(), 0);
}
