//! The filter's unit tests.

use nalgebra::SMatrix;

use super::*;

pub(crate) fn test_cfg() -> EkfConfig {
    crate::testkit::default_section("ekf")
}

fn jerk_cfg() -> EkfConfig {
    EkfConfig {
        input_jerk_noise: true,
        jerk_psd_horizontal: 2.0,
        jerk_psd_vertical: 2.0,
        jerk_psd_floor_horizontal: 3e-4,
        jerk_psd_floor_vertical: 1e-6,
        input_jerk_fraction_horizontal: 0.6,
        input_jerk_fraction_vertical: 1.0,
        input_jerk_corr_s: 0.3,
        ..test_cfg()
    }
}

#[test]
#[allow(clippy::float_cmp)] // exact: the floor and the bound are returned as they are
fn input_driven_jerk_psd_is_the_floor_at_rest_and_follows_the_commanded_jerk() {
    let cfg = jerk_cfg();
    let m = ProcessModel::new(&cfg);
    let mut u = InputState::default();
    assert_eq!(m.jerk_psd(&u), [3e-4, 3e-4, 1e-6]);
    // A steady commanded jerk of 0.5 m/s³ east, 0.1 north, 0.2 up, for 3 s (10 τ).
    let dt = 0.01;
    for _ in 0..300 {
        m.average_jerk(&mut u, [0.5 * dt, 0.1 * dt, 0.2 * dt], dt);
    }
    let want = [0.25, 0.01, 0.04];
    for (k, w) in want.iter().enumerate() {
        assert!((u.jerk2_mean[k] - w).abs() < 1e-4 * w, "{k}: {:?}", u.jerk2_mean);
    }
    let q = m.jerk_psd(&u);
    // floor + 2 ε² τ j̄²
    let expect = [3e-4 + 0.216 * 0.25, 3e-4 + 0.216 * 0.01, 1e-6 + 0.6 * 0.04];
    for k in 0..3 {
        assert!((q[k] - expect[k]).abs() < 1e-4 * expect[k], "{q:?} {expect:?}");
    }
    // Bounded by jerk_psd_*.
    for _ in 0..300 {
        m.average_jerk(&mut u, [10.0 * dt, 0.0, 10.0 * dt], dt);
    }
    let q = m.jerk_psd(&u);
    assert_eq!([q[0], q[2]], [2.0, 2.0]);
    // And released over τ once the sticks hold still: e^-10 of the peak after 3 s.
    let peak = u.jerk2_mean[0];
    for _ in 0..300 {
        m.average_jerk(&mut u, [0.0; 3], dt);
    }
    assert!((u.jerk2_mean[0] / peak - (-10.0f64).exp()).abs() < 1e-9);
    assert_eq!(m.jerk_psd(&InputState::default()), [3e-4, 3e-4, 1e-6]);
    // Off: the constant PSD whatever the input.
    let off = ProcessModel::new(&EkfConfig { input_jerk_noise: false, ..cfg });
    assert_eq!(off.jerk_psd(&u), [2.0, 2.0, 2.0]);
}

#[test]
#[allow(clippy::float_cmp)] // exact: the floor and the bound are returned as they are
fn the_commanded_jerk_average_does_not_depend_on_how_the_step_is_split() {
    let m = ProcessModel::new(&jerk_cfg());
    let (mut a, mut b) = (InputState::default(), InputState::default());
    a.jerk2_mean = [0.3, 0.0, 1.0];
    b.jerk2_mean = a.jerk2_mean;
    let j = [0.7, -0.2, 1.5];
    m.average_jerk(&mut a, j.map(|v| v * 0.03), 0.03);
    for dt in [0.004, 0.011, 0.015] {
        m.average_jerk(&mut b, j.map(|v| v * dt), dt);
    }
    for k in 0..3 {
        assert!((a.jerk2_mean[k] - b.jerk2_mean[k]).abs() < 1e-12, "{a:?} {b:?}");
    }
    // dt <= 0 changes nothing.
    let before = b;
    m.average_jerk(&mut b, [1.0; 3], 0.0);
    assert_eq!(b, before);
}

#[test]
#[allow(clippy::float_cmp)] // exact: the floor and the bound are returned as they are
fn a_stick_step_raises_the_acceleration_uncertainty_and_rest_does_not() {
    let cfg = jerk_cfg();
    let m = ProcessModel::new(&cfg);
    let p0 = StateCov::<PAPER_N>::identity() * 1e-4;
    let mut rest = FilterState::new(0.0, StateVec::zeros(), p0);
    let mut step = rest.clone();
    // Elevate (pitch: world x at zero yaw) and collective.
    step.input.sticks = [0.0, 0.3, 0.2];
    for _ in 0..20 {
        predict(&mut rest, &m, 0.01);
        predict(&mut step, &m, 0.01);
    }
    for k in [0, 2] {
        let (r, s) = (rest.p[(idx::ACC + k, idx::ACC + k)], step.p[(idx::ACC + k, idx::ACC + k)]);
        assert!(s > r + 1e-3, "axis {k}: {s} vs {r}");
    }
    assert!(step.input.jerk2_mean[0] > 1.0 && rest.input.jerk2_mean == [0.0; 3]);
}

#[test]
fn jerk_floor_above_the_bound_is_rejected() {
    let cfg = EkfConfig { jerk_psd_floor_vertical: 3.0, ..jerk_cfg() };
    assert!(cfg.validate("ekf").is_err());
    let cfg = EkfConfig { input_jerk_corr_s: 0.0, ..jerk_cfg() };
    assert!(cfg.validate("ekf").is_err());
    assert!(jerk_cfg().validate("ekf").is_ok());
}

fn random_cov<const N: usize>(seed: u64) -> StateCov<N> {
    let mut rng = crate::testkit::TestRng::new(seed);
    let a = StateCov::<N>::from_fn(|_, _| 2.0 * rng.uniform() - 1.0);
    a * a.transpose() + StateCov::<N>::identity() * 0.1
}

fn structured_predict_matches<const N: usize>() {
    let cfg = test_cfg();
    let m = ProcessModel::new(&cfg);
    let p0 = random_cov::<N>(3);
    let x0 = StateVec::<N>::from_fn(|i, _| 0.1 * i as f64);
    let mut s = FilterState::new(1.0, x0, p0);
    let dt = 0.013;
    predict(&mut s, &m, dt);
    let f = m.transition::<N>(dt);
    let p_dense = f * p0 * f.transpose() + m.noise::<N>(dt);
    let x_dense = f * x0;
    assert!((s.p - p_dense).norm() < 1e-12 * p_dense.norm(), "N {N}");
    assert!((s.x - x_dense).norm() < 1e-12, "N {N}");
    assert!((s.time_s - 1.013).abs() < 1e-15);
}

#[test]
fn structured_predict_matches_dense() {
    structured_predict_matches::<PAPER_N>();
    structured_predict_matches::<BIAS_N>();
}

/// The bias is Gauss-Markov: over a long prediction its variance tends to the configured
/// stationary one, and the helicopter-to-platform covariance gets none of it.
#[test]
fn bias_states_are_gauss_markov() {
    let cfg = test_cfg();
    let m = ProcessModel::new(&cfg);
    let mut s = FilterState::new(0.0, StateVec::<BIAS_N>::zeros(), StateCov::identity() * 1e-4);
    s.x[idx::BIAS] = 1.0;
    // 20 correlation times in 1 s steps.
    for _ in 0..(20.0 * cfg.gps_bias_tau_s) as usize {
        predict(&mut s, &m, 1.0);
    }
    let want = cfg.gps_bias_sigma_horizontal_m.powi(2);
    assert!((s.p[(idx::BIAS, idx::BIAS)] - want).abs() < 1e-6 * want);
    let wz = cfg.gps_bias_sigma_vertical_m.powi(2);
    assert!((s.p[(idx::BIAS + 2, idx::BIAS + 2)] - wz).abs() < 1e-6 * wz);
    assert!(s.x[idx::BIAS].abs() < 1e-6, "the bias decays to zero mean");
    // Without the frame walk, helicopter and platform positions are not correlated by it.
    assert!(s.p[(idx::POS, idx::PLAT)].abs() < 1e-12);
    assert!(covariance_ok(&s.p));
}

fn joseph_update_matches<const N: usize>() {
    let p0 = random_cov::<N>(5);
    let mut h = SMatrix::<f64, 3, N>::zeros();
    h[(0, 6)] = 1.0;
    h[(1, 7)] = 1.0;
    h[(2, 12)] = 0.5;
    h[(2, 16)] = -0.3;
    if has_bias::<N>() {
        h[(0, idx::BIAS)] = 1.0;
        h[(2, idx::BIAS + 2)] = 0.7;
    }
    let r = SMatrix::<f64, 3, 3>::from_diagonal(&Vector3::new(0.2, 0.3, 0.1));
    let y = Vector3::new(0.1, -0.2, 0.05);
    let inn = Innovation { y, h, r };
    let mut s = FilterState::new(0.0, StateVec::<N>::zeros(), p0);
    let (sm, _) = innovation_stats(&s, &inn, "t").unwrap();
    joseph_update(&mut s, &inn, &sm, "t").unwrap();
    let k = p0 * h.transpose() * sm.try_inverse().unwrap();
    let ikh = StateCov::<N>::identity() - k * h;
    let p_ref = ikh * p0 * ikh.transpose() + k * r * k.transpose();
    assert!((s.p - p_ref).norm() < 1e-10 * p_ref.norm(), "N {N}");
    assert!((s.x - k * y).norm() < 1e-12, "N {N}");
    assert!(covariance_ok(&s.p));
}

#[test]
fn joseph_update_matches_textbook() {
    joseph_update_matches::<PAPER_N>();
    joseph_update_matches::<BIAS_N>();
}

#[test]
fn bias_config_is_validated() {
    let mut cfg = test_cfg();
    cfg.gps_bias_tau_s = 0.0;
    let e = cfg.validate("ekf").unwrap_err().to_string();
    assert!(e.contains("ekf.gps_bias_tau_s"), "{e}");
    let mut cfg = test_cfg();
    cfg.gps_bias_sigma_horizontal_m = -1.0;
    let e = cfg.validate("ekf").unwrap_err().to_string();
    assert!(e.contains("gps_bias_sigma_horizontal_m"), "{e}");
}

#[test]
fn chi2_quantiles_match_tables() {
    // Standard table values.
    for (k, p, q) in [
        (1, 0.95, 3.841),
        (3, 0.95, 7.815),
        (3, 0.999, 16.266),
        (6, 0.999, 22.458),
        (2, 0.99, 9.210),
        (60, 0.975, 83.298),
        (60, 0.025, 40.482),
    ] {
        let got = chi2_quantile(k, p);
        assert!((got - q).abs() < 2e-3, "k {k} p {p}: {got} vs {q}");
    }
}

#[test]
fn a_world_frame_prior_is_as_uncertain_in_the_gps_frame_as_the_bias_makes_it() {
    let cfg = test_cfg();
    let prior = Vector3::new(12.0, 6.0, 0.0);
    let mut paper = PaperEkf::new(&cfg, Isometry3::identity());
    paper.set_platform_prior(prior, 0.5, 2.0);
    let mut bias = BiasEkf::new(&cfg, Isometry3::identity());
    bias.set_platform_prior(prior, 0.5, 2.0);
    let (h, v) = (cfg.gps_bias_sigma_horizontal_m, cfg.gps_bias_sigma_vertical_m);
    for k in 0..3 {
        let i = idx::PLAT + k;
        let frame = if k < 2 { h * h } else { v * v };
        // The 19-state platform lives in the GPS's biased frame; the 22-state one in the world.
        assert!((paper.state().p[(i, i)] - (4.0 + frame)).abs() < 1e-12, "paper axis {k}");
        assert!((bias.state().p[(i, i)] - 4.0).abs() < 1e-12, "bias axis {k}");
        assert!((paper.state().x[i] - prior[k]).abs() < 1e-12);
    }
}

#[test]
fn an_attitude_reference_holds_roll_and_pitch_through_a_long_prediction() {
    let cfg = test_cfg();
    let mut f = PaperEkf::new(&cfg, Isometry3::identity());
    fn at<T>(t: f64, value: T) -> Timestamped<T> {
        Timestamped { valid_at_s: t, value }
    }
    f.fuse_gps(&at(
        0.0,
        GpsFix { pos_in_world_m: Vector3::new(0.0, 0.0, 5.0), vel_in_world_mps: Vector3::zeros() },
    ));
    f.fuse_compass(&at(0.0, CompassReading { yaw_rad: 0.3 }));
    assert!(f.is_ready());
    // The helicopter is tilted 6° right and 3° nose down; the reference says so at 20 Hz.
    let m = AttitudeReading { roll_rad: 6f64.to_radians(), pitch_rad: 3f64.to_radians() };
    for k in 1..=100 {
        let t = f64::from(k) * 0.05;
        f.predict_to(t);
        f.fuse_attitude(&at(t, m));
    }
    let n = f.estimate();
    assert!((n.euler_rad.x.to_degrees() - 6.0).abs() < 0.2, "roll {}", n.euler_rad.x.to_degrees());
    assert!((n.euler_rad.y.to_degrees() - 3.0).abs() < 0.2, "pitch {}", n.euler_rad.y.to_degrees());
    // (The first comes at the time of the only snapshot, which holds no state before it: stale.)
    let c = &n.diagnostics.attitude;
    assert!(c.fused >= 99 && c.rejected_gate == 0, "{c:?}");
    // A reading 40° away is refused at first, and taken once it has disagreed for longer than
    // the reset time: the reference, not the estimate, is believed.
    let far = AttitudeReading { roll_rad: -34f64.to_radians(), pitch_rad: 3f64.to_radians() };
    f.fuse_attitude(&at(5.05, far));
    assert_eq!(f.estimate().diagnostics.attitude.rejected_gate, 1);
    let mut t = 5.05;
    while t < 5.05 + cfg.gps_reset_after_s + 0.2 {
        t += 0.05;
        f.predict_to(t);
        f.fuse_attitude(&at(t, far));
    }
    let roll = f.estimate().euler_rad.x.to_degrees();
    assert!((roll + 34.0).abs() < 1.0, "roll after the reset {roll}");
}
