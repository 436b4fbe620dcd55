//! Encoding and decoding: documented bytes, older and newer peers, malformed input.

use ciborium::value::Value;

use super::*;
use crate::msg::*;

fn hello() -> Message {
    Message::Hello(Hello { version: 1, station_id: 7, station_name: "s".into() })
}

#[test]
fn round_trip_and_split_frames() {
    let msgs = vec![
        hello(),
        Message::Command(CommandRequest {
            id: 3,
            command: Command::GoTo { pos_in_world_m: [1.0, 2.0, 3.0], yaw_rad: None },
        }),
        Message::CommandResult(CommandResult::rejected(3, RejectCode::StaleId, "old")),
    ];
    let mut bytes = Vec::new();
    for m in &msgs {
        bytes.extend(encode_frame(m).unwrap());
    }
    let mut d = FrameDecoder::new();
    let mut out = Vec::new();
    for chunk in bytes.chunks(3) {
        d.push(chunk);
        while let Some(m) = d.next_message().unwrap() {
            out.push(m);
        }
    }
    assert_eq!(out, msgs);
    d.finish().unwrap();
}

/// The example of PROTOCOL.md §8, byte for byte.
#[test]
fn documented_hello_frame() {
    let f = encode_frame(&hello()).unwrap();
    let mut want = vec![0, 0, 0, 48, 0xa4, 0x64];
    want.extend(b"type");
    want.push(0x65);
    want.extend(b"hello");
    want.push(0x67);
    want.extend(b"version");
    want.extend([0x01, 0x6a]);
    want.extend(b"station_id");
    want.extend([0x07, 0x6c]);
    want.extend(b"station_name");
    want.extend([0x61, b's']);
    assert_eq!(f, want);
}

/// Additions since the first release decode from what an older peer sends: a `welcome`
/// without `features`, a mode string this build does not know.
#[test]
fn older_and_newer_peers_still_decode() {
    let mut old = Vec::new();
    let t = |s: &str| Value::Text(s.into());
    let v = Value::Map(vec![
        (t("type"), t("welcome")),
        (t("version"), Value::Integer(1.into())),
        (t("vehicle_name"), t("old")),
        (t("simulated"), Value::Bool(true)),
        (t("commander"), Value::Null),
        (t("last_command_id"), Value::Integer(0.into())),
    ]);
    ciborium::into_writer(&v, &mut old).unwrap();
    let Message::Welcome(w) = decode(&old).unwrap() else { panic!("not a welcome") };
    assert!(w.features.is_empty());

    let mut newer = Vec::new();
    ciborium::into_writer(&t("hovering_upside_down"), &mut newer).unwrap();
    let m: ModeWire = ciborium::from_reader(newer.as_slice()).unwrap();
    assert_eq!(m, ModeWire::Other);
    let c: ControlWire = ciborium::from_reader(newer.as_slice()).unwrap();
    assert_eq!(c, ControlWire::Other);
    for (m, s) in [(ModeWire::TakingOff, "taking_off"), (ModeWire::Manual, "manual")] {
        let mut b = Vec::new();
        ciborium::into_writer(&m, &mut b).unwrap();
        let mut want = Vec::new();
        ciborium::into_writer(&t(s), &mut want).unwrap();
        assert_eq!(b, want);
    }
}

fn cbor(v: &Value) -> Vec<u8> {
    let mut b = Vec::new();
    ciborium::into_writer(v, &mut b).unwrap();
    b
}

fn t(s: &str) -> Value {
    Value::Text(s.into())
}

fn command_with(c: Value) -> Vec<u8> {
    cbor(&Value::Map(vec![
        (t("type"), t("command")),
        (t("id"), Value::Integer(1.into())),
        (t("command"), c),
    ]))
}

/// §3: tagged unions are maps with a `kind`; an array in their place (or anywhere this
/// protocol has a map) is malformed, not read as the variant it names.
#[test]
fn arrays_where_maps_belong_are_malformed() {
    let hold = command_with(Value::Array(vec![t("hold")]));
    assert_eq!(decode(&hold).unwrap_err().code, ErrorCode::Malformed);
    let go_to = command_with(Value::Array(vec![
        t("go_to"),
        Value::Array(vec![1.0.into(), 2.0.into(), 6.0.into()]),
        Value::Null,
    ]));
    assert_eq!(decode(&go_to).unwrap_err().code, ErrorCode::Malformed);
    // The map form of the same commands decodes.
    let ok = command_with(Value::Map(vec![(t("kind"), t("hold"))]));
    assert!(matches!(
        decode(&ok).unwrap(),
        Message::Command(CommandRequest { command: Command::Hold, .. })
    ));
    // An event kind as an array, a hello's fields as an array after the type.
    let event = cbor(&Value::Map(vec![
        (t("type"), t("event")),
        (t("seq"), Value::Integer(1.into())),
        (t("time_s"), 1.0.into()),
        (t("kind"), Value::Array(vec![t("target_lost")])),
    ]));
    assert_eq!(decode(&event).unwrap_err().code, ErrorCode::Malformed);
    let mut tel = Vec::new();
    ciborium::into_writer(
        &Message::Telemetry(Box::new(crate::fixtures::telemetry_minimal())),
        &mut tel,
    )
    .unwrap();
    let mut v: Value = ciborium::from_reader(tel.as_slice()).unwrap();
    if let Value::Map(entries) = &mut v {
        for (k, val) in entries.iter_mut() {
            if k.as_text() == Some("reference") {
                *val = Value::Array(vec![
                    Value::Array(vec![0.0.into(); 3]),
                    Value::Array(vec![0.0.into(); 3]),
                    0.0.into(),
                ]);
            }
        }
    }
    assert_eq!(decode(&cbor(&v)).unwrap_err().code, ErrorCode::Malformed);
}

/// Values this build does not know are read as unknown, not refused (§3, §9).
#[test]
fn unknown_enumeration_values_are_read_as_unknown() {
    let kind = command_with(Value::Map(vec![(t("kind"), t("teleport")), (t("to"), t("mars"))]));
    assert!(matches!(
        decode(&kind).unwrap(),
        Message::Command(CommandRequest { command: Command::Unknown, .. })
    ));
    let mode = command_with(Value::Map(vec![(t("kind"), t("set_mode")), (t("mode"), t("hover"))]));
    assert!(matches!(
        decode(&mode).unwrap(),
        Message::Command(CommandRequest {
            command: Command::SetMode { mode: ModeRequest::Unknown },
            ..
        })
    ));
    let event = cbor(&Value::Map(vec![
        (t("type"), t("event")),
        (t("seq"), Value::Integer(1.into())),
        (t("time_s"), 1.0.into()),
        (t("kind"), Value::Map(vec![(t("kind"), t("rotor_overspeed")), (t("rpm"), 2.0.into())])),
    ]));
    assert!(matches!(
        decode(&event).unwrap(),
        Message::Event(Event { kind: EventKind::Unknown, .. })
    ));
    let result = cbor(&Value::Map(vec![
        (t("type"), t("command_result")),
        (t("id"), Value::Integer(1.into())),
        (t("outcome"), t("deferred")),
        (t("code"), t("battery_low")),
        (t("reason"), t("later")),
        (t("duplicate"), Value::Bool(false)),
    ]));
    let Message::CommandResult(r) = decode(&result).unwrap() else { panic!("not a result") };
    assert_eq!((r.outcome, r.code), (Outcome::Unknown, Some(RejectCode::Unknown)));
    assert!(!r.is_accepted());
    // An older vehicle's mode_changed has no reason; its state no platform_known.
    let old = cbor(&Value::Map(vec![
        (t("type"), t("event")),
        (t("seq"), Value::Integer(1.into())),
        (t("time_s"), 1.0.into()),
        (
            t("kind"),
            Value::Map(vec![
                (t("kind"), t("mode_changed")),
                (t("from"), t("assisted")),
                (t("to"), t("landing")),
            ]),
        ),
    ]));
    let Message::Event(e) = decode(&old).unwrap() else { panic!("not an event") };
    assert_eq!(
        e.kind,
        EventKind::ModeChanged {
            from: ModeWire::Assisted,
            to: ModeWire::Landing,
            reason: String::new()
        }
    );
    // A known kind with a missing field is still malformed.
    let bad = command_with(Value::Map(vec![(t("kind"), t("take_off"))]));
    assert_eq!(decode(&bad).unwrap_err().code, ErrorCode::Malformed);
}

#[test]
fn every_command_number_has_a_range() {
    use std::f64::consts::PI;
    let ok = [
        Command::GoTo { pos_in_world_m: [9_999.0, -9_999.0, -10.0], yaw_rad: Some(-2.0 * PI) },
        Command::GoTo { pos_in_world_m: [0.0, 0.0, 1_000.0], yaw_rad: None },
        Command::SetPlatformPrior { pos_in_world_m: [12.0, 6.0, 0.0], heading_rad: 2.0 * PI },
        Command::TakeOff { height_m: 0.5 },
        Command::TakeOff { height_m: 100.0 },
    ];
    for c in ok {
        assert!(c.check_ranges().is_ok(), "{c:?}");
    }
    let bad = [
        Command::GoTo { pos_in_world_m: [0.0, 0.0, 5.0], yaw_rad: Some(1e300) },
        Command::GoTo { pos_in_world_m: [0.0, 0.0, 5.0], yaw_rad: Some(f64::NAN) },
        Command::GoTo { pos_in_world_m: [10_001.0, 0.0, 5.0], yaw_rad: None },
        Command::GoTo { pos_in_world_m: [0.0, 0.0, -11.0], yaw_rad: None },
        Command::SetPlatformPrior { pos_in_world_m: [1e308, 0.0, 0.0], heading_rad: 0.0 },
        Command::SetPlatformPrior { pos_in_world_m: [0.0, f64::INFINITY, 0.0], heading_rad: 0.0 },
        Command::SetPlatformPrior { pos_in_world_m: [0.0, 0.0, 0.0], heading_rad: 7.0 },
        Command::TakeOff { height_m: 0.4 },
        Command::TakeOff { height_m: 101.0 },
        Command::TakeOff { height_m: f64::NAN },
    ];
    for c in bad {
        let e = c.check_ranges().unwrap_err().to_string();
        assert!(e.contains("must be"), "{c:?}: {e}");
    }
}

#[test]
fn pilot_and_take_off_on_the_wire() {
    let p = Message::Pilot(PilotSticks {
        seq: 9,
        sticks: [0.5, -0.25, 0.0, 1.0],
        manual: true,
        sent_ms: 1200,
    });
    let b = encode(&p).unwrap();
    assert_eq!(decode(&b).unwrap(), p);
    let v: Value = ciborium::from_reader(b.as_slice()).unwrap();
    let keys: Vec<String> =
        v.as_map().unwrap().iter().filter_map(|(k, _)| k.as_text().map(str::to_string)).collect();
    assert_eq!(keys, ["type", "seq", "sticks", "manual", "sent_ms"]);
    let c = Message::Command(CommandRequest { id: 4, command: Command::TakeOff { height_m: 5.0 } });
    assert_eq!(decode(&encode(&c).unwrap()).unwrap(), c);
}

#[test]
fn error_codes() {
    let mut d = FrameDecoder::new();
    d.push(&(MAX_FRAME_BYTES as u32 + 1).to_be_bytes());
    assert_eq!(d.next_message().unwrap_err().code, ErrorCode::FrameTooLarge);

    let mut d = FrameDecoder::new();
    let f = encode_frame(&hello()).unwrap();
    d.push(&f[..f.len() - 1]);
    assert!(d.next_message().unwrap().is_none());
    assert_eq!(d.finish().unwrap_err().code, ErrorCode::TruncatedFrame);

    let mut unknown = Vec::new();
    let v = Value::Map(vec![(Value::Text("type".into()), Value::Text("teleport".into()))]);
    ciborium::into_writer(&v, &mut unknown).unwrap();
    assert_eq!(decode(&unknown).unwrap_err().code, ErrorCode::UnknownMessageType);

    let mut bad = Vec::new();
    let v = Value::Map(vec![(Value::Text("type".into()), Value::Text("hello".into()))]);
    ciborium::into_writer(&v, &mut bad).unwrap();
    assert_eq!(decode(&bad).unwrap_err().code, ErrorCode::Malformed);
    assert_eq!(decode(&[0xff, 0x00, 0x13]).unwrap_err().code, ErrorCode::Malformed);
}
