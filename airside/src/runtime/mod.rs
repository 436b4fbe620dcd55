//! The vehicle loop: one physics tick of the world, the sensors that fire on it, the estimator,
//! and (at the control rate) the high- and low-level controllers.
//!
//! This is the only place that wires modules together; each of them stays pure. Time is the
//! simulation's: nothing here reads a wall clock.
//!
//! Authority: the safety pilot's switch wins over every mode and every command, at once. In
//! manual the pilot's sticks go straight to the stabiliser (centred when the pilot's messages
//! go stale); switching back to autonomous resumes in an assisted hold where the helicopter is,
//! never mid-landing. Frames: world ENU.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::config::AirsideConfig;
use crate::control::assisted::{Assisted, AssistedConfig, GoTo, ReferenceShaper};
use crate::control::landing::{
    ContactCyclic, Landing, LandingConfig, LandingOutput, LandingPhase, LandingStatus,
};
use crate::control::low_level::LowLevel;
use crate::control::takeoff::{Takeoff, TakeoffConfig, TakeoffOutput, TakeoffPhase};
use crate::control::{Reference, Sticks};
use crate::fusion::NavState;
use crate::fusion::ekf::{BiasEkf, PaperEkf};
use crate::pilot::PilotConfig;
use crate::rng::{self, SimRng};
use crate::sensors::VisionFix;
use crate::sensors::ahrs::Ahrs;
use crate::sensors::camera::{CameraFrame, CameraSensor, Developing, Renderer};
use crate::sensors::compass::Compass;
use crate::sensors::gps::Gps;
use crate::sensors::{
    AttitudeReading, CompassReading, DelayLine, GpsFix, Timestamped, step_sensor,
};
use crate::sim::{EstimatorKind, World, WorldTruth, ground_effect_ratio};
use crate::vision::{CameraModel, Method, Pattern, Vision, VisionOutput, VisionParams};
use nalgebra::{Isometry3, Translation3};
use std::sync::Arc;

mod camera;
mod commands;
mod control;
mod navigator;
mod parts;

use navigator::Navigator;
use parts::{ActiveLanding, CameraRig, RotorGeometry};

/// The high-level controller's mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// On the ground, motor at idle.
    Idle,
    /// Autonomous take-off to a height.
    TakingOff,
    /// Fly to the operator's go-to and hold.
    Assisted,
    /// Algorithm 2: find the platform and land on it.
    Landing,
    /// The safety pilot flies (switch in manual): no autonomous mode is active.
    Manual,
}

/// Who flies: the computer, or the safety pilot through the switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Authority {
    Autonomous,
    Manual,
}

/// What an RC receiver gives: the pilot's sticks and the autonomous/manual switch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PilotInput {
    pub sticks: Sticks,
    pub manual: bool,
}

/// Why the vehicle refused a command.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CommandError {
    #[error("the safety pilot has control (switch in manual)")]
    ManualControl,
    #[error("on the ground: take off first")]
    OnGround,
    #[error("already flying: take-off is only from the ground")]
    Airborne,
    #[error("not landing: nothing to abort")]
    NotLanding,
    #[error(
        "no platform to land on: give a platform prior (set_platform_prior) first, or fly \
         where the camera sees the platform"
    )]
    NoPlatform,
    #[error("invalid argument: {0}")]
    Invalid(String),
}

/// Something that happened, when (vehicle seconds): the one record of the vehicle's events.
/// Pushed where it happens (a command, the pilot's switch, the control tick, the skids'
/// contact) and drained by whoever steps the vehicle ([`Vehicle::drain_events`]): the link and
/// the recordings convert them into the protocol's events (`link::adapter::wire_event`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleEvent {
    pub time_s: f64,
    pub kind: VehicleEventKind,
}

/// What happened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum VehicleEventKind {
    /// The mode changed; `reason` says why when it was not a command: a landing's end
    /// ([`LandingEnd::reason`]) or the safety pilot's switch. Empty otherwise.
    ModeChanged { from: Mode, to: Mode, reason: String },
    /// The safety pilot's switch moved.
    AuthorityChanged { authority: Authority },
    /// The landing's reference height above the platform changed: a step of Algorithm 2, the
    /// climb on target loss and the return from it, a go-around.
    StepChanged { from_rh_m: f64, to_rh_m: f64 },
    /// A vision fix within `[landing] target_timeout_s` (the landing's own test), in any mode.
    TargetFound,
    /// None for longer than `[landing] target_timeout_s`.
    TargetLost,
    /// The skids met a surface after a flight: the vertical speed then (negative down) and
    /// whether a skid touching is on the platform.
    Touchdown { vz_mps: f64, on_platform: bool },
    /// The take-off's spool-up ended and the climb began.
    TookOff,
}

/// How a landing ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LandingEndKind {
    /// Down on the platform, motor at idle.
    Landed,
    /// The landing mode gave up (platform not found, or lost too long) and holds.
    GaveUp,
    /// A station aborted it (or the link-loss failsafe did): climb back and hold.
    Aborted,
    /// Another command (hold, go-to) or the safety pilot's switch took over.
    Superseded,
}

/// The end of the last landing, kept for the station (its event carries the reason) and
/// reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LandingEnd {
    pub time_s: f64,
    pub kind: LandingEndKind,
    pub reason: String,
}

/// What the sensors delivered on the last tick, for telemetry and tracks.
#[derive(Debug, Clone, Default)]
pub struct Delivered {
    pub gps: Option<Timestamped<GpsFix>>,
    pub compass: Option<Timestamped<CompassReading>>,
    /// A camera frame and what the vision system made of it.
    pub camera: Option<Timestamped<CameraDelivery>>,
}

/// One camera frame through the vision system.
#[derive(Debug, Clone)]
pub struct CameraDelivery {
    /// The frame's pixels; only the window the vision read unless `complete`.
    pub image: Arc<image::GrayImage>,
    pub complete: bool,
    pub vision: VisionOutput,
    /// Whether the vision system had a prior (tracking) or searched the whole image.
    pub had_prior: bool,
}

/// The whole simulated vehicle: world, sensors, estimator and controllers.
pub struct Vehicle {
    world: World,
    gps: Gps,
    gps_line: DelayLine<GpsFix>,
    compass: Compass,
    compass_line: DelayLine<CompassReading>,
    sensor_rng: SimRng,
    /// The attitude reference, when the vehicle has one (`[ahrs] enabled`), with its own stream
    /// so that having it changes no other sensor's draws.
    ahrs: Option<(Ahrs, DelayLine<AttitudeReading>, SimRng)>,
    estimator: Navigator,
    estimator_kind: EstimatorKind,
    camera: Option<CameraRig>,
    /// The last frame through the vision system, for the station's camera view.
    last_camera: Option<Timestamped<CameraDelivery>>,
    /// Develop every n-th delivered frame whole (0: only what the vision reads), and the count.
    camera_complete_every: u64,
    frames_delivered: u64,
    /// Keep a copy of every n-th delivered frame as the vision left it (0: none), for an observer
    /// that develops it elsewhere (a recording), and the latest such copy not yet taken.
    camera_tap_every: u64,
    tapped_frame: Option<Timestamped<CameraFrame>>,
    /// Why the camera is not in the loop when it was asked for.
    camera_error: Option<String>,
    /// Until the estimator is ready the sticks stay centred; then the hold restarts from the
    /// estimate, so nothing flies on the true start position.
    awaiting_estimate: bool,
    /// Whether a go-to was given (the first estimate must not override it with a hold).
    commanded: bool,
    low: LowLevel,
    assisted: Assisted,
    assisted_cfg: AssistedConfig,
    landing_cfg: LandingConfig,
    vision_cfg: crate::vision::VisionLoopConfig,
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
    /// The first touchdown of the flight last reported (the plant's skid contact).
    touchdown_seen_s: Option<f64>,
    sticks: Sticks,
    reference: Reference,
    control_every: u64,
    control_dt_s: f64,
    tick: u64,
    delivered: Delivered,
}

impl std::fmt::Debug for Vehicle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Vehicle")
            .field("time_s", &self.time_s())
            .field("mode", &self.mode)
            .field("authority", &self.authority)
            .finish_non_exhaustive()
    }
}

impl Vehicle {
    /// A vehicle from the configuration and a seed: the same seed gives the same run.
    pub fn new(cfg: &AirsideConfig, seed: u64) -> Self {
        let (camera, camera_error) = if cfg.sim.camera_in_loop {
            match (Pattern::default_pattern(), CameraModel::load(None)) {
                (Ok(pattern), Ok(model)) => (Some((pattern, model)), None),
                (Err(e), _) => (None, Some(format!("platform pattern: {e}"))),
                (_, Err(e)) => (None, Some(format!("camera model: {e}"))),
            }
        } else {
            (None, None)
        };
        let mut cfg = cfg.clone();
        if let Some((pattern, _)) = &camera {
            cfg.use_pattern_board(pattern);
        }
        let cfg = &cfg;
        let camera = camera.map(|(pattern, model)| CameraRig {
            sensor: CameraSensor::new(&cfg.camera, model, pattern.clone(), seed),
            line: DelayLine::new(cfg.camera.rate_hz, cfg.camera.latency_s, 0.0103),
            vision: Vision::new(pattern, model, VisionParams::default()),
            body_from_camera: cfg.camera.body_from_camera(),
            rng: rng::stream(seed, "camera"),
            failed: 0,
            since_search: 0,
        });
        let world = World::new(cfg.plant(), rng::stream(seed, "world"));
        let mut sensor_rng = rng::stream(seed, "sensors");
        let gps = Gps::new(&cfg.gps, &mut sensor_rng);
        let compass = Compass::new(&cfg.compass, &mut sensor_rng);
        let ahrs = cfg.ahrs.enabled.then(|| {
            let mut g = rng::stream(seed, "ahrs");
            let line = DelayLine::new(cfg.ahrs.rate_hz, cfg.ahrs.latency_s, 0.0007);
            (Ahrs::new(&cfg.ahrs, &mut g), line, g)
        });
        // The one switch between flying on the EKF and on the truth (`[sim] estimator`).
        let estimator = match cfg.sim.estimator {
            // The state dimension is a type parameter: `[ekf] gps_bias_states` picks it here.
            EstimatorKind::Ekf if cfg.ekf.gps_bias_states => {
                Navigator::Filter(Box::new(BiasEkf::new(&cfg.ekf, cfg.camera.body_from_camera())))
            }
            EstimatorKind::Ekf => {
                Navigator::Filter(Box::new(PaperEkf::new(&cfg.ekf, cfg.camera.body_from_camera())))
            }
            EstimatorKind::Truth => Navigator::Truth(Box::default()),
        };
        let start = world.truth().heli.pos_in_world_m;
        let yaw = cfg.initial.yaw_deg.to_radians();
        let hold = GoTo { pos_in_world_m: start, yaw_rad: yaw };
        let control_every =
            (cfg.sim.physics_rate_hz / cfg.sim.control_rate_hz).round().max(1.0) as u64;
        // Standing on the surface at the start: the motor idles until a take-off.
        let platform = world.truth().platform;
        let on_ground =
            world.skid_points_in_world().iter().any(|p| p.z <= platform.surface_height_m(p) + 0.01);
        let mut v = Self {
            gps_line: DelayLine::new(cfg.gps.rate_hz, cfg.gps.latency_s, 0.0),
            compass_line: DelayLine::new(cfg.compass.rate_hz, cfg.compass.latency_s, 0.0005),
            world,
            gps,
            compass,
            sensor_rng,
            ahrs,
            estimator,
            estimator_kind: cfg.sim.estimator,
            camera,
            last_camera: None,
            camera_complete_every: 1,
            frames_delivered: 0,
            camera_tap_every: 0,
            tapped_frame: None,
            camera_error,
            awaiting_estimate: true,
            commanded: false,
            low: LowLevel::new(&cfg.control),
            assisted: Assisted::new(&cfg.control.assisted, hold),
            assisted_cfg: cfg.control.assisted.clone(),
            landing_cfg: cfg.landing.clone(),
            vision_cfg: cfg.vision,
            takeoff_cfg: cfg.takeoff.clone(),
            pilot_cfg: cfg.pilot.clone(),
            rotor: RotorGeometry {
                radius_m: cfg.heli.rotor_radius_m,
                hub_above_com_m: cfg.heli.rotor_hub_above_com_m,
                min_height_over_radius: cfg.ground_effect.min_height_over_radius,
                ground_effect: cfg.ground_effect.enabled,
            },
            landing: None,
            last_landing: None,
            landing_end: None,
            takeoff: None,
            mode: if on_ground { Mode::Idle } else { Mode::Assisted },
            authority: Authority::Autonomous,
            pilot: None,
            events: Vec::new(),
            target_in_view: false,
            touchdown_seen_s: None,
            sticks: if on_ground { idle_sticks() } else { Sticks::CENTRED },
            reference: Reference::hold(start, yaw),
            control_every,
            control_dt_s: control_every as f64 / cfg.sim.physics_rate_hz,
            tick: 0,
            delivered: Delivered::default(),
        };
        v.estimator.observe_truth(v.world.truth());
        v
    }

    pub fn truth(&self) -> &WorldTruth {
        self.world.truth()
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    pub fn estimate(&self) -> NavState {
        self.estimator.estimate()
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn estimator_kind(&self) -> EstimatorKind {
        self.estimator_kind
    }

    pub fn authority(&self) -> Authority {
        self.authority
    }

    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The sticks acting on the stabiliser now (the computer's or the pilot's).
    pub fn sticks(&self) -> Sticks {
        self.sticks
    }

    pub fn low_level(&self) -> &LowLevel {
        &self.low
    }

    pub fn delivered(&self) -> &Delivered {
        &self.delivered
    }

    pub fn gps_bias_m(&self) -> Vector3<f64> {
        self.gps.bias_m()
    }

    pub fn time_s(&self) -> f64 {
        self.world.time_s()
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
        self.estimator.platform_known()
    }

    /// The take-off's phase, while taking off.
    pub fn takeoff_phase(&self) -> Option<TakeoffPhase> {
        self.takeoff.as_ref().map(|(t, _)| t.phase())
    }

    /// On the ground with the motor at idle.
    pub fn is_landed(&self) -> bool {
        self.mode == Mode::Idle
    }

    /// The events since the last call, in the order they happened. Whoever steps the vehicle
    /// calls it after every step (and after commands), so the queue holds one tick's worth.
    pub fn drain_events(&mut self) -> Vec<VehicleEvent> {
        std::mem::take(&mut self.events)
    }

    pub(super) fn push_event(&mut self, time_s: f64, kind: VehicleEventKind) {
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

    /// One physics tick.
    pub fn step(&mut self) {
        self.world.step(self.sticks);
        let now = self.world.time_s();
        let truth = self.world.truth();

        self.estimator.observe_truth(truth);
        self.delivered.gps =
            step_sensor(&mut self.gps, &mut self.gps_line, truth, now, &mut self.sensor_rng);
        self.delivered.compass = step_sensor(
            &mut self.compass,
            &mut self.compass_line,
            truth,
            now,
            &mut self.sensor_rng,
        );
        if let Some(m) = &self.delivered.gps {
            self.estimator.fuse_gps(m);
        }
        if let Some(m) = &self.delivered.compass {
            self.estimator.fuse_compass(m);
        }
        if let Some((ahrs, line, g)) = &mut self.ahrs
            && let Some(m) = step_sensor(ahrs, line, truth, now, g)
        {
            self.estimator.fuse_attitude(&m);
        }

        self.step_camera(now);
        // The skids' contact: the first touchdown of a flight (bounces are not new ones).
        let contact = self.world.truth().contact;
        if contact.touchdown_at_s.is_some() && contact.touchdown_at_s != self.touchdown_seen_s {
            let kind = VehicleEventKind::Touchdown {
                vz_mps: contact.touchdown_vz_mps,
                on_platform: contact.on_platform,
            };
            self.push_event(now, kind);
        }
        self.touchdown_seen_s = contact.touchdown_at_s;

        self.tick += 1;
        if self.tick.is_multiple_of(self.control_every) {
            self.estimator.predict_to(now);
            let autonomous = self.authority == Authority::Autonomous;
            if autonomous && self.estimator.ready() {
                let nav = self.estimator.estimate();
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
                self.note_target(self.estimator.estimate().diagnostics.last_vision_s, now);
            }
        }
        if self.authority == Authority::Manual {
            // Every physics tick, so stale sticks centre at once.
            self.sticks = self.pilot_sticks(now);
        }
        if self.tick.is_multiple_of(self.control_every) {
            let s = self.sticks;
            self.estimator.command(now, [s.roll, s.elevate, s.collective]);
        }
    }

    /// Runs for `seconds` of simulation time.
    pub fn run_for(&mut self, seconds: f64) {
        let steps = (seconds / self.world.dt_s()).round() as u64;
        for _ in 0..steps {
            self.step();
        }
    }
}

fn idle_sticks() -> Sticks {
    Sticks { collective: -1.0, ..Sticks::CENTRED }
}
