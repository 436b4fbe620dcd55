//! Attitude reference: the roll and pitch the stabiliser's IMU (or an AHRS) reports, ZYX Euler
//! angles in radians, with white noise and a constant bias per axis drawn at start-up (mounting
//! misalignment and the accelerometers' offsets; a real AHRS also leans in sustained turns,
//! which the hover and the landing do not fly).

use rand_distr::{Distribution, StandardNormal};
use serde::Deserialize;

use super::{AttitudeReading, Sensor};
use crate::frames::{euler_of, wrap_pi};
use crate::rng::SimRng;
use crate::sim::WorldTruth;
use flight::config::{ConfigError, check};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AhrsConfig {
    /// Whether the vehicle has one (the paper's helicopter fused none).
    pub enabled: bool,
    pub rate_hz: f64,
    pub latency_s: f64,
    pub noise_deg: f64,
    /// Standard deviation of the constant bias drawn at start-up, per axis.
    pub bias_sigma_deg: f64,
}

impl AhrsConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "rate_hz", self.rate_hz, 1.0, 1000.0)?;
        check::in_range(s, "latency_s", self.latency_s, 0.0, 0.3)?;
        check::in_range(s, "noise_deg", self.noise_deg, 0.0, 20.0)?;
        check::in_range(s, "bias_sigma_deg", self.bias_sigma_deg, 0.0, 20.0)
    }
}

#[derive(Debug, Clone)]
pub struct Ahrs {
    rate_hz: f64,
    noise_rad: f64,
    bias_rad: [f64; 2],
}

impl Ahrs {
    pub fn new(cfg: &AhrsConfig, rng: &mut SimRng) -> Self {
        let mut draw = || -> f64 { StandardNormal.sample(&mut *rng) };
        let sigma = cfg.bias_sigma_deg.to_radians();
        let bias_rad = [sigma * draw(), sigma * draw()];
        Self { rate_hz: cfg.rate_hz, noise_rad: cfg.noise_deg.to_radians(), bias_rad }
    }

    pub fn bias_rad(&self) -> [f64; 2] {
        self.bias_rad
    }
}

impl Sensor for Ahrs {
    type Output = AttitudeReading;

    fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn sample(&mut self, truth: &WorldTruth, _now_s: f64, rng: &mut SimRng) -> AttitudeReading {
        let e = euler_of(&truth.heli.world_from_body);
        let mut n = || -> f64 { StandardNormal.sample(&mut *rng) };
        AttitudeReading {
            roll_rad: wrap_pi(e.x + self.bias_rad[0] + self.noise_rad * n()),
            pitch_rad: wrap_pi(e.y + self.bias_rad[1] + self.noise_rad * n()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng;

    #[test]
    fn readings_scatter_around_the_true_attitude_plus_the_bias() {
        let cfg = AhrsConfig {
            enabled: true,
            rate_hz: 20.0,
            latency_s: 0.0,
            noise_deg: 0.5,
            bias_sigma_deg: 0.5,
        };
        let mut g = rng::stream(7, "ahrs");
        let mut ahrs = Ahrs::new(&cfg, &mut g);
        let truth = WorldTruth::default();
        let n = 4000;
        let (mut sum, mut sq) = ([0.0; 2], [0.0; 2]);
        for _ in 0..n {
            let m = ahrs.sample(&truth, 0.0, &mut g);
            for (k, v) in [m.roll_rad, m.pitch_rad].into_iter().enumerate() {
                sum[k] += v;
                sq[k] += v * v;
            }
        }
        for k in 0..2 {
            let mean = sum[k] / f64::from(n);
            let sd = (sq[k] / f64::from(n) - mean * mean).sqrt();
            // The mean is the bias (the truth is level) to a few standard errors; the spread is
            // the configured noise to a few percent.
            assert!((mean - ahrs.bias_rad()[k]).abs() < 4.0 * 0.5f64.to_radians() / 63.0);
            assert!((sd.to_degrees() - 0.5).abs() < 0.03, "sd {}", sd.to_degrees());
        }
    }
}
