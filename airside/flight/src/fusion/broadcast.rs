//! The platform's broadcast as an aiding source: a vehicle carrying the board sends its own GPS
//! position and velocity (as Borowczyk et al.'s phone on the car did), each with its 1σ. Fused
//! only by the moving-platform filter (`[ekf] platform_motion = "moving"`); the still filters
//! ignore it.
//!
//! Frames: world ENU, metres. The paper's filter keeps the platform in the helicopter's GPS
//! frame; the broadcast is in the vehicle's receiver's frame. The two differ by the difference
//! of the receivers' biases, which the sender's σ must cover (two receivers of one make under one
//! sky share much of their bias; what they do not share is the broadcast's noise here).
//!
//! *When*: a finite broadcast with positive σ, through a 6-DOF chi-square gate
//! (`broadcast_gate_probability`). *How*: `y = [z_p − P; z_v − P_V]`, `H` the identity on those
//! states, `R = diag(σ²)`.

use nalgebra::{SMatrix, SVector};

use super::state::{FilterState, FusionError, Innovation, has_motion, idx};
use super::update::gated_update;

pub const NAME: &str = "broadcast";
pub const DIM: usize = 6;

pub use crate::measure::PlatformBroadcast;

/// Validity: finite values, positive σ.
pub fn check(m: &PlatformBroadcast) -> Result<(), FusionError> {
    let all = [m.pos_in_world_m, m.vel_in_world_mps, m.pos_sigma_m, m.vel_sigma_mps];
    if !all.iter().all(|v| v.iter().all(|c| c.is_finite())) {
        return Err(FusionError::NotFinite(NAME));
    }
    if !(m.pos_sigma_m.iter().chain(m.vel_sigma_mps.iter()).all(|s| *s > 0.0)) {
        return Err(FusionError::Invalid(NAME, "a standard deviation is not positive"));
    }
    Ok(())
}

/// The linearised broadcast (only for a filter with the platform's motion states).
pub fn innovation<const N: usize>(
    s: &FilterState<N>,
    m: &PlatformBroadcast,
) -> Result<Innovation<DIM, N>, FusionError> {
    if !has_motion::<N>() {
        return Err(FusionError::Invalid(NAME, "the filter models no platform motion"));
    }
    let mut y = SVector::<f64, DIM>::zeros();
    let mut h = SMatrix::<f64, DIM, N>::zeros();
    let mut r = SMatrix::<f64, DIM, DIM>::zeros();
    for k in 0..3 {
        y[k] = m.pos_in_world_m[k] - s.x[idx::PLAT + k];
        y[3 + k] = m.vel_in_world_mps[k] - s.x[idx::PLAT_VEL + k];
        h[(k, idx::PLAT + k)] = 1.0;
        h[(3 + k, idx::PLAT_VEL + k)] = 1.0;
        r[(k, k)] = m.pos_sigma_m[k].powi(2);
        r[(3 + k, 3 + k)] = m.vel_sigma_mps[k].powi(2);
    }
    Ok(Innovation { y, h, r })
}

/// The gated update.
pub fn fuse<const N: usize>(
    s: &mut FilterState<N>,
    m: &PlatformBroadcast,
    gate: f64,
) -> Result<f64, FusionError> {
    check(m)?;
    let inn = innovation(s, m)?;
    gated_update(s, &inn, gate, NAME)
}
