//! The vehicle on MAVLink 2 (`airside serve --mavlink udpin:HOST:PORT | udpout:HOST:PORT`): one
//! more adapter beside the QUIC link, for QGroundControl, MAVProxy, pymavlink and other
//! autopilots. MAVLINK.md is its specification.
//!
//! It is a station of the link server ([`crate::link::StationPort`]): it reads the same
//! telemetry and events as a QUIC station (the estimate, never the truth) and submits protocol
//! commands through the same command path, ledger and command authority (one commander; the
//! pilot's switch wins; a commanding MAVLink station whose heartbeats stop gets the link-loss
//! failsafe). Message signing is on by default with the key in the auth directory.
//!
//! Modules: [`codec`] (frames in and out of datagrams), [`signing`] (the key, the checks),
//! [`streams`] (the messages streamed and their rates), [`commands`] (MAVLink commands as protocol
//! commands), [`params`] (the parameter protocol), [`rates`] (when each
//! is due), `options` and `endpoint` (the UDP task tying them together).
//!
//! Frames: see [`crate::geo`]: the world is ENU, MAVLink is NED and WGS-84 about `[geo]`.

pub mod codec;
pub mod commands;
mod endpoint;
mod options;
pub mod params;
pub mod rates;
pub mod signing;
pub mod streams;

pub use endpoint::start;
pub use options::{
    DEFAULT_HEARTBEAT_TIMEOUT, MavlinkAddr, MavlinkError, MavlinkHandle, MavlinkOptions,
    MavlinkStats,
};
pub use signing::{KEY_FILE, KeyError, PASSPHRASE_FILE, SecretKey, load_or_create_key};
