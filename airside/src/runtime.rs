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
use crate::fusion::ekf::{BiasEkf, PaperEkf};
use crate::fusion::{Estimator, NavState};
use crate::pilot::PilotConfig;
use crate::rng::{self, SimRng};
use crate::sensors::VisionFix;
use crate::sensors::camera::{CameraFrame, CameraSensor, Developing, Renderer};
use crate::sensors::compass::Compass;
use crate::sensors::gps::Gps;
use crate::sensors::{CompassReading, DelayLine, GpsFix, Timestamped, step_sensor};
use crate::sim::{EstimatorKind, World, WorldTruth, ground_effect_ratio};
use crate::truth::TruthEstimator;
use crate::vision::{CameraModel, Method, Pattern, Vision, VisionOutput, VisionParams};
use nalgebra::{Isometry3, Translation3};
use std::sync::Arc;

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

/// Something that happened, for logs, telemetry events and reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum VehicleEvent {
    ModeChanged { time_s: f64, mode: Mode },
    AuthorityChanged { time_s: f64, authority: Authority },
    Step { time_s: f64, rh_from_m: f64, rh_to_m: f64 },
    TargetFound { time_s: f64 },
    TargetLost { time_s: f64 },
    Touchdown { time_s: f64, vz_mps: f64 },
    Landed { time_s: f64 },
    TookOff { time_s: f64 },
    GaveUp { time_s: f64, reason: String },
    Aborted { time_s: f64 },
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

/// The camera, its delay line and the vision system that reads its frames.
struct CameraRig {
    sensor: CameraSensor,
    line: DelayLine<CameraFrame>,
    vision: Vision,
    body_from_camera: Isometry3<f64>,
    rng: SimRng,
    /// Frames in a row without a fix, and frames since the last search.
    failed: u32,
    since_search: u32,
}

/// A landing in progress: the state machine, its reference shaping and the heading it holds.
#[derive(Debug, Clone)]
struct ActiveLanding {
    landing: Landing,
    /// Shapes the reference *relative to the estimated platform*: a GPS fix moves the estimated
    /// helicopter and platform together, and a reference shaped in the world would lag that
    /// common move and fly the helicopter off the board.
    shaper: ReferenceShaper,
    yaw_rad: f64,
    /// Platform estimate and helicopter-to-platform estimate at the last control tick.
    last: Option<(Vector3<f64>, Vector3<f64>)>,
}

/// A change of the estimated helicopter-to-platform position this much larger than the
/// estimated velocity explains, in one control tick, is the platform estimate jumping (the
/// first sighting, a platform placed anew): the reference then stays where it is in the world
/// and the shaper flies it over smoothly.
const REL_JUMP_M: f64 = 0.03;

/// What the vehicle flies on: the flight stack's estimator, or the simulator's truth as a
/// baseline (`[sim] estimator`). Either is an [`Estimator`] to the controllers; only the truth
/// baseline is handed the truth, and the flight estimator has no way to receive it.
enum Navigator {
    Filter(Box<dyn Estimator>),
    Truth(Box<TruthEstimator>),
}

impl Navigator {
    fn observe_truth(&mut self, truth: &WorldTruth) {
        if let Self::Truth(t) = self {
            t.observe(truth);
        }
    }
}

impl std::ops::Deref for Navigator {
    type Target = dyn Estimator;
    fn deref(&self) -> &Self::Target {
        match self {
            Self::Filter(e) => e.as_ref(),
            Self::Truth(t) => t.as_ref(),
        }
    }
}

impl std::ops::DerefMut for Navigator {
    fn deref_mut(&mut self) -> &mut Self::Target {
        match self {
            Self::Filter(e) => e.as_mut(),
            Self::Truth(t) => t.as_mut(),
        }
    }
}

/// The whole simulated vehicle: world, sensors, estimator and controllers.
pub struct Vehicle {
    world: World,
    gps: Gps,
    gps_line: DelayLine<GpsFix>,
    compass: Compass,
    compass_line: DelayLine<CompassReading>,
    sensor_rng: SimRng,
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
    target_in_view: bool,
    touchdowns_reported: u32,
    sticks: Sticks,
    reference: Reference,
    control_every: u64,
    control_dt_s: f64,
    tick: u64,
    delivered: Delivered,
}

/// What the take-off's ground-effect feed-forward needs to know of the rotor.
#[derive(Debug, Clone, Copy)]
struct RotorGeometry {
    radius_m: f64,
    hub_above_com_m: f64,
    min_height_over_radius: f64,
    ground_effect: bool,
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
            touchdowns_reported: 0,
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

    /// The last camera frame and what the vision system made of it.
    pub fn last_camera(&self) -> Option<&Timestamped<CameraDelivery>> {
        self.last_camera.as_ref()
    }

    /// Why the camera is not in the loop although `[sim] camera_in_loop` asked for it.
    pub fn camera_error(&self) -> Option<&str> {
        self.camera_error.as_deref()
    }

    /// The prior pose for the vision system (camera in the platform frame) from the estimate.
    /// The estimate is `age_s` newer than the frame: the prior is taken back along the estimated
    /// motion to when the frame was exposed (at 2 m/s and 30 °/s the 40 ms of camera latency are
    /// 10 px at 5 m, more than tracking's corner walk forgives).
    fn vision_prior(
        nav: &NavState,
        body_from_camera: &Isometry3<f64>,
        age_s: f64,
    ) -> Isometry3<f64> {
        let world_from_platform = Isometry3::from_parts(
            Translation3::from(nav.platform.pos_in_world_m),
            nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, nav.platform.heading_rad),
        );
        let e = nav.euler_rad - nav.euler_rate_radps * age_s;
        let pos = nav.pos_in_world_m - nav.vel_in_world_mps * age_s
            + nav.acc_in_world_mps2 * (0.5 * age_s * age_s);
        let world_from_body = Isometry3::from_parts(
            Translation3::from(pos),
            nalgebra::UnitQuaternion::from_euler_angles(e.x, e.y, e.z),
        );
        world_from_platform.inverse() * world_from_body * body_from_camera
    }

    /// Which delivered frames are developed whole, for those who look at the images: every
    /// `n`-th from the first (1, the default: all), or with 0 only the pixels the vision system
    /// reads (tracking reads a window around the pattern), which is what headless runs need.
    pub fn set_camera_complete_every(&mut self, n: u64) {
        self.camera_complete_every = n;
    }

    /// Keeps a copy of every `n`-th delivered frame from the first (0, the default: none) as the
    /// vision system left it: its exposure and the windows it developed. [`Self::take_tapped_frame`]
    /// hands it out, and a clone of [`Self::camera_renderer`] develops the rest of it on another
    /// thread into exactly the pixels of a whole-frame develop here (a recording), so the
    /// simulation's thread pays only for the copy.
    pub fn set_camera_tap_every(&mut self, n: u64) {
        self.camera_tap_every = n;
        if n == 0 {
            self.tapped_frame = None;
        }
    }

    /// The latest tapped frame (see [`Self::set_camera_tap_every`]) not taken yet; an untaken one
    /// is replaced by the next.
    pub fn take_tapped_frame(&mut self) -> Option<Timestamped<CameraFrame>> {
        self.tapped_frame.take()
    }

    /// The camera's renderer (`None` without a camera in the loop): what develops its frames.
    pub fn camera_renderer(&self) -> Option<&Renderer> {
        self.camera.as_ref().map(|rig| rig.sensor.renderer())
    }

    /// Camera frames delivered now go through the vision system; fixes go to the estimator.
    fn step_camera(&mut self, now: f64) {
        self.delivered.camera = None;
        let Some(rig) = self.camera.as_mut() else { return };
        let truth = self.world.truth();
        let Some(mut frame) = step_sensor(&mut rig.sensor, &mut rig.line, truth, now, &mut rig.rng)
        else {
            return;
        };
        // The last frame's buffer is drawn into again once nobody holds it.
        if let Some(old) = self.last_camera.take()
            && let Ok(img) = Arc::try_unwrap(old.value.image)
        {
            rig.sensor.recycle(img);
        }
        // Track from the estimate while the target was seen lately; otherwise search the image.
        let nav = self.estimator.estimate();
        let recent = nav
            .diagnostics
            .last_vision_s
            .is_some_and(|t| frame.valid_at_s - t <= self.landing_cfg.target_timeout_s);
        let age_s = (nav.time_s - frame.valid_at_s).max(0.0);
        let prior = recent.then(|| Self::vision_prior(&nav, &rig.body_from_camera, age_s));
        // A frame the vision system cannot read is dropped; the vehicle flies on.
        // With a prior (a fix within the target timeout) every frame is read, and searched around
        // the board if tracking fails. The whole-image search is throttled while frames keep
        // failing; without a prior the frame is read only when it is due.
        let search_whole = self.vision_cfg.search_now(rig.failed, rig.since_search);
        let read = prior.is_some() || search_whole;
        let output = if read {
            let out = rig
                .vision
                .process_frame(
                    &mut Developing {
                        renderer: rig.sensor.renderer_mut(),
                        frame: &mut frame.value,
                    },
                    prior.as_ref(),
                    search_whole,
                )
                .unwrap_or_default();
            if out.diagnostics.method == Some(Method::Search) {
                rig.since_search = 0;
            } else {
                rig.since_search += 1;
            }
            out
        } else {
            rig.since_search += 1;
            VisionOutput::default()
        };
        rig.failed = if output.fix.is_some() { 0 } else { rig.failed.saturating_add(1) };
        self.frames_delivered += 1;
        let every = self.camera_complete_every;
        if every > 0 && (self.frames_delivered - 1).is_multiple_of(every) {
            rig.sensor.renderer_mut().develop(&mut frame.value, None);
        }
        let tap = self.camera_tap_every;
        if tap > 0 && (self.frames_delivered - 1).is_multiple_of(tap) {
            self.tapped_frame =
                Some(Timestamped { valid_at_s: frame.valid_at_s, value: frame.value.clone() });
        }
        if let Some(fix) = output.fix {
            self.estimator.fuse_vision(&Timestamped::<VisionFix> {
                valid_at_s: frame.valid_at_s,
                value: fix,
            });
        }
        let delivery = Timestamped {
            valid_at_s: frame.valid_at_s,
            value: CameraDelivery {
                complete: frame.value.is_complete(),
                image: Arc::new(frame.value.into_image()),
                vision: output,
                had_prior: prior.is_some(),
            },
        };
        self.last_camera = Some(delivery.clone());
        self.delivered.camera = Some(delivery);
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

    /// Events since the last call.
    pub fn drain_events(&mut self) -> Vec<VehicleEvent> {
        std::mem::take(&mut self.events)
    }

    fn autonomous(&self) -> Result<(), CommandError> {
        match self.authority {
            Authority::Autonomous => Ok(()),
            Authority::Manual => Err(CommandError::ManualControl),
        }
    }

    fn airborne(&self) -> Result<(), CommandError> {
        self.autonomous()?;
        if self.mode == Mode::Idle { Err(CommandError::OnGround) } else { Ok(()) }
    }

    /// Assisted mode: fly to `target` and hold there.
    pub fn go_to(&mut self, target: GoTo) -> Result<(), CommandError> {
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
    pub fn hold(&mut self) -> Result<(), CommandError> {
        self.airborne()?;
        self.hold_here();
        Ok(())
    }

    fn hold_here(&mut self) {
        let nav = self.estimator.estimate();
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
        self.estimator.set_platform_prior(
            pos_in_world_m,
            heading_rad,
            self.landing_cfg.prior_sigma_m,
        );
        Ok(())
    }

    /// Landing mode: Algorithm 2 from where the helicopter is. Refused without a platform
    /// estimate: the landing would search around a placeholder.
    pub fn land(&mut self) -> Result<(), CommandError> {
        self.airborne()?;
        if self.landing.is_some() {
            return Ok(());
        }
        if !self.estimator.platform_known() {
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
        let platform = self.estimator.estimate().platform.pos_in_world_m;
        shaper.reset(self.reference.pos_in_world_m - platform, self.reference.vel_in_world_mps);
        let now = self.time_s();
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
    pub fn abort(&mut self) -> Result<(), CommandError> {
        self.autonomous()?;
        if self.landing.is_none() {
            return Err(CommandError::NotLanding);
        }
        let nav = self.estimator.estimate();
        let safe_z = nav.platform.pos_in_world_m.z + self.landing_cfg.abort_height_m;
        self.end_landing(LandingEndKind::Aborted, "aborted: climbing back to hold".into());
        self.enter_assisted();
        let p = nav.pos_in_world_m;
        self.assisted.go_to(GoTo {
            pos_in_world_m: Vector3::new(p.x, p.y, safe_z.max(p.z)),
            yaw_rad: self.reference.yaw_rad,
        });
        self.events.push(VehicleEvent::Aborted { time_s: self.time_s() });
        Ok(())
    }

    /// Autonomous take-off from the ground to `height_m` above it.
    pub fn take_off(&mut self, height_m: f64) -> Result<(), CommandError> {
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
        let nav = self.estimator.estimate();
        let now = self.time_s();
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

    /// The safety pilot's receiver: sticks and the switch, received now.
    pub fn pilot_input(&mut self, input: PilotInput) {
        let now = self.time_s();
        self.pilot = Some((input, now));
        let wanted = if input.manual { Authority::Manual } else { Authority::Autonomous };
        if wanted == self.authority {
            return;
        }
        self.authority = wanted;
        self.events.push(VehicleEvent::AuthorityChanged { time_s: now, authority: wanted });
        match wanted {
            Authority::Manual => {
                // The switch wins at once: no landing or take-off carries on under the pilot.
                self.end_landing(
                    LandingEndKind::Superseded,
                    "the safety pilot took control".into(),
                );
                self.takeoff = None;
                self.low.reset();
                self.set_mode(Mode::Manual);
                self.sticks = self.pilot_sticks(now);
            }
            Authority::Autonomous => {
                self.low.reset();
                let nav = self.estimator.estimate();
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

    /// Vehicle seconds since the last pilot input (`None`: none yet).
    pub fn pilot_age_s(&self) -> Option<f64> {
        self.pilot.map(|(_, at)| self.time_s() - at)
    }

    /// The pilot's sticks if fresh, centred if stale.
    fn pilot_sticks(&self, now: f64) -> Sticks {
        match self.pilot {
            Some((p, at)) if now - at <= self.pilot_cfg.stale_after_s => p.sticks.clamped(),
            _ => Sticks::CENTRED,
        }
    }

    fn set_mode(&mut self, mode: Mode) {
        if self.mode != mode {
            self.mode = mode;
            self.events.push(VehicleEvent::ModeChanged { time_s: self.time_s(), mode });
        }
    }

    fn end_landing(&mut self, kind: LandingEndKind, reason: String) {
        if let Some(a) = self.landing.take() {
            self.last_landing = Some(a.landing.status().clone());
            self.landing_end = Some(LandingEnd { time_s: self.time_s(), kind, reason });
        }
    }

    fn enter_assisted(&mut self) {
        if self.mode != Mode::Assisted {
            // Carry the flown reference over so the switch does not jerk the helicopter.
            self.assisted
                .restart_from(self.reference.pos_in_world_m, self.reference.vel_in_world_mps);
        }
        self.end_landing(LandingEndKind::Superseded, "a hold or go-to took over".into());
        self.takeoff = None;
        self.set_mode(Mode::Assisted);
    }

    /// Collective the ground effect saves at the estimated rotor height.
    fn ground_effect_feedforward(&self, nav: &NavState) -> f64 {
        if !self.rotor.ground_effect {
            return 0.0;
        }
        let r = &self.rotor;
        let surface = nav.platform.pos_in_world_m.z.max(0.0);
        let h = nav.pos_in_world_m.z + r.hub_above_com_m - surface;
        1.0 / ground_effect_ratio(h, r.radius_m, r.min_height_over_radius) - 1.0
    }

    /// The high- and low-level controllers, at the control rate.
    fn control(&mut self, nav: &NavState, now: f64) {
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

    fn control_takeoff(&mut self, nav: &NavState, now: f64) {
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
                self.events.push(VehicleEvent::TookOff { time_s: now });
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

    fn control_landing(&mut self, nav: &NavState, now: f64) {
        let dt = self.control_dt_s;
        let Some(active) = self.landing.as_mut() else {
            self.hold_here();
            return;
        };
        let before = active.landing.status().steps.len();
        let phase_before = active.landing.status().phase;
        active.landing.set_collective(self.sticks.collective);
        let out = active.landing.update(nav, nav.diagnostics.last_vision_s, now);
        let st = active.landing.status();
        let in_view = st.target_in_view;
        for e in &st.steps[before..] {
            self.events.push(VehicleEvent::Step {
                time_s: e.time_s,
                rh_from_m: e.rh_from_m,
                rh_to_m: e.rh_to_m,
            });
        }
        if in_view != self.target_in_view {
            self.target_in_view = in_view;
            self.events.push(if in_view {
                VehicleEvent::TargetFound { time_s: now }
            } else {
                VehicleEvent::TargetLost { time_s: now }
            });
        }
        match out {
            LandingOutput::Fly { target_in_world_m, max_descent_mps } => {
                let flare = st.flare;
                let contact = st.ground_contact;
                let platform = nav.platform.pos_in_world_m;
                let rel = nav.pos_in_world_m - platform;
                if let Some((last_platform, last_rel)) = active.last {
                    let unexplained = rel - last_rel - nav.vel_in_world_mps * dt;
                    if unexplained.norm() > REL_JUMP_M {
                        let s = &mut active.shaper;
                        let moved = platform - last_platform;
                        let (p, v) = (s.position(), s.velocity());
                        s.reset(p - moved, v);
                    }
                }
                active.last = Some((platform, rel));
                active.shaper.set_max_descent(max_descent_mps);
                let (p, v) = active.shaper.step(target_in_world_m - platform, dt);
                self.reference = Reference {
                    pos_in_world_m: platform + p,
                    vel_in_world_mps: v,
                    yaw_rad: active.yaw_rad,
                };
                let previous = self.sticks.collective;
                let c = &self.landing_cfg;
                self.sticks = self.low.update(nav, &self.reference, dt);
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
                self.events.push(VehicleEvent::Landed { time_s: now });
                self.low.reset();
                self.sticks = idle_sticks();
            }
            LandingOutput::GiveUp => {
                let c = &self.landing_cfg;
                let went_around = st.go_arounds.len();
                let back_rh = st.rh_m;
                let reason = if phase_before == LandingPhase::Searching {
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
                self.events.push(VehicleEvent::GaveUp { time_s: now, reason: reason.clone() });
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

        self.step_camera(now);
        let contact = self.world.truth().contact;
        if contact.touchdowns > self.touchdowns_reported {
            self.touchdowns_reported = contact.touchdowns;
            self.events
                .push(VehicleEvent::Touchdown { time_s: now, vz_mps: contact.touchdown_vz_mps });
        }

        self.tick += 1;
        if self.tick.is_multiple_of(self.control_every) {
            self.estimator.predict_to(now);
            if self.authority == Authority::Autonomous {
                if self.estimator.ready() {
                    let nav = self.estimator.estimate();
                    if std::mem::take(&mut self.awaiting_estimate) && self.mode == Mode::Assisted {
                        // Fly from where the estimate says the helicopter is; hold there unless
                        // a go-to came first.
                        self.assisted.restart_from(nav.pos_in_world_m, nav.vel_in_world_mps);
                        if !self.commanded {
                            let here = GoTo {
                                pos_in_world_m: nav.pos_in_world_m,
                                yaw_rad: nav.euler_rad.z,
                            };
                            self.assisted.go_to(here);
                        }
                    }
                    self.control(&nav, now);
                } else if self.mode != Mode::Idle {
                    // Nothing to fly on yet (the first GPS fix is still in flight): the
                    // stabiliser holds attitude with centred sticks.
                    self.sticks = Sticks::CENTRED;
                }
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
