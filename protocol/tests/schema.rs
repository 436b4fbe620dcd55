//! The wire format against its two published forms: every message the Rust code encodes
//! validates against `heliland.cddl` (CDDL, RFC 8610), and the test vectors of PROTOCOL.md §8
//! (one per message type, hex) are what the code encodes, byte for byte, and decode back.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use protocol::codec::{decode, encode};
use protocol::fixtures::{telemetry_full, telemetry_minimal, welcome_full};
use protocol::msg::*;

const CDDL: &str = include_str!("../heliland.cddl");
const SPEC: &str = include_str!("../PROTOCOL.md");

fn command(id: u64, command: Command) -> Message {
    Message::Command(CommandRequest { id, command })
}

fn event(kind: EventKind) -> Message {
    Message::Event(Event { seq: 4, time_s: 12.5, kind })
}

/// One message of every type, every command kind and every event kind, with both outcomes and
/// every code a vehicle sends.
fn every_message() -> Vec<Message> {
    let mut all = vec![
        Message::Hello(Hello { version: 1, station_id: 7, station_name: "s".into() }),
        Message::Welcome(welcome_full()),
        Message::Heartbeat(Heartbeat { seq: 5, sent_ms: 1000, echo_of: None, echo_sent_ms: None }),
        Message::Heartbeat(Heartbeat {
            seq: 0,
            sent_ms: 1002,
            echo_of: Some(5),
            echo_sent_ms: Some(1000),
        }),
        command(1, Command::SetMode { mode: ModeRequest::Landing }),
        command(2, Command::SetMode { mode: ModeRequest::Assisted }),
        command(3, Command::GoTo { pos_in_world_m: [3.0, 2.0, 6.0], yaw_rad: None }),
        command(4, Command::GoTo { pos_in_world_m: [3.0, 2.0, 6.0], yaw_rad: Some(1.0) }),
        command(5, Command::Hold),
        command(6, Command::Abort),
        command(
            7,
            Command::SetPlatformPrior { pos_in_world_m: [12.0, 6.0, 0.0], heading_rad: 0.5 },
        ),
        command(8, Command::TakeCommand),
        command(9, Command::ReleaseCommand),
        command(10, Command::TakeOff { height_m: 5.0 }),
        Message::CommandResult(CommandResult::accepted(3)),
        Message::Telemetry(Box::new(telemetry_minimal())),
        Message::Telemetry(Box::new(telemetry_full())),
        Message::CameraFrame(CameraFrame {
            seq: 2,
            time_s: 1.0,
            width_px: 2,
            height_px: 2,
            gray8: vec![0, 64, 128, 255],
            downscale: 2,
            corners_px: vec![[0.5, 1.5]],
        }),
        Message::Pilot(PilotSticks {
            seq: 812,
            sticks: [0.5, 0.0, 0.0, 0.0],
            manual: true,
            sent_ms: 16240,
        }),
        event(EventKind::ModeChanged {
            from: ModeWire::Landing,
            to: ModeWire::Assisted,
            reason: "gave up".into(),
        }),
        event(EventKind::ModeChanged {
            from: ModeWire::Idle,
            to: ModeWire::TakingOff,
            reason: String::new(),
        }),
        event(EventKind::StepChanged { from_rh_m: 2.0, to_rh_m: 1.0 }),
        event(EventKind::TargetLost),
        event(EventKind::TargetFound),
        event(EventKind::Touchdown { vz_mps: -0.4, on_platform: true }),
        event(EventKind::Failsafe { action: "holding position".into() }),
        event(EventKind::CommanderChanged { commander: None }),
        event(EventKind::CommanderChanged { commander: Some(7) }),
    ];
    for code in [
        RejectCode::NotCommander,
        RejectCode::InvalidArgument,
        RejectCode::WrongMode,
        RejectCode::Unsupported,
        RejectCode::StaleId,
    ] {
        all.push(Message::CommandResult(CommandResult::rejected(9, code, "why")));
    }
    all
}

fn validate(rule: &str, bytes: &[u8]) -> Result<(), String> {
    cddl_cat::validate_cbor_bytes(rule, CDDL, bytes).map_err(|e| e.to_string())
}

#[test]
fn every_message_validates_against_the_cddl() {
    let all = every_message();
    let types: std::collections::BTreeSet<&str> = all.iter().map(Message::type_name).collect();
    assert_eq!(types.len(), MESSAGE_TYPES.len(), "a message type left out: {types:?}");
    for m in &all {
        let bytes = encode(m).unwrap();
        validate("message", &bytes).unwrap_or_else(|e| panic!("{m:?}: {e}"));
        // And against its own rule, so a message cannot pass as another.
        validate(m.type_name(), &bytes).unwrap_or_else(|e| panic!("{}: {e}", m.type_name()));
    }
}

/// The schema is not a rubber stamp: what the protocol forbids fails it.
#[test]
fn the_cddl_refuses_what_the_protocol_forbids() {
    let cbor = |v: &ciborium::Value| {
        let mut b = Vec::new();
        ciborium::into_writer(v, &mut b).unwrap();
        b
    };
    let t = |s: &str| ciborium::Value::Text(s.into());
    let int = |i: u64| ciborium::Value::Integer(i.into());
    // A command as an array, a command without its kind, an unknown kind, a 2-vector position,
    // an integer where a float belongs.
    let bad = [
        ciborium::Value::Map(vec![
            (t("type"), t("command")),
            (t("id"), int(1)),
            (t("command"), ciborium::Value::Array(vec![t("hold")])),
        ]),
        ciborium::Value::Map(vec![
            (t("type"), t("command")),
            (t("id"), int(1)),
            (t("command"), ciborium::Value::Map(vec![])),
        ]),
        ciborium::Value::Map(vec![
            (t("type"), t("command")),
            (t("id"), int(1)),
            (t("command"), ciborium::Value::Map(vec![(t("kind"), t("teleport"))])),
        ]),
        ciborium::Value::Map(vec![
            (t("type"), t("command")),
            (t("id"), int(1)),
            (
                t("command"),
                ciborium::Value::Map(vec![
                    (t("kind"), t("go_to")),
                    (t("pos_in_world_m"), ciborium::Value::Array(vec![1.0.into(), 2.0.into()])),
                    (t("yaw_rad"), ciborium::Value::Null),
                ]),
            ),
        ]),
        ciborium::Value::Map(vec![
            (t("type"), t("command")),
            (t("id"), int(1)),
            (
                t("command"),
                ciborium::Value::Map(vec![(t("kind"), t("take_off")), (t("height_m"), int(5))]),
            ),
        ]),
    ];
    for v in &bad {
        assert!(validate("message", &cbor(v)).is_err(), "{v:?} passed the schema");
    }
}

/// `name hex…` lines between the vector markers of PROTOCOL.md (a line starting with spaces
/// continues the hex of the line above).
fn spec_vectors() -> Vec<(String, Vec<u8>)> {
    let start = SPEC.find("<!-- test-vectors -->").expect("the vector block's start");
    let end = SPEC.find("<!-- /test-vectors -->").expect("the vector block's end");
    let mut out: Vec<(String, String)> = Vec::new();
    for line in SPEC[start..end].lines().skip(1) {
        if line.starts_with("```") || line.trim().is_empty() {
            continue;
        }
        if line.starts_with(' ') {
            out.last_mut().expect("a continuation after a vector").1.push_str(line.trim());
        } else {
            let (name, hex) = line.split_once(' ').expect("name then hex");
            out.push((name.to_string(), hex.trim().to_string()));
        }
    }
    out.into_iter()
        .map(|(n, h)| {
            let bytes = (0..h.len())
                .step_by(2)
                .map(|i| u8::from_str_radix(&h[i..i + 2], 16).expect("hex"))
                .collect();
            (n, bytes)
        })
        .collect()
}

/// The messages of the vectors, in the order of PROTOCOL.md.
fn vector_messages() -> Vec<Message> {
    vec![
        Message::Hello(Hello { version: 1, station_id: 7, station_name: "s".into() }),
        Message::Welcome(Welcome {
            version: 1,
            vehicle_name: "v".into(),
            simulated: true,
            commander: None,
            last_command_id: 0,
            features: vec![FEATURE_PILOT.into()],
            camera: None,
            platform: None,
            airframe: None,
        }),
        Message::Heartbeat(Heartbeat { seq: 5, sent_ms: 1000, echo_of: None, echo_sent_ms: None }),
        command(2, Command::GoTo { pos_in_world_m: [3.0, 2.0, 6.0], yaw_rad: None }),
        Message::CommandResult(CommandResult::rejected(2, RejectCode::WrongMode, "on the ground")),
        event(EventKind::ModeChanged {
            from: ModeWire::Landing,
            to: ModeWire::Assisted,
            reason: "gave up".into(),
        }),
        Message::Telemetry(Box::new(telemetry_minimal())),
        Message::CameraFrame(CameraFrame {
            seq: 2,
            time_s: 1.0,
            width_px: 2,
            height_px: 1,
            gray8: vec![0, 255],
            downscale: 2,
            corners_px: vec![[0.5, 0.25]],
        }),
        Message::Pilot(PilotSticks {
            seq: 812,
            sticks: [0.5, 0.0, 0.0, 0.0],
            manual: true,
            sent_ms: 16240,
        }),
    ]
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

#[test]
fn the_test_vectors_of_the_spec_are_what_the_code_encodes() {
    let spec = spec_vectors();
    let ours = vector_messages();
    let names: Vec<&str> = spec.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, MESSAGE_TYPES, "one vector per message type, in §4's order");
    for ((name, want), m) in spec.iter().zip(&ours) {
        assert_eq!(name, m.type_name());
        let got = encode(m).unwrap();
        assert_eq!(hex(&got), hex(want), "{name}: the code encodes {}", hex(&got));
        assert_eq!(&decode(want).unwrap(), m, "{name}: decodes to the message");
        validate(name, want).unwrap();
    }
}
