//! The simulated world: a ~5 kg electric model helicopter (Align T-REX 600 class) flown through
//! a Helicommand-like stabiliser, in wind, with ground effect, landing on a rigid platform.
//!
//! Frames: world ENU (metres, z up; the ground is z = 0); body FLU. The helicopter's position is
//! its centre of mass; skid contact points and the rotor hub are offsets in the body frame. The
//! platform's position is the centre of its top surface.
//!
//! Fixed-step physics (about 1 kHz, semi-implicit Euler). Time is an input; all randomness comes
//! from the world's own seeded stream.

mod heli;
mod wind;

pub use heli::{ContactConfig, GroundEffectConfig, HeliConfig, HeliState, ground_effect_ratio};
pub use wind::{Wind, WindConfig};

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, check};
use crate::control::Sticks;
use crate::frames::{rot_z, world_from_body_euler};
use crate::rng::SimRng;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// Physics steps per second.
    pub physics_rate_hz: f64,
    /// Low-level control updates per second.
    pub control_rate_hz: f64,
    /// What the controllers fly on: the EKF (flight) or the simulated truth (to test the world
    /// and the controllers alone).
    pub estimator: EstimatorKind,
    /// Whether the camera renders frames and the vision system reads them in the loop (off for
    /// fast tests of the world and the controllers alone).
    pub camera_in_loop: bool,
}

/// The `[sim] estimator` key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum EstimatorKind {
    Ekf,
    Truth,
}

impl SimConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "physics_rate_hz", self.physics_rate_hz, 100.0, 10_000.0)?;
        check::in_range(s, "control_rate_hz", self.control_rate_hz, 10.0, self.physics_rate_hz)
    }
}

/// Where the platform is, in the world.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlatformConfig {
    /// Board centre, world x/y.
    pub position_m: [f64; 2],
    /// Height of the board's top surface above the ground (0 = lying on the ground).
    pub height_m: f64,
    pub heading_deg: f64,
    /// The board's size; the pattern file (`assets/platform.toml`) overrides it when loaded.
    pub board_size_m: [f64; 2],
}

impl PlatformConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::all_finite(s, "position_m", &self.position_m)?;
        check::in_range(s, "height_m", self.height_m, 0.0, 10.0)?;
        check::finite(s, "heading_deg", self.heading_deg)?;
        check::all_positive(s, "board_size_m", &self.board_size_m)
    }
}

/// Where the helicopter starts.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialConfig {
    /// Centre of mass, world frame.
    pub position_m: [f64; 3],
    pub velocity_mps: [f64; 3],
    pub yaw_deg: f64,
}

impl InitialConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::all_finite(s, "position_m", &self.position_m)?;
        check::all_finite(s, "velocity_mps", &self.velocity_mps)?;
        check::finite(s, "yaw_deg", self.yaw_deg)
    }
}

/// The platform as it truly is.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PlatformTruth {
    /// Centre of the top surface, world frame.
    pub pos_in_world_m: Vector3<f64>,
    pub heading_rad: f64,
    pub size_m: Vector2<f64>,
}

impl PlatformTruth {
    /// Whether a world point's x/y lies over the board.
    pub fn covers(&self, pos_in_world_m: &Vector3<f64>) -> bool {
        let d = pos_in_world_m - self.pos_in_world_m;
        let local = rot_z(-self.heading_rad) * Vector3::new(d.x, d.y, 0.0);
        local.x.abs() <= 0.5 * self.size_m.x && local.y.abs() <= 0.5 * self.size_m.y
    }

    /// Height of the surface (board top or ground) under a world point.
    pub fn surface_height_m(&self, pos_in_world_m: &Vector3<f64>) -> f64 {
        if self.covers(pos_in_world_m) { self.pos_in_world_m.z } else { 0.0 }
    }
}

/// Contact between the skids and the surface.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactState {
    /// Skid points touching the surface now (0 to 4).
    pub points_in_contact: u8,
    /// Whether any touching point is on the platform.
    pub on_platform: bool,
    /// First touchdown after being airborne, and the vertical speed then.
    pub touchdown_at_s: Option<f64>,
    pub touchdown_vz_mps: f64,
    /// Time since all skid points have rested on the surface with the body nearly still.
    pub settled_for_s: f64,
    /// Time since the last skid left the surface (0 while touching).
    pub airborne_for_s: f64,
    /// Touchdowns so far (airborne to touching), bounces included.
    pub touchdowns: u32,
}

impl ContactState {
    /// Resting on the surface: all skids down and still for half a second.
    pub fn settled(&self) -> bool {
        self.settled_for_s >= 0.5
    }
}

/// Everything true about the world at one instant.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WorldTruth {
    pub time_s: f64,
    pub heli: HeliState,
    pub platform: PlatformTruth,
    pub wind_mps: Vector3<f64>,
    pub contact: ContactState,
    /// Thrust after rotor lag and ground effect, newtons.
    pub thrust_n: f64,
    /// Ground-effect thrust ratio T_IGE / T_OGE now.
    pub ground_effect_ratio: f64,
}

/// The simulated world.
#[derive(Debug, Clone)]
pub struct World {
    heli: heli::Helicopter,
    wind: Wind,
    truth: WorldTruth,
    dt_s: f64,
    step_count: u64,
    rng: SimRng,
}

impl World {
    /// A world from the configuration, with its own random stream.
    pub fn new(cfg: &crate::config::AirsideConfig, mut rng: SimRng) -> Self {
        let p = &cfg.platform;
        let platform = PlatformTruth {
            pos_in_world_m: Vector3::new(p.position_m[0], p.position_m[1], p.height_m),
            heading_rad: p.heading_deg.to_radians(),
            size_m: Vector2::new(p.board_size_m[0], p.board_size_m[1]),
        };
        let i = &cfg.initial;
        let state = HeliState {
            pos_in_world_m: Vector3::from(i.position_m),
            vel_in_world_mps: Vector3::from(i.velocity_mps),
            world_from_body: world_from_body_euler(0.0, 0.0, i.yaw_deg.to_radians()),
            ..HeliState::default()
        };
        let heli = heli::Helicopter::new(
            &cfg.heli,
            &cfg.ground_effect,
            &cfg.contact,
            state,
            cfg.sim.physics_rate_hz,
        );
        let wind = Wind::new(&cfg.wind, &mut rng);
        let mut world = Self {
            heli,
            wind,
            truth: WorldTruth { platform, ..WorldTruth::default() },
            dt_s: 1.0 / cfg.sim.physics_rate_hz,
            step_count: 0,
            rng,
        };
        world.refresh_truth();
        world
    }

    /// Physics time step.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Simulation time now.
    pub fn time_s(&self) -> f64 {
        self.truth.time_s
    }

    /// The truth now.
    pub fn truth(&self) -> &WorldTruth {
        &self.truth
    }

    /// Mass of the helicopter.
    pub fn mass_kg(&self) -> f64 {
        self.heli.mass_kg()
    }

    /// Rotor hub height above the surface under it.
    pub fn rotor_height_m(&self) -> f64 {
        self.heli.rotor_height_m(&self.truth.platform)
    }

    /// The skid contact points in the world frame.
    pub fn skid_points_in_world(&self) -> [Vector3<f64>; 4] {
        self.heli.skid_points_in_world()
    }

    /// Moves the platform (for tests and scenarios).
    pub fn set_platform(&mut self, platform: PlatformTruth) {
        self.truth.platform = platform;
    }

    /// Imposes a gust on top of the wind's own (for tests and scenarios; zero: none).
    pub fn impose_gust(&mut self, gust_in_world_mps: Vector3<f64>) {
        self.wind.impose(gust_in_world_mps);
        self.refresh_truth();
    }

    /// Replaces the helicopter's state (for tests and scenarios).
    pub fn set_heli_state(&mut self, state: HeliState) {
        self.heli.set_state(state);
        self.refresh_truth();
    }

    /// Advances the world by one physics step with the given stick commands.
    pub fn step(&mut self, sticks: Sticks) {
        self.wind.step(self.dt_s, &mut self.rng);
        let wind = self.wind.velocity_mps();
        let now = (self.step_count + 1) as f64 * self.dt_s;
        self.heli.step(sticks.clamped(), wind, &self.truth.platform, now, self.dt_s);
        self.step_count += 1;
        // Time from the step count, so long runs do not accumulate rounding.
        self.truth.time_s = self.step_count as f64 * self.dt_s;
        self.refresh_truth();
    }

    fn refresh_truth(&mut self) {
        self.truth.heli = *self.heli.state();
        self.truth.wind_mps = self.wind.velocity_mps();
        self.truth.contact = *self.heli.contact();
        self.truth.thrust_n = self.heli.thrust_n();
        self.truth.ground_effect_ratio = self.heli.ground_effect_now();
    }
}
