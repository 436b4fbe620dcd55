//! One [`Message`] as CBOR (RFC 8949): a datagram, or a frame's body. Each message type's map
//! is read straight into its struct, so an array where the protocol has a map is `malformed`.

use ciborium::value::Value;

use super::error::{ErrorCode, LinkError};
use crate::msg::{MESSAGE_TYPES, Message};

/// The largest frame body (and datagram) accepted, in bytes.
pub const MAX_FRAME_BYTES: usize = 1 << 20;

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
