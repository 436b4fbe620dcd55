//! Encoding (CBOR, RFC 8949) and framing (a 4-byte big-endian length prefix) of [`Message`]s,
//! and the error codes a connection is closed with.
//!
//! Decoding never panics on any input: bad bytes become a [`LinkError`] that names its
//! [`ErrorCode`].

use ciborium::value::Value;

use crate::msg::{MESSAGE_TYPES, Message};

/// The largest frame body (and datagram) accepted, in bytes.
pub const MAX_FRAME_BYTES: usize = 1 << 20;
/// The length prefix of a frame.
pub const FRAME_HEADER_BYTES: usize = 4;

/// QUIC application error codes a connection is closed with (see PROTOCOL.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum ErrorCode {
    /// Orderly close.
    NoError = 0,
    /// A valid message in the wrong place: before the handshake, on the wrong stream, a second
    /// hello, a vehicle-only message from a station, an unexpected stream.
    ProtocolViolation = 1,
    /// Bytes that are not a CBOR map with a text `type`, or a known type with bad fields.
    Malformed = 2,
    /// A well-formed message whose `type` this side does not know.
    UnknownMessageType = 3,
    /// A frame length of 0 or above [`MAX_FRAME_BYTES`].
    FrameTooLarge = 4,
    /// The stream ended in the middle of a frame.
    TruncatedFrame = 5,
    /// The hello's version is not this side's.
    UnsupportedVersion = 6,
    /// No hello (or welcome) within the handshake timeout.
    HandshakeTimeout = 7,
    /// No message from the peer within the link timeout.
    LinkTimeout = 8,
    /// The vehicle is shutting down, or an internal error.
    Shutdown = 9,
}

impl ErrorCode {
    pub fn as_u32(self) -> u32 {
        self as u32
    }

    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => ErrorCode::NoError,
            1 => ErrorCode::ProtocolViolation,
            2 => ErrorCode::Malformed,
            3 => ErrorCode::UnknownMessageType,
            4 => ErrorCode::FrameTooLarge,
            5 => ErrorCode::TruncatedFrame,
            6 => ErrorCode::UnsupportedVersion,
            7 => ErrorCode::HandshakeTimeout,
            8 => ErrorCode::LinkTimeout,
            9 => ErrorCode::Shutdown,
            _ => return None,
        })
    }

    /// The snake-case name used in PROTOCOL.md and in close reasons.
    pub fn name(self) -> &'static str {
        match self {
            ErrorCode::NoError => "no_error",
            ErrorCode::ProtocolViolation => "protocol_violation",
            ErrorCode::Malformed => "malformed",
            ErrorCode::UnknownMessageType => "unknown_message_type",
            ErrorCode::FrameTooLarge => "frame_too_large",
            ErrorCode::TruncatedFrame => "truncated_frame",
            ErrorCode::UnsupportedVersion => "unsupported_version",
            ErrorCode::HandshakeTimeout => "handshake_timeout",
            ErrorCode::LinkTimeout => "link_timeout",
            ErrorCode::Shutdown => "shutdown",
        }
    }
}

/// Why a connection must close: a code for the peer and a reason for people.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}: {reason}", code.name())]
pub struct LinkError {
    pub code: ErrorCode,
    pub reason: String,
}

impl LinkError {
    pub fn new(code: ErrorCode, reason: impl Into<String>) -> Self {
        Self { code, reason: reason.into() }
    }
}

/// Encodes a message as CBOR (no length prefix: a datagram, or a frame's body).
pub fn encode(msg: &Message) -> Result<Vec<u8>, LinkError> {
    let mut out = Vec::with_capacity(256);
    ciborium::into_writer(msg, &mut out)
        .map_err(|e| LinkError::new(ErrorCode::Shutdown, format!("encoding failed: {e}")))?;
    if out.len() > MAX_FRAME_BYTES {
        return Err(LinkError::new(
            ErrorCode::FrameTooLarge,
            format!("encoded {} is {} bytes, above {MAX_FRAME_BYTES}", msg.type_name(), out.len()),
        ));
    }
    Ok(out)
}

/// Encodes a message as one frame: 4-byte big-endian length, then the CBOR body.
pub fn encode_frame(msg: &Message) -> Result<Vec<u8>, LinkError> {
    let body = encode(msg)?;
    let mut out = Vec::with_capacity(FRAME_HEADER_BYTES + body.len());
    out.extend_from_slice(&(body.len() as u32).to_be_bytes());
    out.extend_from_slice(&body);
    Ok(out)
}

/// Decodes one CBOR message (a datagram or a frame's body). Trailing bytes are malformed.
pub fn decode(bytes: &[u8]) -> Result<Message, LinkError> {
    if bytes.len() > MAX_FRAME_BYTES {
        return Err(LinkError::new(
            ErrorCode::FrameTooLarge,
            format!("{} bytes, above {MAX_FRAME_BYTES}", bytes.len()),
        ));
    }
    let mut rest = bytes;
    let value: Value = ciborium::from_reader(&mut rest)
        .map_err(|e| LinkError::new(ErrorCode::Malformed, format!("not CBOR: {e}")))?;
    if !rest.is_empty() {
        return Err(LinkError::new(
            ErrorCode::Malformed,
            format!("{} trailing bytes after the message", rest.len()),
        ));
    }
    let Value::Map(entries) = &value else {
        return Err(LinkError::new(ErrorCode::Malformed, "a message must be a CBOR map"));
    };
    let ty = entries.iter().find_map(|(k, v)| match (k, v) {
        (Value::Text(k), Value::Text(v)) if k == "type" => Some(v.as_str()),
        _ => None,
    });
    let Some(ty) = ty else {
        return Err(LinkError::new(ErrorCode::Malformed, "a message needs a text `type`"));
    };
    if !MESSAGE_TYPES.contains(&ty) {
        let shown: String = ty.chars().take(40).collect();
        return Err(LinkError::new(
            ErrorCode::UnknownMessageType,
            format!("unknown message type `{shown}`"),
        ));
    }
    let ty = ty.to_owned();
    // Each variant's struct straight from the map: ciborium reads a struct only from a map, so
    // an array where the protocol has a map is malformed at every level.
    let msg = match ty.as_str() {
        "hello" => value.deserialized().map(Message::Hello),
        "welcome" => value.deserialized().map(Message::Welcome),
        "heartbeat" => value.deserialized().map(Message::Heartbeat),
        "command" => value.deserialized().map(Message::Command),
        "command_result" => value.deserialized().map(Message::CommandResult),
        "event" => value.deserialized().map(Message::Event),
        "telemetry" => value.deserialized().map(|t| Message::Telemetry(Box::new(t))),
        "camera_frame" => value.deserialized().map(Message::CameraFrame),
        "pilot" => value.deserialized().map(Message::Pilot),
        other => {
            return Err(LinkError::new(
                ErrorCode::UnknownMessageType,
                format!("no decoder for `{other}`"),
            ));
        }
    };
    msg.map_err(|e| LinkError::new(ErrorCode::Malformed, format!("bad `{ty}`: {e}")))
}

/// Splits a byte stream into frames. Feed it whatever the stream delivers; it yields messages
/// as frames complete, and an error (with its code) at the first bad frame.
#[derive(Debug, Default)]
pub struct FrameDecoder {
    buf: Vec<u8>,
    failed: bool,
}

impl FrameDecoder {
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        if !self.failed {
            self.buf.extend_from_slice(bytes);
        }
    }

    /// The next complete message, `Ok(None)` when more bytes are needed.
    pub fn next_message(&mut self) -> Result<Option<Message>, LinkError> {
        if self.failed {
            return Ok(None);
        }
        if self.buf.len() < FRAME_HEADER_BYTES {
            return Ok(None);
        }
        let len = u32::from_be_bytes([self.buf[0], self.buf[1], self.buf[2], self.buf[3]]) as usize;
        if len == 0 || len > MAX_FRAME_BYTES {
            self.failed = true;
            self.buf.clear();
            return Err(LinkError::new(
                ErrorCode::FrameTooLarge,
                format!("frame length {len} outside 1..={MAX_FRAME_BYTES}"),
            ));
        }
        if self.buf.len() < FRAME_HEADER_BYTES + len {
            return Ok(None);
        }
        let result = decode(&self.buf[FRAME_HEADER_BYTES..FRAME_HEADER_BYTES + len]);
        self.buf.drain(..FRAME_HEADER_BYTES + len);
        if result.is_err() {
            self.failed = true;
            self.buf.clear();
        }
        result.map(Some)
    }

    /// Call when the stream has ended: an error if it ended inside a frame.
    pub fn finish(&self) -> Result<(), LinkError> {
        if !self.failed && !self.buf.is_empty() {
            return Err(LinkError::new(
                ErrorCode::TruncatedFrame,
                format!("stream ended with {} bytes of an unfinished frame", self.buf.len()),
            ));
        }
        Ok(())
    }

    /// Bytes waiting for the rest of their frame.
    pub fn pending_bytes(&self) -> usize {
        self.buf.len()
    }
}

#[cfg(test)]
mod tests {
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
        ciborium::into_writer(&Message::Telemetry(Box::new(tests_support::telemetry())), &mut tel)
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
        let mode =
            command_with(Value::Map(vec![(t("kind"), t("set_mode")), (t("mode"), t("hover"))]));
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
            (
                t("kind"),
                Value::Map(vec![(t("kind"), t("rotor_overspeed")), (t("rpm"), 2.0.into())]),
            ),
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
            Command::SetPlatformPrior {
                pos_in_world_m: [0.0, f64::INFINITY, 0.0],
                heading_rad: 0.0,
            },
            Command::SetPlatformPrior { pos_in_world_m: [0.0, 0.0, 0.0], heading_rad: 7.0 },
            Command::TakeOff { height_m: 0.4 },
            Command::TakeOff { height_m: 101.0 },
            Command::TakeOff { height_m: f64::NAN },
        ];
        for c in bad {
            let e = c.check_ranges().unwrap_err();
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
        let keys: Vec<String> = v
            .as_map()
            .unwrap()
            .iter()
            .filter_map(|(k, _)| k.as_text().map(str::to_string))
            .collect();
        assert_eq!(keys, ["type", "seq", "sticks", "manual", "sent_ms"]);
        let c =
            Message::Command(CommandRequest { id: 4, command: Command::TakeOff { height_m: 5.0 } });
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
}

#[cfg(test)]
mod roundtrip {
    use proptest::prelude::*;

    use super::*;
    use crate::msg::*;

    fn finite() -> impl Strategy<Value = f64> {
        -1e6..1e6f64
    }

    fn v3() -> impl Strategy<Value = [f64; 3]> {
        [finite(), finite(), finite()]
    }

    fn command() -> impl Strategy<Value = Command> {
        prop_oneof![
            Just(Command::Hold),
            Just(Command::Abort),
            Just(Command::TakeCommand),
            Just(Command::ReleaseCommand),
            Just(Command::SetMode { mode: ModeRequest::Landing }),
            Just(Command::SetMode { mode: ModeRequest::Assisted }),
            finite().prop_map(|height_m| Command::TakeOff { height_m }),
            (v3(), proptest::option::of(finite()))
                .prop_map(|(p, y)| Command::GoTo { pos_in_world_m: p, yaw_rad: y }),
            (v3(), finite())
                .prop_map(|(p, h)| Command::SetPlatformPrior { pos_in_world_m: p, heading_rad: h }),
        ]
    }

    fn message() -> impl Strategy<Value = Message> {
        prop_oneof![
            (any::<u64>(), command())
                .prop_map(|(id, command)| Message::Command(CommandRequest { id, command })),
            (any::<u64>(), any::<u64>(), proptest::option::of(any::<u64>())).prop_map(
                |(seq, sent_ms, e)| Message::Heartbeat(Heartbeat {
                    seq,
                    sent_ms,
                    echo_of: e,
                    echo_sent_ms: e
                })
            ),
            (any::<u64>(), ".{0,20}").prop_map(|(id, r)| Message::CommandResult(
                CommandResult::rejected(id, RejectCode::WrongMode, r)
            )),
            (any::<u64>(), [finite(), finite(), finite(), finite()], any::<bool>(), any::<u64>())
                .prop_map(|(seq, sticks, manual, sent_ms)| Message::Pilot(PilotSticks {
                    seq,
                    sticks,
                    manual,
                    sent_ms
                })),
            (any::<u16>(), any::<u64>(), ".{0,20}").prop_map(
                |(version, station_id, station_name)| {
                    Message::Hello(Hello { version, station_id, station_name })
                }
            ),
            (any::<u64>(), finite(), proptest::collection::vec(any::<u8>(), 0..64)).prop_map(
                |(seq, t, px)| {
                    Message::CameraFrame(CameraFrame {
                        seq,
                        time_s: t,
                        width_px: px.len() as u32,
                        height_px: 1,
                        gray8: px,
                        downscale: 1,
                        corners_px: vec![[t, -t]],
                    })
                }
            ),
        ]
    }

    proptest! {
        /// Any valid messages, framed back to back and cut anywhere, decode to themselves.
        #[test]
        fn frames_round_trip(msgs in proptest::collection::vec(message(), 1..6), cut in 1usize..97) {
            let mut bytes = Vec::new();
            for m in &msgs {
                bytes.extend(encode_frame(m).unwrap());
            }
            let mut d = FrameDecoder::new();
            let mut out = Vec::new();
            for chunk in bytes.chunks(cut) {
                d.push(chunk);
                while let Some(m) = d.next_message().unwrap() {
                    out.push(m);
                }
            }
            prop_assert_eq!(out, msgs);
            prop_assert!(d.finish().is_ok());
        }
    }
}
