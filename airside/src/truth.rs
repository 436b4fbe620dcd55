//! The truth as a baseline to fly on (`[sim] estimator = "truth"`): the simulator's exact state
//! as a navigation state, where the flight stack would have its estimate, for tests of the
//! world and the controllers alone. It is no estimator that peeks: the vehicle hands the
//! autopilot this state whole each tick (`flight::autopilot::NavSource::External`, as an INS
//! would), and the flight estimator never sees it.
//!
//! Frames: as the estimate's (world ENU, Euler ZYX).

use flight::frames::euler_of;
use flight::fusion::{Diagnostics, NavState, PlatformEstimate};
use nalgebra::Vector3;

use crate::sim::WorldTruth;

/// The exact state, as a perfect estimator would report it.
pub fn nav_from_truth(truth: &WorldTruth) -> NavState {
    let h = &truth.heli;
    NavState {
        time_s: truth.time_s,
        pos_in_world_m: h.pos_in_world_m,
        vel_in_world_mps: h.vel_in_world_mps,
        acc_in_world_mps2: h.acc_in_world_mps2,
        euler_rad: euler_of(&h.world_from_body),
        euler_rate_radps: h.euler_rates(),
        platform: PlatformEstimate {
            pos_in_world_m: truth.platform.pos_in_world_m,
            heading_rad: truth.platform.heading_rad,
            // Zero for a still platform; the deck's when it rides on a truck.
            vel_in_world_mps: truth.platform.vel_in_world_mps,
            acc_in_world_mps2: truth.platform.acc_in_world_mps2,
            yaw_rate_radps: truth.platform.rate_in_world_radps.z,
        },
        pos_std_m: Vector3::zeros(),
        rel_pos_std_m: Vector3::zeros(),
        gps_bias_m: None,
        diagnostics: Diagnostics::default(),
    }
}
