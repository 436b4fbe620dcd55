//! The simulated world: a ~5 kg electric model helicopter (Align T-REX 600 class) flown through
//! a Helicommand-like stabiliser, in wind, with ground effect, landing on a rigid platform that
//! stands still, rides on a truck (`[truck]`, see [`truck`]) or on a ship's helideck in a seaway
//! (`[ship]`, see [`ship`]; the world's ground is then the mean sea surface).
//!
//! Frames: world ENU (metres, z up; the ground is z = 0); body FLU. The helicopter's position is
//! its centre of mass; skid contact points and the rotor hub are offsets in the body frame. The
//! platform's position is the centre of its top surface.
//!
//! Fixed-step physics (about 1 kHz, semi-implicit Euler). Time is an input; all randomness comes
//! from the world's own seeded streams (`world` for the wind, `truck` for the road's vibration,
//! `wake` for the truck's wake, `ship` for the sea, `airwake` for the ship's airwake).

pub mod airwake;
pub mod config;
mod gusts;
mod heli;
pub mod ship;
mod surface;
pub mod truck;
pub mod wake;
mod wind;

pub use heli::{HeliState, ground_effect_ratio};
pub use ship::{Ship, ShipConfig};
pub use surface::{ContactState, DeckLock, PlatformTruth};
pub use truck::{Truck, TruckConfig};
pub use wind::Wind;

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::control::Sticks;
use crate::frames::world_from_body_euler;
use crate::rng::SimRng;
pub use config::{
    ContactConfig, EstimatorKind, GroundEffectConfig, HeliConfig, InitialConfig, PlantConfig,
    PlatformConfig, SimConfig, WindConfig,
};

/// Everything true about the world at one instant.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WorldTruth {
    pub time_s: f64,
    pub heli: HeliState,
    pub platform: PlatformTruth,
    /// The air's velocity at the helicopter (the wind and, behind a truck, its wake).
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
    /// The vehicle the platform rides on, if any (`[truck] enabled`), and its wake.
    truck: Option<Truck>,
    wake: Option<wake::Wake>,
    /// The ship the platform rides on instead (`[ship] enabled`), and its airwake.
    ship: Option<Ship>,
    airwake: Option<airwake::Airwake>,
}

impl World {
    /// A world from the configuration and the run's seed (the world's streams are forked from
    /// it by name).
    pub fn new(cfg: PlantConfig<'_>, seed: u64) -> Self {
        let mut rng = crate::rng::stream(seed, "world");
        let p = cfg.platform;
        let size = Vector2::new(p.board_size_m[0], p.board_size_m[1]);
        let truck = cfg
            .truck
            .enabled
            .then(|| Truck::new(cfg.truck, &mut crate::rng::stream(seed, "truck")));
        let wake = (cfg.truck.enabled && cfg.truck.wake.enabled)
            .then(|| wake::Wake::new(&cfg.truck.wake, crate::rng::stream(seed, "wake")));
        // Exclusive with the truck (the configuration's validation refuses both).
        let ship = (cfg.ship.enabled && !cfg.truck.enabled)
            .then(|| Ship::new(cfg.ship, &mut crate::rng::stream(seed, "ship")));
        let airwake = (ship.is_some() && cfg.ship.airwake.enabled)
            .then(|| airwake::Airwake::new(&cfg.ship.airwake, crate::rng::stream(seed, "airwake")));
        let lock = (ship.is_some() && cfg.ship.lock.enabled).then_some(&cfg.ship.lock);
        let platform = match (&truck, &ship) {
            (Some(t), _) => t.platform_at(0.0, size),
            (None, Some(s)) => s.platform_at(0.0, size),
            (None, None) => PlatformTruth {
                pos_in_world_m: Vector3::new(p.position_m[0], p.position_m[1], p.height_m),
                heading_rad: p.heading_deg.to_radians(),
                size_m: size,
                ..PlatformTruth::default()
            },
        };
        let i = cfg.initial;
        let state = HeliState {
            pos_in_world_m: Vector3::from(i.position_m),
            vel_in_world_mps: Vector3::from(i.velocity_mps),
            world_from_body: world_from_body_euler(0.0, 0.0, i.yaw_deg.to_radians()),
            ..HeliState::default()
        };
        let heli = heli::Helicopter::new(
            cfg.heli,
            cfg.ground_effect,
            cfg.contact,
            lock,
            state,
            cfg.sim.physics_rate_hz,
        );
        let wind = Wind::new(cfg.wind, &mut rng);
        let mut world = Self {
            heli,
            wind,
            truth: WorldTruth { platform, ..WorldTruth::default() },
            dt_s: 1.0 / cfg.sim.physics_rate_hz,
            step_count: 0,
            rng,
            truck,
            wake,
            ship,
            airwake,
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

    /// The vehicle the platform rides on, if any.
    pub fn truck(&self) -> Option<&Truck> {
        self.truck.as_ref()
    }

    /// The ship the platform rides on, if any.
    pub fn ship(&self) -> Option<&Ship> {
        self.ship.as_ref()
    }

    /// Moves the platform (for tests and scenarios; a truck or ship moves it on at the next
    /// step).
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
        if let Some(w) = &mut self.wake {
            w.step(self.dt_s);
        }
        if let Some(w) = &mut self.airwake {
            w.step(self.dt_s);
        }
        let wind = self.air_velocity_mps();
        let now = (self.step_count + 1) as f64 * self.dt_s;
        self.heli.step(sticks.clamped(), wind, &self.truth.platform, now, self.dt_s);
        self.step_count += 1;
        // Time from the step count, so long runs do not accumulate rounding.
        self.truth.time_s = self.step_count as f64 * self.dt_s;
        if let Some(t) = &self.truck {
            self.truth.platform = t.platform_at(self.truth.time_s, self.truth.platform.size_m);
        }
        if let Some(s) = &self.ship {
            self.truth.platform = s.platform_at(self.truth.time_s, self.truth.platform.size_m);
        }
        self.refresh_truth();
    }

    /// The air's velocity at the helicopter: the wind, and the truck's wake or the ship's
    /// airwake where it reaches.
    fn air_velocity_mps(&self) -> Vector3<f64> {
        let wind = self.wind.velocity_mps();
        let at = &self.heli.state().pos_in_world_m;
        match (&self.wake, &self.airwake) {
            (Some(w), _) => wind + w.velocity_at(&self.truth.platform, at),
            (None, Some(a)) => wind + a.velocity_at(&self.truth.platform, &wind, at),
            (None, None) => wind,
        }
    }

    fn refresh_truth(&mut self) {
        self.truth.heli = *self.heli.state();
        self.truth.wind_mps = self.air_velocity_mps();
        self.truth.contact = *self.heli.contact();
        self.truth.thrust_n = self.heli.thrust_n();
        self.truth.ground_effect_ratio = self.heli.ground_effect_now();
    }
}
