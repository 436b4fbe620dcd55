//! `airside`: everything that flies.
//!
//! The simulated world (`sim`), the sensors that sample it (`sensors`), the vision system that
//! reads the camera's images (`vision`), the EKF that fuses the measurements (`fusion`), the
//! low- and high-level controllers (`control`) and the vehicle loop that ties them together
//! (`runtime`); `record` writes Rerun recordings of what crosses the link; `stats` holds the one
//! percentile every report uses. On a real helicopter
//! only `sim` and the sensor drivers would change.
//!
//! Frames (see ARCHITECTURE.md): world = ENU metres (x east, y north, z up); body = FLU (x
//! forward, y left, z up); Euler angles ZYX (yaw ψ, pitch θ, roll φ) in radians; camera =
//! OpenCV axes (x right, y down, z optical axis); platform frame = board centre, z up, rotated by
//! the platform heading about world z.

pub mod campaign;
pub mod config;
pub mod control;
pub mod exit;
pub mod flight;
pub mod frames;
pub mod fusion;
pub mod link;
pub mod mission;
pub mod record;
pub mod rng;
pub mod runtime;
pub mod sensors;
pub mod shard;
pub mod sim;
pub mod stats;
pub mod vision;
