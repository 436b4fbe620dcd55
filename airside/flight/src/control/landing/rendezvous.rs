//! The rendezvous with a moving platform (`[landing.rendezvous]`, beyond Algorithm 2, which
//! assumed a platform that stands): before the steps, fly to a point behind and above the
//! platform, match its velocity there, then approach it and look for the pattern; and, at any
//! time in the air, abort when the platform brakes or turns harder than the helicopter can
//! follow: climb away behind it, wait for it to drive calmly again, and retry, a configured
//! number of times, then hold and report. Active only while the estimate has the platform
//! moving (`[ekf] platform_motion = "moving"`); a still platform's landing is the paper's.
//!
//! Frames: world ENU; "behind" is against the platform's estimated horizontal velocity (its
//! heading when it is slower than `min_speed_mps`); heights above the estimated platform.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, check};
use crate::fusion::PlatformEstimate;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RendezvousConfig {
    /// Off: Algorithm 2 from the start even over a moving platform.
    pub enabled: bool,
    /// The platform counts as moving above this horizontal speed (estimated).
    pub min_speed_mps: f64,
    /// The rendezvous point: this far behind the platform and this high above its deck.
    pub behind_m: f64,
    pub above_m: f64,
    /// The shaped reference's horizontal speed over the deck while closing on the point (and
    /// dropping back on an abort): the steps' `max_speed_mps` took half a minute to close 25 m.
    pub approach_speed_mps: f64,
    /// Matched: within this of the point, at a horizontal speed over the deck below this, for
    /// this long.
    pub match_distance_m: f64,
    pub match_speed_mps: f64,
    pub match_hold_s: f64,
    /// What the helicopter can follow: the platform's horizontal acceleration and turn rate
    /// (estimated) beyond these abort the landing.
    pub max_platform_accel_mps2: f64,
    pub max_turn_rate_dps: f64,
    /// From this estimated speed up the turn rate is the course's, from the platform's velocity
    /// and acceleration (a road vehicle does not slide), which its broadcast observes; below it
    /// the heading rate's state, which only vision observes: out of view it kept the last
    /// value it had, 12.9 deg/s, and held a landing in the abort for three minutes behind a
    /// truck driving straight.
    pub course_rate_above_mps: f64,
    /// ...for this long without a break (an estimate's single spike is not a braking truck).
    pub abort_after_s: f64,
    /// The abort climbs this much above where the landing was (at least to `above_m`) and
    /// drops back this far behind the platform...
    pub abort_climb_m: f64,
    pub abort_behind_m: f64,
    /// ...and waits until the platform has been followable for this long before retrying.
    pub calm_s: f64,
    /// Retries after an abort; one more abort holds and reports.
    pub max_retries: u32,
}

impl RendezvousConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "min_speed_mps", self.min_speed_mps, 0.05, 10.0)?;
        check::in_range(s, "behind_m", self.behind_m, 0.0, 50.0)?;
        check::in_range(s, "above_m", self.above_m, 1.0, 50.0)?;
        check::in_range(s, "approach_speed_mps", self.approach_speed_mps, 0.1, 15.0)?;
        check::in_range(s, "match_distance_m", self.match_distance_m, 0.05, 20.0)?;
        check::in_range(s, "match_speed_mps", self.match_speed_mps, 0.01, 5.0)?;
        check::in_range(s, "match_hold_s", self.match_hold_s, 0.0, 60.0)?;
        check::in_range(s, "max_platform_accel_mps2", self.max_platform_accel_mps2, 0.1, 20.0)?;
        check::in_range(s, "max_turn_rate_dps", self.max_turn_rate_dps, 0.1, 180.0)?;
        check::in_range(s, "course_rate_above_mps", self.course_rate_above_mps, 0.5, 100.0)?;
        check::in_range(s, "abort_after_s", self.abort_after_s, 0.0, 10.0)?;
        check::in_range(s, "abort_climb_m", self.abort_climb_m, 0.0, 50.0)?;
        check::in_range(s, "abort_behind_m", self.abort_behind_m, 0.0, 100.0)?;
        check::in_range(s, "calm_s", self.calm_s, 0.0, 60.0)?;
        check::rule(
            self.max_retries <= 20,
            s,
            "max_retries",
            self.max_retries,
            "must be at most 20",
        )
    }

    /// Whether the platform moves, as far as the rendezvous cares.
    pub fn moving(&self, p: &PlatformEstimate) -> bool {
        self.enabled && p.vel_in_world_mps.xy().norm() >= self.min_speed_mps
    }

    /// Why the helicopter cannot follow the platform now, if it cannot.
    pub fn beyond_following(&self, p: &PlatformEstimate) -> Option<AbortReason> {
        if !self.enabled {
            return None;
        }
        if p.acc_in_world_mps2.xy().norm() > self.max_platform_accel_mps2 {
            return Some(AbortReason::Acceleration);
        }
        if self.turn_rate_radps(p).abs() > self.max_turn_rate_dps.to_radians() {
            return Some(AbortReason::TurnRate);
        }
        None
    }

    /// The platform's turn rate as the abort judges it (see `course_rate_above_mps`).
    pub fn turn_rate_radps(&self, p: &PlatformEstimate) -> f64 {
        let (v, a) = (p.vel_in_world_mps.xy(), p.acc_in_world_mps2.xy());
        let speed2 = v.norm_squared();
        if speed2 >= self.course_rate_above_mps.powi(2) {
            (v.x * a.y - v.y * a.x) / speed2
        } else {
            p.yaw_rate_radps
        }
    }
}

/// The horizontal unit vector pointing backwards from the platform: against its velocity, or
/// against its heading when it (nearly) stands.
pub fn backwards(p: &PlatformEstimate, min_speed_mps: f64) -> Vector2<f64> {
    let v = p.vel_in_world_mps.xy();
    let n = v.norm();
    if n >= min_speed_mps.max(1e-6) {
        -v / n
    } else {
        -Vector2::new(p.heading_rad.cos(), p.heading_rad.sin())
    }
}

/// The point `behind_m` behind the platform and `above_m` above its deck (world).
pub fn behind_point(
    p: &PlatformEstimate,
    behind_m: f64,
    above_m: f64,
    min_speed_mps: f64,
) -> Vector3<f64> {
    let b = backwards(p, min_speed_mps) * behind_m;
    p.pos_in_world_m + Vector3::new(b.x, b.y, above_m)
}

/// Why a landing over a moving platform aborted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AbortReason {
    /// The platform braked or accelerated harder than `max_platform_accel_mps2`.
    Acceleration,
    /// It turned faster than `max_turn_rate_dps`.
    TurnRate,
}

/// An abort, for the reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AbortEvent {
    pub time_s: f64,
    pub reason: AbortReason,
    /// Height above the platform and distance to it then.
    pub h_m: f64,
    pub d_m: f64,
}
