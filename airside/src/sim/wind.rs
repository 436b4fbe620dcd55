//! Wind: a mean vector plus gusts, each axis an Ornstein-Uhlenbeck process (a first-order
//! Dryden-like spectrum). World frame (ENU), metres per second.

use nalgebra::Vector3;
use rand_distr::{Distribution, StandardNormal};

use super::config::WindConfig;
use crate::rng::SimRng;

/// The wind's state.
#[derive(Debug, Clone)]
pub struct Wind {
    mean: Vector3<f64>,
    sigma: Vector3<f64>,
    tau_s: f64,
    gust: Vector3<f64>,
    /// A gust imposed on top of the drawn ones (scenarios and tests).
    imposed: Vector3<f64>,
}

impl Wind {
    pub fn new(cfg: &WindConfig, rng: &mut SimRng) -> Self {
        let sigma =
            Vector3::new(cfg.gust_sigma_mps, cfg.gust_sigma_mps, cfg.gust_sigma_vertical_mps);
        // Start the gusts in their stationary distribution so a run has no warm-up transient.
        let gust = Vector3::from_fn(|i, _| {
            let n: f64 = StandardNormal.sample(rng);
            sigma[i] * n
        });
        Self {
            mean: Vector3::from(cfg.mean_mps),
            sigma,
            tau_s: cfg.gust_tau_s,
            gust,
            imposed: Vector3::zeros(),
        }
    }

    /// Advances the gusts by `dt_s` (exact discretisation of the OU process).
    pub fn step(&mut self, dt_s: f64, rng: &mut SimRng) {
        let a = (-dt_s / self.tau_s).exp();
        let b = (1.0 - a * a).sqrt();
        for i in 0..3 {
            let n: f64 = StandardNormal.sample(rng);
            self.gust[i] = a * self.gust[i] + self.sigma[i] * b * n;
        }
    }

    /// The air's velocity now.
    pub fn velocity_mps(&self) -> Vector3<f64> {
        self.mean + self.gust + self.imposed
    }

    /// Adds `gust_mps` to the wind until it is set again (zero: none), without touching the
    /// random stream, so a run with an imposed gust is otherwise the same run.
    pub fn impose(&mut self, gust_mps: Vector3<f64>) {
        self.imposed = gust_mps;
    }
}
