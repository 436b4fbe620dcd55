//! A horizontal disturbance observer fed forward to the low level (issue 15's "wind or
//! disturbance-force estimate fed forward"): what pushes the helicopter that its tilt does not
//! explain, cancelled by tilting against it before the position error builds up.
//!
//! The estimate's acceleration, minus what the estimated attitude's thrust tilt gives
//! (`g·tan θ` forward, `−g·tan φ` to the left, in the heading frame), is the acceleration of the
//! unmodelled force (wind, gust, a push); low-passed with `tau_s`, a share `fraction` of it is
//! cancelled with the stick that tilts that much (`stick_tilt_deg` per unit stick, the
//! stabiliser's model). On engaging, the low level's integrators hand over to it what it takes,
//! so the wind they already held is not cancelled twice; then they integrate what remains. Active only while the
//! landing's gains are (the last metres over the board).
//!
//! Frames: the estimate in the world frame (ENU); the observer works in the heading frame (x along
//! the helicopter's heading, y to its left).

use nalgebra::Vector2;
use serde::Deserialize;

use crate::config::{ConfigError, check};
use crate::frames::world_to_heading;
use crate::fusion::NavState;

const G_MPS2: f64 = 9.81;

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceConfig {
    pub enabled: bool,
    /// Low-pass time constant of the observed disturbance.
    pub tau_s: f64,
    /// Share of the observed disturbance cancelled by the feed-forward.
    pub fraction: f64,
    /// Tilt per unit roll or elevate stick (the stabiliser's, as the filter models it).
    pub stick_tilt_deg: f64,
    /// Largest feed-forward, as a tilt.
    pub max_tilt_deg: f64,
}

impl DisturbanceConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "tau_s", self.tau_s, 1e-3, 10.0)?;
        check::in_range(s, "fraction", self.fraction, 0.0, 1.0)?;
        check::in_range(s, "stick_tilt_deg", self.stick_tilt_deg, 1.0, 60.0)?;
        check::in_range(s, "max_tilt_deg", self.max_tilt_deg, 0.0, 30.0)
    }
}

/// The observer's state: the filtered disturbance acceleration in the heading frame.
#[derive(Debug, Clone)]
pub struct DisturbanceObserver {
    cfg: DisturbanceConfig,
    accel_heading_mps2: Option<Vector2<f64>>,
}

impl DisturbanceObserver {
    pub fn new(cfg: DisturbanceConfig) -> Self {
        Self { cfg, accel_heading_mps2: None }
    }

    pub fn enabled(&self) -> bool {
        self.cfg.enabled
    }

    pub fn reset(&mut self) {
        self.accel_heading_mps2 = None;
    }

    /// The filtered disturbance (heading frame, m/s²), once observed.
    pub fn accel_heading_mps2(&self) -> Option<Vector2<f64>> {
        self.accel_heading_mps2
    }

    /// Observes `nav` and returns the `(roll, elevate)` sticks that cancel the configured share.
    pub fn update(&mut self, nav: &NavState, dt_s: f64) -> (f64, f64) {
        if !self.cfg.enabled {
            return (0.0, 0.0);
        }
        let [roll, pitch, yaw] = [nav.euler_rad.x, nav.euler_rad.y, nav.euler_rad.z];
        let a = world_to_heading(nav.acc_in_world_mps2.xy(), yaw);
        let from_tilt = Vector2::new(G_MPS2 * pitch.tan(), -G_MPS2 * roll.tan());
        let d = a - from_tilt;
        if !(d.x.is_finite() && d.y.is_finite() && dt_s.is_finite() && dt_s > 0.0) {
            return (0.0, 0.0);
        }
        let alpha = 1.0 - (-dt_s / self.cfg.tau_s).exp();
        let f = match self.accel_heading_mps2 {
            Some(prev) => prev + alpha * (d - prev),
            None => d,
        };
        self.accel_heading_mps2 = Some(f);
        // Cancel a forward push with nose up, a push to the left with a bank to the right.
        let limit = self.cfg.max_tilt_deg.to_radians();
        let tilt = |acc: f64| (-self.cfg.fraction * acc / G_MPS2).atan().clamp(-limit, limit);
        let per_stick = self.cfg.stick_tilt_deg.to_radians();
        let elevate = tilt(f.x) / per_stick;
        let roll = -tilt(f.y) / per_stick;
        (roll, elevate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn cfg() -> DisturbanceConfig {
        DisturbanceConfig {
            enabled: true,
            tau_s: 0.3,
            fraction: 1.0,
            stick_tilt_deg: 20.0,
            max_tilt_deg: 10.0,
        }
    }

    fn nav(acc: Vector3<f64>, euler: Vector3<f64>) -> NavState {
        NavState { acc_in_world_mps2: acc, euler_rad: euler, ..NavState::default() }
    }

    #[test]
    fn a_push_the_tilt_does_not_explain_is_cancelled_by_tilting_against_it() {
        let mut o = DisturbanceObserver::new(cfg());
        // Level, heading north (yaw 90°), pushed east at 0.5 m/s²: east is the heading frame's
        // right (−y), so the cancellation banks left (roll < 0), elevate stays.
        let n = nav(Vector3::new(0.5, 0.0, 0.0), Vector3::new(0.0, 0.0, 90f64.to_radians()));
        let mut out = (0.0, 0.0);
        for _ in 0..300 {
            out = o.update(&n, 0.01);
        }
        let want = (0.5f64 / G_MPS2).atan() / 20f64.to_radians();
        assert!((out.0 + want).abs() < 1e-6, "roll {}", out.0);
        assert!(out.1.abs() < 1e-9, "elevate {}", out.1);
    }

    #[test]
    fn an_acceleration_the_tilt_explains_is_no_disturbance() {
        let mut o = DisturbanceObserver::new(cfg());
        // Nose down 5°, heading east, accelerating forward at g·tan 5°: nothing to cancel.
        let pitch = 5f64.to_radians();
        let n = nav(Vector3::new(G_MPS2 * pitch.tan(), 0.0, 0.0), Vector3::new(0.0, pitch, 0.0));
        let out = o.update(&n, 0.01);
        assert!(out.0.abs() < 1e-9 && out.1.abs() < 1e-9, "{out:?}");
    }

    #[test]
    fn off_or_fed_nonsense_it_gives_nothing() {
        let mut o = DisturbanceObserver::new(DisturbanceConfig { enabled: false, ..cfg() });
        assert_eq!(o.update(&nav(Vector3::new(3.0, 0.0, 0.0), Vector3::zeros()), 0.01), (0.0, 0.0));
        let mut o = DisturbanceObserver::new(cfg());
        let n = nav(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
        assert_eq!(o.update(&n, 0.01), (0.0, 0.0));
        assert!(o.accel_heading_mps2().is_none());
        // The limit holds against a push far beyond it.
        let out = o.update(&nav(Vector3::new(50.0, 0.0, 0.0), Vector3::zeros()), 0.01);
        assert!((out.1.abs() - 0.5).abs() < 1e-9, "{out:?}");
    }
}
