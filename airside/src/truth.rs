//! The truth as a baseline to fly on (`[sim] estimator = "truth"`): the simulator's exact state
//! where the flight stack would have its estimate, for tests of the world and the controllers
//! alone. It is no estimator and the flight stack cannot see it: the vehicle hands it the truth
//! each tick ([`TruthEstimator::observe`]); to the controllers it is one more [`Estimator`].
//!
//! Frames: as the estimate's (world ENU, Euler ZYX).

use flight::frames::euler_of;
use flight::fusion::{Diagnostics, Estimator, NavState, PlatformEstimate};
use flight::measure::{CompassReading, GpsFix, Timestamped, VisionFix};
use nalgebra::Vector3;

use crate::sim::WorldTruth;

/// Passes the simulated truth through as the estimate.
#[derive(Debug, Clone)]
pub struct TruthEstimator {
    state: Option<NavState>,
    diagnostics: Diagnostics,
}

impl TruthEstimator {
    pub fn new() -> Self {
        Self { state: None, diagnostics: Diagnostics::default() }
    }

    /// The truth of this tick, the estimate from now on.
    pub fn observe(&mut self, truth: &WorldTruth) {
        self.state = Some(nav_from_truth(truth));
    }
}

impl Default for TruthEstimator {
    fn default() -> Self {
        Self::new()
    }
}

impl Estimator for TruthEstimator {
    fn predict_to(&mut self, _now_s: f64) {}
    fn fuse_gps(&mut self, _m: &Timestamped<GpsFix>) {
        self.diagnostics.gps.fused += 1;
    }
    fn fuse_compass(&mut self, _m: &Timestamped<CompassReading>) {
        self.diagnostics.compass.fused += 1;
    }
    fn fuse_vision(&mut self, m: &Timestamped<VisionFix>) {
        self.diagnostics.vision.fused += 1;
        self.diagnostics.last_vision_s = Some(m.valid_at_s);
    }
    fn estimate(&self) -> NavState {
        let mut s = self.state.clone().unwrap_or_else(|| nav_from_truth(&WorldTruth::default()));
        s.diagnostics = self.diagnostics.clone();
        s
    }
}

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
        },
        pos_std_m: Vector3::zeros(),
        rel_pos_std_m: Vector3::zeros(),
        gps_bias_m: None,
        diagnostics: Diagnostics::default(),
    }
}
