//! The go-around of the final push (`[landing.go_around]`, beyond Algorithm 2): its
//! configuration, the look back that decides it (the distance to the centre now and predicted
//! at touchdown, or no vision fix for too long, above the decision height; over a moving deck
//! the distance alone, on down to the wave-off height), and the events it leaves. What a go-around does to the landing (climb back to the last step's height, or hold
//! once they have run out) is the state machine's (`machine`).
//!
//! Frames: heights above the estimated platform; horizontal offsets and velocities in the world
//! frame (ENU).

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, check};

/// The go-around of the final push.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoAroundConfig {
    /// Off: the paper's final push, committed from the last step down.
    pub enabled: bool,
    /// Estimated height of the centre of mass above the platform below which the landing
    /// commits; not below `flare_height_m`, where the camera no longer reads the pattern.
    pub decision_height_m: f64,
    /// Largest horizontal distance to the centre, now or predicted at touchdown, that keeps
    /// the skids on the board with room for what the estimate and the last drift add.
    pub margin_m: f64,
    /// The prediction carries the present horizontal velocity on for the time to touchdown at
    /// the final descent speed, but never longer than this (a noisy velocity extrapolated far
    /// would turn back landings that were fine).
    pub predict_max_s: f64,
    /// Go around too when no vision fix has been fused for this long above the decision height:
    /// a gust the filter's stick model does not expect moves the helicopter, the fixes that see
    /// it fail the filter's gate, and the estimate no longer sees the drift.
    pub vision_timeout_s: f64,
    /// Go-arounds before the landing holds at the last step's height and reports.
    pub max_attempts: u32,
    /// Descent speed below the decision height: the committed part, kept short.
    pub commit_descent_mps: f64,
    /// Over a moving deck the committed part still goes around on the distance (now or
    /// predicted), down to this estimated height of the centre of mass and until ground
    /// contact: the wake's gusts there blew a helicopter that had stalled in ground effect 0.4 m
    /// off the centre, a skid over the edge. Not the vision timeout: the camera is blind there.
    pub moving_wave_off_height_m: f64,
}

impl GoAroundConfig {
    pub fn validate(&self, s: &str, flare_height_m: f64) -> Result<(), ConfigError> {
        check::in_range(s, "decision_height_m", self.decision_height_m, 0.0, 5.0)?;
        check::rule(
            !self.enabled || self.decision_height_m >= flare_height_m,
            s,
            "decision_height_m",
            self.decision_height_m,
            "must not be below landing.flare_height_m (the camera is blind there)",
        )?;
        check::in_range(s, "margin_m", self.margin_m, 0.01, 5.0)?;
        check::in_range(s, "predict_max_s", self.predict_max_s, 0.0, 10.0)?;
        check::in_range(s, "vision_timeout_s", self.vision_timeout_s, 0.01, 10.0)?;
        check::rule(
            self.max_attempts <= 20,
            s,
            "max_attempts",
            self.max_attempts,
            "must be at most 20",
        )?;
        check::in_range(s, "commit_descent_mps", self.commit_descent_mps, 0.05, 3.0)?;
        check::in_range(s, "moving_wave_off_height_m", self.moving_wave_off_height_m, 0.0, 5.0)?;
        check::rule(
            self.moving_wave_off_height_m <= self.decision_height_m,
            s,
            "moving_wave_off_height_m",
            self.moving_wave_off_height_m,
            "must not be above decision_height_m",
        )
    }
}

/// What the go-around sees of the final push, one tick.
#[derive(Debug, Clone, Copy)]
pub(super) struct FinalPush {
    /// Estimated height of the centre of mass above the platform; the horizontal distance to the
    /// platform's centre, the offset from it and the velocity (world frame).
    pub(super) h_m: f64,
    pub(super) d_m: f64,
    pub(super) rel_xy_m: Vector2<f64>,
    pub(super) vel_xy_mps: Vector2<f64>,
    /// Time to the landed height at the final descent speed (before `predict_max_s` caps it).
    pub(super) to_go_s: f64,
    /// Whether the flare has latched.
    pub(super) flare: bool,
    /// Over a moving deck (the rendezvous's test), and whether ground contact has latched.
    pub(super) moving: bool,
    pub(super) contact: bool,
}

/// The go-around's look at the final push.
#[derive(Debug, Clone, Copy)]
pub(super) struct Look {
    /// The horizontal distance predicted at touchdown.
    pub(super) predicted_d_m: f64,
    /// Why to go around now, if it should.
    pub(super) reason: Option<GoAroundReason>,
}

impl GoAroundConfig {
    /// The look back at the final push, given the time of the last fused vision fix; `None`
    /// when the go-around does not look: off, at or below the decision height (committed), or
    /// once the flare has latched (the height then runs on GPS and may wander back above the
    /// decision height with the skids already near the board). Over a moving deck the committed
    /// part looks at the distance alone, down to `moving_wave_off_height_m` and until ground
    /// contact.
    pub(super) fn look(
        &self,
        push: &FinalPush,
        last_vision_s: Option<f64>,
        now_s: f64,
    ) -> Option<Look> {
        let committed = push.h_m <= self.decision_height_m || push.flare;
        let wave_off = push.moving && !push.contact && push.h_m > self.moving_wave_off_height_m;
        if !self.enabled || (committed && !wave_off) {
            return None;
        }
        let to_go_s = push.to_go_s.min(self.predict_max_s);
        let predicted = (push.rel_xy_m + push.vel_xy_mps * to_go_s).norm();
        let blind =
            !committed && !last_vision_s.is_some_and(|t| now_s - t <= self.vision_timeout_s);
        let reason = if push.d_m.max(predicted) > self.margin_m {
            Some(GoAroundReason::Distance)
        } else if blind {
            Some(GoAroundReason::VisionLost)
        } else {
            None
        };
        Some(Look { predicted_d_m: predicted, reason })
    }
}

/// Why a go-around was flown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GoAroundReason {
    /// The distance, now or predicted at touchdown, passed the margin.
    Distance,
    /// No vision fix was fused for `vision_timeout_s`.
    VisionLost,
}

/// A go-around that was flown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GoAroundEvent {
    pub time_s: f64,
    pub reason: GoAroundReason,
    /// Estimated height above the platform and horizontal distance to it, now and predicted
    /// at touchdown, when it was decided.
    pub h_m: f64,
    pub d_m: f64,
    pub predicted_d_m: f64,
}
