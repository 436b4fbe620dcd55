//! The low-level controller (paper, Section III): anti-windup PIDs for roll, elevate and
//! collective and a customised P controller for heading, taking the helicopter to a reference
//! position and heading.
//!
//! The horizontal position error is taken into the heading frame (x along the helicopter's
//! heading, y to its left): elevate acts on the forward error, roll on the lateral error. The
//! derivative term is the velocity error, so a moving reference feeds its velocity forward.

use nalgebra::Vector2;
use serde::Deserialize;

use super::assisted::AssistedConfig;
use super::pid::{Pid, PidConfig};
use super::{Reference, Sticks};
use crate::config::{ConfigError, check};
use crate::frames::{world_to_heading, wrap_pi};
use crate::fusion::NavState;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YawConfig {
    /// Yaw stick per radian of heading error.
    pub kp: f64,
    /// Largest yaw stick the controller gives.
    pub output_limit: f64,
    /// Heading errors below this are left alone, so compass noise does not chatter the tail.
    pub deadband_deg: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Lateral position to roll stick.
    pub roll: PidConfig,
    /// Forward position to elevate stick.
    pub elevate: PidConfig,
    /// Height to collective stick.
    pub collective: PidConfig,
    /// Roll and elevate while landing (a gain schedule): firmer than `roll` and `elevate`,
    /// which go-tos and holds fly with, because gust drift in the final metre is most of the
    /// touchdown error.
    pub landing_horizontal: PidConfig,
    pub yaw: YawConfig,
    pub assisted: AssistedConfig,
}

impl ControlConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        self.roll.validate(&format!("{s}.roll"))?;
        self.elevate.validate(&format!("{s}.elevate"))?;
        self.collective.validate(&format!("{s}.collective"))?;
        self.landing_horizontal.validate(&format!("{s}.landing_horizontal"))?;
        let y = format!("{s}.yaw");
        check::non_negative(&y, "kp", self.yaw.kp)?;
        check::in_range(&y, "output_limit", self.yaw.output_limit, 0.0, 1.0)?;
        check::in_range(&y, "deadband_deg", self.yaw.deadband_deg, 0.0, 30.0)?;
        self.assisted.validate(&format!("{s}.assisted"))
    }
}

/// What the low-level controller did on its last update, for telemetry and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LowLevelDebug {
    /// Position error in the heading frame: forward, left, up.
    pub error_heading_frame_m: [f64; 3],
    pub yaw_error_rad: f64,
    pub collective_integral: f64,
}

#[derive(Debug, Clone)]
pub struct LowLevel {
    roll: Pid,
    elevate: Pid,
    /// The horizontal gains of holds and go-tos, of landings, and which are flown now.
    horizontal: (PidConfig, PidConfig),
    landing_horizontal: PidConfig,
    landing_gains: bool,
    collective: Pid,
    yaw: YawConfig,
    debug: LowLevelDebug,
}

impl LowLevel {
    pub fn new(cfg: &ControlConfig) -> Self {
        Self {
            roll: Pid::new(cfg.roll),
            elevate: Pid::new(cfg.elevate),
            horizontal: (cfg.roll, cfg.elevate),
            landing_horizontal: cfg.landing_horizontal,
            landing_gains: false,
            collective: Pid::new(cfg.collective),
            yaw: cfg.yaw.clone(),
            debug: LowLevelDebug::default(),
        }
    }

    pub fn reset(&mut self) {
        self.roll.reset();
        self.elevate.reset();
        self.collective.reset();
    }

    /// Flies roll and elevate on the landing's gains (`true`) or on the others.
    pub fn use_landing_gains(&mut self, on: bool) {
        if on == self.landing_gains {
            return;
        }
        self.landing_gains = on;
        let (roll, elevate) =
            if on { (self.landing_horizontal, self.landing_horizontal) } else { self.horizontal };
        self.roll.set_config(roll);
        self.elevate.set_config(elevate);
    }

    /// Roll and elevate sticks of the horizontal integrators alone: the trim they hold against
    /// the mean wind, without the position and velocity terms.
    pub fn horizontal_trim(&self) -> (f64, f64) {
        (-self.roll.integral(), self.elevate.integral())
    }

    pub fn debug(&self) -> &LowLevelDebug {
        &self.debug
    }

    /// Presets the collective integrator (bumpless hand-over from an open-loop spool-up).
    pub fn preset_collective(&mut self, collective: f64) {
        self.collective.set_integral(collective);
    }

    /// Sticks that take the helicopter from `nav` towards `reference`.
    pub fn update(&mut self, nav: &NavState, reference: &Reference, dt_s: f64) -> Sticks {
        self.update_with_feedforward(nav, reference, 0.0, dt_s)
    }

    /// As [`LowLevel::update`], with a collective feed-forward added to the PID (the lift the
    /// ground effect gives, during take-off).
    pub fn update_with_feedforward(
        &mut self,
        nav: &NavState,
        reference: &Reference,
        collective_ff: f64,
        dt_s: f64,
    ) -> Sticks {
        let yaw = nav.euler_rad.z;
        let e = reference.pos_in_world_m - nav.pos_in_world_m;
        let ev = reference.vel_in_world_mps - nav.vel_in_world_mps;
        let e_h = world_to_heading(Vector2::new(e.x, e.y), yaw);
        let ev_h = world_to_heading(Vector2::new(ev.x, ev.y), yaw);

        // Nose down (elevate > 0) accelerates forward; banking right (roll > 0) moves right, so
        // an error to the left asks for negative roll.
        let elevate = self.elevate.update(e_h.x, ev_h.x, dt_s);
        let roll = -self.roll.update(e_h.y, ev_h.y, dt_s);
        let collective = self.collective.update(e.z, ev.z, dt_s) + collective_ff;

        let mut yaw_err = wrap_pi(reference.yaw_rad - yaw);
        if yaw_err.abs() < self.yaw.deadband_deg.to_radians() {
            yaw_err = 0.0;
        }
        let yaw_stick =
            (self.yaw.kp * yaw_err).clamp(-self.yaw.output_limit, self.yaw.output_limit);

        self.debug = LowLevelDebug {
            error_heading_frame_m: [e_h.x, e_h.y, e.z],
            yaw_error_rad: yaw_err,
            collective_integral: self.collective.integral(),
        };
        Sticks { roll, elevate, collective, yaw: yaw_stick }.clamped()
    }
}
