//! GPS aiding: position and velocity of the helicopter in the world frame (ENU, metres).
//!
//! *When*: a fix is fused if it is finite and passes the 6-DOF chi-square gate; a run of gated
//! fixes longer than `gps_reset_after_s` resets the position (see [`super::ekf::Ekf`]). *How*: the
//! model is linear, `h(x) = [p; v]`, with the configured noise as `R` (the receiver reports none).
//! The GPS bias is not modelled here: the platform's random walk absorbs it.

use nalgebra::{SMatrix, SVector};

use super::ekf::{EkfConfig, FilterState, FusionError, Innovation, N, gated_update, idx};
use crate::sensors::GpsFix;

pub const NAME: &str = "gps";
pub const DIM: usize = 6;

/// Validity: every component finite.
pub fn check(fix: &GpsFix) -> Result<(), FusionError> {
    if fix.pos_in_world_m.iter().chain(fix.vel_in_world_mps.iter()).all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(FusionError::NotFinite(NAME))
    }
}

/// `R`: the configured noise.
pub fn noise(cfg: &EkfConfig) -> SMatrix<f64, DIM, DIM> {
    let (h, v, s) =
        (cfg.gps_noise_horizontal_m, cfg.gps_noise_vertical_m, cfg.gps_noise_velocity_mps);
    SMatrix::from_diagonal(&SVector::<f64, DIM>::from([h * h, h * h, v * v, s * s, s * s, s * s]))
}

/// `h(x) = [p; v]`.
pub fn predicted(s: &FilterState) -> SVector<f64, DIM> {
    let x = &s.x;
    SVector::<f64, DIM>::from([
        x[idx::POS],
        x[idx::POS + 1],
        x[idx::POS + 2],
        x[idx::VEL],
        x[idx::VEL + 1],
        x[idx::VEL + 2],
    ])
}

/// `H`: selects position and velocity.
pub fn jacobian() -> SMatrix<f64, DIM, N> {
    let mut h = SMatrix::<f64, DIM, N>::zeros();
    for k in 0..3 {
        h[(k, idx::POS + k)] = 1.0;
        h[(3 + k, idx::VEL + k)] = 1.0;
    }
    h
}

pub fn innovation(s: &FilterState, fix: &GpsFix, cfg: &EkfConfig) -> Innovation<DIM> {
    let z = SVector::<f64, DIM>::from([
        fix.pos_in_world_m.x,
        fix.pos_in_world_m.y,
        fix.pos_in_world_m.z,
        fix.vel_in_world_mps.x,
        fix.vel_in_world_mps.y,
        fix.vel_in_world_mps.z,
    ]);
    Innovation { y: z - predicted(s), h: jacobian(), r: noise(cfg) }
}

/// Gate and Joseph update; returns the normalised innovation squared.
pub fn fuse(
    s: &mut FilterState,
    fix: &GpsFix,
    cfg: &EkfConfig,
    gate: f64,
) -> Result<f64, FusionError> {
    gated_update(s, &innovation(s, fix, cfg), gate, NAME)
}

/// The first fix sets position and velocity (and their covariance, uncorrelated).
pub fn initialise(s: &mut FilterState, fix: &GpsFix, cfg: &EkfConfig) {
    let r = noise(cfg);
    for k in 0..3 {
        reset_state(s, idx::POS + k, fix.pos_in_world_m[k], r[(k, k)].max(cfg.init_pos_sigma_m.powi(2)));
        reset_state(s, idx::VEL + k, fix.vel_in_world_mps[k], r[(3 + k, 3 + k)].max(cfg.init_vel_sigma_mps.powi(2)));
    }
}

/// Sets one state and its variance, clearing its correlations.
pub(crate) fn reset_state(s: &mut FilterState, i: usize, value: f64, var: f64) {
    for j in 0..N {
        s.p[(i, j)] = 0.0;
        s.p[(j, i)] = 0.0;
    }
    s.x[i] = value;
    s.p[(i, i)] = var;
}
