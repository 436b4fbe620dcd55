//! The vehicle: the plant and the flight stack's autopilot composed. The plant is the simulated
//! world, its sensors and their delay lines, the skids' contact sensor and the camera's
//! renderer; the autopilot (`flight::autopilot`) is everything the helicopter would carry. A
//! step moves the world with the autopilot's sticks, hands the autopilot what the sensors
//! deliver on that tick (GPS, compass, the attitude reference, camera frames, a touchdown; with `[sim] estimator =
//! "truth"` the truth as a whole navigation state, the only place it crosses) and steps it.
//!
//! The commands and the pilot's receiver go to the autopilot with the vehicle's time; its
//! events are drained by whoever steps the vehicle ([`Vehicle::drain_events`]). Time is the
//! simulation's: nothing here reads a wall clock. Frames: world ENU.

use nalgebra::Vector3;
use std::sync::Arc;

use crate::config::AirsideConfig;
use crate::control::assisted::GoTo;
use crate::control::landing::LandingStatus;
use crate::control::low_level::LowLevel;
use crate::control::takeoff::TakeoffPhase;
use crate::control::{Reference, Sticks};
use crate::fusion::NavState;
use crate::rng::{self, SimRng};
use crate::sensors::ahrs::Ahrs;
use crate::sensors::broadcast::Broadcast;
use crate::sensors::camera::{CameraFrame, CameraSensor, Developing, Renderer};
use crate::sensors::compass::Compass;
use crate::sensors::contact::ContactSensor;
use crate::sensors::gps::Gps;
use crate::sensors::{
    AttitudeReading, CompassReading, DelayLine, GpsFix, PlatformBroadcast, Timestamped, step_sensor,
};
use crate::sim::{EstimatorKind, World, WorldTruth};
use crate::truth::nav_from_truth;
use crate::vision::{CameraModel, Pattern, Vision, VisionOutput, VisionParams};
use flight::autopilot::{Autopilot, NavSource, Start};

pub use flight::autopilot::{
    Authority, CommandError, LandingEnd, LandingEndKind, Mode, PilotInput, VehicleEvent,
    VehicleEventKind,
};

mod camera;
mod parts;

use parts::CameraRig;

/// What the sensors delivered on the last tick, for telemetry and tracks.
#[derive(Debug, Clone, Default)]
pub struct Delivered {
    pub gps: Option<Timestamped<GpsFix>>,
    pub compass: Option<Timestamped<CompassReading>>,
    /// The truck's broadcast of its own position and velocity.
    pub broadcast: Option<Timestamped<PlatformBroadcast>>,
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

/// The whole simulated vehicle: the plant and the autopilot that flies it.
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
    /// The truck's broadcast, when there is a truck and it sends one, with its own stream.
    broadcast: Option<(Broadcast, DelayLine<PlatformBroadcast>, SimRng)>,
    contact: ContactSensor,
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
    delivered: Delivered,
    autopilot: Autopilot,
}

impl std::fmt::Debug for Vehicle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Vehicle")
            .field("time_s", &self.time_s())
            .field("autopilot", &self.autopilot)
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
        let (camera, vision) = match camera {
            Some((pattern, model)) => {
                let rig = CameraRig {
                    sensor: CameraSensor::new(&cfg.camera, model, pattern.clone(), seed),
                    line: DelayLine::new(cfg.camera.rate_hz, cfg.camera.latency_s, 0.0103),
                    rng: rng::stream(seed, "camera"),
                };
                (Some(rig), Some(Vision::new(pattern, model, VisionParams::default())))
            }
            None => (None, None),
        };
        let world = World::new(cfg.plant(), seed);
        let mut sensor_rng = rng::stream(seed, "sensors");
        let gps = Gps::new(&cfg.gps, &mut sensor_rng);
        let compass = Compass::new(&cfg.compass, &mut sensor_rng);
        let ahrs = cfg.ahrs.enabled.then(|| {
            let mut g = rng::stream(seed, "ahrs");
            let line = DelayLine::new(cfg.ahrs.rate_hz, cfg.ahrs.latency_s, 0.0007);
            (Ahrs::new(&cfg.ahrs, &mut g), line, g)
        });
        let carried = cfg.truck.enabled || cfg.ship.enabled;
        let broadcast = (carried && cfg.truck_broadcast.enabled).then(|| {
            let b = &cfg.truck_broadcast;
            let mut g = rng::stream(seed, "truck-broadcast");
            (Broadcast::new(b, &mut g), DelayLine::new(b.rate_hz, b.latency_s, 0.0031), g)
        });
        // The one switch between flying on the EKF and on the truth (`[sim] estimator`).
        let nav = match cfg.sim.estimator {
            EstimatorKind::Ekf => NavSource::ekf(&cfg.ekf, cfg.camera.body_from_camera()),
            EstimatorKind::Truth => NavSource::external(nav_from_truth(world.truth())),
        };
        // Standing on the surface at the start: the motor idles until a take-off.
        let platform = world.truth().platform;
        let on_ground =
            world.skid_points_in_world().iter().any(|p| p.z <= platform.surface_height_m(p) + 0.01);
        let start = Start {
            time_s: world.time_s(),
            hold: GoTo {
                pos_in_world_m: world.truth().heli.pos_in_world_m,
                yaw_rad: cfg.initial.yaw_deg.to_radians(),
            },
            on_ground,
        };
        let autopilot = Autopilot::new(&cfg.autopilot(), nav, vision, start);
        Self {
            gps_line: DelayLine::new(cfg.gps.rate_hz, cfg.gps.latency_s, 0.0),
            compass_line: DelayLine::new(cfg.compass.rate_hz, cfg.compass.latency_s, 0.0005),
            world,
            gps,
            compass,
            sensor_rng,
            ahrs,
            broadcast,
            contact: ContactSensor::default(),
            estimator_kind: cfg.sim.estimator,
            camera,
            last_camera: None,
            camera_complete_every: 1,
            frames_delivered: 0,
            camera_tap_every: 0,
            tapped_frame: None,
            camera_error,
            delivered: Delivered::default(),
            autopilot,
        }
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
        self.autopilot.estimate()
    }

    pub fn mode(&self) -> Mode {
        self.autopilot.mode()
    }

    pub fn estimator_kind(&self) -> EstimatorKind {
        self.estimator_kind
    }

    pub fn authority(&self) -> Authority {
        self.autopilot.authority()
    }

    pub fn reference(&self) -> &Reference {
        self.autopilot.reference()
    }

    /// The sticks acting on the stabiliser now (the computer's or the pilot's).
    pub fn sticks(&self) -> Sticks {
        self.autopilot.sticks()
    }

    pub fn low_level(&self) -> &LowLevel {
        self.autopilot.low_level()
    }

    pub fn delivered(&self) -> &Delivered {
        &self.delivered
    }

    pub fn gps_bias_m(&self) -> Vector3<f64> {
        self.gps.bias_m()
    }

    /// The truck broadcast receiver's bias now (truth), when there is one.
    pub fn broadcast_bias_m(&self) -> Option<Vector3<f64>> {
        self.broadcast.as_ref().map(|(b, _, _)| b.bias_m())
    }

    /// The last truck broadcast the autopilot was handed.
    pub fn last_platform_broadcast(&self) -> Option<&Timestamped<PlatformBroadcast>> {
        self.autopilot.last_platform_broadcast()
    }

    pub fn time_s(&self) -> f64 {
        self.world.time_s()
    }

    /// The current go-to target.
    pub fn target(&self) -> GoTo {
        self.autopilot.target()
    }

    /// The landing's state: the one in progress, else the last one.
    pub fn landing_status(&self) -> Option<&LandingStatus> {
        self.autopilot.landing_status()
    }

    /// Whether a landing is in progress.
    pub fn is_landing(&self) -> bool {
        self.autopilot.is_landing()
    }

    /// How the last landing ended (`None` while none has).
    pub fn landing_end(&self) -> Option<&LandingEnd> {
        self.autopilot.landing_end()
    }

    /// Whether the estimate holds a platform to land on (a prior was given, or vision placed
    /// it): without one a landing is refused.
    pub fn platform_known(&self) -> bool {
        self.autopilot.platform_known()
    }

    /// The take-off's phase, while taking off.
    pub fn takeoff_phase(&self) -> Option<TakeoffPhase> {
        self.autopilot.takeoff_phase()
    }

    /// On the ground with the motor at idle.
    pub fn is_landed(&self) -> bool {
        self.autopilot.is_landed()
    }

    /// The autopilot's events since the last call, in the order they happened. Whoever steps
    /// the vehicle calls it after every step (and after commands), so nothing piles up.
    pub fn drain_events(&mut self) -> Vec<VehicleEvent> {
        self.autopilot.drain_events()
    }

    /// Assisted mode: fly to `target` and hold there.
    pub fn go_to(&mut self, target: GoTo) -> Result<(), CommandError> {
        self.autopilot.go_to(target, self.world.time_s())
    }

    /// Assisted hold where the helicopter is now (by the estimate).
    pub fn hold(&mut self) -> Result<(), CommandError> {
        self.autopilot.hold(self.world.time_s())
    }

    /// The approximate platform position given before the flight: the estimator starts its
    /// platform states there.
    pub fn set_platform_prior(
        &mut self,
        pos_in_world_m: Vector3<f64>,
        heading_rad: f64,
    ) -> Result<(), CommandError> {
        self.autopilot.set_platform_prior(pos_in_world_m, heading_rad)
    }

    /// Landing mode: Algorithm 2 from where the helicopter is (refused without a platform).
    pub fn land(&mut self) -> Result<(), CommandError> {
        self.autopilot.land(self.world.time_s())
    }

    /// Abort a landing: climb back to the safe height above the platform, then hold.
    pub fn abort(&mut self) -> Result<(), CommandError> {
        self.autopilot.abort(self.world.time_s())
    }

    /// Autonomous take-off from the ground to `height_m` above it.
    pub fn take_off(&mut self, height_m: f64) -> Result<(), CommandError> {
        self.autopilot.take_off(height_m, self.world.time_s())
    }

    /// New landing and take-off configuration (validated by the caller as the TOML
    /// configuration is), for the next landing and take-off (`PARAM_SET` over MAVLink).
    pub fn set_landing_takeoff_config(
        &mut self,
        landing: flight::control::landing::LandingConfig,
        takeoff: flight::control::takeoff::TakeoffConfig,
    ) {
        self.autopilot.set_landing_takeoff_config(landing, takeoff);
    }

    /// The safety pilot's receiver: sticks and the switch, received now.
    pub fn pilot_input(&mut self, input: PilotInput) {
        self.autopilot.pilot_input(input, self.world.time_s());
    }

    /// Vehicle seconds since the last pilot input (`None`: none yet).
    pub fn pilot_age_s(&self) -> Option<f64> {
        self.autopilot.pilot_age_s(self.world.time_s())
    }

    /// One physics tick: the plant moves on the sticks of the last, the autopilot is handed
    /// what the sensors deliver now and steps.
    pub fn step(&mut self) {
        self.world.step(self.autopilot.sticks());
        let now = self.world.time_s();
        let truth = self.world.truth();

        if self.estimator_kind == EstimatorKind::Truth {
            // The truth baseline: the one place the truth crosses, as a whole navigation state.
            self.autopilot.external_nav(nav_from_truth(truth));
        }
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
            self.autopilot.gps(m);
        }
        if let Some(m) = &self.delivered.compass {
            self.autopilot.compass(m);
        }
        if let Some((ahrs, line, g)) = &mut self.ahrs
            && let Some(m) = step_sensor(ahrs, line, truth, now, g)
        {
            self.autopilot.attitude(&m);
        }
        self.delivered.broadcast = match &mut self.broadcast {
            Some((b, line, g)) => step_sensor(b, line, truth, now, g),
            None => None,
        };
        if let Some(m) = &self.delivered.broadcast {
            self.autopilot.platform_broadcast(m);
        }

        self.step_camera(now);
        if let Some(m) = self.contact.step(self.world.truth(), now) {
            self.autopilot.touchdown(&m);
        }
        self.autopilot.step(now);
    }

    /// Runs for `seconds` of simulation time.
    pub fn run_for(&mut self, seconds: f64) {
        let steps = (seconds / self.world.dt_s()).round() as u64;
        for _ in 0..steps {
            self.step();
        }
    }
}
