//! The ground control station as a library: the binary `gcs` is a thin shell over it.
//!
//! - [`headless`]: `gcs headless`, which drives the vehicle through the protocol only and
//!   prints telemetry as JSON lines (the tests and scripts use it).
//!
//! The link client itself is [`protocol::client`]. Frames: world ENU metres (see
//! `protocol::msg`).

pub mod headless;
