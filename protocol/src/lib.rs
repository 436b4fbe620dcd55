//! The wire types and the link session between the vehicle (`airside`) and the station (`gcs`).
//!
//! Frames follow the project's conventions: world ENU metres, body FLU, Euler ZYX radians.
//! The full specification lives in `PROTOCOL.md` beside this crate.

/// The protocol version announced in the handshake.
pub const PROTOCOL_VERSION: u16 = 1;
