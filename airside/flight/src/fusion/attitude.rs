//! Attitude aiding: roll and pitch from an attitude reference (the stabiliser's IMU or an AHRS),
//! ZYX Euler angles in radians.
//!
//! Why: the paper's filter sees roll and pitch only through the stick model and the vision
//! poses. A vision fix that passes its gate while the pattern is misread can then turn the
//! attitude estimate tens of degrees, after which the fixes that follow no longer fit, and the
//! relative position drifts with the attitude. Every real helicopter carries the gravity
//! reference its stabiliser flies on; fusing it keeps the attitude where the helicopter is.
//!
//! *When*: a reading is fused if finite and inside the 2-DOF chi-square gate; one gated out for
//! longer than `[ekf] gps_reset_after_s` resets roll and pitch to it (the estimate, not the
//! sensor, is then what went wrong). *How*: `h(x) = [φ, θ]`, the innovations wrapped to
//! (−π, π]; the reference's bias is not a state, its size is part of the noise.

use nalgebra::{SMatrix, SVector};

use super::ekf_config::EkfConfig;
use super::state::{FilterState, FusionError, Innovation, idx, reset_state};
use super::update::gated_update;
use crate::frames::wrap_pi;
use crate::measure::AttitudeReading;

pub const NAME: &str = "attitude";
pub const DIM: usize = 2;

pub fn check(m: &AttitudeReading) -> Result<(), FusionError> {
    if m.roll_rad.is_finite() && m.pitch_rad.is_finite() {
        Ok(())
    } else {
        Err(FusionError::NotFinite(NAME))
    }
}

pub fn jacobian<const N: usize>() -> SMatrix<f64, DIM, N> {
    let mut h = SMatrix::<f64, DIM, N>::zeros();
    h[(0, idx::ROLL)] = 1.0;
    h[(1, idx::PITCH)] = 1.0;
    h
}

pub fn innovation<const N: usize>(
    s: &FilterState<N>,
    m: &AttitudeReading,
    cfg: &EkfConfig,
) -> Innovation<DIM, N> {
    let var = cfg.attitude_noise_deg.to_radians().powi(2);
    Innovation {
        y: SVector::<f64, DIM>::new(
            wrap_pi(m.roll_rad - s.x[idx::ROLL]),
            wrap_pi(m.pitch_rad - s.x[idx::PITCH]),
        ),
        h: jacobian(),
        r: SMatrix::<f64, DIM, DIM>::from_diagonal_element(var),
    }
}

pub fn fuse<const N: usize>(
    s: &mut FilterState<N>,
    m: &AttitudeReading,
    cfg: &EkfConfig,
    gate: f64,
) -> Result<f64, FusionError> {
    gated_update(s, &innovation(s, m, cfg), gate, NAME)
}

/// Roll and pitch taken from the reading, their rates started afresh: what a filter that lost
/// its attitude falls back on.
pub fn reset<const N: usize>(s: &mut FilterState<N>, m: &AttitudeReading, cfg: &EkfConfig) {
    let var = cfg.attitude_noise_deg.to_radians().powi(2);
    reset_state(s, idx::ROLL, wrap_pi(m.roll_rad), var);
    reset_state(s, idx::PITCH, wrap_pi(m.pitch_rad), var);
    let vr = cfg.init_rate_sigma_dps.to_radians().powi(2);
    reset_state(s, idx::RATE, 0.0, vr);
    reset_state(s, idx::RATE + 1, 0.0, vr);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fusion::state::{PAPER_N, StateCov, StateVec};
    use crate::testkit::default_section;

    fn filter(roll_deg: f64, sigma_deg: f64) -> FilterState<PAPER_N> {
        let mut x = StateVec::<PAPER_N>::zeros();
        x[idx::ROLL] = roll_deg.to_radians();
        let mut p = StateCov::<PAPER_N>::identity() * 1e-4;
        p[(idx::ROLL, idx::ROLL)] = sigma_deg.to_radians().powi(2);
        p[(idx::PITCH, idx::PITCH)] = sigma_deg.to_radians().powi(2);
        FilterState::new(0.0, x, p)
    }

    fn cfg() -> EkfConfig {
        default_section("ekf")
    }

    #[test]
    fn a_reading_pulls_an_uncertain_roll_to_it_and_shrinks_its_variance() {
        let cfg = cfg();
        let mut s = filter(10.0, 10.0);
        let before = s.p[(idx::ROLL, idx::ROLL)];
        let m = AttitudeReading { roll_rad: 2f64.to_radians(), pitch_rad: 0.0 };
        fuse(&mut s, &m, &cfg, 1e9).expect("fused");
        // σ 10° against the reading's σ: the estimate ends within a few tenths of the reading.
        let r = cfg.attitude_noise_deg;
        let expect = 2.0 + 8.0 * r * r / (100.0 + r * r);
        assert!((s.x[idx::ROLL].to_degrees() - expect).abs() < 1e-6, "{}", s.x[idx::ROLL]);
        assert!(s.p[(idx::ROLL, idx::ROLL)] < before / 10.0);
    }

    #[test]
    fn a_reading_far_from_a_confident_estimate_is_gated_and_a_reset_takes_it() {
        let cfg = cfg();
        let gate = crate::fusion::update::chi2_quantile(DIM, 0.9999);
        let mut s = filter(-50.0, 0.5);
        let m = AttitudeReading { roll_rad: 1f64.to_radians(), pitch_rad: -1f64.to_radians() };
        let before = s.clone();
        assert!(matches!(fuse(&mut s, &m, &cfg, gate), Err(FusionError::Gate { .. })));
        assert_eq!(s, before, "a refused reading changes nothing");
        reset(&mut s, &m, &cfg);
        assert!((s.x[idx::ROLL].to_degrees() - 1.0).abs() < 1e-9);
        assert!((s.x[idx::PITCH].to_degrees() + 1.0).abs() < 1e-9);
        assert!(check(&AttitudeReading { roll_rad: f64::NAN, pitch_rad: 0.0 }).is_err());
    }
}
