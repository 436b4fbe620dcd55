//! GPS aiding: position and velocity of the helicopter in the world frame (ENU, metres).
//!
//! *When*: a fix is fused if it is finite; its velocity and its position each pass their own
//! 3-DOF chi-square gate; a run of gated positions longer than `gps_reset_after_s` resets the
//! position (see [`super::ekf::Ekf`]). *How*: the models are linear, `h(x) = p` and `h(x) = v`,
//! with the configured noise as `R` (the receiver reports none).
//! The GPS bias is not modelled here: the platform's random walk absorbs it.

use nalgebra::{SMatrix, Vector3};

use super::ekf::{EkfConfig, FilterState, FusionError, Innovation, N, gated_update, idx};
use crate::sensors::GpsFix;

pub const NAME: &str = "gps";
/// Position and velocity are fused as two 3-DOF measurements with their own gates: a jump of
/// the satellite set shows in the position alone, and the velocity keeps being fused through it.
pub const DIM: usize = 3;

/// Validity: every component finite.
pub fn check(fix: &GpsFix) -> Result<(), FusionError> {
    if fix.pos_in_world_m.iter().chain(fix.vel_in_world_mps.iter()).all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(FusionError::NotFinite(NAME))
    }
}

/// `R` of the position and of the velocity: the configured noise.
pub fn noise_pos(cfg: &EkfConfig) -> SMatrix<f64, DIM, DIM> {
    let (h, v) = (cfg.gps_noise_horizontal_m, cfg.gps_noise_vertical_m);
    SMatrix::from_diagonal(&Vector3::new(h * h, h * h, v * v))
}

pub fn noise_vel(cfg: &EkfConfig) -> SMatrix<f64, DIM, DIM> {
    SMatrix::identity() * cfg.gps_noise_velocity_mps.powi(2)
}

/// `H` of `h(x) = p` (block 0) or `h(x) = v`.
pub fn jacobian(first: usize) -> SMatrix<f64, DIM, N> {
    let mut h = SMatrix::<f64, DIM, N>::zeros();
    for k in 0..3 {
        h[(k, first + k)] = 1.0;
    }
    h
}

fn block(s: &FilterState, first: usize) -> Vector3<f64> {
    Vector3::new(s.x[first], s.x[first + 1], s.x[first + 2])
}

pub fn innovation_pos(s: &FilterState, pos: &Vector3<f64>, cfg: &EkfConfig) -> Innovation<DIM> {
    Innovation { y: pos - block(s, idx::POS), h: jacobian(idx::POS), r: noise_pos(cfg) }
}

pub fn innovation_vel(s: &FilterState, vel: &Vector3<f64>, cfg: &EkfConfig) -> Innovation<DIM> {
    Innovation { y: vel - block(s, idx::VEL), h: jacobian(idx::VEL), r: noise_vel(cfg) }
}

/// Gate and Joseph update of the position; returns the normalised innovation squared.
pub fn fuse_pos(
    s: &mut FilterState,
    pos: &Vector3<f64>,
    cfg: &EkfConfig,
    gate: f64,
) -> Result<f64, FusionError> {
    gated_update(s, &innovation_pos(s, pos, cfg), gate, NAME)
}

pub fn fuse_vel(
    s: &mut FilterState,
    vel: &Vector3<f64>,
    cfg: &EkfConfig,
    gate: f64,
) -> Result<f64, FusionError> {
    gated_update(s, &innovation_vel(s, vel, cfg), gate, NAME)
}

/// Both parts of a fix (velocity first); the first error is returned.
pub fn fuse(
    s: &mut FilterState,
    fix: &GpsFix,
    cfg: &EkfConfig,
    gate: f64,
) -> Result<(), FusionError> {
    let v = fuse_vel(s, &fix.vel_in_world_mps, cfg, gate);
    let p = fuse_pos(s, &fix.pos_in_world_m, cfg, gate);
    v.and(p).map(|_| ())
}

/// The first fix sets position and velocity (and their covariance, uncorrelated).
pub fn initialise(s: &mut FilterState, fix: &GpsFix, cfg: &EkfConfig) {
    let (rp, rv) = (noise_pos(cfg), noise_vel(cfg));
    for k in 0..3 {
        let vp = rp[(k, k)].max(cfg.init_pos_sigma_m.powi(2));
        reset_state(s, idx::POS + k, fix.pos_in_world_m[k], vp);
        let vv = rv[(k, k)].max(cfg.init_vel_sigma_mps.powi(2));
        reset_state(s, idx::VEL + k, fix.vel_in_world_mps[k], vv);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fusion::ekf::StateVec;

    /// The GPS and compass models are linear: their `H` is checked against finite differences
    /// of the innovation all the same.
    #[test]
    fn jacobians_match_finite_differences() {
        let cfg = crate::config::AirsideConfig::defaults().unwrap().ekf;
        let x0 = StateVec::from_fn(|i, _| 0.3 * i as f64 - 2.0);
        let s0 = FilterState::new(0.0, x0, crate::fusion::ekf::StateCov::identity());
        let z = Vector3::new(1.0, 2.0, 3.0);
        let m = crate::sensors::CompassReading { yaw_rad: 0.4 };
        for j in 0..N {
            let eps = 1e-6;
            let mut sp = s0.clone();
            let mut sm = s0.clone();
            sp.x[j] += eps;
            sm.x[j] -= eps;
            // y = z − h(x), so ∂h/∂x = −∂y/∂x.
            let dp =
                -(innovation_pos(&sp, &z, &cfg).y - innovation_pos(&sm, &z, &cfg).y) / (2.0 * eps);
            let dv =
                -(innovation_vel(&sp, &z, &cfg).y - innovation_vel(&sm, &z, &cfg).y) / (2.0 * eps);
            let dc = -(crate::fusion::compass::innovation(&sp, &m, &cfg).y
                - crate::fusion::compass::innovation(&sm, &m, &cfg).y)
                / (2.0 * eps);
            let hp = jacobian(idx::POS);
            let hv = jacobian(idx::VEL);
            let hc = crate::fusion::compass::jacobian();
            for i in 0..3 {
                assert!((dp[i] - hp[(i, j)]).abs() < 1e-8);
                assert!((dv[i] - hv[(i, j)]).abs() < 1e-8);
            }
            assert!((dc[0] - hc[(0, j)]).abs() < 1e-8);
        }
    }
}
