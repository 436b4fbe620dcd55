//! The QUIC application error codes a connection is closed with, and [`LinkError`]: a code
//! for the peer and a reason for people.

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
