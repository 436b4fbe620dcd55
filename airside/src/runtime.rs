//! The vehicle loop: one physics tick of the world, the sensors that fire on it, the estimator,
//! and (at the control rate) the high- and low-level controllers.
//!
//! This is the only place that wires modules together; each of them stays pure. Time is the
//! simulation's: nothing here reads a wall clock.

use nalgebra::Vector3;

use crate::config::AirsideConfig;
use crate::control::assisted::{Assisted, GoTo};
use crate::control::low_level::LowLevel;
use crate::control::{Reference, Sticks};
use crate::fusion::ekf::Ekf;
use crate::fusion::vision::nominal_body_from_camera;
use crate::fusion::{Estimator, NavState, TruthEstimator};
use crate::rng::{self, SimRng};
use crate::sensors::compass::Compass;
use crate::sensors::gps::Gps;
use crate::sensors::{CompassReading, DelayLine, GpsFix, Timestamped, step_sensor};
use crate::sim::{EstimatorKind, World, WorldTruth};

/// The high-level controller's mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Assisted,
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
    estimator_kind: EstimatorKind,
    /// Until the estimator is ready the sticks stay centred; then the hold (and the shaped
    /// reference) restart from the estimate, so nothing flies on the true start position.
    awaiting_estimate: bool,
    commanded: bool,
    low: LowLevel,
    assisted: Assisted,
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
        // The one switch between flying on the EKF and flying on the truth (`[sim] estimator`).
        let estimator: Box<dyn Estimator> = match cfg.sim.estimator {
            // TODO(camera config): take the mount from the `[camera]` section once it lands.
            EstimatorKind::Ekf => Box::new(Ekf::new(&cfg.ekf, nominal_body_from_camera())),
            EstimatorKind::Truth => Box::new(TruthEstimator::new()),
        };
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
            estimator_kind: cfg.sim.estimator,
            awaiting_estimate: true,
            commanded: false,
            low: LowLevel::new(&cfg.control),
            assisted: Assisted::new(&cfg.control.assisted, hold),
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

    pub fn estimator_kind(&self) -> EstimatorKind {
        self.estimator_kind
    }

    /// The approximate platform (world frame, heading about world z, 1σ metres) the landing mode
    /// is given before the flight.
    pub fn set_platform_prior(
        &mut self,
        pos_in_world_m: Vector3<f64>,
        heading_rad: f64,
        sigma_m: f64,
    ) {
        self.estimator.set_platform_prior(pos_in_world_m, heading_rad, sigma_m);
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
        self.mode = Mode::Assisted;
        self.commanded = true;
        self.assisted.go_to(target);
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

        self.tick += 1;
        if self.tick % self.control_every == 0 {
            self.estimator.predict_to(now);
            if !self.estimator.ready() {
                // Nothing to fly on yet (the first GPS fix is still in flight): the stabiliser
                // holds attitude with centred sticks.
                self.sticks = Sticks::CENTRED;
                return;
            }
            let nav = self.estimator.estimate();
            if self.awaiting_estimate {
                self.awaiting_estimate = false;
                if self.estimator_kind != EstimatorKind::Truth {
                    if !self.commanded {
                        let hold =
                            GoTo { pos_in_world_m: nav.pos_in_world_m, yaw_rad: nav.euler_rad.z };
                        self.assisted.go_to(hold);
                    }
                    self.assisted.restart_from(nav.pos_in_world_m, nav.vel_in_world_mps);
                }
            }
            self.reference = match self.mode {
                Mode::Assisted => self.assisted.update(self.control_dt_s),
            };
            self.sticks = self.low.update(&nav, &self.reference, self.control_dt_s);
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
