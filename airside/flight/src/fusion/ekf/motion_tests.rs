//! The moving-platform filter (29 states) against synthetic flights: a platform driving a
//! straight line and a curve, a helicopter following it, GPS, compass and vision fixes
//! generated here with `testkit` noise. The platform velocity's NEES over Monte Carlo runs must
//! sit in its chi-square bounds, and its error must be small.
//!
//! Frames: world ENU; the vision fix is the camera in the platform frame, as `vision` models it.

use nalgebra::{Matrix3, Matrix6, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::*;
use crate::frames::rot_z;
use crate::fusion::broadcast::PlatformBroadcast;
use crate::fusion::ekf_config::PlatformMotion;
use crate::testkit::TestRng;

fn motion_cfg() -> EkfConfig {
    EkfConfig {
        platform_motion: PlatformMotion::Moving,
        // No sticks are given here: the helicopter's jerk is the constant PSD's, set to what the
        // synthetic helicopter does (it follows the platform, whose jerk has the PSD 0.5, with a
        // slow wander of its own on top).
        input_jerk_noise: false,
        jerk_psd_horizontal: 0.6,
        jerk_psd_vertical: 0.1,
        // The synthetic deck does not sway or heave: the filter is told so, as it is told the
        // fixes' noise (a filter that expects 1 cm of heave on mm-level fixes is under-confident
        // by a third here).
        platform_tilt_sigma_deg: 0.0,
        platform_heave_sigma_m: 0.0,
        ..tests::test_cfg()
    }
}

/// A platform path: constant speed, the course turning by a heading rate that ramps up over
/// `ramp_s` to `speed / radius` at `turn_at_s`, holds, and ramps down again after `turn_s`
/// (`radius` infinite: a straight line).
#[derive(Clone, Copy)]
struct Path {
    speed_mps: f64,
    radius_m: f64,
    turn_at_s: f64,
    turn_s: f64,
    ramp_s: f64,
}

impl Path {
    fn yaw_rate(&self, t: f64) -> f64 {
        let w = self.speed_mps / self.radius_m;
        let u = t - self.turn_at_s;
        let up = (u / self.ramp_s).clamp(0.0, 1.0);
        let down = ((u - self.turn_s) / self.ramp_s).clamp(0.0, 1.0);
        w * (up - down)
    }
}

/// The true state the measurements are drawn from.
#[derive(Clone, Copy)]
struct Truth {
    plat: Vector3<f64>,
    plat_vel: Vector3<f64>,
    /// The perturbation's acceleration (Gauss-Markov), on top of the path's.
    extra_acc: Vector3<f64>,
    course: f64,
    heli: Vector3<f64>,
    heli_vel: Vector3<f64>,
}

const HELI_YAW: f64 = 0.3;

fn at<T>(t: f64, value: T) -> Timestamped<T> {
    Timestamped { valid_at_s: t, value }
}
const DT: f64 = 0.001;

/// The helicopter's offset from the platform: 4 m above, wandering slowly.
fn offset(t: f64) -> (Vector3<f64>, Vector3<f64>) {
    let p =
        Vector3::new(0.5 * (0.3 * t).sin(), 0.4 * (0.2 * t).cos(), 4.0 + 0.2 * (0.25 * t).sin());
    let v = Vector3::new(0.15 * (0.3 * t).cos(), -0.08 * (0.2 * t).sin(), 0.05 * (0.25 * t).cos());
    (p, v)
}

impl Truth {
    fn start(path: &Path) -> Self {
        let (o, ov) = offset(0.0);
        let v = Vector3::new(path.speed_mps, 0.0, 0.0);
        Self {
            plat: Vector3::new(0.0, 0.0, 1.5),
            plat_vel: v,
            extra_acc: Vector3::zeros(),
            course: 0.0,
            heli: Vector3::new(0.0, 0.0, 1.5) + o,
            heli_vel: v + ov,
        }
    }

    /// One millisecond: the path's acceleration plus a Gauss-Markov perturbation driven by the
    /// filter's own jerk PSD (decaying over `tau`), and the driver's speed hold.
    fn step(&mut self, path: &Path, t: f64, q: [f64; 3], rng: &mut TestRng) {
        let tau = 2.0;
        for (a, qk) in self.extra_acc.iter_mut().zip(q) {
            let j = rng.normal((qk / DT).sqrt()) - *a / tau;
            *a += j * DT;
        }
        let w = path.yaw_rate(t);
        let along = Vector3::new(self.course.cos(), self.course.sin(), 0.0);
        let across = Vector3::new(-self.course.sin(), self.course.cos(), 0.0);
        let speed = along.dot(&self.plat_vel);
        // A driver holding the path's speed (over 5 s): the perturbation moves the truck about
        // its path without running its speed away.
        let hold = -along * (speed - path.speed_mps) / 5.0;
        let acc = across * speed * w + hold + self.extra_acc;
        let v0 = self.plat_vel;
        self.plat_vel += acc * DT;
        self.plat += 0.5 * (v0 + self.plat_vel) * DT;
        // The course follows the velocity's direction (a vehicle does not slide).
        self.course = self.plat_vel.y.atan2(self.plat_vel.x);
        let (o, ov) = offset(t + DT);
        self.heli = self.plat + o;
        self.heli_vel = self.plat_vel + ov;
    }
}

struct Run {
    /// `(time, NEES of the platform velocity, its horizontal error)` once a second.
    samples: Vec<(f64, f64, f64)>,
    vision_fused: u64,
    vision_rejected: u64,
    broadcast_fused: u64,
    /// The helicopter relative to the platform at the end, truth less estimate.
    rel_err_m: Vector3<f64>,
}

/// The vehicle's broadcast in a test flight: its stated 1σ of position and velocity, and its
/// receiver's offset from the helicopter's GPS frame (the truth's here).
#[derive(Clone, Copy)]
struct Bcast {
    pos_sigma_m: f64,
    vel_sigma_mps: f64,
    offset_m: Vector3<f64>,
}

impl Bcast {
    fn unbiased(pos_sigma_m: f64, vel_sigma_mps: f64) -> Self {
        Self { pos_sigma_m, vel_sigma_mps, offset_m: Vector3::zeros() }
    }
}

/// One flight of `duration_s`: fixes at 33 Hz (every 30 ms) until `vision_until_s`, GPS at
/// 5 Hz, compass at 10 Hz, broadcast at 2 Hz when `broadcast` is given.
fn fly(
    path: Path,
    seed: u64,
    duration_s: f64,
    broadcast: Option<Bcast>,
    vision_until_s: f64,
) -> Run {
    let cfg = motion_cfg();
    let b = vision::nominal_body_from_camera();
    let mut f = MotionEkf::new(&cfg, b);
    let mut rng = TestRng::new(seed);
    let mut truth = Truth::start(&path);
    let h = cfg.platform_jerk_psd_horizontal;
    let q = [h, h, cfg.platform_jerk_psd_vertical];
    let (sg_h, sg_v, sg_vel) =
        (cfg.gps_noise_horizontal_m, cfg.gps_noise_vertical_m, cfg.gps_noise_velocity_mps);
    let (sv_t, sv_r) = (0.01, 0.005);
    let mut samples = Vec::new();
    let steps = (duration_s / DT).round() as u64;
    for ms in 0..=steps {
        let t = ms as f64 * DT;
        if ms % 200 == 0 {
            let n = Vector3::new(rng.normal(sg_h), rng.normal(sg_h), rng.normal(sg_v));
            let nv = Vector3::new(rng.normal(sg_vel), rng.normal(sg_vel), rng.normal(sg_vel));
            let fix =
                GpsFix { pos_in_world_m: truth.heli + n, vel_in_world_mps: truth.heli_vel + nv };
            f.fuse_gps(&at(t, fix));
        }
        if ms % 100 == 0 {
            let yaw = HELI_YAW + rng.normal(cfg.compass_noise_deg.to_radians());
            f.fuse_compass(&at(t, CompassReading { yaw_rad: yaw }));
        }
        if ms == 300 {
            let err = Vector3::new(rng.normal(1.0), rng.normal(1.0), 0.0);
            f.set_platform_prior(truth.plat + err, truth.course + rng.normal(0.05), 1.0);
        }
        if let Some(Bcast { pos_sigma_m: sp, vel_sigma_mps: sv, offset_m }) = broadcast
            && ms % 500 == 250
        {
            let m = PlatformBroadcast {
                pos_in_world_m: truth.plat
                    + offset_m
                    + Vector3::new(rng.normal(sp), rng.normal(sp), 0.0),
                vel_in_world_mps: truth.plat_vel
                    + Vector3::new(rng.normal(sv), rng.normal(sv), rng.normal(sv)),
                pos_sigma_m: Vector3::new(sp, sp, sp),
                vel_sigma_mps: Vector3::new(sv, sv, sv),
            };
            f.fuse_platform_broadcast(&at(t, m));
        }
        if t < vision_until_s && ms > 300 && ms % 30 == 0 {
            let world_from_platform = Isometry3::from_parts(
                Translation3::from(truth.plat),
                UnitQuaternion::from_rotation_matrix(&rot_z(truth.course)),
            );
            let world_from_body = Isometry3::from_parts(
                Translation3::from(truth.heli),
                UnitQuaternion::from_euler_angles(0.0, 0.0, HELI_YAW),
            );
            let pc = world_from_platform.inverse() * world_from_body * b;
            let nt = Vector3::new(rng.normal(sv_t), rng.normal(sv_t), rng.normal(sv_t));
            let nr = Vector3::new(rng.normal(sv_r), rng.normal(sv_r), rng.normal(sv_r));
            // R_true = exp([δθ]×) R_measured.
            let r_meas = Rotation3::from_scaled_axis(-nr) * pc.rotation.to_rotation_matrix();
            let mut cov = Matrix6::zeros();
            for i in 0..6 {
                cov[(i, i)] = if i < 3 { sv_t * sv_t } else { sv_r * sv_r };
            }
            let fix = VisionFix {
                platform_from_camera: Isometry3::from_parts(
                    Translation3::from(pc.translation.vector + nt),
                    UnitQuaternion::from_rotation_matrix(&r_meas),
                ),
                covariance: cov,
                corners: 40,
                reprojection_rms_px: 0.3,
            };
            f.fuse_vision(&at(t, fix));
        }
        f.predict_to(t + 0.5 * DT);
        if ms % 1000 == 0 && ms > 0 {
            let s = f.state();
            let e = truth.plat_vel
                - Vector3::new(s.x[idx::PLAT_VEL], s.x[idx::PLAT_VEL + 1], s.x[idx::PLAT_VEL + 2]);
            let p: Matrix3<f64> = s.p.fixed_view::<3, 3>(idx::PLAT_VEL, idx::PLAT_VEL).into();
            let nees = e.dot(&(p.try_inverse().unwrap() * e));
            samples.push((t, nees, e.xy().norm()));
        }
        truth.step(&path, t, q, &mut rng);
    }
    let n = f.estimate();
    let d = n.diagnostics;
    Run {
        samples,
        vision_fused: d.vision.fused,
        vision_rejected: d.vision.rejected_gate,
        broadcast_fused: d.broadcast.fused,
        rel_err_m: (truth.heli - truth.plat) - (n.pos_in_world_m - n.platform.pos_in_world_m),
    }
}

const RUNS: u64 = 20;

/// The average NEES over the runs at each sampled second after `settle_s`, the share of them
/// inside the two-sided 95 % chi-square bounds of that average (3 dof × runs), and the RMS of
/// the horizontal velocity error.
fn nees_over_runs(path: Path, settle_s: f64) -> (Vec<f64>, f64, f64, (f64, f64)) {
    let runs: Vec<Run> =
        (0..RUNS).map(|k| fly(path, 1000 + k, 60.0, None, f64::INFINITY)).collect();
    for r in &runs {
        // The fixes are the truth's with their stated noise: nearly all of them pass the gate.
        assert!(
            r.vision_rejected * 100 < r.vision_fused,
            "{} of {}",
            r.vision_rejected,
            r.vision_fused
        );
    }
    let dof = 3 * RUNS as usize;
    let lo = chi2_quantile(dof, 0.025) / RUNS as f64;
    let hi = chi2_quantile(dof, 0.975) / RUNS as f64;
    let n = runs[0].samples.len();
    let mut avg = Vec::new();
    let (mut sq, mut count) = (0.0, 0.0);
    for i in 0..n {
        if runs[0].samples[i].0 < settle_s {
            continue;
        }
        avg.push(runs.iter().map(|r| r.samples[i].1).sum::<f64>() / RUNS as f64);
        for r in &runs {
            sq += r.samples[i].2.powi(2);
            count += 1.0;
        }
    }
    let inside = avg.iter().filter(|a| (lo..=hi).contains(*a)).count() as f64 / avg.len() as f64;
    (avg, inside, (sq / count).sqrt(), (lo, hi))
}

fn check_consistent(path: Path, what: &str) {
    let (avg, inside, rms, (lo, hi)) = nees_over_runs(path, 15.0);
    let mean = avg.iter().sum::<f64>() / avg.len() as f64;
    eprintln!(
        "{what}: ANEES {mean:.2} (bounds {lo:.2}..{hi:.2}), {:.0} % inside, RMS {rms:.3} m/s",
        inside * 100.0
    );
    // 95 % bounds at each second: a consistent filter has about 5 % outside; the samples a
    // second apart are correlated, so allow some more. A filter over- or under-confident by
    // 40 % would have most of them outside.
    assert!(
        inside >= 0.8,
        "{what}: only {:.0} % inside [{lo:.2}, {hi:.2}]: {avg:?}",
        inside * 100.0
    );
    assert!((lo..=hi).contains(&mean), "{what}: mean NEES {mean:.2} outside [{lo:.2}, {hi:.2}]");
    // The platform's velocity is the helicopter's less the relative velocity vision measures to
    // millimetres per fix; the helicopter's comes from GPS (0.1 m/s per axis at 5 Hz, 0.14 m/s
    // horizontally), smoothed only as far as the helicopter's and the platform's jerk PSDs
    // allow: the filter's own 1σ is about 0.1 m/s per axis. 0.2 m/s RMS is that with room for
    // the correlation of the samples, and below the touchdown bound of 0.3 m/s over the deck
    // (which the relative velocity, from vision, decides). Measured: 0.13-0.17 m/s.
    assert!(rms < 0.2, "{what}: RMS horizontal velocity error {rms:.3} m/s");
}

#[test]
fn platform_velocity_is_consistent_on_a_straight_line() {
    let path =
        Path { speed_mps: 6.0, radius_m: f64::INFINITY, turn_at_s: 0.0, turn_s: 0.0, ramp_s: 1.0 };
    check_consistent(path, "straight, 6 m/s");
}

#[test]
fn platform_velocity_is_consistent_through_a_curve() {
    // 9 m/s on a 40 m radius (2 m/s² sideways), entered and left over 3 s, from 15 s to 45 s.
    let path = Path { speed_mps: 9.0, radius_m: 40.0, turn_at_s: 15.0, turn_s: 27.0, ramp_s: 3.0 };
    check_consistent(path, "curve, 9 m/s");
}

#[test]
fn the_broadcast_alone_gives_the_platform_velocity() {
    // No vision: the platform's own GPS position and velocity (1 m, 0.2 m/s at 2 Hz) only.
    let path = Path { speed_mps: 8.0, radius_m: 60.0, turn_at_s: 10.0, turn_s: 10.0, ramp_s: 3.0 };
    let r = fly(path, 77, 40.0, Some(Bcast::unbiased(1.0, 0.2)), 0.0);
    assert!(r.broadcast_fused >= 75, "fused {}", r.broadcast_fused);
    let late: Vec<_> = r.samples.iter().filter(|s| s.0 >= 10.0).collect();
    let rms = (late.iter().map(|s| s.2 * s.2).sum::<f64>() / late.len() as f64).sqrt();
    let mean_nees = late.iter().map(|s| s.1).sum::<f64>() / late.len() as f64;
    // 0.2 m/s per fix at 2 Hz against a platform whose acceleration wanders (jerk PSD 0.5):
    // the filter knows its velocity to ~0.25 m/s per axis, ~0.35 m/s horizontally (measured
    // 0.40 m/s, NEES 3.3). What matters is that it says so: one run's NEES (3 dof) averaged over
    // 30 correlated samples, within [1.5, 6]; and the error is a fraction of the speed.
    assert!(rms < 0.5, "RMS {rms:.3} m/s");
    assert!((1.5..6.0).contains(&mean_nees), "mean NEES {mean_nees:.2}");
}

#[test]
fn a_still_filter_ignores_the_broadcast_and_counts_it() {
    let cfg = tests::test_cfg();
    let mut f = PaperEkf::new(&cfg, Isometry3::identity());
    f.fuse_gps(&at(
        0.0,
        GpsFix { pos_in_world_m: Vector3::zeros(), vel_in_world_mps: Vector3::zeros() },
    ));
    f.fuse_compass(&at(0.0, CompassReading { yaw_rad: 0.0 }));
    let before = f.state().clone();
    let m = PlatformBroadcast {
        pos_in_world_m: Vector3::new(3.0, 0.0, 0.0),
        vel_in_world_mps: Vector3::new(5.0, 0.0, 0.0),
        pos_sigma_m: Vector3::repeat(1.0),
        vel_sigma_mps: Vector3::repeat(0.2),
    };
    f.fuse_platform_broadcast(&at(0.0, m));
    assert_eq!(f.state(), &before);
    assert_eq!(f.estimate().diagnostics.broadcast.rejected_invalid, 1);
    assert_eq!(f.estimate().platform.vel_in_world_mps, Vector3::zeros());
}

#[test]
fn a_broadcast_gated_out_for_long_places_the_platform_anew() {
    // The filter's platform has run off (9797: an acceleration of 6 m/s² it could not lose):
    // here it is placed 80 m away at 20 m/s with a firm covariance, and the truck's own receiver
    // says it is at the origin doing 14 m/s. Every broadcast fails the gate; after
    // `broadcast_reset_after_s` the filter believes it.
    let cfg = motion_cfg();
    let mut f = MotionEkf::new(&cfg, vision::nominal_body_from_camera());
    let still = GpsFix { pos_in_world_m: Vector3::zeros(), vel_in_world_mps: Vector3::zeros() };
    f.fuse_gps(&at(0.0, still));
    f.fuse_compass(&at(0.0, CompassReading { yaw_rad: 0.0 }));
    f.set_platform_prior(Vector3::new(80.0, 0.0, 0.0), 0.0, 0.1);
    let mut s = f.state().clone();
    s.x[idx::PLAT_VEL] = 20.0;
    for k in 0..3 {
        let (v, a) = (s.x[idx::PLAT_VEL + k], s.x[idx::PLAT_ACC + k]);
        reset_state(&mut s, idx::PLAT_VEL + k, v, 0.01);
        reset_state(&mut s, idx::PLAT_ACC + k, a, 0.01);
    }
    f.state = s;
    let m = |t: f64| PlatformBroadcast {
        pos_in_world_m: Vector3::new(14.0 * t, 0.0, 0.0),
        vel_in_world_mps: Vector3::new(14.0, 0.0, 0.0),
        pos_sigma_m: Vector3::repeat(1.5),
        vel_sigma_mps: Vector3::repeat(0.1),
    };
    let mut t = 0.0;
    while t < cfg.broadcast_reset_after_s - 0.3 {
        t += 0.2;
        f.fuse_gps(&at(t, still));
        f.fuse_platform_broadcast(&at(t, m(t)));
        f.predict_to(t);
    }
    let d = f.estimate().diagnostics;
    assert!(d.broadcast.rejected_gate >= 5, "{d:?}");
    assert!(f.estimate().platform.pos_in_world_m.x > 60.0, "not yet placed anew");
    for _ in 0..5 {
        t += 0.2;
        f.fuse_gps(&at(t, still));
        f.fuse_platform_broadcast(&at(t, m(t)));
        f.predict_to(t);
    }
    let p = f.estimate().platform;
    assert!((p.pos_in_world_m.x - 14.0 * t).abs() < 3.0, "placed anew: {:?}", p.pos_in_world_m);
    assert!((p.vel_in_world_mps.x - 14.0).abs() < 0.5, "{:?}", p.vel_in_world_mps);
    assert!(p.acc_in_world_mps2.norm() < 1.0, "{:?}", p.acc_in_world_mps2);
}

#[test]
fn moving_with_the_bias_states_is_refused_by_name() {
    let cfg = EkfConfig { gps_bias_states: true, ..motion_cfg() };
    let e = cfg.validate("ekf").unwrap_err().to_string();
    assert!(e.contains("ekf.platform_motion"), "{e}");
    let cfg = EkfConfig { platform_jerk_psd_horizontal: -1.0, ..motion_cfg() };
    let e = cfg.validate("ekf").unwrap_err().to_string();
    assert!(e.contains("ekf.platform_jerk_psd_horizontal"), "{e}");
}

#[test]
fn the_moving_transition_matches_the_prediction() {
    // F from `transition` against `predict` on a state with platform motion (no input, no
    // decays touching the platform): the mean moves as F x, the covariance as F P Fᵀ + Q.
    let cfg = motion_cfg();
    let m = ProcessModel::new(&cfg);
    let mut x = StateVec::<MOTION_N>::zeros();
    x[idx::PLAT] = 1.0;
    x[idx::PLAT_VEL] = 8.0;
    x[idx::PLAT_VEL + 1] = -2.0;
    x[idx::PLAT_ACC] = -3.0;
    x[idx::PLAT_YAW] = 0.4;
    x[idx::PLAT_YAW_RATE] = 0.2;
    let mut p = StateCov::<MOTION_N>::identity() * 0.01;
    p[(idx::PLAT_VEL, idx::PLAT_ACC)] = 0.003;
    p[(idx::PLAT_ACC, idx::PLAT_VEL)] = 0.003;
    let mut s = FilterState::new(0.0, x, p);
    let dt = 0.05;
    predict(&mut s, &m, dt);
    let f = m.transition::<MOTION_N>(dt);
    let want_x = f * x;
    for i in [idx::PLAT, idx::PLAT + 1, idx::PLAT_VEL, idx::PLAT_VEL + 1, idx::PLAT_YAW] {
        assert!((s.x[i] - want_x[i]).abs() < 1e-12, "x[{i}] {} vs {}", s.x[i], want_x[i]);
    }
    assert!((s.x[idx::PLAT] - (1.0 + 8.0 * dt - 1.5 * dt * dt)).abs() < 1e-12);
    let want_p = f * p * f.transpose() + m.noise::<MOTION_N>(dt);
    assert!((s.p - want_p).norm() < 1e-12, "{}", (s.p - want_p).norm());
}

#[test]
fn out_of_view_the_broadcast_keeps_the_platform_where_vision_put_it() {
    // The truck's receiver 3 m east, 1 m north and 2 m up of the helicopter's GPS frame, each
    // broadcast saying 1.5 m: vision for 25 s, then 20 s without the pattern. Fused as the
    // platform's own position, the broadcast pulled the platform (and the helicopter's relative
    // estimate) towards its frame within seconds: metres here.
    let path = Path { speed_mps: 8.0, radius_m: 60.0, turn_at_s: 30.0, turn_s: 8.0, ramp_s: 3.0 };
    let offset_m = Vector3::new(3.0, 1.0, 2.0);
    let b = Bcast { pos_sigma_m: 1.5, vel_sigma_mps: 0.1, offset_m };
    for seed in [5, 6, 7] {
        let r = fly(path, seed, 45.0, Some(b), 25.0);
        assert!(r.broadcast_fused >= 80, "fused {}", r.broadcast_fused);
        // 20 s on the helicopter's GPS (0.1 m/s) and the broadcast's velocity (0.1 m/s at 2 Hz)
        // through a curve: a few decimetres of drift, against the 3.3 m the offset would make.
        let e = r.rel_err_m;
        assert!(e.xy().norm() < 0.8, "seed {seed}: relative error {e}");
        assert!(e.z.abs() < 0.5, "seed {seed}: relative height error {e}");
    }
}
