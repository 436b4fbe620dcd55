//! Vision aiding: the camera's pose in the platform frame, which through the camera mounting
//! places the helicopter relative to the platform.
//!
//! Frames: world ENU; body FLU; camera OpenCV (x right, y down, z optical axis); platform frame
//! at the board centre, z up, rotated by `P_θ` about world z. The model is
//!
//! `platform_from_camera = (Rz(P_θ), P)⁻¹ · (R_wb(φ, θ, ψ), p) · body_from_camera`,
//!
//! so `t = Rz(P_θ)ᵀ (p + R_wb t_bc − P)` and `R_pc = Rz(P_θ)ᵀ R_wb R_bc`. The rotation residual is
//! the rotation vector `e = log(R_pc(x) R_measuredᵀ)` in platform axes, the same axes and sign as
//! the fix's covariance (`R_true = exp([δθ]×) R_measured`), so `e` at the true state is the noise.
//!
//! *When*: a fix is fused if its pose and covariance are finite and the covariance is a usable
//! covariance, and it passes the 6-DOF chi-square gate. *How*: `y = [t_meas − t(x); −e(x)]`,
//! analytic `H` (with the inverse left Jacobian of SO(3) for the rotation part), `R` the fix's
//! covariance with floors under its diagonal.

use nalgebra::{
    Isometry3, Matrix3, Rotation3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3,
};

use super::ekf_config::EkfConfig;
use super::process::{add_platform_manoeuvre, add_white_jerk};
use super::state::{FilterState, FusionError, Innovation, has_motion, idx, reset_state, set_block};
use super::update::{gated_update_or_manoeuvre, innovation_stats, joseph_update};
use crate::frames::{rot_z, wrap_pi};
use crate::measure::VisionFix;

pub const NAME: &str = "vision";
pub const DIM: usize = 6;

/// The nominal straight-down camera: camera x = body −y, camera y = body −x, camera z = body −z,
/// 5 cm ahead of and 10 cm below the centre of mass. Until the `[camera]` mount is configured.
pub fn nominal_body_from_camera() -> Isometry3<f64> {
    let r = Matrix3::new(0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Isometry3::from_parts(Translation3::new(0.05, 0.0, -0.1), rot)
}

/// Validity: finite pose with a unit rotation, a finite symmetric covariance with a positive
/// diagonal.
pub fn check(fix: &VisionFix) -> Result<(), FusionError> {
    let t = &fix.platform_from_camera.translation.vector;
    let q = fix.platform_from_camera.rotation.quaternion();
    if !(t.iter().all(|v| v.is_finite())
        && q.coords.iter().all(|v| v.is_finite())
        && fix.covariance.iter().all(|v| v.is_finite()))
    {
        return Err(FusionError::NotFinite(NAME));
    }
    if (q.norm() - 1.0).abs() > 1e-6 {
        return Err(FusionError::Invalid(NAME, "rotation is not a unit quaternion"));
    }
    let c = &fix.covariance;
    if (0..6).any(|i| c[(i, i)] < 0.0) {
        return Err(FusionError::Invalid(NAME, "covariance has a negative variance"));
    }
    if (c - c.transpose()).abs().max() > 1e-9 * (1.0 + c.abs().max()) {
        return Err(FusionError::Invalid(NAME, "covariance is not symmetric"));
    }
    Ok(())
}

/// Derivative of the world-axes rotation vector of `R_wb` with respect to `[roll, pitch, yaw]`:
/// `δR_wb R_wbᵀ = [E δeuler]×`.
/// (Roll does not enter: it is the innermost rotation.)
pub fn euler_rate_matrix(pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    Matrix3::new(cy * cp, -sy, 0.0, sy * cp, cy, 0.0, -sp, 0.0, 1.0)
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Inverse left Jacobian of SO(3): `log(exp(a) exp(φ)) ≈ φ + J_l⁻¹(φ) a` for small `a`.
pub fn inverse_left_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let th = phi.norm();
    let k = skew(phi);
    let c = if th < 1e-6 {
        1.0 / 12.0
    } else {
        1.0 / (th * th) - (1.0 + th.cos()) / (2.0 * th * th.sin())
    };
    Matrix3::identity() - 0.5 * k + c * k * k
}

/// The predicted camera pose in the platform frame: `(t, R_pc)`.
pub fn predicted_pose<const N: usize>(
    x: &SVector<f64, N>,
    body_from_camera: &Isometry3<f64>,
) -> (Vector3<f64>, Rotation3<f64>) {
    let r_wb = Rotation3::from_euler_angles(x[idx::ROLL], x[idx::PITCH], x[idx::YAW]);
    let r_pw = rot_z(x[idx::PLAT_YAW]).transpose();
    let p = Vector3::new(x[idx::POS], x[idx::POS + 1], x[idx::POS + 2]);
    let plat = Vector3::new(x[idx::PLAT], x[idx::PLAT + 1], x[idx::PLAT + 2]);
    let t_bc = body_from_camera.translation.vector;
    let t = r_pw * (p + r_wb * t_bc - plat);
    let r_pc = r_pw * r_wb * body_from_camera.rotation.to_rotation_matrix();
    (t, r_pc)
}

/// `h(x) = [t(x); e(x)]` with `e = log(R_pc(x) R_measᵀ)`, and its analytic Jacobian.
pub fn model<const N: usize>(
    x: &SVector<f64, N>,
    r_meas: &Rotation3<f64>,
    body_from_camera: &Isometry3<f64>,
) -> (SVector<f64, DIM>, SMatrix<f64, DIM, N>) {
    let (t, r_pc) = predicted_pose(x, body_from_camera);
    let e = (r_pc * r_meas.transpose()).scaled_axis();
    let r_wb = Rotation3::from_euler_angles(x[idx::ROLL], x[idx::PITCH], x[idx::YAW]);
    let r_pw = *rot_z(x[idx::PLAT_YAW]).transpose().matrix();
    let em = euler_rate_matrix(x[idx::PITCH], x[idx::YAW]);
    let lever_w = r_wb * body_from_camera.translation.vector;

    let mut h = SMatrix::<f64, DIM, N>::zeros();
    // Translation.
    set_block(&mut h, 0, idx::POS, &r_pw);
    set_block(&mut h, 0, idx::PLAT, &(-r_pw));
    set_block(&mut h, 0, idx::EUL, &(-r_pw * skew(&lever_w) * em));
    h[(0, idx::PLAT_YAW)] = t.y;
    h[(1, idx::PLAT_YAW)] = -t.x;
    // Rotation: R_pc(x + δ) = exp([J δ]×) R_pc(x), then through the log.
    let jl = inverse_left_jacobian(&e);
    set_block(&mut h, 3, idx::EUL, &(jl * r_pw * em));
    let jz = jl * Vector3::new(0.0, 0.0, -1.0);
    for k in 0..3 {
        h[(3 + k, idx::PLAT_YAW)] = jz[k];
    }
    let mut hx = SVector::<f64, DIM>::zeros();
    hx.fixed_rows_mut::<3>(0).copy_from(&t);
    hx.fixed_rows_mut::<3>(3).copy_from(&e);
    (hx, h)
}

/// `R`: the fix's covariance, each variance raised to at least its floor.
pub fn noise(fix: &VisionFix, cfg: &EkfConfig) -> SMatrix<f64, DIM, DIM> {
    let mut r = fix.covariance;
    let fp = cfg.vision_noise_floor_m.powi(2);
    let fa = cfg.vision_noise_floor_deg.to_radians().powi(2);
    for i in 0..DIM {
        let floor = if i < 3 { fp } else { fa };
        r[(i, i)] = r[(i, i)].max(floor);
    }
    r
}

pub fn innovation<const N: usize>(
    s: &FilterState<N>,
    fix: &VisionFix,
    body_from_camera: &Isometry3<f64>,
    cfg: &EkfConfig,
) -> Innovation<DIM, N> {
    let r_meas = fix.platform_from_camera.rotation.to_rotation_matrix();
    let (hx, h) = model(&s.x, &r_meas, body_from_camera);
    let t_meas = fix.platform_from_camera.translation.vector;
    let mut y = SVector::<f64, DIM>::zeros();
    y.fixed_rows_mut::<3>(0).copy_from(&(t_meas - hx.fixed_rows::<3>(0)));
    y.fixed_rows_mut::<3>(3).copy_from(&(-hx.fixed_rows::<3>(3)));
    let mut r = noise(fix, cfg);
    if has_motion::<N>() {
        // A vehicle's deck rolls and pitches with the road, which no state models; a fix good
        // to a tenth of a degree then fails its gate on the deck's half-degree sway (two fixes in
        // three did on a truck), so the sway is measurement noise on the fix's rotation.
        let tilt = cfg.platform_tilt_sigma_deg.to_radians().powi(2);
        for i in 3..DIM {
            r[(i, i)] += tilt;
        }
        // The deck's heave moves the board under the camera, and its sway swings the camera's
        // position in the board's frame by the range times the angle: 1.6 m/s² of heave given
        // to the helicopter gated a fix in four out and the GPS with it.
        let swing = t_meas.norm_squared() * tilt;
        let heave = cfg.platform_heave_sigma_m.powi(2);
        for i in 0..3 {
            r[(i, i)] += heave + swing;
        }
    }
    Innovation { y, h, r }
}

/// The gated update; a fix that fails the gate is tried once more as an unmodelled manoeuvre
/// (`[ekf] vision_maneuver_*`), on a copy of the state whose helicopter position, velocity and
/// acceleration carry the extra uncertainty, and fused from that copy if it passes the same gate.
///
/// Why: at a metre above the board a fix is good to millimetres, and the filter's jerk noise in a
/// hover (the commanded motion is small) is tiny; a gust's push of 1 m/s² shows as a few
/// centimetres within a few fixes, each then gated out, and the filter flies on a prediction that
/// no longer moves with the helicopter. Depends on the state alone, so a replay decides alike.
pub fn fuse<const N: usize>(
    s: &mut FilterState<N>,
    fix: &VisionFix,
    body_from_camera: &Isometry3<f64>,
    cfg: &EkfConfig,
    gate: f64,
) -> Result<f64, FusionError> {
    let inn = innovation(s, fix, body_from_camera, cfg);
    let (q, window_s) = (cfg.vision_maneuver_jerk_psd, cfg.vision_maneuver_window_s);
    gated_update_or_manoeuvre(s, &inn, gate, NAME, q > 0.0, |p| {
        for axis in 0..3 {
            add_white_jerk(p, axis, q, window_s);
        }
        if has_motion::<N>() {
            // Over a moving platform the fix sees the relative motion: the platform may have
            // manoeuvred (braked, swerved) as well as the helicopter; GPS tells them apart.
            add_platform_manoeuvre(p, q, window_s);
        }
    })
}

/// Without a prior, the first fix places the platform: its mean by inverting the model at the
/// current helicopter estimate, a wide covariance around it, then an ungated update with the
/// fix so roll, pitch and the platform come out jointly consistent.
pub fn initialise_platform<const N: usize>(
    s: &mut FilterState<N>,
    fix: &VisionFix,
    body_from_camera: &Isometry3<f64>,
    cfg: &EkfConfig,
) -> Result<(), FusionError> {
    let x = &s.x;
    let r_wb = Rotation3::from_euler_angles(x[idx::ROLL], x[idx::PITCH], x[idx::YAW]);
    let world_from_platform_rot = r_wb
        * body_from_camera.rotation.to_rotation_matrix()
        * fix.platform_from_camera.rotation.to_rotation_matrix().transpose();
    let m = world_from_platform_rot.matrix();
    let heading = m[(1, 0)].atan2(m[(0, 0)]);
    let p = Vector3::new(x[idx::POS], x[idx::POS + 1], x[idx::POS + 2]);
    let plat = p + r_wb * body_from_camera.translation.vector
        - rot_z(heading) * fix.platform_from_camera.translation.vector;
    for k in 0..4 {
        let (v, sd) = if k < 3 { (plat[k], 5.0) } else { (wrap_pi(heading), 20f64.to_radians()) };
        reset_state(s, idx::PLAT + k, v, sd * sd);
    }
    let inn = innovation(s, fix, body_from_camera, cfg);
    let (sm, _) = innovation_stats(s, &inn, NAME)?;
    joseph_update(s, &inn, &sm, NAME)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fusion::ekf::{BIAS_N, MOTION_N, PAPER_N, has_bias};

    fn state<const N: usize>() -> SVector<f64, N> {
        let mut x = SVector::<f64, N>::zeros();
        x[idx::POS] = 12.3;
        x[idx::POS + 1] = 5.4;
        x[idx::POS + 2] = 2.1;
        x[idx::ROLL] = 0.08;
        x[idx::PITCH] = -0.12;
        x[idx::YAW] = 2.2;
        x[idx::PLAT] = 12.0;
        x[idx::PLAT + 1] = 6.0;
        x[idx::PLAT + 2] = 0.1;
        x[idx::PLAT_YAW] = 0.5;
        if has_bias::<N>() {
            x[idx::BIAS] = 1.2;
            x[idx::BIAS + 1] = -0.7;
            x[idx::BIAS + 2] = 0.4;
        }
        x
    }

    #[test]
    fn nominal_mount_points_down() {
        let b = nominal_body_from_camera();
        let axis_in_body = b.rotation * Vector3::z();
        assert!((axis_in_body - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        assert!((b.rotation * Vector3::x() - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn model_matches_isometry_composition() {
        let x = state::<PAPER_N>();
        let b = nominal_body_from_camera();
        let (t, r) = predicted_pose(&x, &b);
        let wp = Isometry3::from_parts(
            Translation3::new(x[15], x[16], x[17]),
            UnitQuaternion::from_euler_angles(0.0, 0.0, x[18]),
        );
        let wb = Isometry3::from_parts(
            Translation3::new(x[6], x[7], x[8]),
            UnitQuaternion::from_euler_angles(x[12], x[13], x[14]),
        );
        let pc = wp.inverse() * wb * b;
        assert!((pc.translation.vector - t).norm() < 1e-12);
        assert!((pc.rotation.to_rotation_matrix().matrix() - r.matrix()).norm() < 1e-12);
    }

    /// The analytic `H` against central differences, for both state dimensions (vision does not
    /// see the GPS bias: its columns are zero).
    fn jacobian_matches<const N: usize>() {
        let x = state::<N>();
        let b = nominal_body_from_camera();
        // A measured rotation some way off the prediction, so J_l⁻¹ matters.
        let (_, r_pc) = predicted_pose(&x, &b);
        let r_meas = Rotation3::from_scaled_axis(Vector3::new(0.05, -0.03, 0.08)) * r_pc;
        let (_, h) = model(&x, &r_meas, &b);
        let eps = 1e-6;
        for j in 0..N {
            let mut xp = x;
            let mut xm = x;
            xp[j] += eps;
            xm[j] -= eps;
            let d = (model(&xp, &r_meas, &b).0 - model(&xm, &r_meas, &b).0) / (2.0 * eps);
            for i in 0..DIM {
                assert!(
                    (d[i] - h[(i, j)]).abs() < 1e-6,
                    "H[{i},{j}] analytic {} numeric {}",
                    h[(i, j)],
                    d[i]
                );
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        jacobian_matches::<PAPER_N>();
        jacobian_matches::<BIAS_N>();
        jacobian_matches::<MOTION_N>();
    }

    /// A settled state a metre above the board and the fix it predicts, moved `dx_m` along x.
    fn settled_with_fix(dx_m: f64) -> (FilterState<PAPER_N>, VisionFix) {
        let mut x = SVector::<f64, PAPER_N>::zeros();
        x[idx::POS + 2] = 1.0;
        let p = SMatrix::<f64, PAPER_N, PAPER_N>::identity() * 1e-6;
        let s = FilterState::new(0.0, x, p);
        let b = nominal_body_from_camera();
        let (t, r) = predicted_pose(&x, &b);
        let fix = VisionFix {
            platform_from_camera: Isometry3::from_parts(
                Translation3::from(t + Vector3::new(dx_m, 0.0, 0.0)),
                UnitQuaternion::from_rotation_matrix(&r),
            ),
            covariance: nalgebra::Matrix6::identity() * 1e-6,
            corners: 40,
            reprojection_rms_px: 0.3,
        };
        (s, fix)
    }

    #[test]
    fn a_fix_a_gust_explains_is_fused_as_a_manoeuvre_and_one_it_does_not_is_gated() {
        let mut cfg: EkfConfig = crate::testkit::default_section("ekf");
        let b = nominal_body_from_camera();
        let gate = crate::fusion::ekf::chi2_quantile(DIM, cfg.vision_gate_probability);
        // 4 cm off against millimetre uncertainties: out of the gate as the filter stands.
        cfg.vision_maneuver_jerk_psd = 0.0;
        let (mut s, fix) = settled_with_fix(0.04);
        assert!(matches!(fuse(&mut s, &fix, &b, &cfg, gate), Err(FusionError::Gate { .. })));
        assert!(s.x[idx::POS].abs() < 1e-15, "a rejected fix changes nothing");
        // As a manoeuvre it is fused: the helicopter moves towards the fix, and the velocity and
        // acceleration learn the push (their covariance with the position was opened).
        cfg.vision_maneuver_jerk_psd = 5.0;
        let (mut s, fix) = settled_with_fix(0.04);
        fuse(&mut s, &fix, &b, &cfg, gate).unwrap();
        assert!(s.x[idx::POS] > 0.03, "position follows the fix: {}", s.x[idx::POS]);
        assert!(s.x[idx::VEL] > 0.0 && s.x[idx::ACC] > 0.0, "{} {}", s.x[idx::VEL], s.x[idx::ACC]);
        // A metre off is no gust over half a second: still gated, nothing changes.
        let (mut s, fix) = settled_with_fix(1.0);
        assert!(matches!(fuse(&mut s, &fix, &b, &cfg, gate), Err(FusionError::Gate { .. })));
        assert!(s.x[idx::POS].abs() < 1e-15);
    }

    #[test]
    fn over_a_moving_deck_the_fix_carries_the_deck_s_sway_and_heave() {
        let cfg = crate::testkit::default_section::<EkfConfig>("ekf");
        let b = nominal_body_from_camera();
        // The camera 1.2 m above the board and a little off its centre.
        let t = Vector3::new(0.2, -0.1, 1.2);
        let fix = VisionFix {
            platform_from_camera: Isometry3::from_parts(
                Translation3::from(t),
                UnitQuaternion::identity(),
            ),
            covariance: nalgebra::Matrix6::identity() * 1e-6,
            corners: 40,
            reprojection_rms_px: 0.3,
        };
        let still = FilterState::<PAPER_N>::new(0.0, state::<PAPER_N>(), SMatrix::identity());
        let moving = FilterState::<MOTION_N>::new(0.0, state::<MOTION_N>(), SMatrix::identity());
        let (rs, rm) =
            (innovation(&still, &fix, &b, &cfg).r, innovation(&moving, &fix, &b, &cfg).r);
        let sway = cfg.platform_tilt_sigma_deg.to_radians().powi(2);
        let heave = cfg.platform_heave_sigma_m.powi(2);
        assert!(sway > 0.0 && heave > 0.0);
        // The rotation gets the sway; the position the heave and the sway's swing of the camera
        // (its range times the angle: 1.6 cm here at 0.6 deg).
        let swing = t.norm_squared() * sway;
        for i in 0..DIM {
            let extra = if i < 3 { heave + swing } else { sway };
            assert!((rm[(i, i)] - rs[(i, i)] - extra).abs() < 1e-15, "row {i}");
        }
        assert!(rm.fixed_view::<3, 3>(0, 0).norm() > rs.fixed_view::<3, 3>(0, 0).norm());
    }

    #[test]
    fn a_manoeuvre_over_a_moving_deck_opens_its_horizontal_motion_only() {
        let cfg = crate::testkit::default_section::<EkfConfig>("ekf");
        let b = nominal_body_from_camera();
        let mut x = SVector::<f64, MOTION_N>::zeros();
        x[idx::POS + 2] = 1.0;
        let s = FilterState::new(0.0, x, SMatrix::<f64, MOTION_N, MOTION_N>::identity() * 1e-6);
        let (t, r) = predicted_pose(&x, &b);
        // 8 cm off sideways and 8 cm off in height: a gust's push at a metre (outside the gate
        // even with the deck's heave and sway on the fix).
        let fix = VisionFix {
            platform_from_camera: Isometry3::from_parts(
                Translation3::from(t + Vector3::new(0.08, 0.0, 0.08)),
                UnitQuaternion::from_rotation_matrix(&r),
            ),
            covariance: nalgebra::Matrix6::identity() * 1e-6,
            corners: 40,
            reprojection_rms_px: 0.3,
        };
        let mut fused = s.clone();
        fuse(&mut fused, &fix, &b, &cfg, 24.1).unwrap();
        // The deck's vertical motion learnt nothing from it: a road vehicle does not sink.
        for k in [idx::PLAT_VEL + 2, idx::PLAT_ACC + 2] {
            assert!(fused.x[k].abs() < 1e-9, "state {k}: {}", fused.x[k]);
        }
        assert!(fused.x[idx::PLAT_VEL].abs() > 1e-6 || fused.x[idx::PLAT_VEL + 1].abs() > 1e-6);
    }

    #[test]
    fn bad_fixes_are_rejected() {
        let good = VisionFix {
            platform_from_camera: Isometry3::identity(),
            covariance: nalgebra::Matrix6::identity() * 1e-4,
            corners: 40,
            reprojection_rms_px: 0.3,
        };
        assert!(check(&good).is_ok());
        let mut nan = good;
        nan.platform_from_camera.translation.vector.x = f64::NAN;
        assert!(matches!(check(&nan), Err(FusionError::NotFinite(_))));
        let mut inf = good;
        inf.covariance[(2, 2)] = f64::INFINITY;
        assert!(matches!(check(&inf), Err(FusionError::NotFinite(_))));
        let mut asym = good;
        asym.covariance[(0, 1)] = 1e-3;
        assert!(matches!(check(&asym), Err(FusionError::Invalid(..))));
    }
}
