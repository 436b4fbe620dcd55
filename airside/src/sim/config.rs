//! The plant's configuration: `[sim]`, `[heli]`, `[ground_effect]`, `[contact]`, `[wind]`,
//! `[platform]`, `[initial]` (and `[truck]`, in [`super::truck`], `[ship]`, in [`super::ship`]),
//! each with its validation. A leaf: the loader
//! (`airside::config`) composes these with the flight stack's tables.
//!
//! Frames: world ENU, metres; angles in degrees where the key says so (`_deg`).

use serde::{Deserialize, Serialize};

use flight::config::{ConfigError, check};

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

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeliConfig {
    pub mass_kg: f64,
    /// Principal moments of inertia about body x, y, z.
    pub inertia_kgm2: [f64; 3],
    pub rotor_radius_m: f64,
    /// Rotor hub above the centre of mass.
    pub rotor_hub_above_com_m: f64,
    /// Maximum thrust over the nominal weight (collective +1).
    pub max_thrust_over_weight: f64,
    /// Rotor lag from collective to thrust.
    pub rotor_lag_s: f64,
    /// Roll and pitch angle at full cyclic.
    pub max_tilt_deg: f64,
    /// Time constant of the stabiliser's attitude response.
    pub attitude_tau_s: f64,
    /// Time constant of the rate loop beneath it.
    pub rate_tau_s: f64,
    /// Torque the rotor head can make about each body axis.
    pub max_torque_nm: [f64; 3],
    /// Yaw rate at full yaw stick.
    pub max_yaw_rate_dps: f64,
    /// Delay from stick command to the servos.
    pub actuator_delay_s: f64,
    /// Linear drag coefficients along body x, y, z (N per m/s of air-relative speed).
    pub drag_linear_ns_per_m: [f64; 3],
    /// Quadratic drag coefficients along body x, y, z (N per (m/s)²).
    pub drag_quadratic_ns2_per_m2: [f64; 3],
    /// Rotational drag about body x, y, z (N m per rad/s).
    pub rotational_drag_nms: [f64; 3],
    /// Skid contact points: half-length along x, half-width along y, and drop below the centre
    /// of mass.
    pub skid_half_length_m: f64,
    pub skid_half_width_m: f64,
    pub skid_drop_m: f64,
}

impl HeliConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::positive(s, "mass_kg", self.mass_kg)?;
        check::all_positive(s, "inertia_kgm2", &self.inertia_kgm2)?;
        check::positive(s, "rotor_radius_m", self.rotor_radius_m)?;
        check::non_negative(s, "rotor_hub_above_com_m", self.rotor_hub_above_com_m)?;
        check::in_range(s, "max_thrust_over_weight", self.max_thrust_over_weight, 1.05, 5.0)?;
        check::positive(s, "rotor_lag_s", self.rotor_lag_s)?;
        check::in_range(s, "max_tilt_deg", self.max_tilt_deg, 1.0, 60.0)?;
        check::positive(s, "attitude_tau_s", self.attitude_tau_s)?;
        check::positive(s, "rate_tau_s", self.rate_tau_s)?;
        check::all_positive(s, "max_torque_nm", &self.max_torque_nm)?;
        check::positive(s, "max_yaw_rate_dps", self.max_yaw_rate_dps)?;
        check::in_range(s, "actuator_delay_s", self.actuator_delay_s, 0.0, 1.0)?;
        check::all_non_negative(s, "drag_linear_ns_per_m", &self.drag_linear_ns_per_m)?;
        check::all_non_negative(s, "drag_quadratic_ns2_per_m2", &self.drag_quadratic_ns2_per_m2)?;
        check::all_non_negative(s, "rotational_drag_nms", &self.rotational_drag_nms)?;
        check::positive(s, "skid_half_length_m", self.skid_half_length_m)?;
        check::positive(s, "skid_half_width_m", self.skid_half_width_m)?;
        check::positive(s, "skid_drop_m", self.skid_drop_m)
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundEffectConfig {
    pub enabled: bool,
    /// The Cheeseman-Bennett formula is singular at z = R/4: heights are clamped to this
    /// multiple of the rotor radius.
    pub min_height_over_radius: f64,
}

impl GroundEffectConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "min_height_over_radius", self.min_height_over_radius, 0.3, 10.0)
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactConfig {
    /// Spring and damper of each of the four skid contact points.
    pub stiffness_n_per_m: f64,
    pub damping_ns_per_m: f64,
    /// Coulomb friction coefficient.
    pub friction_mu: f64,
    /// Slip speed below which friction is regularised (viscous).
    pub friction_slip_mps: f64,
}

impl ContactConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::positive(s, "stiffness_n_per_m", self.stiffness_n_per_m)?;
        check::non_negative(s, "damping_ns_per_m", self.damping_ns_per_m)?;
        check::in_range(s, "friction_mu", self.friction_mu, 0.0, 3.0)?;
        check::positive(s, "friction_slip_mps", self.friction_slip_mps)
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindConfig {
    /// Mean wind the air moves with, world frame.
    pub mean_mps: [f64; 3],
    /// Standard deviation of the horizontal gusts, per axis.
    pub gust_sigma_mps: f64,
    /// Standard deviation of the vertical gusts.
    pub gust_sigma_vertical_mps: f64,
    /// Correlation time of the gusts.
    pub gust_tau_s: f64,
}

impl WindConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::all_finite(s, "mean_mps", &self.mean_mps)?;
        check::non_negative(s, "gust_sigma_mps", self.gust_sigma_mps)?;
        check::non_negative(s, "gust_sigma_vertical_mps", self.gust_sigma_vertical_mps)?;
        check::positive(s, "gust_tau_s", self.gust_tau_s)
    }
}

/// The plant's tables, borrowed from the whole configuration (`AirsideConfig::plant`): what the
/// simulated world is built from.
#[derive(Debug, Clone, Copy)]
pub struct PlantConfig<'a> {
    pub sim: &'a SimConfig,
    pub heli: &'a HeliConfig,
    pub wind: &'a WindConfig,
    pub ground_effect: &'a GroundEffectConfig,
    pub contact: &'a ContactConfig,
    pub platform: &'a PlatformConfig,
    pub initial: &'a InitialConfig,
    pub truck: &'a super::truck::TruckConfig,
    pub ship: &'a super::ship::ShipConfig,
}
