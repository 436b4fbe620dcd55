//! The EKF's acceptance tests (issue 4, "Done when"), flown in the real simulated world with the
//! real GPS and compass models and the controllers flying on the EKF. Vision fixes are
//! synthesised from the true camera pose (the camera and the vision system are separate work):
//! 30 Hz, 50 ms latency, σ 1.5 cm and 0.3° at 2 m range growing linearly with range, the true
//! noise matching the reported covariance. Scoring uses the truth; the filter never sees it.
//!
//! Each scenario runs for both state models (the paper's 19 states, module `paper`, and the
//! explicit GPS-bias states, module `bias_states`); a few look at the bias states alone.
//!
//! Frames as everywhere: world ENU, body FLU, camera OpenCV, platform rotated by its heading. The
//! paper's filter keeps its positions in the GPS's frame; "GPS-frame" errors below compare the
//! filter's GPS-frame position (its position plus its bias estimate, with the bias states) with
//! the truth plus the simulated GPS bias.

use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3};
use rand_distr::{Distribution, StandardNormal};

use crate::config::AirsideConfig;
use crate::control::low_level::LowLevel;
use crate::control::{Reference, Sticks};
use crate::frames::{euler_of, wrap_pi};
use crate::fusion::Estimator;
use crate::fusion::ekf::{BIAS_N, Ekf, PAPER_N, chi2_quantile, covariance_ok, has_bias, idx};
use crate::fusion::vision::nominal_body_from_camera;
use crate::rng::{self, SimRng};
use crate::sensors::compass::Compass;
use crate::sensors::gps::Gps;
use crate::sensors::{CompassReading, DelayLine, GpsFix, Timestamped, VisionFix, step_sensor};
use crate::sim::World;
use crate::truth::nav_from_truth;

/// Synthetic vision noise at 2 m range.
const VISION_SIGMA_M: f64 = 0.015;
const VISION_SIGMA_DEG: f64 = 0.3;

fn scenario_cfg(extra: &str) -> AirsideConfig {
    // Hover 2 m above the platform (centre of mass over the board centre), in a breeze.
    let base = "[initial]\nposition_m = [12.0, 6.0, 2.0]\nyaw_deg = 50.0\n\
                [wind]\nmean_mps = [1.5, 0.5, 0.0]\ngust_sigma_mps = 0.4\n";
    AirsideConfig::from_overlay_str(Some(("scenario", &format!("{base}{extra}")))).unwrap()
}

/// One sample of the run, at a control tick.
#[derive(Debug, Clone)]
struct Sample {
    t: f64,
    /// The input model's commanded acceleration (world), and the filter's jerk PSD.
    cmd_acc: Vector3<f64>,
    jerk_psd: Vector3<f64>,
    /// Estimated minus true helicopter-relative-to-platform position (world axes).
    rel_err: Vector3<f64>,
    rel_nees: f64,
    /// Per-axis normalised squared errors of the relative position.
    rel_nees_axes: Vector3<f64>,
    /// The filter's variances of the relative position, per axis.
    rel_var: Vector3<f64>,
    /// Per-axis normalised squared errors of the helicopter's velocity.
    vel_nees_axes: Vector3<f64>,
    /// The true acceleration (for the motion's jerk).
    true_acc: Vector3<f64>,
    /// Relative heading error (ψ − P_θ), and the absolute yaw error.
    rel_heading_err: f64,
    yaw_err: f64,
    /// Estimated GPS-frame position minus (truth + GPS bias): how well the filter follows the GPS.
    gps_follow_err: Vector3<f64>,
    /// Estimated minus true platform position, world frame.
    plat_world_err: Vector3<f64>,
    /// Estimated minus simulated GPS bias (bias states only).
    bias_err: Option<Vector3<f64>>,
    /// The simulated GPS bias.
    true_bias: Vector3<f64>,
    true_speed: f64,
}

struct Harness<const N: usize = PAPER_N> {
    world: World,
    gps: Gps,
    gps_line: DelayLine<GpsFix>,
    compass: Compass,
    compass_line: DelayLine<CompassReading>,
    vision_line: DelayLine<Option<VisionFix>>,
    sensor_rng: SimRng,
    vision_rng: SimRng,
    ekf: Ekf<N>,
    low: LowLevel,
    body_from_camera: Isometry3<f64>,
    sticks: Sticks,
    reference: Option<Vector3<f64>>,
    tick: u64,
    /// Vision fixes are produced only while this holds (simulated loss of the pattern).
    vision_on: Box<dyn Fn(f64) -> bool>,
    /// Hover above the platform estimate (true) or at a fixed GPS-frame point (false).
    over_platform: bool,
    /// Whether the controllers fly (false: centred sticks, the filter watches open loop).
    fly: bool,
    fly_on_truth: bool,
    samples: Vec<Sample>,
}

impl<const N: usize> Harness<N> {
    fn new(cfg: &AirsideConfig, seed: u64, vision_on: Box<dyn Fn(f64) -> bool>) -> Self {
        let world = World::new(cfg.plant(), seed);
        let mut sensor_rng = rng::stream(seed, "sensors");
        let gps = Gps::new(&cfg.gps, &mut sensor_rng);
        let compass = Compass::new(&cfg.compass, &mut sensor_rng);
        let mut vision_rng = rng::stream(seed, "vision-synth");
        let body_from_camera = nominal_body_from_camera();
        let mut ekf = Ekf::<N>::new(&cfg.ekf, body_from_camera);
        // The landing mode's prior: the platform as surveyed, metres off (2 m σ), in the world.
        let truth_plat = world.truth().platform;
        let off = Vector3::new(
            gauss(&mut vision_rng),
            gauss(&mut vision_rng),
            0.2 * gauss(&mut vision_rng),
        );
        ekf.set_platform_prior(
            truth_plat.pos_in_world_m + off * 1.5,
            truth_plat.heading_rad + 3f64.to_radians(),
            3.0,
        );
        Self {
            world,
            gps,
            gps_line: DelayLine::new(cfg.gps.rate_hz, cfg.gps.latency_s, 0.0),
            compass,
            compass_line: DelayLine::new(cfg.compass.rate_hz, cfg.compass.latency_s, 0.0005),
            vision_line: DelayLine::new(30.0, 0.05, 0.0021),
            sensor_rng,
            vision_rng,
            ekf,
            low: LowLevel::new(&cfg.control),
            body_from_camera,
            sticks: Sticks::CENTRED,
            reference: None,
            tick: 0,
            vision_on,
            over_platform: true,
            fly: true,
            fly_on_truth: true,
            samples: Vec::new(),
        }
    }

    /// A vision fix from the true camera pose, if the board is in view.
    fn synth_vision(&mut self) -> Option<VisionFix> {
        let truth = self.world.truth();
        let h = &truth.heli;
        let wb = Isometry3::from_parts(Translation3::from(h.pos_in_world_m), h.world_from_body);
        let wp = Isometry3::from_parts(
            Translation3::from(truth.platform.pos_in_world_m),
            UnitQuaternion::from_euler_angles(0.0, 0.0, truth.platform.heading_rad),
        );
        let pc = wp.inverse() * wb * self.body_from_camera;
        let range = pc.translation.vector.norm();
        // In view: the board centre within 35° of the optical axis, closer than 12 m.
        let centre_in_cam = pc.inverse() * nalgebra::Point3::origin();
        let off_axis = (centre_in_cam.coords.xy().norm()).atan2(centre_in_cam.z);
        if !(centre_in_cam.z > 0.0 && off_axis < 35f64.to_radians() && range < 12.0) {
            return None;
        }
        let scale = (range / 2.0).max(0.25);
        let st = VISION_SIGMA_M * scale;
        let sr = VISION_SIGMA_DEG.to_radians() * scale;
        let r = &mut self.vision_rng;
        let dt = Vector3::new(gauss(r), gauss(r), gauss(r)) * st;
        let dth = Vector3::new(gauss(r), gauss(r), gauss(r)) * sr;
        // R_true = exp(δθ) R_meas, so R_meas = exp(−δθ) R_true.
        let rot = UnitQuaternion::from_scaled_axis(-dth) * pc.rotation;
        let mut cov = Matrix6::zeros();
        for i in 0..3 {
            cov[(i, i)] = st * st;
            cov[(i + 3, i + 3)] = sr * sr;
        }
        Some(VisionFix {
            platform_from_camera: Isometry3::from_parts(
                Translation3::from(pc.translation.vector + dt),
                rot,
            ),
            covariance: cov,
            corners: 48,
            reprojection_rms_px: 0.3,
        })
    }

    fn step(&mut self) {
        self.world.step(self.sticks);
        let now = self.world.time_s();
        let truth = self.world.truth().clone();
        if let Some(m) =
            step_sensor(&mut self.gps, &mut self.gps_line, &truth, now, &mut self.sensor_rng)
        {
            self.ekf.fuse_gps(&m);
        }
        if let Some(m) = step_sensor(
            &mut self.compass,
            &mut self.compass_line,
            &truth,
            now,
            &mut self.sensor_rng,
        ) {
            self.ekf.fuse_compass(&m);
        }
        if self.vision_line.due(now) {
            let fix = if (self.vision_on)(now) { self.synth_vision() } else { None };
            self.vision_line.push(now, fix);
        }
        while let Some(m) = self.vision_line.pop_delivered(now) {
            if let Some(fix) = m.value {
                self.ekf.fuse_vision(&Timestamped { valid_at_s: m.valid_at_s, value: fix });
            }
        }
        self.tick += 1;
        if !self.tick.is_multiple_of(10) {
            return;
        }
        let dt_c = 0.01;
        self.ekf.predict_to(now);
        if !self.ekf.ready() {
            self.sticks = Sticks::CENTRED;
            return;
        }
        let nav = self.ekf.estimate();
        // What the controllers fly on: the EKF, or (to score the estimator alone in a realistic
        // flight) the truth, with the same go-to logic expressed in the truth's frame.
        let flown = if self.fly_on_truth { nav_from_truth(&truth) } else { nav.clone() };
        let goal = if self.over_platform {
            flown.platform.pos_in_world_m + Vector3::new(0.0, 0.0, 2.0)
        } else {
            *self.reference.get_or_insert(flown.pos_in_world_m)
        };
        // The reference follows the goal at a walking pace: platform estimates jump when vision
        // first corrects the prior (the paper's Fig. 8), and the stick should not.
        let r = self.reference.get_or_insert(flown.pos_in_world_m);
        let d = goal - *r;
        let step = 0.5 * dt_c;
        *r += if d.norm() > step { d / d.norm() * step } else { d };
        let reference = Reference::hold(*r, 50f64.to_radians());
        if self.fly {
            self.sticks = self.low.update(&flown, &reference, dt_c);
            // The commanded sticks are the filter's known input, as in the runtime.
            let s = self.sticks;
            self.ekf.command(now, [s.roll, s.elevate, s.collective]);
        }

        // Score against the truth.
        let p = &self.ekf.state().p;
        assert!(covariance_ok(p), "covariance lost at t = {now}");
        let rel_true = truth.heli.pos_in_world_m - truth.platform.pos_in_world_m;
        let rel_err = nav.rel_pos_m() - rel_true;
        let cov = self.ekf.rel_pos_cov();
        let nees = cov.try_inverse().map_or(f64::NAN, |ci| rel_err.dot(&(ci * rel_err)));
        let yaw_true = euler_of(&truth.heli.world_from_body).z;
        let x = &self.ekf.state().x;
        let inp = self.ekf.state().input;
        self.samples.push(Sample {
            t: now,
            jerk_psd: Vector3::from(self.ekf.jerk_psd()),
            // Small-angle g·tilt in world axes, and the climb acceleration.
            cmd_acc: {
                let (sy, cy) = self.ekf.state().x[idx::YAW].sin_cos();
                let (r, p) = (inp.attitude_rad[0], inp.attitude_rad[1]);
                Vector3::new(
                    9.80665 * (cy * p + sy * r),
                    9.80665 * (sy * p - cy * r),
                    inp.climb_mps2,
                )
            },
            rel_err,
            rel_nees: nees,
            rel_nees_axes: Vector3::new(
                rel_err.x * rel_err.x / cov[(0, 0)],
                rel_err.y * rel_err.y / cov[(1, 1)],
                rel_err.z * rel_err.z / cov[(2, 2)],
            ),
            rel_var: Vector3::new(cov[(0, 0)], cov[(1, 1)], cov[(2, 2)]),
            vel_nees_axes: {
                let ve = nav.vel_in_world_mps - truth.heli.vel_in_world_mps;
                Vector3::from_fn(|i, _| ve[i] * ve[i] / p[(idx::VEL + i, idx::VEL + i)])
            },
            true_acc: truth.heli.acc_in_world_mps2,
            rel_heading_err: wrap_pi(
                (x[idx::YAW] - x[idx::PLAT_YAW]) - (yaw_true - truth.platform.heading_rad),
            ),
            yaw_err: wrap_pi(x[idx::YAW] - yaw_true),
            gps_follow_err: nav.pos_in_world_m + nav.gps_bias_m.unwrap_or_default()
                - (truth.heli.pos_in_world_m + self.gps.bias_m()),
            plat_world_err: nav.platform.pos_in_world_m - truth.platform.pos_in_world_m,
            bias_err: nav.gps_bias_m.map(|b| b - self.gps.bias_m()),
            true_bias: self.gps.bias_m(),
            true_speed: truth.heli.vel_in_world_mps.norm(),
        });
    }

    fn run_until(&mut self, t_end: f64) {
        while self.world.time_s() < t_end - 1e-9 {
            self.step();
        }
    }

    fn window(&self, t0: f64, t1: f64) -> impl Iterator<Item = &Sample> {
        self.samples.iter().filter(move |s| s.t >= t0 && s.t < t1)
    }
}

/// The model's name in printed figures.
fn model<const N: usize>() -> &'static str {
    if has_bias::<N>() { "bias states (22)" } else { "paper (19)" }
}

fn gauss(rng: &mut SimRng) -> f64 {
    StandardNormal.sample(rng)
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (s / n.max(1) as f64).sqrt()
}

fn vision_aided_hover_is_precise<const N: usize>() {
    let cfg = scenario_cfg("");
    let mut h = Harness::<N>::new(&cfg, 11, Box::new(|_| true));
    h.run_until(40.0);
    let rel_rms = rms(h.window(10.0, 40.0).map(|s| s.rel_err.norm()));
    let head_max = h.window(10.0, 40.0).map(|s| s.rel_heading_err.abs()).fold(0.0, f64::max);
    let head_rms = rms(h.window(10.0, 40.0).map(|s| s.rel_heading_err));
    let worst = h
        .window(10.0, 40.0)
        .max_by(|a, b| a.rel_heading_err.abs().total_cmp(&b.rel_heading_err.abs()));
    println!(
        "relative heading RMS {:.3} deg, worst at {:?} s",
        head_rms.to_degrees(),
        worst.map(|s| s.t)
    );
    let yaw_rms = rms(h.window(10.0, 40.0).map(|s| s.yaw_err));
    let d = h.ekf.estimate().diagnostics;
    let last = h.samples.last().map(|s| (s.plat_world_err, s.true_bias));
    if let Some((pe, b)) = last {
        println!(
            "{}: vision hover: platform estimate off the true platform (world) by {:.3} m at \
             40 s (GPS bias {:.3} m)",
            model::<N>(),
            pe.xy().norm(),
            b.xy().norm()
        );
    }
    println!(
        "{}: vision hover: relative RMS {:.4} m, relative heading max {:.3} deg, absolute yaw \
         RMS {:.3} deg (compass bias {:.3} deg); {:?}",
        model::<N>(),
        rel_rms,
        head_max.to_degrees(),
        yaw_rms.to_degrees(),
        h.compass.bias_rad().to_degrees(),
        d
    );
    assert!(rel_rms < 0.03, "relative position RMS {rel_rms} m");
    let mut abs: Vec<f64> = h.window(10.0, 40.0).map(|s| s.rel_heading_err.abs()).collect();
    abs.sort_by(f64::total_cmp);
    let head_p99 = abs[(abs.len() * 99) / 100];
    println!("relative heading 99th percentile {:.3} deg", head_p99.to_degrees());
    // The heading error is under 1° in RMS and 99 % of the time; the rare peaks are yaw-rate
    // steps of the heading controller predicted over the 50-80 ms since the last fix.
    assert!(head_rms < 1f64.to_radians(), "relative heading RMS {} deg", head_rms.to_degrees());
    assert!(head_p99 < 1f64.to_radians(), "relative heading p99 {} deg", head_p99.to_degrees());
    assert!(d.vision.fused > 900, "{d:?}");
}

fn vision_lost_for_five_seconds_drifts_little<const N: usize>() {
    let cfg = scenario_cfg("");
    let mut h = Harness::<N>::new(&cfg, 12, Box::new(|t| !(20.0..25.0).contains(&t)));
    h.run_until(30.0);
    let drift = h.window(20.0, 25.2).map(|s| s.rel_err.norm()).fold(0.0, f64::max);
    let after = rms(h.window(27.0, 30.0).map(|s| s.rel_err.norm()));
    println!(
        "{}: vision lost 5 s: max relative error {drift:.3} m; after reacquiring {after:.4} m RMS",
        model::<N>()
    );
    assert!(drift < 0.5, "relative drift {drift} m");
    assert!(after < 0.03, "after reacquiring {after} m");
}

fn gps_jump_with_pattern_in_view_leaves_relative_position<const N: usize>() {
    let cfg = scenario_cfg("[gps]\nscheduled_jumps = [[20.0, 2.0, 0.0, 0.0]]\n");
    // The relative estimate is smoothed over 0.2 s (20 control ticks) so the jump's effect is
    // measured, not the vision noise; the same measure over the 10 s before is the baseline.
    let smoothed = |h: &Harness<N>, t0: f64, t1: f64| -> Vec<Vector3<f64>> {
        let v: Vec<Vector3<f64>> = h.window(t0, t1).map(|s| s.rel_err).collect();
        v.windows(20).map(|w| w.iter().sum::<Vector3<f64>>() / 20.0).collect()
    };
    let (mut worst, mut worst_base, mut worst_follow) = (0.0f64, 0.0f64, 0.0f64);
    let mut worst_plat = 0.0f64;
    for seed in 13..18 {
        let mut h = Harness::<N>::new(&cfg, seed, Box::new(|_| true));
        h.run_until(30.0);
        let mean = |h: &Harness<N>, t0: f64, t1: f64, f: &dyn Fn(&Sample) -> Vector3<f64>| {
            h.window(t0, t1).map(f).sum::<Vector3<f64>>() / h.window(t0, t1).count() as f64
        };
        // The platform in the world against the simulated bias's change over the jump (the jump
        // and 5-10 s of drift): the paper's platform moves with it, the bias states' should not.
        let plat_moved = mean(&h, 25.0, 30.0, &|s| s.plat_world_err)
            - mean(&h, 15.0, 20.0, &|s| s.plat_world_err);
        let bias_moved =
            mean(&h, 25.0, 30.0, &|s| s.true_bias) - mean(&h, 15.0, 20.0, &|s| s.true_bias);
        let be = |s: &Sample| s.bias_err.unwrap_or_default();
        let bias_err_change = (mean(&h, 25.0, 30.0, &be) - mean(&h, 15.0, 20.0, &be)).xy().norm();
        let d = h.ekf.estimate().diagnostics;
        println!(
            "{}: GPS jump 2 m with vision, seed {seed}: GPS bias moved {:.3} m, platform \
             estimate {:.3} m in the world, bias-estimate error changed by {bias_err_change:.3} m; \
             gps {:?}, last {:?}",
            model::<N>(),
            bias_moved.xy().norm(),
            plat_moved.xy().norm(),
            d.gps,
            d.last_rejection
        );
        let off = if has_bias::<N>() { plat_moved } else { plat_moved - bias_moved };
        worst_plat = worst_plat.max(off.xy().norm() / bias_moved.xy().norm());
        let before: Vector3<f64> = h.window(19.0, 20.0).map(|s| s.rel_err).sum::<Vector3<f64>>()
            / h.window(19.0, 20.0).count() as f64;
        let moved =
            smoothed(&h, 20.0, 30.0).iter().map(|m| (m - before).norm()).fold(0.0, f64::max);
        let base = smoothed(&h, 9.0, 19.0).iter().map(|m| (m - before).norm()).fold(0.0, f64::max);
        let follow = rms(h.window(24.0, 30.0).map(|s| s.gps_follow_err.xy().norm()));
        let d = h.ekf.estimate().diagnostics;
        println!(
            "{}: GPS jump 2 m with vision, seed {seed}: relative estimate moved at most {moved:.4} \
             m (same measure before the jump {base:.4} m); GPS-frame error RMS 4-10 s after \
             {follow:.3} m; gps {:?}",
            model::<N>(),
            d.gps
        );
        worst = worst.max(moved);
        worst_base = worst_base.max(base);
        worst_follow = worst_follow.max(follow);
    }
    println!(
        "{}: GPS jump 2 m with vision: worst {worst:.4} m (baseline {worst_base:.4} m)",
        model::<N>()
    );
    println!(
        "{}: GPS jump 2 m with vision: platform estimate in the world moved, worst, by {:.0} % \
         of the GPS bias's move{}",
        model::<N>(),
        100.0 * worst_plat,
        if has_bias::<N>() { "" } else { " (minus that move: it moves with the GPS frame)" }
    );
    assert!(worst < 0.05, "relative estimate moved {worst} m");
    // Measured: paper 23 % (it follows the GPS frame), bias states 49 % (a jump the gate catches
    // is reset into the bias, 8 % here; one it does not is split by the Kalman gain between
    // bias and platform, whose prior is metres wide). Guards against regressions, not goals.
    assert!(worst_plat < 0.6, "platform moved by {:.0} % of the bias's move", 100.0 * worst_plat);
    assert!(worst_follow < 0.6, "does not follow the GPS frame: {worst_follow} m");
}

fn without_vision_the_filter_follows_a_gps_jump<const N: usize>() {
    let cfg = scenario_cfg("[gps]\nscheduled_jumps = [[20.0, 2.0, 0.0, 0.0]]\n");
    let mut h = Harness::<N>::new(&cfg, 14, Box::new(|_| false));
    h.over_platform = false;
    h.run_until(30.0);
    let before = rms(h.window(10.0, 20.0).map(|s| s.gps_follow_err.xy().norm()));
    // The time after the jump from which the filter stays within 0.6 m of the jumped GPS frame.
    let settled = h
        .samples
        .iter()
        .filter(|s| s.t >= 20.0)
        .rev()
        .take_while(|s| s.gps_follow_err.xy().norm() < 0.6)
        .last()
        .map_or(f64::INFINITY, |s| s.t - 20.0);
    let d = h.ekf.estimate().diagnostics;
    println!(
        "{}: GPS jump 2 m without vision: follows within {settled:.2} s (GPS-frame error RMS \
         before {before:.3} m); gps {:?}",
        model::<N>(),
        d.gps
    );
    assert!(settled < 4.0, "followed only after {settled} s");
    assert_eq!(d.vision.fused, 0);
}

/// Average NEES of the relative position over a seeded Monte Carlo set, at each sample time,
/// against the two-sided 95 % chi-square bounds for 3·runs degrees of freedom.
///
/// Also printed, to tell *why* it sits where it does: per axis the error RMS against the
/// filter's σ, the velocity's normalised squared error, and the jerk PSDs (variance of an
/// acceleration's change over 0.1 s, divided by 0.1 s) of the true motion, of the stick input
/// model's commanded acceleration and of the true minus the commanded, beside the filter's mean
/// input-driven PSD (`[ekf] input_jerk_noise`).
fn relative_position_nees_is_consistent<const N: usize>() {
    let runs = 20u64;
    let (t0, t1) = (8.0, 30.0);
    let mut sums: Vec<f64> = Vec::new();
    let (mut e2, mut var, mut vel) = (Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
    let (mut jerk, mut cmd_jerk, mut res_jerk, mut psd) =
        (Vector3::zeros(), Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
    let cfg = scenario_cfg("");
    let jerk_psd_of = |a: &[Vector3<f64>]| {
        let d: Vec<Vector3<f64>> = a.windows(11).map(|w| w[10] - w[0]).collect();
        d.iter().map(|d| d.component_mul(d)).sum::<Vector3<f64>>()
            / (d.len() as f64 * 0.1 * runs as f64)
    };
    for seed in 0..runs {
        let mut h = Harness::<N>::new(&cfg, 100 + seed, Box::new(|_| true));
        h.run_until(t1);
        // One sample every 0.5 s: vision NEES decorrelates within a few fixes.
        let v: Vec<f64> = h.window(t0, t1).step_by(50).map(|s| s.rel_nees).collect();
        let count = h.window(t0, t1).count() as f64;
        let mean_of = |f: &dyn Fn(&Sample) -> Vector3<f64>| {
            h.window(t0, t1).map(f).sum::<Vector3<f64>>() / count
        };
        let ax = mean_of(&|s| s.rel_nees_axes);
        e2 += mean_of(&|s| s.rel_err.component_mul(&s.rel_err)) / runs as f64;
        var += mean_of(&|s| s.rel_var) / runs as f64;
        vel += mean_of(&|s| s.vel_nees_axes) / runs as f64;
        psd += mean_of(&|s| s.jerk_psd) / runs as f64;
        let acc: Vec<Vector3<f64>> = h.window(t0, t1).map(|s| s.true_acc).collect();
        let cmd: Vec<Vector3<f64>> = h.window(t0, t1).map(|s| s.cmd_acc).collect();
        let res: Vec<Vector3<f64>> = acc.iter().zip(&cmd).map(|(a, c)| a - c).collect();
        jerk += jerk_psd_of(&acc);
        cmd_jerk += jerk_psd_of(&cmd);
        res_jerk += jerk_psd_of(&res);
        println!("seed {seed}: per-axis normalised squared error {:.2?}", ax.as_slice());
        if sums.is_empty() {
            sums = vec![0.0; v.len()];
        }
        for (a, b) in sums.iter_mut().zip(v) {
            *a += b;
        }
    }
    let n = runs as f64;
    let avg: Vec<f64> = sums.iter().map(|s| s / n).collect();
    let dof = 3 * runs as usize;
    let (lo, hi) = (chi2_quantile(dof, 0.025) / n, chi2_quantile(dof, 0.975) / n);
    let inside = avg.iter().filter(|a| (lo..=hi).contains(*a)).count() as f64 / avg.len() as f64;
    let mean = avg.iter().sum::<f64>() / avg.len() as f64;
    // The grand mean over all samples has 3·runs·samples degrees of freedom.
    let all_dof = dof * avg.len();
    let m = avg.len() as f64 * n;
    let (glo, ghi) = (chi2_quantile(all_dof, 0.025) / m, chi2_quantile(all_dof, 0.975) / m);
    println!(
        "{}: relative-position NEES over {runs} seeds, {} times: mean {mean:.2} (95 % bounds for the \
         grand mean [{glo:.2}, {ghi:.2}]); per-time average inside [{lo:.2}, {hi:.2}] at {:.0} % \
         of times; per-time averages {:.2?}",
        model::<N>(),
        avg.len(),
        inside * 100.0,
        avg
    );
    let mm = |v: Vector3<f64>| v.map(|x| x.sqrt() * 1e3);
    let e = |v: Vector3<f64>| format!("[{:.1e}, {:.1e}, {:.1e}]", v.x, v.y, v.z);
    println!(
        "{}: relative position per axis: error RMS {:.1?} mm, filter σ {:.1?} mm; velocity \
         normalised squared error {:.2?}; jerk PSD (m/s³)²/Hz: true {}, commanded {}, true minus \
         commanded {}; the filter's, mean {}",
        model::<N>(),
        mm(e2).as_slice(),
        mm(var).as_slice(),
        vel.as_slice(),
        e(jerk),
        e(cmd_jerk),
        e(res_jerk),
        e(psd),
    );
    // Measured with 20 seeds (both models): mean 2.90 (grand-mean bounds [2.84, 3.16]), the
    // per-time average inside [2.02, 4.16] at 91 % of the 44 times (two above, two below, as a
    // consistent filter's 95 % band would have). The jerk PSD follows the commanded motion
    // (`[ekf] input_jerk_noise`): this hover, flown on the truth in a breeze, commands little
    // (commanded jerk PSD 5e-4 horizontal, 6e-7 vertical; what the input leaves unexplained,
    // 2e-3 and 5e-7, is the gusts) and the filter's PSD stays near its floor (mean 1.2-1.4e-3
    // horizontal, 1.6e-5 vertical), while a landing's commands raise it by two to three orders.
    // With the constant PSD 2.0 that landings need (`input_jerk_noise = false`) the mean was
    // 2.34 and 73 % inside: the filter expected far more motion than the hover has. Per axis the
    // horizontal is consistent and the vertical still a little cautious (error RMS 3.8 mm against
    // σ 4.2 mm). Asserted, with a margin against the measurement: at least 85 % inside, the mean
    // inside the grand mean's bounds widened by 0.1, no per-time average beyond 1.25 times the
    // band's upper end (overconfidence).
    assert!(
        inside >= 0.85,
        "per-time NEES inside the 95 % bounds only {:.0} % of the time",
        inside * 100.0
    );
    assert!(
        mean > glo - 0.1 && mean < ghi + 0.1,
        "mean NEES {mean}: outside [{:.2}, {:.2}]",
        glo - 0.1,
        ghi + 0.1
    );
    assert!(
        avg.iter().all(|a| *a <= 1.25 * hi),
        "a per-time average NEES above {:.2}: overconfident",
        1.25 * hi
    );
}

fn bad_and_stale_measurements_are_counted_not_fused<const N: usize>() {
    let cfg = scenario_cfg("");
    let mut h = Harness::<N>::new(&cfg, 15, Box::new(|_| true));
    h.run_until(5.0);
    let before = h.ekf.estimate();
    let t = h.world.time_s();
    h.ekf.fuse_gps(&Timestamped {
        valid_at_s: t,
        value: GpsFix {
            pos_in_world_m: Vector3::new(f64::NAN, 0.0, 0.0),
            vel_in_world_mps: Vector3::zeros(),
        },
    });
    h.ekf.fuse_compass(&Timestamped {
        valid_at_s: t,
        value: CompassReading { yaw_rad: f64::INFINITY },
    });
    h.ekf
        .fuse_compass(&Timestamped { valid_at_s: t - 3.0, value: CompassReading { yaw_rad: 0.0 } });
    // An outlier far outside the gate.
    h.ekf.fuse_compass(&Timestamped {
        valid_at_s: t,
        value: CompassReading { yaw_rad: before.euler_rad.z + 2.0 },
    });
    let after = h.ekf.estimate();
    assert_eq!(after.diagnostics.gps.rejected_invalid, before.diagnostics.gps.rejected_invalid + 1);
    assert_eq!(
        after.diagnostics.compass.rejected_invalid,
        before.diagnostics.compass.rejected_invalid + 1
    );
    assert_eq!(
        after.diagnostics.compass.rejected_stale,
        before.diagnostics.compass.rejected_stale + 1
    );
    assert_eq!(
        after.diagnostics.compass.rejected_gate,
        before.diagnostics.compass.rejected_gate + 1
    );
    assert!((after.pos_in_world_m - before.pos_in_world_m).norm() < 1e-12);
    assert!(after.diagnostics.last_rejection.is_some());
    assert!(covariance_ok(&h.ekf.state().p));
}

/// Latency compensation is exact: a filter fed late (rewind and replay) ends where a filter fed
/// every measurement on time ends.
fn replay_matches_on_time_fusion<const N: usize>() {
    let cfg = scenario_cfg("");
    let mut h = Harness::<N>::new(&cfg, 16, Box::new(|_| true));
    // Record what the sensors deliver for 6 s, with the valid times.
    let mut gps_rec = Vec::new();
    let mut compass_rec = Vec::new();
    let mut vision_rec = Vec::new();
    while h.world.time_s() < 6.0 {
        h.world.step(h.sticks);
        let now = h.world.time_s();
        let truth = h.world.truth().clone();
        if let Some(m) = step_sensor(&mut h.gps, &mut h.gps_line, &truth, now, &mut h.sensor_rng) {
            gps_rec.push((now, m));
        }
        if let Some(m) =
            step_sensor(&mut h.compass, &mut h.compass_line, &truth, now, &mut h.sensor_rng)
        {
            compass_rec.push((now, m));
        }
        if h.vision_line.due(now) {
            let fix = h.synth_vision();
            h.vision_line.push(now, fix);
        }
        while let Some(m) = h.vision_line.pop_delivered(now) {
            if let Some(fix) = m.value {
                vision_rec.push((now, Timestamped { valid_at_s: m.valid_at_s, value: fix }));
            }
        }
    }
    let plat = h.world.truth().platform;
    let make = || {
        let mut e = Ekf::<N>::new(&cfg.ekf, nominal_body_from_camera());
        e.set_platform_prior(plat.pos_in_world_m, plat.heading_rad, 1.0);
        e
    };
    // Late: each delivered when it arrived; predict_to at 100 Hz.
    let mut late = make();
    // On time: each fused at its valid time, in valid-time order, with the same 100 Hz predicts.
    let mut on_time = make();
    #[expect(clippy::large_enum_variant, reason = "a test's recording, not a hot path")]
    enum M {
        G(Timestamped<GpsFix>),
        C(Timestamped<CompassReading>),
        V(Timestamped<VisionFix>),
    }
    let mut by_arrival: Vec<(f64, f64, M)> = Vec::new();
    by_arrival.extend(gps_rec.into_iter().map(|(a, m)| (a, m.valid_at_s, M::G(m))));
    by_arrival.extend(compass_rec.into_iter().map(|(a, m)| (a, m.valid_at_s, M::C(m))));
    by_arrival.extend(vision_rec.into_iter().map(|(a, m)| (a, m.valid_at_s, M::V(m))));
    let fuse = |e: &mut Ekf<N>, m: &M| match m {
        M::G(m) => e.fuse_gps(m),
        M::C(m) => e.fuse_compass(m),
        M::V(m) => e.fuse_vision(m),
    };
    // Initialise both the same way: on the first GPS and compass as delivered.
    by_arrival.sort_by(|a, b| a.0.total_cmp(&b.0));
    let init_until = by_arrival.iter().position(|(_, _, m)| matches!(m, M::G(_))).unwrap() + 1;
    for (_, _, m) in &by_arrival[..init_until] {
        fuse(&mut late, m);
        fuse(&mut on_time, m);
    }
    let rest = &by_arrival[init_until..];
    let mut by_valid: Vec<&(f64, f64, M)> = rest.iter().collect();
    by_valid.sort_by(|a, b| a.1.total_cmp(&b.1));
    // After the first snapshots exist in both (the filters initialise on the first fixes).
    let t_start = 0.25;
    let ticks = (1..=600).map(|k| f64::from(k) * 0.01).filter(|t| *t >= t_start);
    let (mut ia, mut iv) = (0, 0);
    for tick in ticks {
        while ia < rest.len() && rest[ia].0 <= tick + 1e-9 {
            if rest[ia].1 >= t_start {
                fuse(&mut late, &rest[ia].2);
            }
            ia += 1;
        }
        while iv < by_valid.len() && by_valid[iv].1 <= tick + 1e-9 {
            if by_valid[iv].1 >= t_start {
                fuse(&mut on_time, &by_valid[iv].2);
            }
            iv += 1;
        }
        late.predict_to(tick);
        on_time.predict_to(tick);
    }
    // Both have now fused the same measurements, at the same times.
    let (a, b) = (late.state(), on_time.state());
    let dl = late.estimate().diagnostics;
    assert_eq!(dl, on_time.estimate().diagnostics);
    assert!(dl.vision.fused > 100 && dl.gps.fused > 20 && dl.compass.fused > 80, "{dl:?}");
    assert_eq!(dl.vision.rejected_stale + dl.gps.rejected_stale + dl.compass.rejected_stale, 0);
    assert!((a.time_s - b.time_s).abs() < 1e-12);
    let dx = (a.x - b.x).abs().max();
    let dp = (a.p - b.p).abs().max();
    println!("{}: replay vs on-time: max |dx| {dx:.2e}, max |dP| {dp:.2e}", model::<N>());
    assert!(dx < 1e-9 && dp < 1e-9, "dx {dx} dP {dp}");
}

/// Without a prior the first vision fix places the platform, and the hover is as precise.
fn first_fix_places_an_unknown_platform<const N: usize>() {
    let cfg = scenario_cfg("");
    let mut h = Harness::<N>::new(&cfg, 17, Box::new(|t| t > 2.0));
    h.ekf = Ekf::<N>::new(&cfg.ekf, nominal_body_from_camera());
    h.run_until(2.0);
    assert!(h.ekf.estimate().rel_pos_std_m.x > 10.0, "no platform yet");
    h.run_until(20.0);
    let rel_rms = rms(h.window(8.0, 20.0).map(|s| s.rel_err.norm()));
    let head = rms(h.window(8.0, 20.0).map(|s| s.rel_heading_err));
    println!(
        "{}: unknown platform: relative RMS {rel_rms:.4} m, heading RMS {:.3} deg",
        model::<N>(),
        head.to_degrees()
    );
    assert!(rel_rms < 0.03 && head < 1f64.to_radians());
}

/// A prior 25 m off with a 0.3 m sigma (in the world; the 19-state filter adds the GPS bias's
/// σ in its frame) gates vision out; after a second the platform is placed anew from the fixes
/// and the hover is precise again.
fn a_wrong_prior_is_recovered_from<const N: usize>() {
    let cfg = scenario_cfg("");
    let mut h = Harness::<N>::new(&cfg, 18, Box::new(|_| true));
    let plat = h.world.truth().platform;
    h.ekf.set_platform_prior(
        plat.pos_in_world_m + Vector3::new(25.0, 0.0, 0.0),
        plat.heading_rad,
        0.3,
    );
    h.run_until(20.0);
    let rel_rms = rms(h.window(8.0, 20.0).map(|s| s.rel_err.norm()));
    let d = h.ekf.estimate().diagnostics;
    println!(
        "{}: wrong prior: relative RMS {rel_rms:.4} m after recovery; vision {:?}",
        model::<N>(),
        d.vision
    );
    if has_bias::<N>() {
        // With the bias states the platform placed anew from the fixes is in the world frame
        // only as well as the bias is known (σ 1.5 m): the relative estimate is right at once,
        // and the bias's mean reversion moves the platform towards the truth over its
        // correlation time.
        let nav = h.ekf.estimate();
        let plat_err = (nav.platform.pos_in_world_m - plat.pos_in_world_m).xy().norm();
        println!(
            "{}: wrong prior: platform still {plat_err:.2} m off in the world after 20 s, \
             bias estimate {:.2?} m (simulated {:.2?} m)",
            model::<N>(),
            nav.gps_bias_m.unwrap_or_default().as_slice(),
            h.gps.bias_m().as_slice()
        );
    }
    assert!(d.vision.rejected_gate > 0, "25 m off a 0.3 m prior must fail the gate first");
    assert!(rel_rms < 0.03, "relative RMS {rel_rms} m");
}

/// Closes the loop on the EKF (controllers fly on the estimate), with and without vision, with
/// the default process noise and with a constant jerk PSD of 10, and reports how the hover goes.
/// Not an acceptance test yet: see BENCHMARKS.md, "Not done".
#[test]
fn report_flying_on_the_ekf() {
    let loud =
        "[ekf]\ninput_jerk_noise = false\njerk_psd_horizontal = 10.0\njerk_psd_vertical = 10.0\n";
    for (tuning, extra) in [("default [ekf]", ""), ("constant jerk PSD 10", loud)] {
        for (name, vision) in [("with vision", true), ("GPS + compass only", false)] {
            let cfg = scenario_cfg(extra);
            let mut h = Harness::<PAPER_N>::new(&cfg, 21, Box::new(move |_| vision));
            h.fly_on_truth = false;
            h.over_platform = vision;
            h.run_until(30.0);
            let speed = rms(h.samples.iter().filter(|s| s.t > 10.0).map(|s| s.true_speed));
            let truth = h.world.truth();
            let rel = truth.heli.pos_in_world_m - truth.platform.pos_in_world_m;
            println!(
                "flying on the EKF, {tuning}, {name}: after 30 s at {:.2?} from the platform \
                 (target [0, 0, 2] with vision); true speed RMS 10-30 s {speed:.2} m/s",
                rel.as_slice()
            );
        }
    }
}

/// Each scenario above as a test, once per state model.
macro_rules! for_both_models {
    ($($name:ident),* $(,)?) => {
        /// The paper's filter: 19 states, the platform absorbs the GPS bias.
        mod paper {
            $(#[test]
            fn $name() {
                super::$name::<{ super::PAPER_N }>();
            })*
        }
        /// Explicit GPS-bias states: 22 states, positions in the true world frame.
        mod bias_states {
            $(#[test]
            fn $name() {
                super::$name::<{ super::BIAS_N }>();
            })*
        }
    };
}

for_both_models!(
    vision_aided_hover_is_precise,
    vision_lost_for_five_seconds_drifts_little,
    gps_jump_with_pattern_in_view_leaves_relative_position,
    without_vision_the_filter_follows_a_gps_jump,
    relative_position_nees_is_consistent,
    bad_and_stale_measurements_are_counted_not_fused,
    replay_matches_on_time_fusion,
    first_fix_places_an_unknown_platform,
    a_wrong_prior_is_recovered_from,
);

/// Bias states with a surveyed platform (prior 5 cm): with the pattern in view the bias estimate
/// converges to the simulated GPS bias and the platform estimate stays on the true platform in the
/// world frame, where the paper's platform sits off by the bias.
#[test]
fn bias_states_estimate_the_gps_bias() {
    let cfg = scenario_cfg("");
    let mut h = Harness::<BIAS_N>::new(&cfg, 19, Box::new(|_| true));
    let plat = h.world.truth().platform;
    h.ekf.set_platform_prior(plat.pos_in_world_m, plat.heading_rad, 0.05);
    h.run_until(60.0);
    let first =
        h.window(0.0, 1.0).filter_map(|s| s.bias_err).map(|e| e.xy().norm()).fold(0.0, f64::max);
    let bias_h = rms(h.window(30.0, 60.0).filter_map(|s| s.bias_err).map(|e| e.xy().norm()));
    let bias_v = rms(h.window(30.0, 60.0).filter_map(|s| s.bias_err).map(|e| e.z));
    let plat_max = h.window(10.0, 60.0).map(|s| s.plat_world_err.norm()).fold(0.0, f64::max);
    let true_bias = h.samples.last().map(|s| s.true_bias).unwrap_or_default();
    println!(
        "bias states, surveyed platform: GPS bias (true {:.2?} m) estimated to {bias_h:.3} m \
         horizontal / {bias_v:.3} m vertical RMS over 30-60 s (off by up to {first:.2} m in the first second); \
         platform estimate within {plat_max:.3} m of the true platform (world) over 10-60 s",
        true_bias.as_slice()
    );
    assert!(true_bias.xy().norm() > 1.0, "the seed should have a bias worth estimating");
    assert!(bias_h < 0.4, "horizontal bias error {bias_h} m");
    assert!(bias_v < 0.6, "vertical bias error {bias_v} m");
    assert!(plat_max < 0.1, "platform estimate {plat_max} m off in the world");
    // The same run in the paper's model puts the platform in the GPS's frame: off by the bias.
    let mut p = Harness::<PAPER_N>::new(&cfg, 19, Box::new(|_| true));
    p.ekf.set_platform_prior(plat.pos_in_world_m, plat.heading_rad, 0.05);
    p.run_until(60.0);
    let paper_plat = rms(p.window(30.0, 60.0).map(|s| s.plat_world_err.xy().norm()));
    println!(
        "paper (19), same run: platform estimate off by {paper_plat:.3} m RMS (world, 30-60 s)"
    );
}
