//! GPS: position and velocity at 5-10 Hz with white noise, a slowly drifting bias (first-order
//! Gauss-Markov, metres over minutes, as the paper's Fig. 2 shows for a receiver lying still),
//! sudden jumps when the satellite set changes (Fig. 2's arrow), and latency.
//! World frame (ENU), metres.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Deserialize;

use super::{GpsFix, Sensor};
use crate::rng::SimRng;
use crate::sim::WorldTruth;
use flight::config::{ConfigError, check};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GpsConfig {
    pub rate_hz: f64,
    pub latency_s: f64,
    /// White noise on each horizontal position axis, and vertically.
    pub noise_horizontal_m: f64,
    pub noise_vertical_m: f64,
    pub noise_velocity_mps: f64,
    /// Stationary standard deviation of the bias, horizontal and vertical.
    pub bias_sigma_horizontal_m: f64,
    pub bias_sigma_vertical_m: f64,
    /// Correlation time of the bias.
    pub bias_tau_s: f64,
    /// Mean number of satellite-set jumps per minute (Poisson).
    pub jumps_per_minute: f64,
    /// Size range of a random jump (horizontal, random direction).
    pub jump_min_m: f64,
    pub jump_max_m: f64,
    /// Jumps at fixed times: `[[t_s, dx_m, dy_m, dz_m], ...]`, for scenarios and tests.
    pub scheduled_jumps: Vec<[f64; 4]>,
}

impl GpsConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "rate_hz", self.rate_hz, 0.1, 100.0)?;
        check::in_range(s, "latency_s", self.latency_s, 0.0, 2.0)?;
        check::non_negative(s, "noise_horizontal_m", self.noise_horizontal_m)?;
        check::non_negative(s, "noise_vertical_m", self.noise_vertical_m)?;
        check::non_negative(s, "noise_velocity_mps", self.noise_velocity_mps)?;
        check::non_negative(s, "bias_sigma_horizontal_m", self.bias_sigma_horizontal_m)?;
        check::non_negative(s, "bias_sigma_vertical_m", self.bias_sigma_vertical_m)?;
        check::positive(s, "bias_tau_s", self.bias_tau_s)?;
        check::non_negative(s, "jumps_per_minute", self.jumps_per_minute)?;
        check::non_negative(s, "jump_min_m", self.jump_min_m)?;
        check::non_negative(s, "jump_max_m", self.jump_max_m)?;
        check::rule(
            self.jump_max_m >= self.jump_min_m,
            s,
            "jump_max_m",
            self.jump_max_m,
            "must be at least jump_min_m",
        )?;
        for j in &self.scheduled_jumps {
            check::all_finite(s, "scheduled_jumps", j)?;
        }
        Ok(())
    }
}

/// The simulated receiver.
#[derive(Debug, Clone)]
pub struct Gps {
    cfg: GpsConfig,
    bias_m: Vector3<f64>,
    last_sample_s: Option<f64>,
    next_scheduled: usize,
}

impl Gps {
    pub fn new(cfg: &GpsConfig, rng: &mut SimRng) -> Self {
        let mut scheduled = cfg.scheduled_jumps.clone();
        scheduled.sort_by(|a, b| a[0].total_cmp(&b[0]));
        // The bias starts in its stationary distribution: a receiver switched on long ago.
        let bias_m = Vector3::new(
            cfg.bias_sigma_horizontal_m * gauss(rng),
            cfg.bias_sigma_horizontal_m * gauss(rng),
            cfg.bias_sigma_vertical_m * gauss(rng),
        );
        Self {
            cfg: GpsConfig { scheduled_jumps: scheduled, ..cfg.clone() },
            bias_m,
            last_sample_s: None,
            next_scheduled: 0,
        }
    }

    /// The bias now (truth, for scoring and plots).
    pub fn bias_m(&self) -> Vector3<f64> {
        self.bias_m
    }

    fn advance_bias(&mut self, now_s: f64, rng: &mut SimRng) {
        let dt = match self.last_sample_s {
            Some(t) => (now_s - t).max(0.0),
            None => 0.0,
        };
        self.last_sample_s = Some(now_s);
        if dt > 0.0 {
            let a = (-dt / self.cfg.bias_tau_s).exp();
            let b = (1.0 - a * a).sqrt();
            let sig = [
                self.cfg.bias_sigma_horizontal_m,
                self.cfg.bias_sigma_horizontal_m,
                self.cfg.bias_sigma_vertical_m,
            ];
            for (i, s) in sig.iter().enumerate() {
                self.bias_m[i] = a * self.bias_m[i] + s * b * gauss(rng);
            }
            // Random satellite-set changes: a Poisson process over this interval.
            let p_jump = 1.0 - (-self.cfg.jumps_per_minute / 60.0 * dt).exp();
            if rng.random::<f64>() < p_jump {
                let size = rng.random_range(self.cfg.jump_min_m..=self.cfg.jump_max_m);
                let dir = rng.random_range(0.0..std::f64::consts::TAU);
                self.bias_m += Vector3::new(size * dir.cos(), size * dir.sin(), 0.0);
            }
        }
        while let Some(j) = self.cfg.scheduled_jumps.get(self.next_scheduled) {
            if j[0] > now_s {
                break;
            }
            self.bias_m += Vector3::new(j[1], j[2], j[3]);
            self.next_scheduled += 1;
        }
    }
}

fn gauss(rng: &mut SimRng) -> f64 {
    StandardNormal.sample(rng)
}

impl Sensor for Gps {
    type Output = GpsFix;

    fn rate_hz(&self) -> f64 {
        self.cfg.rate_hz
    }

    fn sample(&mut self, truth: &WorldTruth, now_s: f64, rng: &mut SimRng) -> GpsFix {
        self.advance_bias(now_s, rng);
        let c = &self.cfg;
        let noise = Vector3::new(
            c.noise_horizontal_m * gauss(rng),
            c.noise_horizontal_m * gauss(rng),
            c.noise_vertical_m * gauss(rng),
        );
        let vnoise = Vector3::new(gauss(rng), gauss(rng), gauss(rng)) * c.noise_velocity_mps;
        GpsFix {
            pos_in_world_m: truth.heli.pos_in_world_m + self.bias_m + noise,
            vel_in_world_mps: truth.heli.vel_in_world_mps + vnoise,
        }
    }
}
