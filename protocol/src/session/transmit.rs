//! What a session hands its I/O adapter to send: bytes and the channel they go on (the framed
//! control stream or one datagram).

use crate::codec::{LinkError, encode, encode_frame};
use crate::msg::Message;

/// Where a transmit goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// The control stream (bytes are already framed).
    Control,
    /// One QUIC datagram (one unframed message).
    Datagram,
}

/// Bytes to send.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Transmit {
    pub channel: Channel,
    pub bytes: Vec<u8>,
}

/// `msg` as one datagram.
pub(super) fn datagram(msg: &Message) -> Result<Transmit, LinkError> {
    Ok(Transmit { channel: Channel::Datagram, bytes: encode(msg)? })
}

/// `msg` framed for the control stream.
pub(super) fn frame(msg: &Message) -> Result<Transmit, LinkError> {
    Ok(Transmit { channel: Channel::Control, bytes: encode_frame(msg)? })
}
