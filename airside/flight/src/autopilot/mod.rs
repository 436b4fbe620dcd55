//! The autopilot: the flight side of a vehicle. Its modes and the commands that move between
//! them, the perception policy (when the vision reads a frame, from which prior), the safety
//! pilot's switch, the controllers' wiring (take-off, assisted, Algorithm 2's landing, the low
//! level), the estimator it flies on, and the one source of the vehicle's events.
//!
//! # The seam
//!
//! Everything goes in as a measurement or a command with its time, and comes out as sticks and
//! events; nothing here reads a clock, draws a random number or sees the plant:
//!
//! | in | out |
//! |---|---|
//! | [`Autopilot::gps`], [`Autopilot::compass`], [`Autopilot::attitude`]: `Timestamped` fixes and readings, stamped with the time they are valid at, handed in when delivered | [`Autopilot::sticks`]: roll, elevate, collective, yaw in [-1, 1] for the stabiliser, after every [`Autopilot::step`] |
//! | [`Autopilot::camera_frame`]: a frame (a [`FrameSource`], read on demand) with its exposure time | its [`VisionOutput`] and whether it tracked from a prior (the fix is fused here) |
//! | [`Autopilot::touchdown`]: the skids' contact sensor's [`Touchdown`] | [`Autopilot::drain_events`]: the [`VehicleEvent`]s since the last call |
//! | [`Autopilot::external_nav`]: a whole [`NavState`] when it flies on one from outside ([`NavSource::External`]) | [`Autopilot::estimate`], [`Autopilot::reference`], the mode, the landing's status |
//! | [`Autopilot::pilot_input`]: the receiver's sticks and switch; commands (`go_to`, `land`, ...) | `Result<(), CommandError>` for each command |
//! | [`Autopilot::step`]: the time, at the rate of [`AutopilotConfig::step_rate_hz`] | |
//!
//! A step at the control rate predicts the estimate to now, turns it into a reference by the
//! mode, and the reference into sticks; the sticks go back to the estimator as a known input.
//! In manual the pilot's sticks replace the computer's on every step (centred when stale).
//!
//! Authority: the safety pilot's switch wins over every mode and every command, at once.
//! Switching back to autonomous resumes in an assisted hold where the helicopter is, never
//! mid-landing. Frames: world ENU; the landing's reference relative to the estimated platform;
//! the vision's prior is the camera in the platform frame.

use nalgebra::{Isometry3, Vector3};

use crate::control::assisted::{Assisted, AssistedConfig, GoTo, ReferenceShaper};
use crate::control::landing::{LandingConfig, LandingStatus};
use crate::control::low_level::{ControlConfig, LowLevel};
use crate::control::takeoff::{Takeoff, TakeoffConfig, TakeoffPhase};
use crate::control::{Reference, Sticks};
use crate::fusion::NavState;
use crate::measure::{
    AttitudeReading, CompassReading, GpsFix, PlatformBroadcast, Timestamped, Touchdown,
};
use crate::pilot::PilotConfig;
use crate::vision::{FrameSource, Vision, VisionLoopConfig, VisionOutput};

mod commands;
mod control;
mod nav;
mod parts;
mod perception;
mod types;

pub use nav::{ExternalNav, NavSource};
pub use parts::RotorGeometry;
pub use types::{
    Authority, CommandError, LandingEnd, LandingEndKind, Mode, PilotInput, VehicleEvent,
    VehicleEventKind,
};

use parts::{ActiveLanding, Perception};

/// What the autopilot is built from: the flight stack's configuration.
#[derive(Debug, Clone)]
pub struct AutopilotConfig {
    pub control: ControlConfig,
    pub landing: LandingConfig,
    pub takeoff: TakeoffConfig,
    pub vision: VisionLoopConfig,
    pub pilot: PilotConfig,
    pub rotor: RotorGeometry,
    /// The camera's mount on the body.
    pub body_from_camera: Isometry3<f64>,
    /// How often [`Autopilot::step`] is called, and the control rate (a whole number of steps).
    pub step_rate_hz: f64,
    pub control_rate_hz: f64,
}

/// Where the autopilot starts: the time, the hold it flies once the estimate is ready (unless
/// a go-to comes first: it then restarts from the estimate), and whether the skids are on the
/// ground (the motor idles until a take-off).
#[derive(Debug, Clone, Copy)]
pub struct Start {
    pub time_s: f64,
    pub hold: GoTo,
    pub on_ground: bool,
}

/// What the vision made of a frame.
#[derive(Debug, Clone, Default)]
pub struct Perceived {
    pub vision: VisionOutput,
    /// Whether the vision had a prior (tracking) rather than searching the image.
    pub had_prior: bool,
}

/// The flight side of the vehicle; see the module's documentation for its seam.
pub struct Autopilot {
    nav: NavSource,
    perception: Option<Perception>,
    /// Until the estimator is ready the sticks stay centred; then the hold restarts from the
    /// estimate, so nothing flies on the start it was given.
    awaiting_estimate: bool,
    /// Whether a go-to was given (the first estimate must not override it with a hold).
    commanded: bool,
    low: LowLevel,
    assisted: Assisted,
    assisted_cfg: AssistedConfig,
    landing_cfg: LandingConfig,
    vision_cfg: VisionLoopConfig,
    takeoff_cfg: TakeoffConfig,
    pilot_cfg: PilotConfig,
    rotor: RotorGeometry,
    landing: Option<ActiveLanding>,
    /// The last landing's status, kept after it ends for reports and the station.
    last_landing: Option<LandingStatus>,
    /// How the last landing ended.
    landing_end: Option<LandingEnd>,
    takeoff: Option<(Takeoff, ReferenceShaper)>,
    mode: Mode,
    authority: Authority,
    pilot: Option<(PilotInput, f64)>,
    events: Vec<VehicleEvent>,
    /// Whether the target counted as in view at the last control tick.
    target_in_view: bool,
    sticks: Sticks,
    reference: Reference,
    control_every: u64,
    control_dt_s: f64,
    tick: u64,
    /// The time of the last step or command.
    time_s: f64,
    /// The platform's last broadcast, if it sends one (kept, not yet fused).
    platform_broadcast: Option<Timestamped<PlatformBroadcast>>,
}

impl std::fmt::Debug for Autopilot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Autopilot")
            .field("time_s", &self.time_s)
            .field("mode", &self.mode)
            .field("authority", &self.authority)
            .finish_non_exhaustive()
    }
}

impl Autopilot {
    /// An autopilot flying on `nav`, with the vision system that reads the camera's frames (if
    /// there is a camera).
    pub fn new(
        cfg: &AutopilotConfig,
        nav: NavSource,
        vision: Option<Vision>,
        start: Start,
    ) -> Self {
        let control_every = (cfg.step_rate_hz / cfg.control_rate_hz).round().max(1.0) as u64;
        let hold = start.hold;
        Self {
            nav,
            perception: vision.map(|vision| Perception {
                vision,
                body_from_camera: cfg.body_from_camera,
                failed: 0,
                since_search: 0,
            }),
            awaiting_estimate: true,
            commanded: false,
            low: LowLevel::new(&cfg.control),
            assisted: Assisted::new(&cfg.control.assisted, hold),
            assisted_cfg: cfg.control.assisted.clone(),
            landing_cfg: cfg.landing.clone(),
            vision_cfg: cfg.vision,
            takeoff_cfg: cfg.takeoff.clone(),
            pilot_cfg: cfg.pilot.clone(),
            rotor: cfg.rotor,
            landing: None,
            last_landing: None,
            landing_end: None,
            takeoff: None,
            mode: if start.on_ground { Mode::Idle } else { Mode::Assisted },
            authority: Authority::Autonomous,
            pilot: None,
            events: Vec::new(),
            platform_broadcast: None,
            target_in_view: false,
            sticks: if start.on_ground { idle_sticks() } else { Sticks::CENTRED },
            reference: Reference::hold(hold.pos_in_world_m, hold.yaw_rad),
            control_every,
            control_dt_s: control_every as f64 / cfg.step_rate_hz,
            tick: 0,
            time_s: start.time_s,
        }
    }

    pub fn estimate(&self) -> NavState {
        self.nav.estimate()
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn authority(&self) -> Authority {
        self.authority
    }

    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The sticks for the stabiliser now (the computer's or the pilot's).
    pub fn sticks(&self) -> Sticks {
        self.sticks
    }

    pub fn low_level(&self) -> &LowLevel {
        &self.low
    }

    /// The current go-to target.
    pub fn target(&self) -> GoTo {
        self.assisted.target()
    }

    /// The landing's state: the one in progress, else the last one.
    pub fn landing_status(&self) -> Option<&LandingStatus> {
        self.landing.as_ref().map(|a| a.landing.status()).or(self.last_landing.as_ref())
    }

    /// Whether a landing is in progress.
    pub fn is_landing(&self) -> bool {
        self.landing.is_some()
    }

    /// How the last landing ended (`None` while none has).
    pub fn landing_end(&self) -> Option<&LandingEnd> {
        self.landing_end.as_ref()
    }

    /// Whether the estimate holds a platform to land on (a prior was given, or vision placed
    /// it): without one a landing is refused.
    pub fn platform_known(&self) -> bool {
        self.nav.platform_known()
    }

    /// The take-off's phase, while taking off.
    pub fn takeoff_phase(&self) -> Option<TakeoffPhase> {
        self.takeoff.as_ref().map(|(t, _)| t.phase())
    }

    /// On the ground with the motor at idle.
    pub fn is_landed(&self) -> bool {
        self.mode == Mode::Idle
    }

    /// Seconds at `now_s` since the last pilot input (`None`: none yet).
    pub fn pilot_age_s(&self, now_s: f64) -> Option<f64> {
        self.pilot.map(|(_, at)| now_s - at)
    }

    /// The events since the last call, in the order they happened. Whoever steps the autopilot
    /// calls it after every step (and after commands), so the queue holds one step's worth.
    pub fn drain_events(&mut self) -> Vec<VehicleEvent> {
        std::mem::take(&mut self.events)
    }

    /// A GPS fix delivered now.
    pub fn gps(&mut self, m: &Timestamped<GpsFix>) {
        self.nav.fuse_gps(m);
    }

    /// A compass reading delivered now.
    pub fn compass(&mut self, m: &Timestamped<CompassReading>) {
        self.nav.fuse_compass(m);
    }

    /// An attitude reference's reading (roll and pitch) delivered now.
    pub fn attitude(&mut self, m: &Timestamped<AttitudeReading>) {
        self.nav.fuse_attitude(m);
    }

    /// The platform's broadcast (a truck's own GPS position and velocity) delivered now: fused
    /// by the moving-platform filter (the still ones count it invalid) and kept as the last one
    /// ([`Autopilot::last_platform_broadcast`]).
    pub fn platform_broadcast(&mut self, m: &Timestamped<PlatformBroadcast>) {
        self.nav.fuse_platform_broadcast(m);
        self.platform_broadcast = Some(*m);
    }

    /// The last platform broadcast delivered, if any.
    pub fn last_platform_broadcast(&self) -> Option<&Timestamped<PlatformBroadcast>> {
        self.platform_broadcast.as_ref()
    }

    /// The skids' contact sensor: they met a surface after a flight.
    pub fn touchdown(&mut self, m: &Timestamped<Touchdown>) {
        let Touchdown { vz_mps, on_platform } = m.value;
        if let Some(active) = self.landing.as_mut() {
            active.landing.note_touchdown();
        }
        self.push_event(m.valid_at_s, VehicleEventKind::Touchdown { vz_mps, on_platform });
    }

    /// The navigation state of now from outside, for [`NavSource::External`] (ignored by an
    /// estimator of its own).
    pub fn external_nav(&mut self, nav: NavState) {
        if let NavSource::External(x) = &mut self.nav {
            x.set(nav);
        }
    }

    fn push_event(&mut self, time_s: f64, kind: VehicleEventKind) {
        self.events.push(VehicleEvent { time_s, kind });
    }

    /// The target found / lost events, from the landing's test of in view, at a control tick.
    fn note_target(&mut self, last_vision_s: Option<f64>, now: f64) {
        let in_view = self.landing_cfg.target_in_view(last_vision_s, now);
        if in_view != self.target_in_view {
            self.target_in_view = in_view;
            let kind =
                if in_view { VehicleEventKind::TargetFound } else { VehicleEventKind::TargetLost };
            self.push_event(now, kind);
        }
    }

    /// One step at `now_s`, after the measurements delivered by then: at the control rate the
    /// controllers; in manual the pilot's sticks.
    pub fn step(&mut self, now_s: f64) {
        let now = now_s;
        self.time_s = now;
        self.tick += 1;
        if self.tick.is_multiple_of(self.control_every) {
            self.nav.predict_to(now);
            let autonomous = self.authority == Authority::Autonomous;
            if autonomous && self.nav.ready() {
                let nav = self.nav.estimate();
                if std::mem::take(&mut self.awaiting_estimate) && self.mode == Mode::Assisted {
                    // Fly from where the estimate says the helicopter is; hold there unless a
                    // go-to came first.
                    self.assisted.restart_from(nav.pos_in_world_m, nav.vel_in_world_mps);
                    if !self.commanded {
                        let here =
                            GoTo { pos_in_world_m: nav.pos_in_world_m, yaw_rad: nav.euler_rad.z };
                        self.assisted.go_to(here);
                    }
                }
                self.note_target(nav.diagnostics.last_vision_s, now);
                self.control(&nav, now);
            } else {
                if autonomous && self.mode != Mode::Idle {
                    // Nothing to fly on yet (the first GPS fix is still in flight): the
                    // stabiliser holds attitude with centred sticks.
                    self.sticks = Sticks::CENTRED;
                }
                self.note_target(self.nav.estimate().diagnostics.last_vision_s, now);
            }
        }
        if self.authority == Authority::Manual {
            // Every step, so stale sticks centre at once.
            self.sticks = self.pilot_sticks(now);
        }
        if self.tick.is_multiple_of(self.control_every) {
            let s = self.sticks;
            self.nav.command(now, [s.roll, s.elevate, s.collective]);
        }
    }

    /// A camera frame exposed at `valid_at_s`, delivered now: the perception policy decides
    /// whether the vision reads it and from which prior; a fix goes to the estimator. `None`
    /// without a vision system.
    pub fn camera_frame(
        &mut self,
        valid_at_s: f64,
        frame: &mut impl FrameSource,
    ) -> Option<Perceived> {
        self.perceive(valid_at_s, frame)
    }
}

/// The sticks of a motor at idle.
fn idle_sticks() -> Sticks {
    Sticks { collective: -1.0, ..Sticks::CENTRED }
}

#[cfg(test)]
mod tests;
