//! Compass aiding: the helicopter's yaw (counter-clockwise from east about world z, radians).
//!
//! *When*: a reading is fused if finite and inside the 1-DOF chi-square gate; the first one
//! initialises the heading. *How*: `h(x) = ψ`, the innovation wrapped to (−π, π]. The compass's
//! constant bias is absorbed, with vision in view, by the platform heading `P_θ`.

use nalgebra::{SMatrix, SVector};

use super::ekf_config::EkfConfig;
use super::state::{FilterState, FusionError, Innovation, idx, reset_state};
use super::update::gated_update;
use crate::frames::wrap_pi;
use crate::measure::CompassReading;

pub const NAME: &str = "compass";
pub const DIM: usize = 1;

pub fn check(m: &CompassReading) -> Result<(), FusionError> {
    if m.yaw_rad.is_finite() { Ok(()) } else { Err(FusionError::NotFinite(NAME)) }
}

pub fn jacobian<const N: usize>() -> SMatrix<f64, DIM, N> {
    let mut h = SMatrix::<f64, DIM, N>::zeros();
    h[(0, idx::YAW)] = 1.0;
    h
}

pub fn innovation<const N: usize>(
    s: &FilterState<N>,
    m: &CompassReading,
    cfg: &EkfConfig,
) -> Innovation<DIM, N> {
    let sigma = cfg.compass_noise_deg.to_radians();
    Innovation {
        y: SVector::<f64, 1>::new(wrap_pi(m.yaw_rad - s.x[idx::YAW])),
        h: jacobian(),
        r: SMatrix::<f64, 1, 1>::new(sigma * sigma),
    }
}

pub fn fuse<const N: usize>(
    s: &mut FilterState<N>,
    m: &CompassReading,
    cfg: &EkfConfig,
    gate: f64,
) -> Result<f64, FusionError> {
    gated_update(s, &innovation(s, m, cfg), gate, NAME)
}

/// The first reading sets the heading.
pub fn initialise<const N: usize>(s: &mut FilterState<N>, m: &CompassReading, cfg: &EkfConfig) {
    let var =
        cfg.compass_noise_deg.to_radians().powi(2).max(cfg.init_yaw_sigma_deg.to_radians().powi(2));
    reset_state(s, idx::YAW, wrap_pi(m.yaw_rad), var);
}
