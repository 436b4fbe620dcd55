//! Compass: the helicopter's yaw (counter-clockwise from east, radians) at >= 10 Hz, with white
//! noise and a small constant bias drawn at start-up (residual mounting and declination error).

use rand_distr::{Distribution, StandardNormal};
use serde::Deserialize;

use super::{CompassReading, Sensor};
use crate::frames::{euler_of, wrap_pi};
use crate::rng::SimRng;
use crate::sim::WorldTruth;
use flight::config::{ConfigError, check};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompassConfig {
    pub rate_hz: f64,
    pub latency_s: f64,
    pub noise_deg: f64,
    /// Standard deviation of the constant bias drawn at start-up.
    pub bias_sigma_deg: f64,
}

impl CompassConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "rate_hz", self.rate_hz, 10.0, 1000.0)?;
        check::in_range(s, "latency_s", self.latency_s, 0.0, 1.0)?;
        check::in_range(s, "noise_deg", self.noise_deg, 0.0, 45.0)?;
        check::in_range(s, "bias_sigma_deg", self.bias_sigma_deg, 0.0, 45.0)
    }
}

#[derive(Debug, Clone)]
pub struct Compass {
    rate_hz: f64,
    noise_rad: f64,
    bias_rad: f64,
}

impl Compass {
    pub fn new(cfg: &CompassConfig, rng: &mut SimRng) -> Self {
        let n: f64 = StandardNormal.sample(rng);
        Self {
            rate_hz: cfg.rate_hz,
            noise_rad: cfg.noise_deg.to_radians(),
            bias_rad: cfg.bias_sigma_deg.to_radians() * n,
        }
    }

    pub fn bias_rad(&self) -> f64 {
        self.bias_rad
    }
}

impl Sensor for Compass {
    type Output = CompassReading;

    fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn sample(&mut self, truth: &WorldTruth, _now_s: f64, rng: &mut SimRng) -> CompassReading {
        let n: f64 = StandardNormal.sample(rng);
        let yaw = euler_of(&truth.heli.world_from_body).z;
        CompassReading { yaw_rad: wrap_pi(yaw + self.bias_rad + self.noise_rad * n) }
    }
}
