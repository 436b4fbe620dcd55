//! What the autopilot can be told, and the safety pilot's switch: each command checked against
//! the mode and the authority (refused with a [`CommandError`] that says why), the pilot's
//! sticks taken over at once and centred when they go stale. Each command comes with the time
//! it is given at.
//!
//! Frames: world ENU.

use super::*;
use crate::control::landing::Landing;

/// Why the mode changed when the safety pilot's switch went to manual.
const MANUAL_REASON: &str = "the safety pilot took control";

impl Autopilot {
    pub(super) fn autonomous(&self) -> Result<(), CommandError> {
        match self.authority {
            Authority::Autonomous => Ok(()),
            Authority::Manual => Err(CommandError::ManualControl),
        }
    }

    pub(super) fn airborne(&self) -> Result<(), CommandError> {
        self.autonomous()?;
        if self.mode == Mode::Idle { Err(CommandError::OnGround) } else { Ok(()) }
    }

    /// Replaces the landing and take-off configuration (the caller validated it, as the TOML
    /// configuration is): the next landing and take-off start from it, and the checks of the
    /// commands use it from now on; a landing or take-off under way keeps the values it
    /// started with.
    pub fn set_landing_takeoff_config(&mut self, landing: LandingConfig, takeoff: TakeoffConfig) {
        self.landing_cfg = landing;
        self.takeoff_cfg = takeoff;
    }

    /// Assisted mode: fly to `target` and hold there.
    pub fn go_to(&mut self, target: GoTo, now_s: f64) -> Result<(), CommandError> {
        self.time_s = now_s;
        if !(target.pos_in_world_m.iter().all(|x| x.is_finite()) && target.yaw_rad.is_finite()) {
            return Err(CommandError::Invalid("go-to position and heading must be finite".into()));
        }
        self.airborne()?;
        self.enter_assisted();
        self.assisted.go_to(target);
        self.commanded = true;
        Ok(())
    }

    /// Assisted hold where the helicopter is now (by the estimate).
    pub fn hold(&mut self, now_s: f64) -> Result<(), CommandError> {
        self.time_s = now_s;
        self.airborne()?;
        self.hold_here();
        Ok(())
    }

    pub(super) fn hold_here(&mut self) {
        let nav = self.nav.estimate();
        self.enter_assisted();
        self.assisted.restart_from(nav.pos_in_world_m, nav.vel_in_world_mps);
        self.assisted.go_to(GoTo { pos_in_world_m: nav.pos_in_world_m, yaw_rad: nav.euler_rad.z });
    }

    /// The approximate platform position given before the flight: the estimator starts its
    /// platform states there.
    pub fn set_platform_prior(
        &mut self,
        pos_in_world_m: Vector3<f64>,
        heading_rad: f64,
    ) -> Result<(), CommandError> {
        if !(pos_in_world_m.iter().all(|x| x.is_finite()) && heading_rad.is_finite()) {
            return Err(CommandError::Invalid(
                "platform position and heading must be finite".into(),
            ));
        }
        self.nav.set_platform_prior(pos_in_world_m, heading_rad, self.landing_cfg.prior_sigma_m);
        Ok(())
    }

    /// Landing mode: Algorithm 2 from where the helicopter is. Refused without a platform
    /// estimate: the landing would search around a placeholder.
    pub fn land(&mut self, now_s: f64) -> Result<(), CommandError> {
        self.time_s = now_s;
        self.airborne()?;
        if self.landing.is_some() {
            return Ok(());
        }
        if !self.nav.platform_known() {
            return Err(CommandError::NoPlatform);
        }
        let mut shaper = ReferenceShaper::new(
            &AssistedConfig {
                max_speed_mps: self.landing_cfg.max_speed_mps,
                max_accel_mps2: self.landing_cfg.max_accel_mps2,
                max_descent_mps: self.landing_cfg.step_descent_mps,
                ..self.assisted_cfg.clone()
            },
            self.reference.pos_in_world_m,
        );
        let platform = self.nav.estimate().platform;
        // The shaper works relative to the platform: its velocity is over the deck.
        let vel = if control::platform_moves(&platform) {
            self.reference.vel_in_world_mps - platform.vel_in_world_mps
        } else {
            self.reference.vel_in_world_mps
        };
        shaper.reset(self.reference.pos_in_world_m - platform.pos_in_world_m, vel);
        let now = self.time_s;
        self.takeoff = None;
        self.landing = Some(ActiveLanding {
            landing: Landing::new(&self.landing_cfg, now),
            shaper,
            yaw_rad: self.reference.yaw_rad,
            last: None,
        });
        self.set_mode(Mode::Landing);
        Ok(())
    }

    /// Abort a landing: climb back to the safe height above the platform, then hold.
    pub fn abort(&mut self, now_s: f64) -> Result<(), CommandError> {
        self.time_s = now_s;
        self.autonomous()?;
        if self.landing.is_none() {
            return Err(CommandError::NotLanding);
        }
        let nav = self.nav.estimate();
        let safe_z = nav.platform.pos_in_world_m.z + self.landing_cfg.abort_height_m;
        self.end_landing(LandingEndKind::Aborted, "aborted: climbing back to hold".into());
        self.enter_assisted();
        let p = nav.pos_in_world_m;
        self.assisted.go_to(GoTo {
            pos_in_world_m: Vector3::new(p.x, p.y, safe_z.max(p.z)),
            yaw_rad: self.reference.yaw_rad,
        });
        Ok(())
    }

    /// Autonomous take-off from the ground to `height_m` above it.
    pub fn take_off(&mut self, height_m: f64, now_s: f64) -> Result<(), CommandError> {
        self.time_s = now_s;
        // A bad height is refused as such whatever the mode.
        if !(height_m.is_finite() && height_m >= 0.5 && height_m <= self.takeoff_cfg.max_height_m) {
            return Err(CommandError::Invalid(format!(
                "take-off height {height_m} m: must be within [0.5, {}] m",
                self.takeoff_cfg.max_height_m
            )));
        }
        self.autonomous()?;
        if self.mode != Mode::Idle {
            return Err(CommandError::Airborne);
        }
        let nav = self.nav.estimate();
        let now = self.time_s;
        let t = Takeoff::new(&self.takeoff_cfg, nav.pos_in_world_m, height_m, now);
        let shaper = ReferenceShaper::new(
            &AssistedConfig {
                max_climb_mps: self.takeoff_cfg.climb_mps,
                ..self.assisted_cfg.clone()
            },
            nav.pos_in_world_m,
        );
        self.reference = Reference::hold(nav.pos_in_world_m, nav.euler_rad.z);
        self.takeoff = Some((t, shaper));
        self.set_mode(Mode::TakingOff);
        Ok(())
    }

    /// The safety pilot's receiver: sticks and the switch, received at `now_s`.
    pub fn pilot_input(&mut self, input: PilotInput, now_s: f64) {
        self.time_s = now_s;
        let now = now_s;
        self.pilot = Some((input, now));
        let wanted = if input.manual { Authority::Manual } else { Authority::Autonomous };
        if wanted == self.authority {
            return;
        }
        self.authority = wanted;
        self.push_event(now, VehicleEventKind::AuthorityChanged { authority: wanted });
        match wanted {
            Authority::Manual => {
                // The switch wins at once: no landing or take-off carries on under the pilot.
                self.end_landing(LandingEndKind::Superseded, MANUAL_REASON.into());
                self.takeoff = None;
                self.low.reset();
                self.set_mode(Mode::Manual);
                self.sticks = self.pilot_sticks(now);
            }
            Authority::Autonomous => {
                self.low.reset();
                let nav = self.nav.estimate();
                let h = nav.rel_pos_m().z;
                let on_ground = h < self.landing_cfg.landed_height_m
                    && nav.vel_in_world_mps.norm() < self.landing_cfg.landed_speed_mps;
                if on_ground {
                    self.set_mode(Mode::Idle);
                    self.sticks = idle_sticks();
                } else {
                    self.hold_here();
                }
            }
        }
    }

    /// The pilot's sticks if fresh, centred if stale.
    pub(super) fn pilot_sticks(&self, now: f64) -> Sticks {
        match self.pilot {
            Some((p, at)) if now - at <= self.pilot_cfg.stale_after_s => p.sticks.clamped(),
            _ => Sticks::CENTRED,
        }
    }

    pub(super) fn set_mode(&mut self, mode: Mode) {
        if self.mode != mode {
            // Every way out of a landing ends it first, with its reason.
            let reason = match &self.landing_end {
                Some(end) if self.mode == Mode::Landing => end.reason.clone(),
                _ if mode == Mode::Manual => MANUAL_REASON.to_string(),
                _ => String::new(),
            };
            let from = std::mem::replace(&mut self.mode, mode);
            self.push_event(self.time_s, VehicleEventKind::ModeChanged { from, to: mode, reason });
        }
    }

    pub(super) fn end_landing(&mut self, kind: LandingEndKind, reason: String) {
        if let Some(a) = self.landing.take() {
            self.last_landing = Some(a.landing.status().clone());
            self.landing_end = Some(LandingEnd { time_s: self.time_s, kind, reason });
        }
    }

    pub(super) fn enter_assisted(&mut self) {
        if self.mode != Mode::Assisted {
            // Carry the flown reference over so the switch does not jerk the helicopter.
            self.assisted
                .restart_from(self.reference.pos_in_world_m, self.reference.vel_in_world_mps);
        }
        self.end_landing(LandingEndKind::Superseded, "a hold or go-to took over".into());
        self.takeoff = None;
        self.set_mode(Mode::Assisted);
    }
}
