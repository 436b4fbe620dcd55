//! GPS aiding: position and velocity of the helicopter in the world frame (ENU, metres).
//!
//! *When*: a fix is fused if it is finite; its velocity and its position each pass their own
//! 3-DOF chi-square gate; a run of gated positions longer than `gps_reset_after_s` resets the
//! position (see [`super::ekf::Ekf`]). *How*: the models are linear, `h(x) = p` (or `p + b` with
//! the bias states) and `h(x) = v`, with the configured noise as `R` (the receiver reports none).
//!
//! Frames: in the paper's 19-state filter the bias is not modelled here: the helicopter's
//! position is in the GPS's (biased) frame and the platform's random walk absorbs the bias. In
//! the 22-state filter (`[ekf] gps_bias_states`) the position is in the true world frame and the
//! bias `b` (world axes) is a state: `z = p + b + noise`. The velocity model ignores the bias's
//! rate (centimetres per second at most for a bias drifting over minutes).

use nalgebra::{SMatrix, SVector, Vector3};

use super::ekf_config::EkfConfig;
use super::state::{FilterState, FusionError, Innovation, has_bias, idx, reset_state};
use super::update::gated_update;
use crate::measure::GpsFix;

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

/// `H` of the position: `∂(p [+ b])/∂x`.
pub fn jacobian_pos<const N: usize>() -> SMatrix<f64, DIM, N> {
    let mut h = SMatrix::<f64, DIM, N>::zeros();
    for k in 0..3 {
        h[(k, idx::POS + k)] = 1.0;
        if has_bias::<N>() {
            h[(k, idx::BIAS + k)] = 1.0;
        }
    }
    h
}

/// `H` of the velocity, `h(x) = v`.
pub fn jacobian_vel<const N: usize>() -> SMatrix<f64, DIM, N> {
    let mut h = SMatrix::<f64, DIM, N>::zeros();
    for k in 0..3 {
        h[(k, idx::VEL + k)] = 1.0;
    }
    h
}

fn block<const N: usize>(x: &SVector<f64, N>, first: usize) -> Vector3<f64> {
    Vector3::new(x[first], x[first + 1], x[first + 2])
}

/// Where the GPS should put the helicopter: `p`, plus the bias when it is a state.
pub fn predicted_pos<const N: usize>(x: &SVector<f64, N>) -> Vector3<f64> {
    let p = block(x, idx::POS);
    if has_bias::<N>() { p + block(x, idx::BIAS) } else { p }
}

pub fn innovation_pos<const N: usize>(
    s: &FilterState<N>,
    pos: &Vector3<f64>,
    cfg: &EkfConfig,
) -> Innovation<DIM, N> {
    Innovation { y: pos - predicted_pos(&s.x), h: jacobian_pos(), r: noise_pos(cfg) }
}

pub fn innovation_vel<const N: usize>(
    s: &FilterState<N>,
    vel: &Vector3<f64>,
    cfg: &EkfConfig,
) -> Innovation<DIM, N> {
    Innovation { y: vel - block(&s.x, idx::VEL), h: jacobian_vel(), r: noise_vel(cfg) }
}

/// Gate and Joseph update of the position; returns the normalised innovation squared.
pub fn fuse_pos<const N: usize>(
    s: &mut FilterState<N>,
    pos: &Vector3<f64>,
    cfg: &EkfConfig,
    gate: f64,
) -> Result<f64, FusionError> {
    gated_update(s, &innovation_pos(s, pos, cfg), gate, NAME)
}

pub fn fuse_vel<const N: usize>(
    s: &mut FilterState<N>,
    vel: &Vector3<f64>,
    cfg: &EkfConfig,
    gate: f64,
) -> Result<f64, FusionError> {
    gated_update(s, &innovation_vel(s, vel, cfg), gate, NAME)
}

/// Both parts of a fix (velocity first); the first error is returned.
pub fn fuse<const N: usize>(
    s: &mut FilterState<N>,
    fix: &GpsFix,
    cfg: &EkfConfig,
    gate: f64,
) -> Result<(), FusionError> {
    let v = fuse_vel(s, &fix.vel_in_world_mps, cfg, gate);
    let p = fuse_pos(s, &fix.pos_in_world_m, cfg, gate);
    v.and(p).map(|_| ())
}

/// The first fix sets position and velocity (and their covariance, uncorrelated). With the bias
/// states it sets `p = z − b`: the position inherits the bias's uncertainty, anticorrelated with
/// it, so a later vision fix of a known platform moves the two against each other.
pub fn initialise<const N: usize>(s: &mut FilterState<N>, fix: &GpsFix, cfg: &EkfConfig) {
    let (rp, rv) = (noise_pos(cfg), noise_vel(cfg));
    for k in 0..3 {
        let vp = rp[(k, k)].max(cfg.init_pos_sigma_m.powi(2));
        let vv = rv[(k, k)].max(cfg.init_vel_sigma_mps.powi(2));
        reset_state(s, idx::VEL + k, fix.vel_in_world_mps[k], vv);
        if has_bias::<N>() {
            let (b, vb) = (s.x[idx::BIAS + k], s.p[(idx::BIAS + k, idx::BIAS + k)]);
            reset_state(s, idx::POS + k, fix.pos_in_world_m[k] - b, vp + vb);
            s.p[(idx::POS + k, idx::BIAS + k)] = -vb;
            s.p[(idx::BIAS + k, idx::POS + k)] = -vb;
        } else {
            reset_state(s, idx::POS + k, fix.pos_in_world_m[k], vp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fusion::ekf::{BIAS_N, PAPER_N, StateCov, StateVec};

    /// The GPS and compass models are linear: their `H` is checked against finite differences
    /// of the innovation all the same, for both state dimensions.
    fn jacobians_match<const N: usize>() {
        let cfg: EkfConfig = crate::testkit::default_section("ekf");
        let x0 = StateVec::<N>::from_fn(|i, _| 0.3 * i as f64 - 2.0);
        let s0 = FilterState::new(0.0, x0, StateCov::<N>::identity());
        let z = Vector3::new(1.0, 2.0, 3.0);
        let m = crate::measure::CompassReading { yaw_rad: 0.4 };
        let hp = jacobian_pos::<N>();
        let hv = jacobian_vel::<N>();
        let hc = crate::fusion::compass::jacobian::<N>();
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
            for i in 0..3 {
                assert!((dp[i] - hp[(i, j)]).abs() < 1e-8, "N {N}: H_pos[{i},{j}]");
                assert!((dv[i] - hv[(i, j)]).abs() < 1e-8, "N {N}: H_vel[{i},{j}]");
            }
            assert!((dc[0] - hc[(0, j)]).abs() < 1e-8);
        }
        if has_bias::<N>() {
            // The bias columns are there and are the identity.
            assert!(
                (hp.fixed_view::<3, 3>(0, idx::BIAS).into_owned() - nalgebra::Matrix3::identity())
                    .norm()
                    < 1e-15
            );
        }
    }

    #[test]
    fn jacobians_match_finite_differences() {
        jacobians_match::<PAPER_N>();
        jacobians_match::<BIAS_N>();
    }

    /// With the bias states the first fix places `p = z − b` with the bias's uncertainty, and
    /// `p + b` (what the GPS sees) is as certain as the fix.
    #[test]
    fn first_fix_with_bias_states() {
        let cfg: EkfConfig = crate::testkit::default_section("ekf");
        let mut p = StateCov::<BIAS_N>::identity();
        for k in 0..3 {
            p[(idx::BIAS + k, idx::BIAS + k)] = 4.0;
        }
        let mut s = FilterState::new(0.0, StateVec::<BIAS_N>::zeros(), p);
        let fix = GpsFix {
            pos_in_world_m: Vector3::new(5.0, 6.0, 7.0),
            vel_in_world_mps: Vector3::zeros(),
        };
        initialise(&mut s, &fix, &cfg);
        assert!((predicted_pos(&s.x) - fix.pos_in_world_m).norm() < 1e-12);
        let h = jacobian_pos::<BIAS_N>();
        let seen = h * s.p * h.transpose();
        assert!((seen[(0, 0)] - cfg.init_pos_sigma_m.powi(2).max(0.25)).abs() < 1e-9);
        assert!(s.p[(idx::POS, idx::POS)] > 4.0);
    }
}
