//! Unit gusts: three independent unit-variance Ornstein-Uhlenbeck processes with one correlation
//! time, on their own random stream. The truck's wake and the ship's airwake scale them by the
//! local intensity, so where the helicopter is changes their size and not their draws.
//!
//! Frames: none of their own (the user's axes; both users take them as world axes).

use nalgebra::Vector3;
use rand_distr::{Distribution, StandardNormal};

use crate::rng::SimRng;

/// The unit gusts' state and their stream.
#[derive(Debug, Clone)]
pub struct UnitGusts {
    tau_s: f64,
    value: Vector3<f64>,
    rng: SimRng,
}

impl UnitGusts {
    /// Gusts of correlation time `tau_s`, started from their stationary distribution.
    pub fn new(tau_s: f64, mut rng: SimRng) -> Self {
        let value = Vector3::from_fn(|_, _| StandardNormal.sample(&mut rng));
        Self { tau_s, value, rng }
    }

    /// Advances the gusts by `dt_s` (exact discretisation of the OU process).
    pub fn step(&mut self, dt_s: f64) {
        let a = (-dt_s / self.tau_s).exp();
        let b = (1.0 - a * a).sqrt();
        for i in 0..3 {
            let n: f64 = StandardNormal.sample(&mut self.rng);
            self.value[i] = a * self.value[i] + b * n;
        }
    }

    /// The gusts now, unit variance per axis.
    pub fn value(&self) -> Vector3<f64> {
        self.value
    }
}
