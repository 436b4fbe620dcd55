//! The control tick (at the control rate): the high-level mode's reference (assisted, take-off,
//! Algorithm 2's landing shaped relative to the estimated platform) through the low-level PIDs
//! to the sticks.
//!
//! Frames: world ENU; the landing's reference relative to the estimated platform.

use super::*;
use crate::control::ground_effect::ground_effect_ratio;
use crate::control::landing::{ContactCyclic, LandingOutput, LandingPhase};
use crate::control::takeoff::TakeoffOutput;

/// A change of the estimated helicopter-to-platform position this much larger than the
/// estimated velocity explains, in one control tick, is the platform estimate jumping (the
/// first sighting, a platform placed anew): the reference then stays where it is in the world
/// and the shaper flies it over smoothly.
const REL_JUMP_M: f64 = 0.03;

/// Whether the estimate has the platform moving (a still model's platform never does).
pub(super) fn platform_moves(p: &crate::fusion::PlatformEstimate) -> bool {
    p.vel_in_world_mps.iter().chain(p.acc_in_world_mps2.iter()).any(|v| *v != 0.0)
}

impl Autopilot {
    /// Collective the ground effect saves at the estimated rotor height.
    pub(super) fn ground_effect_feedforward(&self, nav: &NavState) -> f64 {
        if !self.rotor.ground_effect {
            return 0.0;
        }
        let r = &self.rotor;
        let surface = nav.platform.pos_in_world_m.z.max(0.0);
        let h = nav.pos_in_world_m.z + r.hub_above_com_m - surface;
        1.0 / ground_effect_ratio(h, r.radius_m, r.min_height_over_radius) - 1.0
    }

    /// The high- and low-level controllers, at the control rate.
    pub(super) fn control(&mut self, nav: &NavState, now: f64) {
        let dt = self.control_dt_s;
        let firm = self.mode == Mode::Landing
            && self
                .landing
                .as_ref()
                .is_some_and(|a| a.landing.status().rh_m <= self.landing_cfg.firm_gains_below_rh_m);
        self.low.use_landing_gains(firm);
        match self.mode {
            Mode::Idle => {
                // Motor at idle: keep the integrators from winding up on the ground.
                self.low.reset();
                self.sticks = idle_sticks();
            }
            Mode::Assisted => {
                self.reference = self.assisted.update(dt);
                self.sticks = self.low.update(nav, &self.reference, dt);
            }
            Mode::TakingOff => self.control_takeoff(nav, now),
            Mode::Landing => self.control_landing(nav, now),
            // Only reached if the authority and the mode disagree: hold rather than fly blind.
            Mode::Manual => self.hold_here(),
        }
    }

    pub(super) fn control_takeoff(&mut self, nav: &NavState, now: f64) {
        let dt = self.control_dt_s;
        let ff = self.ground_effect_feedforward(nav);
        let Some((takeoff, shaper)) = self.takeoff.as_mut() else {
            self.hold_here();
            return;
        };
        match takeoff.update(nav, now) {
            TakeoffOutput::Open(sticks) => self.sticks = sticks,
            TakeoffOutput::StartClimb { collective_preset } => {
                self.low.reset();
                self.low.preset_collective(collective_preset - ff);
                shaper.reset(nav.pos_in_world_m, Vector3::zeros());
                self.push_event(now, VehicleEventKind::TookOff);
            }
            TakeoffOutput::Fly { target_in_world_m, .. } => {
                let (p, v) = shaper.step(target_in_world_m, dt);
                self.reference = Reference {
                    pos_in_world_m: p,
                    vel_in_world_mps: v,
                    yaw_rad: self.reference.yaw_rad,
                };
                self.sticks = self.low.update_with_feedforward(nav, &self.reference, ff, dt);
            }
            TakeoffOutput::Done { target_in_world_m } => {
                let yaw = self.reference.yaw_rad;
                self.enter_assisted();
                self.assisted.go_to(GoTo { pos_in_world_m: target_in_world_m, yaw_rad: yaw });
                self.reference = self.assisted.update(dt);
                self.sticks = self.low.update(nav, &self.reference, dt);
            }
        }
    }

    pub(super) fn control_landing(&mut self, nav: &NavState, now: f64) {
        let dt = self.control_dt_s;
        let Some(active) = self.landing.as_mut() else {
            self.hold_here();
            return;
        };
        let rh_before = active.landing.status().rh_m;
        let phase_before = active.landing.status().phase;
        active.landing.set_collective(self.sticks.collective);
        let out = active.landing.update(nav, nav.diagnostics.last_vision_s, now);
        let st = active.landing.status();
        if (st.rh_m - rh_before).abs() > 1e-9 {
            let kind = VehicleEventKind::StepChanged { from_rh_m: rh_before, to_rh_m: st.rh_m };
            // `self.push_event` would borrow all of `self`, the landing's status is borrowed.
            self.events.push(VehicleEvent { time_s: now, kind });
        }
        match out {
            LandingOutput::Fly { target_in_world_m, max_descent_mps } => {
                let flare = st.flare;
                let contact = st.ground_contact;
                let platform = nav.platform.pos_in_world_m;
                let rel = nav.pos_in_world_m - platform;
                let moving = platform_moves(&nav.platform);
                let plat_vel = nav.platform.vel_in_world_mps;
                if let Some((last_platform, last_rel)) = active.last {
                    let unexplained = rel - last_rel - (nav.vel_in_world_mps - plat_vel) * dt;
                    if unexplained.norm() > REL_JUMP_M {
                        let s = &mut active.shaper;
                        let moved = platform - last_platform;
                        let (p, v) = (s.position(), s.velocity());
                        s.reset(p - moved, v);
                    }
                }
                active.last = Some((platform, rel));
                active.shaper.set_max_descent(max_descent_mps);
                let closing = matches!(st.phase, LandingPhase::Rendezvous | LandingPhase::Aborting);
                // The landing's own copy, taken when it started: a `LND_MAX_SPD_MPS` set since
                // applies from the next landing (MAVLINK.md), not half-way through this one.
                let own = active.landing.config();
                let max_speed_mps =
                    if closing { own.rendezvous.approach_speed_mps } else { own.max_speed_mps };
                active.shaper.set_max_speed(max_speed_mps);
                let (p, v) = active.shaper.step(target_in_world_m - platform, dt);
                // The shaper flies relative to the platform: its velocity is over the deck, the
                // platform's own is added (and its acceleration fed forward as tilt). A still
                // platform adds nothing, not even a zero, so the static arithmetic stays as it was.
                self.reference = Reference {
                    pos_in_world_m: platform + p,
                    vel_in_world_mps: if moving { v + plat_vel } else { v },
                    yaw_rad: active.yaw_rad,
                };
                let previous = self.sticks.collective;
                let c = &self.landing_cfg;
                self.sticks = if moving {
                    let acc = nav.platform.acc_in_world_mps2;
                    self.low.update_with_accel_feedforward(nav, &self.reference, acc, dt)
                } else {
                    self.low.update(nav, &self.reference, dt)
                };
                if contact {
                    let (roll, elevate) = match c.contact_cyclic {
                        ContactCyclic::Track => (self.sticks.roll, self.sticks.elevate),
                        ContactCyclic::Level => (0.0, 0.0),
                        ContactCyclic::Trim => self.low.horizontal_trim(),
                    };
                    self.sticks.roll = roll;
                    self.sticks.elevate = elevate;
                }
                if flare {
                    let rate = if contact {
                        c.flare_collective_rate_per_s.max(c.contact_collective_rate_per_s)
                    } else {
                        c.flare_collective_rate_per_s
                    };
                    let ramp = previous - rate * dt;
                    self.sticks.collective = self.sticks.collective.min(previous).min(ramp);
                }
            }
            LandingOutput::Idle => {
                self.end_landing(LandingEndKind::Landed, "landed".into());
                self.set_mode(Mode::Idle);
                self.low.reset();
                self.sticks = idle_sticks();
            }
            LandingOutput::GiveUp => {
                // The values this landing flew with (copied when it started), not any set since
                // (`LND_GA_MARGIN_M` mid-landing): the reason names the margin that was applied.
                let c = active.landing.config();
                let went_around = st.go_arounds.len();
                let back_rh = st.rh_m;
                let aborted = st.aborts.len();
                let reason = if aborted > c.rendezvous.max_retries as usize {
                    format!(
                        "gave up: the platform braked or turned beyond what the helicopter can \
                         follow ({} m/s², {} deg/s) {aborted} times; holding",
                        c.rendezvous.max_platform_accel_mps2, c.rendezvous.max_turn_rate_dps,
                    )
                } else if phase_before == LandingPhase::Searching {
                    format!(
                        "gave up: the platform was not found within {} s; holding",
                        c.search_give_up_s
                    )
                } else if matches!(phase_before, LandingPhase::Final | LandingPhase::GoAround) {
                    format!(
                        "gave up: the final push went wrong again after {} go-arounds (a drift \
                         past {} m, or no vision fix for {} s); holding {back_rh} m above the \
                         platform",
                        went_around - 1,
                        c.go_around.margin_m,
                        c.go_around.vision_timeout_s,
                    )
                } else {
                    format!(
                        "gave up: the platform was out of view for more than {} s; holding",
                        c.lost_give_up_s
                    )
                };
                self.end_landing(LandingEndKind::GaveUp, reason);
                if went_around > 0 {
                    // Out of go-arounds: hold where the last try began, not low over the board.
                    self.enter_assisted();
                    let target = nav.platform.pos_in_world_m + Vector3::new(0.0, 0.0, back_rh);
                    self.assisted.go_to(GoTo { pos_in_world_m: target, yaw_rad: nav.euler_rad.z });
                } else {
                    self.hold_here();
                }
                self.reference = self.assisted.update(dt);
                self.sticks = self.low.update(nav, &self.reference, dt);
            }
        }
    }
}
