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
use super::disturbance::{DisturbanceConfig, DisturbanceObserver};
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
    /// The disturbance observer fed forward while the landing's gains fly.
    pub disturbance: DisturbanceConfig,
    pub yaw: YawConfig,
    pub assisted: AssistedConfig,
}

impl ControlConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        self.roll.validate(&format!("{s}.roll"))?;
        self.elevate.validate(&format!("{s}.elevate"))?;
        self.collective.validate(&format!("{s}.collective"))?;
        self.landing_horizontal.validate(&format!("{s}.landing_horizontal"))?;
        self.disturbance.validate(&format!("{s}.disturbance"))?;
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
    disturbance: DisturbanceObserver,
    /// The `(roll, elevate)` feed-forward in the sticks now. On engaging, the integrators hand
    /// over what it takes (and take it back on leaving), so the wind is not counted twice.
    disturbance_ff: (f64, f64),
    collective: Pid,
    yaw: YawConfig,
    /// Tilt per unit roll or elevate stick (the stabiliser's), for acceleration feed-forward.
    stick_tilt_rad: f64,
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
            disturbance: DisturbanceObserver::new(cfg.disturbance),
            disturbance_ff: (0.0, 0.0),
            collective: Pid::new(cfg.collective),
            yaw: cfg.yaw.clone(),
            stick_tilt_rad: cfg.disturbance.stick_tilt_deg.to_radians(),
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
        self.disturbance.reset();
        self.hand_over_feedforward((0.0, 0.0));
        let (roll, elevate) =
            if on { (self.landing_horizontal, self.landing_horizontal) } else { self.horizontal };
        self.roll.set_config(roll);
        self.elevate.set_config(elevate);
    }

    /// Moves the disturbance feed-forward to `ff`, the integrators giving up (or taking back) the
    /// same sticks: roll is the negated roll PID, elevate the elevate PID.
    fn hand_over_feedforward(&mut self, ff: (f64, f64)) {
        let (dr, de) = (ff.0 - self.disturbance_ff.0, ff.1 - self.disturbance_ff.1);
        if dr != 0.0 {
            self.roll.set_integral(self.roll.integral() + dr);
        }
        if de != 0.0 {
            self.elevate.set_integral(self.elevate.integral() - de);
        }
        self.disturbance_ff = ff;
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

    /// As [`LowLevel::update`], with the reference's acceleration (world, m/s²: a moving
    /// platform's) fed forward: the tilt that gives it horizontally, `atan(a/g)` as sticks
    /// through the stabiliser's `stick_tilt_deg` (forward: elevate; to the left: negative roll),
    /// and vertically the collective's share of the weight.
    pub fn update_with_accel_feedforward(
        &mut self,
        nav: &NavState,
        reference: &Reference,
        acc_in_world_mps2: nalgebra::Vector3<f64>,
        dt_s: f64,
    ) -> Sticks {
        const G: f64 = 9.81;
        let a_h = world_to_heading(acc_in_world_mps2.xy(), nav.euler_rad.z);
        let mut sticks = self.update_with_feedforward(nav, reference, 0.0, dt_s);
        if self.stick_tilt_rad > 0.0 {
            sticks.elevate += (a_h.x / G).atan() / self.stick_tilt_rad;
            sticks.roll -= (a_h.y / G).atan() / self.stick_tilt_rad;
        }
        // Collective 0 is hover and ±1 the limits; about one g either way (`collective_accel`).
        sticks.collective += acc_in_world_mps2.z / G;
        sticks.clamped()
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
        let ff = if self.landing_gains && self.disturbance.enabled() {
            let engaging = self.disturbance.accel_heading_mps2().is_none();
            let ff = self.disturbance.update(nav, dt_s);
            if engaging {
                // Bumpless: what the integrators held against the wind, the observer now holds
                // (before the PIDs run, so this very update already shares it out).
                self.hand_over_feedforward(ff);
            }
            self.disturbance_ff = ff;
            Some(ff)
        } else {
            None
        };
        let mut elevate = self.elevate.update(e_h.x, ev_h.x, dt_s);
        let mut roll = -self.roll.update(e_h.y, ev_h.y, dt_s);
        if let Some((roll_ff, elevate_ff)) = ff {
            roll += roll_ff;
            elevate += elevate_ff;
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::default_section;
    use nalgebra::Vector3;

    fn low(disturbance: bool) -> LowLevel {
        let mut cfg: ControlConfig = default_section("control");
        cfg.disturbance =
            DisturbanceConfig { enabled: disturbance, fraction: 1.0, ..cfg.disturbance };
        LowLevel::new(&cfg)
    }

    /// Holding 1 cm behind the reference, level, heading east, pushed by `push` m/s² forward.
    fn nav(push: f64) -> NavState {
        NavState {
            pos_in_world_m: Vector3::new(-0.01, 0.0, 1.0),
            acc_in_world_mps2: Vector3::new(push, 0.0, 0.0),
            ..NavState::default()
        }
    }

    #[test]
    fn a_platform_acceleration_is_fed_forward_as_the_tilt_that_gives_it() {
        // Heading north (yaw 90°): the platform accelerating north at 1 m/s² and west at 0.5 is
        // forward and to the left; level, on the reference, nothing else to answer.
        let reference = Reference::hold(Vector3::new(0.0, 0.0, 1.0), 0.0);
        let n = NavState {
            pos_in_world_m: Vector3::new(0.0, 0.0, 1.0),
            euler_rad: Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            ..NavState::default()
        };
        let (mut a, mut b) = (low(false), low(false));
        let acc = Vector3::new(-0.5, 1.0, 0.2);
        let with = a.update_with_accel_feedforward(&n, &reference, acc, 0.01);
        let without = b.update(&n, &reference, 0.01);
        let tilt = 20f64.to_radians();
        let want_elevate = (1.0f64 / 9.81).atan() / tilt;
        let want_roll = -(0.5f64 / 9.81).atan() / tilt;
        assert!((with.elevate - without.elevate - want_elevate).abs() < 1e-9, "{with:?}");
        assert!((with.roll - without.roll - want_roll).abs() < 1e-9, "{with:?}");
        assert!((with.collective - without.collective - 0.2 / 9.81).abs() < 1e-9);
        // Nothing to feed forward: the plain update, exactly.
        let (mut c, mut d) = (low(false), low(false));
        let zero = c.update_with_accel_feedforward(&n, &reference, Vector3::zeros(), 0.01);
        assert_eq!(zero, d.update(&n, &reference, 0.01));
    }

    #[test]
    fn the_observer_engages_without_a_bump_and_then_meets_a_push_before_the_error_grows() {
        let reference = Reference::hold(Vector3::new(0.0, 0.0, 1.0), 0.0);
        let (mut with, mut without) = (low(true), low(false));
        for l in [&mut with, &mut without] {
            // Winds the elevate integrator on the hold's gains, then switches to the landing's.
            for _ in 0..2000 {
                l.update(&nav(0.0), &reference, 0.01);
            }
            l.use_landing_gains(true);
        }
        // Engaging while tilted 3° nose down and not accelerating: the tilt holds against a
        // headwind, which the observer now cancels; the integrators hand it over, same sticks.
        let tilted = NavState { euler_rad: Vector3::new(0.0, 3f64.to_radians(), 0.0), ..nav(0.0) };
        let a = with.update(&tilted, &reference, 0.01);
        let b = without.update(&tilted, &reference, 0.01);
        assert!((a.elevate - b.elevate).abs() < 1e-12 && (a.roll - b.roll).abs() < 1e-12);
        assert!(
            with.disturbance_ff.1 > 0.1,
            "the observer holds the headwind: {:?}",
            with.disturbance_ff
        );
        // Now level and pushed forward at 1 m/s² (nothing in the tilt explains it): the observer
        // turns from the headwind's nose down to nose up over its time constant (0.3 s); the
        // PID alone has no new error to answer yet.
        let (ff0, a0, b0) = (with.disturbance_ff.1, a.elevate, b.elevate);
        let (mut a, mut b) = (a, b);
        for _ in 0..300 {
            a = with.update(&nav(1.0), &reference, 0.01);
            b = without.update(&nav(1.0), &reference, 0.01);
        }
        let want = -(1.0f64 / 9.81).atan() / 20f64.to_radians() - ff0;
        let got = (a.elevate - a0) - (b.elevate - b0);
        assert!((got - want).abs() < 0.01, "{got} against {want}");
    }
}
