//! The truck's broadcast (`[truck_broadcast]`, optional per run): the vehicle carrying the
//! platform sends its own GPS position and velocity to the helicopter, as Borowczyk et al.'s
//! phone on the car did (a ship's helideck, `[ship]`, broadcasts the same way: its navigation
//! data sent to the helicopter, as shipboard UAV systems do). Its receiver is not the helicopter's: its own white noise, its own
//! slowly drifting bias (first-order Gauss-Markov), its own rate and latency, and its own random
//! stream (`truck-broadcast`), so having it changes no other sensor's draws.
//!
//! Frames: world ENU, metres; the position is the board's centre on the deck (the antenna is
//! taken to sit there).

use nalgebra::Vector3;
use rand_distr::{Distribution, StandardNormal};
use serde::Deserialize;

use super::Sensor;
use crate::rng::SimRng;
use crate::sim::WorldTruth;
use flight::config::{ConfigError, check};
use flight::measure::PlatformBroadcast;

/// The least 1σ the broadcast states (metres, metres per second).
const MIN_SIGMA: f64 = 0.01;

/// `[truck_broadcast]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BroadcastConfig {
    /// Whether the truck broadcasts (only a truck or a ship does: `[truck]` or `[ship] enabled`
    /// too).
    pub enabled: bool,
    pub rate_hz: f64,
    /// From the fix's time to its arrival at the helicopter (receiver and radio link).
    pub latency_s: f64,
    pub noise_horizontal_m: f64,
    pub noise_vertical_m: f64,
    pub noise_velocity_mps: f64,
    /// Stationary standard deviation of the bias, horizontal and vertical, and its correlation
    /// time.
    pub bias_sigma_horizontal_m: f64,
    pub bias_sigma_vertical_m: f64,
    pub bias_tau_s: f64,
}

impl BroadcastConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "rate_hz", self.rate_hz, 0.1, 100.0)?;
        check::in_range(s, "latency_s", self.latency_s, 0.0, 2.0)?;
        check::non_negative(s, "noise_horizontal_m", self.noise_horizontal_m)?;
        check::non_negative(s, "noise_vertical_m", self.noise_vertical_m)?;
        check::non_negative(s, "noise_velocity_mps", self.noise_velocity_mps)?;
        check::non_negative(s, "bias_sigma_horizontal_m", self.bias_sigma_horizontal_m)?;
        check::non_negative(s, "bias_sigma_vertical_m", self.bias_sigma_vertical_m)?;
        check::positive(s, "bias_tau_s", self.bias_tau_s)
    }
}

/// The truck's receiver.
#[derive(Debug, Clone)]
pub struct Broadcast {
    cfg: BroadcastConfig,
    bias_m: Vector3<f64>,
    last_sample_s: Option<f64>,
}

fn gauss(rng: &mut SimRng) -> f64 {
    StandardNormal.sample(rng)
}

impl Broadcast {
    /// The receiver, its bias drawn from its stationary distribution (switched on long ago).
    pub fn new(cfg: &BroadcastConfig, rng: &mut SimRng) -> Self {
        let bias_m = Vector3::new(
            cfg.bias_sigma_horizontal_m * gauss(rng),
            cfg.bias_sigma_horizontal_m * gauss(rng),
            cfg.bias_sigma_vertical_m * gauss(rng),
        );
        Self { cfg: cfg.clone(), bias_m, last_sample_s: None }
    }

    /// The bias now (truth, for scoring and plots).
    pub fn bias_m(&self) -> Vector3<f64> {
        self.bias_m
    }
}

impl Sensor for Broadcast {
    type Output = PlatformBroadcast;

    fn rate_hz(&self) -> f64 {
        self.cfg.rate_hz
    }

    fn sample(&mut self, truth: &WorldTruth, now_s: f64, rng: &mut SimRng) -> PlatformBroadcast {
        let c = &self.cfg;
        let dt = self.last_sample_s.map_or(0.0, |t| (now_s - t).max(0.0));
        self.last_sample_s = Some(now_s);
        if dt > 0.0 {
            let a = (-dt / c.bias_tau_s).exp();
            let b = (1.0 - a * a).sqrt();
            let sig =
                [c.bias_sigma_horizontal_m, c.bias_sigma_horizontal_m, c.bias_sigma_vertical_m];
            for (i, s) in sig.iter().enumerate() {
                self.bias_m[i] = a * self.bias_m[i] + s * b * gauss(rng);
            }
        }
        let noise = Vector3::new(
            c.noise_horizontal_m * gauss(rng),
            c.noise_horizontal_m * gauss(rng),
            c.noise_vertical_m * gauss(rng),
        );
        let vnoise = Vector3::new(gauss(rng), gauss(rng), gauss(rng)) * c.noise_velocity_mps;
        PlatformBroadcast {
            pos_in_world_m: truth.platform.pos_in_world_m + self.bias_m + noise,
            vel_in_world_mps: truth.platform.vel_in_world_mps + vnoise,
            // The accuracy the receiver states: its noise and its bias together, floored so a
            // noiseless configuration still states a usable σ.
            pos_sigma_m: Vector3::new(
                c.noise_horizontal_m.hypot(c.bias_sigma_horizontal_m),
                c.noise_horizontal_m.hypot(c.bias_sigma_horizontal_m),
                c.noise_vertical_m.hypot(c.bias_sigma_vertical_m),
            )
            .map(|x| x.max(MIN_SIGMA)),
            vel_sigma_mps: Vector3::repeat(c.noise_velocity_mps.max(MIN_SIGMA)),
        }
    }
}
