//! The wire types and the link session between the vehicle (`airside`) and the station (`gcs`).
//!
//! - [`msg`]: every message, as plain data with units in the names;
//! - [`codec`]: CBOR encoding, length-prefixed framing, the error codes;
//! - [`session`]: the sans-IO session state machines (handshake, heartbeats, commands,
//!   retries, dedupe, link-loss detection, command authority);
//! - [`tls`]: identities, certificate pinning and the quinn endpoint configurations;
//! - [`client`]: the station's async client (tokio + quinn) with reconnect and backoff;
//! - [`fixtures`]: filled-in messages for tests.
//!
//! Frames follow the project's conventions: world ENU metres, body FLU, Euler ZYX radians.
//! The full specification is `PROTOCOL.md` beside this crate.

pub mod client;
pub mod codec;
pub mod fixtures;
pub mod msg;
pub mod session;
pub mod tls;

pub use codec::{ErrorCode, LinkError, MAX_FRAME_BYTES};
pub use msg::*;

/// The protocol version announced in the handshake.
pub const PROTOCOL_VERSION: u16 = 1;

/// The ALPN protocol id of the link.
pub const ALPN: &[u8] = b"heliland/1";

/// The TLS server name a station uses (the vehicle's certificate is pinned, so the name only
/// has to match the one in the vehicle's certificate).
pub const VEHICLE_SERVER_NAME: &str = "heliland-vehicle";

/// Telemetry rate, in samples per second of wall time.
pub const TELEMETRY_RATE_HZ: f64 = 50.0;
