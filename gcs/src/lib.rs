//! The ground control station as a library: the binary `gcs` is a thin shell over it.
//!
//! - [`headless`]: `gcs headless`, which drives the vehicle through the protocol only and
//!   prints telemetry as JSON lines (the tests and scripts use it).
//! - [`cli`]: the windowed station's command line; [`app`]: the windowed station (eframe/egui)
//!   with its [`panels`] and the wgpu 3D view ([`scene`]), fed by [`station`] state that the
//!   [`link`] thread fills from the network through [`channels`]; [`tracks`] keeps 30 minutes
//!   of positions and decimates them for drawing; [`screenshot`] renders the window to a PNG;
//!   [`fixtures`] makes synthetic telemetry for the tests and the benchmark.
//!
//! The link client itself is [`protocol::client`]. Frames: world ENU metres (see
//! `protocol::msg`).

pub mod app;
pub mod channels;
pub mod cli;
pub mod fixtures;
pub mod headless;
pub mod link;
pub mod panels;
pub mod scene;
pub mod screenshot;
pub mod station;
pub mod tracks;
