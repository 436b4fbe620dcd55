//! The vehicle loop: one physics tick of the world, the sensors that fire on it, the estimator,
//! and (at the control rate) the high- and low-level controllers.
//!
//! This is the only place that wires modules together; each of them stays pure. Time is the
//! simulation's: nothing here reads a wall clock.

use nalgebra::Vector3;

use crate::config::AirsideConfig;
use crate::control::assisted::{Assisted, AssistedConfig, GoTo, ReferenceShaper};
use crate::control::landing::{Landing, LandingConfig, LandingOutput, LandingStatus};
use crate::control::low_level::LowLevel;
use crate::control::{Reference, Sticks};
use crate::fusion::{Estimator, NavState, TruthEstimator};
use crate::rng::{self, SimRng};
use crate::sensors::compass::Compass;
use crate::sensors::gps::Gps;
use crate::sensors::{CompassReading, DelayLine, GpsFix, Timestamped, step_sensor};
use crate::sim::{World, WorldTruth};

/// The high-level controller's mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Fly to the operator's go-to and hold.
    Assisted,
    /// Algorithm 2: find the platform and land on it.
    Landing,
}

/// Why the vehicle refused a command.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CommandError {
    #[error("no platform position is known: set the approximate platform position first")]
    NoPlatformPrior,
    #[error("already landed: take off first")]
    Landed,
    #[error("not landing: nothing to abort")]
    NotLanding,
    #[error("invalid argument: {0}")]
    Invalid(String),
}

/// Something that happened, for logs, telemetry events and reports.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum VehicleEvent {
    ModeChanged { time_s: f64, mode: Mode },
    Step { time_s: f64, rh_from_m: f64, rh_to_m: f64 },
    TargetFound { time_s: f64 },
    TargetLost { time_s: f64 },
    Touchdown { time_s: f64, vz_mps: f64 },
    Landed { time_s: f64 },
    GaveUp { time_s: f64, reason: String },
    Aborted { time_s: f64 },
}

/// What the sensors delivered on the last tick, for telemetry and tracks.
#[derive(Debug, Clone, Default)]
pub struct Delivered {
    pub gps: Option<Timestamped<GpsFix>>,
    pub compass: Option<Timestamped<CompassReading>>,
}

/// The whole simulated vehicle: world, sensors, estimator and controllers.
#[derive(Debug)]
pub struct Vehicle {
    world: World,
    gps: Gps,
    gps_line: DelayLine<GpsFix>,
    compass: Compass,
    compass_line: DelayLine<CompassReading>,
    sensor_rng: SimRng,
    estimator: Box<dyn Estimator>,
    low: LowLevel,
    assisted: Assisted,
    assisted_cfg: AssistedConfig,
    landing_cfg: LandingConfig,
    landing: Option<(Landing, ReferenceShaper, f64)>,
    landed: bool,
    events: Vec<VehicleEvent>,
    target_in_view: bool,
    touchdown_reported: bool,
    mode: Mode,
    sticks: Sticks,
    reference: Reference,
    control_every: u64,
    control_dt_s: f64,
    tick: u64,
    delivered: Delivered,
}

impl std::fmt::Debug for dyn Estimator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("dyn Estimator")
    }
}

impl Vehicle {
    /// A vehicle from the configuration and a seed: the same seed gives the same run.
    pub fn new(cfg: &AirsideConfig, seed: u64) -> Self {
        let world = World::new(cfg, rng::stream(seed, "world"));
        let mut sensor_rng = rng::stream(seed, "sensors");
        let gps = Gps::new(&cfg.gps, &mut sensor_rng);
        let compass = Compass::new(&cfg.compass, &mut sensor_rng);
        let estimator: Box<dyn Estimator> = Box::new(TruthEstimator::new());
        let start = world.truth().heli.pos_in_world_m;
        let yaw = cfg.initial.yaw_deg.to_radians();
        let hold = GoTo { pos_in_world_m: start, yaw_rad: yaw };
        let control_every =
            (cfg.sim.physics_rate_hz / cfg.sim.control_rate_hz).round().max(1.0) as u64;
        let mut v = Self {
            gps_line: DelayLine::new(cfg.gps.rate_hz, cfg.gps.latency_s, 0.0),
            compass_line: DelayLine::new(cfg.compass.rate_hz, cfg.compass.latency_s, 0.0005),
            world,
            gps,
            compass,
            sensor_rng,
            estimator,
            low: LowLevel::new(&cfg.control),
            assisted: Assisted::new(&cfg.control.assisted, hold),
            assisted_cfg: cfg.control.assisted.clone(),
            landing_cfg: cfg.landing.clone(),
            landing: None,
            landed: false,
            events: Vec::new(),
            target_in_view: false,
            touchdown_reported: false,
            mode: Mode::Assisted,
            sticks: Sticks::CENTRED,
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

    pub fn reference(&self) -> &Reference {
        &self.reference
    }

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

    /// Assisted mode: fly to `target` and hold there.
    pub fn go_to(&mut self, target: GoTo) {
        self.enter_assisted();
        self.assisted.go_to(target);
    }

    /// Assisted hold where the helicopter is now (by the estimate).
    pub fn hold(&mut self) {
        let nav = self.estimator.estimate();
        self.enter_assisted();
        self.assisted.go_to(GoTo { pos_in_world_m: nav.pos_in_world_m, yaw_rad: nav.euler_rad.z });
        self.assisted.restart_from(nav.pos_in_world_m, nav.vel_in_world_mps);
    }

    /// The approximate platform position given before the flight: the estimator starts its
    /// platform states there.
    pub fn set_platform_prior(&mut self, pos_in_world_m: Vector3<f64>, heading_rad: f64) {
        self.estimator.set_platform_prior(pos_in_world_m, heading_rad);
    }

    /// Landing mode: Algorithm 2 from where the helicopter is.
    pub fn land(&mut self) -> Result<(), CommandError> {
        if self.landed {
            return Err(CommandError::Landed);
        }
        if self.mode == Mode::Landing {
            return Ok(());
        }
        let nav = self.estimator.estimate();
        let now = self.time_s();
        let mut shaper = ReferenceShaper::new(
            &AssistedConfig {
                max_speed_mps: self.landing_cfg.max_speed_mps,
                max_accel_mps2: self.landing_cfg.max_accel_mps2,
                max_descent_mps: self.landing_cfg.step_descent_mps,
                ..self.assisted_cfg.clone()
            },
            nav.pos_in_world_m,
        );
        shaper.reset(self.reference.pos_in_world_m, self.reference.vel_in_world_mps);
        self.landing =
            Some((Landing::new(&self.landing_cfg, now), shaper, self.assisted.target().yaw_rad));
        self.set_mode(Mode::Landing);
        Ok(())
    }

    /// Abort a landing: climb back to the safe height above the platform, then hold.
    pub fn abort(&mut self) -> Result<(), CommandError> {
        if self.mode != Mode::Landing {
            return Err(CommandError::NotLanding);
        }
        let nav = self.estimator.estimate();
        let safe_z = nav.platform.pos_in_world_m.z + self.landing_cfg.abort_height_m;
        let yaw = nav.euler_rad.z;
        self.enter_assisted();
        self.assisted.restart_from(nav.pos_in_world_m, nav.vel_in_world_mps);
        let p = nav.pos_in_world_m;
        self.assisted
            .go_to(GoTo { pos_in_world_m: Vector3::new(p.x, p.y, safe_z.max(p.z)), yaw_rad: yaw });
        self.landed = false;
        self.events.push(VehicleEvent::Aborted { time_s: self.time_s() });
        Ok(())
    }

    /// The landing's state, while landing (or after it ended in landed).
    pub fn landing_status(&self) -> Option<&LandingStatus> {
        self.landing.as_ref().map(|(l, _, _)| l.status())
    }

    /// Whether the landing mode has put the helicopter down and idled the motor.
    pub fn is_landed(&self) -> bool {
        self.landed
    }

    /// Events since the last call.
    pub fn drain_events(&mut self) -> Vec<VehicleEvent> {
        std::mem::take(&mut self.events)
    }

    fn set_mode(&mut self, mode: Mode) {
        if self.mode != mode {
            self.mode = mode;
            self.events.push(VehicleEvent::ModeChanged { time_s: self.time_s(), mode });
        }
    }

    fn enter_assisted(&mut self) {
        if self.mode == Mode::Landing {
            // Carry the flown reference over so the switch does not jerk the helicopter.
            self.assisted
                .restart_from(self.reference.pos_in_world_m, self.reference.vel_in_world_mps);
            self.landing = None;
        }
        self.set_mode(Mode::Assisted);
    }

    /// The high-level controller: the reference (and, once landed, idle sticks).
    fn high_level(&mut self, nav: &NavState, now: f64) -> Option<Sticks> {
        match self.mode {
            Mode::Assisted => {
                self.reference = self.assisted.update(self.control_dt_s);
                None
            }
            Mode::Landing => {
                let Some((landing, shaper, yaw)) = self.landing.as_mut() else {
                    self.set_mode(Mode::Assisted);
                    return None;
                };
                let before = landing.status().steps.len();
                let out = landing.update(nav, nav.diagnostics.last_vision_s, now);
                let st = landing.status();
                let in_view = st.target_in_view;
                let new_steps: Vec<VehicleEvent> = st.steps[before..]
                    .iter()
                    .map(|e| VehicleEvent::Step {
                        time_s: e.time_s,
                        rh_from_m: e.rh_from_m,
                        rh_to_m: e.rh_to_m,
                    })
                    .collect();
                let yaw = *yaw;
                let sticks = match out {
                    LandingOutput::Fly { target_in_world_m, max_descent_mps } => {
                        shaper.set_max_descent(max_descent_mps);
                        let (p, v) = shaper.step(target_in_world_m, self.control_dt_s);
                        self.reference =
                            Reference { pos_in_world_m: p, vel_in_world_mps: v, yaw_rad: yaw };
                        None
                    }
                    LandingOutput::Idle => {
                        if !self.landed {
                            self.landed = true;
                            self.events.push(VehicleEvent::Landed { time_s: now });
                        }
                        Some(Sticks { collective: -1.0, ..Sticks::CENTRED })
                    }
                    LandingOutput::GiveUp => {
                        self.events.push(VehicleEvent::GaveUp {
                            time_s: now,
                            reason: "the target was not in view in time".to_string(),
                        });
                        self.hold();
                        None
                    }
                };
                self.events.extend(new_steps);
                if in_view != self.target_in_view {
                    self.target_in_view = in_view;
                    self.events.push(if in_view {
                        VehicleEvent::TargetFound { time_s: now }
                    } else {
                        VehicleEvent::TargetLost { time_s: now }
                    });
                }
                sticks
            }
        }
    }

    /// The current go-to target.
    pub fn target(&self) -> GoTo {
        self.assisted.target()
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

        if !self.touchdown_reported
            && let Some(t) = self.world.truth().contact.touchdown_at_s
        {
            self.touchdown_reported = true;
            let vz = self.world.truth().contact.touchdown_vz_mps;
            self.events.push(VehicleEvent::Touchdown { time_s: t, vz_mps: vz });
        }
        self.tick += 1;
        if self.tick.is_multiple_of(self.control_every) {
            self.estimator.predict_to(now);
            let nav = self.estimator.estimate();
            match self.high_level(&nav, now) {
                Some(idle) => {
                    // On the ground with the motor at idle: keep the integrators from winding.
                    self.low.reset();
                    self.sticks = idle;
                }
                None => self.sticks = self.low.update(&nav, &self.reference, self.control_dt_s),
            }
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
