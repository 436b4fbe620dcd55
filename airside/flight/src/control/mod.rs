//! Control (paper, Section III): the low-level controller (anti-windup PID for roll, elevate and
//! collective, a P controller for heading) takes the helicopter to a reference; the high-level
//! controller (assisted and landing modes) decides which reference.
//!
//! Frames: references are in the world frame (ENU); the PIDs work in the heading frame (x along
//! the helicopter's heading, y to its left, z up).

pub mod assisted;
pub mod disturbance;
pub mod ground_effect;
pub mod landing;
pub mod low_level;
pub mod pid;
pub mod takeoff;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Stick commands to the pilot-support stabiliser, each in [-1, 1].
///
/// - `roll` > 0 banks right (the helicopter moves right, -y in body FLU),
/// - `elevate` > 0 pitches nose down (moves forward),
/// - `collective` 0 is the hover thrust of the nominal mass out of ground effect, ±1 the limits,
/// - `yaw` > 0 turns left (counter-clockwise seen from above).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Sticks {
    pub roll: f64,
    pub elevate: f64,
    pub collective: f64,
    pub yaw: f64,
}

impl Sticks {
    /// Centred sticks: hold attitude level, hover collective, no yaw rate.
    pub const CENTRED: Sticks = Sticks { roll: 0.0, elevate: 0.0, collective: 0.0, yaw: 0.0 };

    /// The same sticks with every value clamped into [-1, 1] and NaN replaced by centre.
    pub fn clamped(self) -> Sticks {
        let c = |v: f64| if v.is_finite() { v.clamp(-1.0, 1.0) } else { 0.0 };
        Sticks {
            roll: c(self.roll),
            elevate: c(self.elevate),
            collective: c(self.collective),
            yaw: c(self.yaw),
        }
    }
}

/// Where the low-level controller should take the helicopter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    pub pos_in_world_m: Vector3<f64>,
    /// Feed-forward velocity of a moving reference (zero for a fixed point).
    pub vel_in_world_mps: Vector3<f64>,
    pub yaw_rad: f64,
}

impl Reference {
    /// A fixed point to hold.
    pub fn hold(pos_in_world_m: Vector3<f64>, yaw_rad: f64) -> Self {
        Self { pos_in_world_m, vel_in_world_mps: Vector3::zeros(), yaw_rad }
    }
}
