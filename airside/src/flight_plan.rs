//! Headless assisted flights scored on the truth: what `airside fly` runs and what the world's
//! acceptance tests measure.
//!
//! A plan is a sequence of go-tos: the next one is given once the helicopter is within 0.2 m of
//! the current target, slower than 0.2 m/s. Hover errors are taken against the target once it has
//! been held for [`SETTLE_S`] seconds, so the RMS measures holding, not travelling. World frame.
//! Arrival is judged on the estimate (what the vehicle knows); the errors are scored on the truth.
//! With `[sim] estimator = "ekf"` and no vision the hover errors include the GPS bias.

use nalgebra::Vector3;
use serde::Serialize;

use crate::config::AirsideConfig;
use crate::control::assisted::GoTo;
use crate::frames::tilt_of;
use crate::runtime::Vehicle;
use crate::sim::EstimatorKind;

/// Seconds a target must have been reached before hover errors count.
pub const SETTLE_S: f64 = 5.0;

#[derive(Debug, Clone)]
pub struct FlightPlan {
    /// Targets in the world frame, each with an optional heading (radians).
    pub gotos: Vec<(Vector3<f64>, Option<f64>)>,
    pub duration_s: f64,
}

/// The summary `airside fly --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct FlySummary {
    pub seed: u64,
    pub duration_s: f64,
    /// Distance from the last target at the end.
    pub final_error_m: f64,
    pub hover_rms_horizontal_m: f64,
    pub hover_rms_vertical_m: f64,
    pub max_tilt_deg: f64,
    /// What the controllers flew on (`[sim] estimator`).
    pub estimator: EstimatorKind,
    /// RMS of the horizontal estimation error (estimate − truth) over the flight; with the EKF
    /// and no vision this is the GPS bias.
    pub estimate_rms_horizontal_m: f64,
    /// Whether every go-to was accepted and the last one reached (by the estimate) within the
    /// duration.
    pub plan_completed: bool,
}

/// Flies the plan and scores it.
pub fn fly(cfg: &AirsideConfig, seed: u64, plan: &FlightPlan) -> FlySummary {
    let mut v = Vehicle::new(cfg, seed);
    let mut pending = plan.gotos.iter();
    let mut reached_at: Option<f64> = None;
    let (mut sum_h, mut sum_v, mut n) = (0.0, 0.0, 0u64);
    let (mut sum_est, mut n_est) = (0.0, 0u64);
    let mut max_tilt: f64 = 0.0;
    let issue_next = |v: &mut Vehicle, g: Option<&(Vector3<f64>, Option<f64>)>| -> bool {
        match g {
            Some((p, yaw)) => {
                let yaw = yaw.unwrap_or(v.target().yaw_rad);
                // A refused go-to (on the ground, pilot in manual) ends the plan.
                v.go_to(GoTo { pos_in_world_m: *p, yaw_rad: yaw }).is_ok()
            }
            None => false,
        }
    };
    let first = pending.next();
    let mut travelling = issue_next(&mut v, first);
    let mut refused = first.is_some() && !travelling;
    if !travelling {
        reached_at = Some(0.0);
    }
    let steps = (plan.duration_s / v.world().dt_s()).round() as u64;
    for _ in 0..steps {
        v.step();
        // Scored on the truth and the estimate: the events only must not pile up.
        v.drain_events();
        let t = v.time_s();
        let truth = v.truth();
        max_tilt = max_tilt.max(tilt_of(&truth.heli.world_from_body));
        let err = truth.heli.pos_in_world_m - v.target().pos_in_world_m;
        // The next go-to is given when the vehicle believes it has arrived, as an operator
        // watching the estimate would (the same numbers as the truth with `estimator = "truth"`).
        let nav = v.estimate();
        let est_err = nav.pos_in_world_m - v.target().pos_in_world_m;
        let est_pos_err = nav.pos_in_world_m - truth.heli.pos_in_world_m;
        sum_est += est_pos_err.x * est_pos_err.x + est_pos_err.y * est_pos_err.y;
        n_est += 1;
        if travelling && est_err.norm() < 0.2 && nav.vel_in_world_mps.norm() < 0.2 {
            let next = pending.next();
            travelling = issue_next(&mut v, next);
            refused |= next.is_some() && !travelling;
            reached_at = if travelling { None } else { Some(t) };
        }
        if let Some(t0) = reached_at
            && t - t0 >= SETTLE_S
        {
            sum_h += err.x * err.x + err.y * err.y;
            sum_v += err.z * err.z;
            n += 1;
        }
    }
    let final_err = (v.truth().heli.pos_in_world_m - v.target().pos_in_world_m).norm();
    let rms = |s: f64| if n > 0 { (s / n as f64).sqrt() } else { f64::NAN };
    FlySummary {
        seed,
        duration_s: v.time_s(),
        final_error_m: final_err,
        hover_rms_horizontal_m: rms(sum_h),
        hover_rms_vertical_m: rms(sum_v),
        max_tilt_deg: max_tilt.to_degrees(),
        estimator: v.estimator_kind(),
        estimate_rms_horizontal_m: if n_est > 0 {
            (sum_est / n_est as f64).sqrt()
        } else {
            f64::NAN
        },
        plan_completed: !travelling && !refused,
    }
}
