//! `airside`: the flight stack in its simulated plant, and what it offers the world.
//!
//! The flight stack is the `flight` crate (vision, EKF, controllers, Algorithm 2; re-exported
//! here as `control`, `frames`, `fusion`, `vision`): it sees measurements, never the truth. This
//! crate holds the plant it flies in: the simulated world (`sim`), the sensors that sample it
//! (`sensors`), the truth as a baseline to fly on (`truth`) and the vision evaluation against the
//! truth (`vision_eval`); the vehicle loop that ties plant and flight stack together (`runtime`);
//! the QUIC link (`link`); `record` feeds the `recorder` crate's Rerun recorder from a vehicle
//! in this process, `describe` is what the vehicle says about itself (to a station's `welcome`,
//! to a recording's scene); scored
//! runs and campaigns (`mission`, `campaign`, `shard`, `flight_plan`); `stats` holds the one
//! percentile every report uses. On a real helicopter only `sim`, `sensors` and `truth` would be
//! replaced, by the drivers.
//!
//! Frames (see ARCHITECTURE.md): world = ENU metres (x east, y north, z up); body = FLU (x
//! forward, y left, z up); Euler angles ZYX (yaw ψ, pitch θ, roll φ) in radians; camera =
//! OpenCV axes (x right, y down, z optical axis); platform frame = board centre, z up, rotated by
//! the platform heading about world z.

pub use flight::{autopilot, control, frames, fusion, pilot, vision};

pub mod campaign;
pub mod config;
pub mod describe;
/// The exit statuses of `airside` and `gcs` and their Ctrl-C handler (in the recorder's crate,
/// which both binaries link).
pub use recorder::exit;
pub mod flight_plan;
#[cfg(test)]
mod fusion_scenarios;
pub mod geo;
pub mod link;
pub mod mavlink;
pub mod mission;
pub mod record;
pub mod rng;
pub mod runtime;
pub mod sensors;
pub mod shard;
pub mod sim;
pub mod stats;
pub mod truth;
pub mod vision_eval;
