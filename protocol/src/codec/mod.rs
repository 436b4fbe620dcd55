//! Encoding (CBOR, RFC 8949) and framing (a 4-byte big-endian length prefix) of [`Message`]s,
//! and the error codes a connection is closed with.
//!
//! Decoding never panics on any input: bad bytes become a [`LinkError`] that names its
//! [`ErrorCode`].
//!
//! - `cbor`: one message as CBOR ([`encode`], [`decode`]);
//! - `frame`: the length-prefixed frames of the streams ([`encode_frame`], [`FrameDecoder`]);
//! - `error`: the [`ErrorCode`]s and [`LinkError`].

mod cbor;
mod error;
mod frame;

pub use cbor::{MAX_FRAME_BYTES, decode, encode};
pub use error::{ErrorCode, LinkError};
pub use frame::{FRAME_HEADER_BYTES, FrameDecoder, encode_frame};

#[cfg(test)]
mod roundtrip;
#[cfg(test)]
mod tests;
