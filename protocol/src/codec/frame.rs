//! Framing on the streams: a 4-byte big-endian length prefix before each CBOR body, and the
//! [`FrameDecoder`] that splits a byte stream back into messages.

use super::cbor::{MAX_FRAME_BYTES, decode, encode};
use super::error::{ErrorCode, LinkError};
use crate::msg::Message;

/// The length prefix of a frame.
pub const FRAME_HEADER_BYTES: usize = 4;

/// Encodes a message as one frame: 4-byte big-endian length, then the CBOR body.
pub fn encode_frame(msg: &Message) -> Result<Vec<u8>, LinkError> {
    let body = encode(msg)?;
    let mut out = Vec::with_capacity(FRAME_HEADER_BYTES + body.len());
    out.extend_from_slice(&(body.len() as u32).to_be_bytes());
    out.extend_from_slice(&body);
    Ok(out)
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
