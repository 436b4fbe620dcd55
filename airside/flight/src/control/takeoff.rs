//! Autonomous take-off, which the paper left to the safety pilot: spool the rotor up open-loop,
//! climb through the ground effect with its lift fed forward, then settle at the target height
//! before handing over to an assisted hold.
//!
//! Frames: world ENU; heights are of the centre of mass above the surface the helicopter stood on.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::Sticks;
use crate::config::{ConfigError, check};
use crate::fusion::NavState;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TakeoffConfig {
    /// Seconds to ramp the collective from idle to `spool_collective`.
    pub spool_up_s: f64,
    /// Collective at the end of the spool-up: just under lift-off in ground effect.
    pub spool_collective: f64,
    /// Climb rate of the shaped reference.
    pub climb_mps: f64,
    /// Within this radius of the target and slower than `settle_speed_mps` for `settle_s`, the
    /// take-off is done.
    pub settle_radius_m: f64,
    pub settle_speed_mps: f64,
    pub settle_s: f64,
    /// Highest take-off a command may ask for.
    pub max_height_m: f64,
}

impl TakeoffConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "spool_up_s", self.spool_up_s, 0.1, 30.0)?;
        check::in_range(s, "spool_collective", self.spool_collective, -1.0, 0.5)?;
        check::in_range(s, "climb_mps", self.climb_mps, 0.1, 5.0)?;
        check::positive(s, "settle_radius_m", self.settle_radius_m)?;
        check::positive(s, "settle_speed_mps", self.settle_speed_mps)?;
        check::non_negative(s, "settle_s", self.settle_s)?;
        check::in_range(s, "max_height_m", self.max_height_m, 0.5, 500.0)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TakeoffPhase {
    SpoolUp,
    Climb,
    Settle,
    Done,
}

/// What the take-off asks of the helicopter this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TakeoffOutput {
    /// Open loop: these sticks, straight to the stabiliser.
    Open(Sticks),
    /// Hand over to the low level: the collective integrator starts at `collective_preset`.
    StartClimb { collective_preset: f64 },
    /// Closed loop toward the target.
    Fly { target_in_world_m: Vector3<f64>, max_climb_mps: f64 },
    /// Settled at the target: hold there.
    Done { target_in_world_m: Vector3<f64> },
}

#[derive(Debug, Clone)]
pub struct Takeoff {
    cfg: TakeoffConfig,
    phase: TakeoffPhase,
    started_s: f64,
    target: Vector3<f64>,
    height_m: f64,
    settled_for_s: f64,
    last_s: f64,
}

impl Takeoff {
    /// A take-off from `ground_pos` (the centre of mass standing on the surface) to `height_m`
    /// above it.
    pub fn new(cfg: &TakeoffConfig, ground_pos: Vector3<f64>, height_m: f64, now_s: f64) -> Self {
        Self {
            cfg: cfg.clone(),
            phase: TakeoffPhase::SpoolUp,
            started_s: now_s,
            target: ground_pos + Vector3::new(0.0, 0.0, height_m),
            height_m,
            settled_for_s: 0.0,
            last_s: now_s,
        }
    }

    pub fn phase(&self) -> TakeoffPhase {
        self.phase
    }

    pub fn target(&self) -> Vector3<f64> {
        self.target
    }

    pub fn update(&mut self, nav: &NavState, now_s: f64) -> TakeoffOutput {
        let dt = (now_s - self.last_s).max(0.0);
        self.last_s = now_s;
        let c = &self.cfg;
        match self.phase {
            TakeoffPhase::SpoolUp => {
                let f = ((now_s - self.started_s) / c.spool_up_s).clamp(0.0, 1.0);
                if f >= 1.0 {
                    // The ground as the estimate has it after the spool-up, not at the command:
                    // a GPS-only estimate is still settling on its first fixes then.
                    if nav.pos_in_world_m.iter().all(|v| v.is_finite()) {
                        self.target = nav.pos_in_world_m + Vector3::new(0.0, 0.0, self.height_m);
                    }
                    self.phase = TakeoffPhase::Climb;
                    return TakeoffOutput::StartClimb { collective_preset: c.spool_collective };
                }
                let collective = -1.0 + f * (c.spool_collective + 1.0);
                TakeoffOutput::Open(Sticks { collective, ..Sticks::CENTRED })
            }
            TakeoffPhase::Climb | TakeoffPhase::Settle => {
                let err = (nav.pos_in_world_m - self.target).norm();
                let slow = nav.vel_in_world_mps.norm() < c.settle_speed_mps;
                if err < c.settle_radius_m && slow {
                    self.phase = TakeoffPhase::Settle;
                    self.settled_for_s += dt;
                } else {
                    self.settled_for_s = 0.0;
                }
                if self.phase == TakeoffPhase::Settle && self.settled_for_s >= c.settle_s {
                    self.phase = TakeoffPhase::Done;
                    return TakeoffOutput::Done { target_in_world_m: self.target };
                }
                TakeoffOutput::Fly { target_in_world_m: self.target, max_climb_mps: c.climb_mps }
            }
            TakeoffPhase::Done => TakeoffOutput::Done { target_in_world_m: self.target },
        }
    }
}
