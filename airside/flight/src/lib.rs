//! `flight`: the flight stack, with no simulation in it.
//!
//! What a helicopter carries between its sensors and its servos: the measurement types
//! (`measure`), the vision system that reads the camera's images (`vision`), the EKF that fuses
//! the measurements (`fusion`), the low- and high-level controllers, Algorithm 2's landing among
//! them (`control`), the autopilot that wires them into a vehicle's flight side, with its
//! modes, perception policy, pilot switch and events (`autopilot`: its seam, measurements in and
//! sticks and events out, is documented there), and the validation every configuration value
//! goes through (`config`). Time
//! and measurements are inputs; nothing here draws a random number or reads a clock, so the same
//! inputs fly the same way. The simulated plant (`airside`'s `sim` and `sensors`) or a real
//! helicopter's drivers feed it.
//!
//! Frames (see ARCHITECTURE.md): world = ENU metres (x east, y north, z up); body = FLU (x
//! forward, y left, z up); Euler angles ZYX (yaw ψ, pitch θ, roll φ) in radians; camera =
//! OpenCV axes (x right, y down, z optical axis); platform frame = board centre, z up, rotated by
//! the platform heading about world z.

pub mod autopilot;
pub mod config;
pub mod control;
pub mod frames;
pub mod fusion;
pub mod measure;
pub mod pilot;
#[cfg(test)]
mod testkit;
pub mod vision;
