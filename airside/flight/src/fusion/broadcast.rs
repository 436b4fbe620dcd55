//! The platform's broadcast as an aiding source: a vehicle carrying the board sends its own GPS
//! position and velocity (as Borowczyk et al.'s phone on the car did), each with its 1σ. Fused
//! only by the moving-platform filter (`[ekf] platform_motion = "moving"`); the still filters
//! ignore it.
//!
//! Frames: world ENU, metres. The paper's filter keeps the platform in the helicopter's GPS
//! frame; the broadcast is in the vehicle's receiver's frame. The two differ by the difference
//! of the receivers' biases, the filter's offset state `O` (`[ekf] broadcast_offset_*`): a
//! position fused as the platform's own pulled it metres into the broadcast's frame whenever the
//! pattern was out of view, and the helicopter's relative estimate with it. The sender's σ (its
//! noise and its bias together) is taken as the white noise: the offset is what the bias does
//! relative to the helicopter's frame, so this counts the bias twice, on the safe side.
//!
//! *When*: a finite broadcast with positive σ, through a 6-DOF chi-square gate
//! (`broadcast_gate_probability`); one that fails it is tried once more with the platform's
//! horizontal motion opened as for a manoeuvre (`vision_maneuver_*`): the vehicle's own receiver
//! is the first to see it brake. *How*: `y = [z_p − P − O; z_v − P_V]`, `H` the identity on
//! those states, `R = diag(σ²)`.

use nalgebra::{SMatrix, SVector};

use super::ekf_config::EkfConfig;
use super::process::add_platform_manoeuvre;
use super::state::{FilterState, FusionError, Innovation, has_motion, idx};
use super::update::gated_update_or_manoeuvre;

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
        y[k] = m.pos_in_world_m[k] - s.x[idx::PLAT + k] - s.x[idx::BCAST_OFFSET + k];
        y[3 + k] = m.vel_in_world_mps[k] - s.x[idx::PLAT_VEL + k];
        h[(k, idx::PLAT + k)] = 1.0;
        h[(k, idx::BCAST_OFFSET + k)] = 1.0;
        h[(3 + k, idx::PLAT_VEL + k)] = 1.0;
        r[(k, k)] = m.pos_sigma_m[k].powi(2);
        r[(3 + k, 3 + k)] = m.vel_sigma_mps[k].powi(2);
    }
    Ok(Innovation { y, h, r })
}

/// The gated update, retried once as a manoeuvre of the platform.
///
/// Why: the platform's white jerk is a truck changing speed gently; braking at 3 m/s² set up in
/// a second leaves the broadcast's velocity outside the gate within a few messages, and a filter
/// that refuses them flies on at the old speed until the broadcast is given up on.
pub fn fuse<const N: usize>(
    s: &mut FilterState<N>,
    m: &PlatformBroadcast,
    cfg: &EkfConfig,
    gate: f64,
) -> Result<f64, FusionError> {
    check(m)?;
    let inn = innovation(s, m)?;
    let (q, window_s) = (cfg.vision_maneuver_jerk_psd, cfg.vision_maneuver_window_s);
    gated_update_or_manoeuvre(s, &inn, gate, NAME, q > 0.0, |p| {
        add_platform_manoeuvre(p, q, window_s)
    })
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::fusion::state::{MOTION_N, StateCov, StateVec};
    use crate::fusion::update::gated_update;

    /// A truck at 8 m/s east whose filter is sure of it (0.05 m/s, 0.1 m/s²), as after a minute
    /// of calm driving.
    fn cruising() -> FilterState<MOTION_N> {
        let mut x = StateVec::<MOTION_N>::zeros();
        x[idx::PLAT_VEL] = 8.0;
        let mut p = StateCov::<MOTION_N>::identity() * 0.01;
        for k in 0..3 {
            p[(idx::PLAT + k, idx::PLAT + k)] = 0.3f64.powi(2);
            p[(idx::PLAT_VEL + k, idx::PLAT_VEL + k)] = 0.05f64.powi(2);
            p[(idx::PLAT_ACC + k, idx::PLAT_ACC + k)] = 0.1f64.powi(2);
        }
        FilterState::new(0.0, x, p)
    }

    /// The truck's own receiver, 1.5 m/s slower than the filter thinks: it has braked.
    fn braked() -> PlatformBroadcast {
        PlatformBroadcast {
            pos_in_world_m: Vector3::zeros(),
            vel_in_world_mps: Vector3::new(6.5, 0.0, 0.0),
            pos_sigma_m: Vector3::repeat(0.5),
            vel_sigma_mps: Vector3::repeat(0.1),
        }
    }

    fn cfg() -> EkfConfig {
        crate::testkit::default_section("ekf")
    }

    /// χ²(6) at 0.999.
    const GATE: f64 = 22.46;

    #[test]
    fn a_braking_platform_s_broadcast_is_fused_as_a_manoeuvre() {
        let mut s = cruising();
        // Far outside the gate as the white jerk sees it (NIS ≈ 2.25 / 0.0125 = 180)...
        let inn = innovation(&s, &braked()).unwrap();
        let mut plain = s.clone();
        assert!(matches!(
            gated_update(&mut plain, &inn, GATE, NAME),
            Err(FusionError::Gate { .. })
        ));
        // ...inside it once the platform may have manoeuvred: the velocity follows the
        // broadcast and the filter learns the deceleration.
        let nis = fuse(&mut s, &braked(), &cfg(), GATE).unwrap();
        assert!(nis < GATE, "NIS {nis}");
        let v = s.x[idx::PLAT_VEL];
        assert!((6.5..7.0).contains(&v), "velocity {v}");
        assert!(s.x[idx::PLAT_ACC] < -0.5, "acceleration {}", s.x[idx::PLAT_ACC]);
        // Horizontally only: the vertical motion stays as sure as it was.
        let pz = s.p[(idx::PLAT_VEL + 2, idx::PLAT_VEL + 2)];
        assert!(pz <= 0.05f64.powi(2) + 1e-12, "vertical velocity variance {pz}");
    }

    #[test]
    fn without_the_manoeuvre_noise_the_braking_broadcast_is_refused_and_nothing_moves() {
        let mut s = cruising();
        let before = s.x;
        let cfg = EkfConfig { vision_maneuver_jerk_psd: 0.0, ..cfg() };
        assert!(matches!(fuse(&mut s, &braked(), &cfg, GATE), Err(FusionError::Gate { .. })));
        assert_eq!(s.x, before);
    }

    #[test]
    fn a_broadcast_a_manoeuvre_cannot_explain_is_still_refused() {
        let mut s = cruising();
        let before = s.x;
        // 8 m/s the wrong way: no braking within half a second does that.
        let m = PlatformBroadcast { vel_in_world_mps: Vector3::new(-8.0, 0.0, 0.0), ..braked() };
        assert!(matches!(fuse(&mut s, &m, &cfg(), GATE), Err(FusionError::Gate { .. })));
        assert_eq!(s.x, before);
    }
}
