//! The messages that cross the link, as plain data (no airside types).
//!
//! Frames: positions, velocities and accelerations in the world frame (ENU: x east, y north,
//! z up; metres, m/s, m/s²); Euler angles ZYX as `[roll, pitch, yaw]` in radians; yaw is
//! counter-clockwise from east. Vision poses are the camera in the platform frame (board centre,
//! z up, rotated by the platform heading about world z). Times are vehicle seconds (`_s`, the
//! simulation clock when simulated) unless a name says otherwise. Units are in every name.
//!
//! Every message is one variant of [`Message`], encoded as a CBOR map with a `"type"` key (see
//! `PROTOCOL.md`).
//!
//! - `handshake`: [`Hello`], [`Welcome`], [`Heartbeat`], [`PilotSticks`];
//! - `command`: [`CommandRequest`], [`Command`], [`limits`], [`CommandResult`];
//! - `event`: [`Event`], [`EventKind`];
//! - `telemetry`: [`Telemetry`] and its parts, [`CameraFrame`];
//! - `pose`: how positions and attitudes are written ([`Vec3`]).

mod command;
mod event;
mod handshake;
mod pose;
mod tagged;
mod telemetry;

pub use command::*;
pub use event::*;
pub use handshake::*;
pub use pose::*;
pub use telemetry::*;

use serde::Serialize;

/// Every message of the protocol. The `type` key names the variant in snake case. Decoded by
/// [`crate::codec::decode`], which reads each variant's map directly (a derived `Deserialize`
/// of the tagged enum would also take arrays where the protocol has maps).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Message {
    /// Station → vehicle, first frame on the control stream.
    Hello(Hello),
    /// Vehicle → station, the answer to a valid `hello`.
    Welcome(Welcome),
    /// Either way, in datagrams: liveness and round-trip time.
    Heartbeat(Heartbeat),
    /// Station → vehicle on the control stream.
    Command(CommandRequest),
    /// Vehicle → station on the control stream, once per command (again for a retried id).
    CommandResult(CommandResult),
    /// Vehicle → station on the control stream.
    Event(Event),
    /// Vehicle → station on the telemetry stream, 50 Hz of wall time.
    Telemetry(Box<Telemetry>),
    /// Vehicle → station on the camera stream, at a low rate.
    CameraFrame(CameraFrame),
    /// Station → vehicle in datagrams, at the pilot rate (50 Hz): the safety pilot's sticks
    /// and switch. Only the commander's are used; stale ones centre the sticks.
    Pilot(PilotSticks),
}

/// The `type` strings of [`Message`], for telling an unknown type from a malformed message.
pub const MESSAGE_TYPES: &[&str] = &[
    "hello",
    "welcome",
    "heartbeat",
    "command",
    "command_result",
    "event",
    "telemetry",
    "camera_frame",
    "pilot",
];

impl Message {
    /// The `type` string of this message.
    pub fn type_name(&self) -> &'static str {
        match self {
            Message::Hello(_) => "hello",
            Message::Welcome(_) => "welcome",
            Message::Heartbeat(_) => "heartbeat",
            Message::Command(_) => "command",
            Message::CommandResult(_) => "command_result",
            Message::Event(_) => "event",
            Message::Telemetry(_) => "telemetry",
            Message::CameraFrame(_) => "camera_frame",
            Message::Pilot(_) => "pilot",
        }
    }
}
