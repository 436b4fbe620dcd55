//! The truck's wake (`[truck.wake]`): the air behind a moving truck is dragged along with it and
//! churned. Close behind and above the bed the air moves forward with a fraction of the truck's
//! speed (entrainment) and carries gusts whose size is a fraction of that speed; both fade
//! exponentially with the distance behind the deck's rear edge and the height above it, and
//! beside the truck's width. An engineering model sized by its parameters, not a flow solution.
//!
//! The gusts are unit Ornstein-Uhlenbeck processes (one per axis, the wake's own random stream)
//! scaled by the local intensity, so where the helicopter is changes their size and not their
//! draws. Frames: world ENU; distances behind, beside and above are in the truck's axes (x
//! forward along its heading, z up).

use nalgebra::Vector3;
use serde::Deserialize;

use flight::config::{ConfigError, check};

use super::gusts::UnitGusts;
use super::surface::PlatformTruth;
use crate::rng::SimRng;

/// `[truck.wake]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WakeConfig {
    pub enabled: bool,
    /// Forward air speed at the deck's rear edge as a fraction of the truck's speed.
    pub entrainment: f64,
    /// RMS gust there, per axis, as a fraction of the truck's speed.
    pub intensity: f64,
    /// E-folding distance behind the deck's rear edge, height above it and half-width beside it.
    pub length_m: f64,
    pub height_m: f64,
    pub half_width_m: f64,
    /// Correlation time of the wake's gusts.
    pub tau_s: f64,
}

impl WakeConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "entrainment", self.entrainment, 0.0, 1.0)?;
        check::in_range(s, "intensity", self.intensity, 0.0, 1.0)?;
        check::positive(s, "length_m", self.length_m)?;
        check::positive(s, "height_m", self.height_m)?;
        check::positive(s, "half_width_m", self.half_width_m)?;
        check::positive(s, "tau_s", self.tau_s)
    }
}

/// The wake's state: its unit gusts.
#[derive(Debug, Clone)]
pub struct Wake {
    cfg: WakeConfig,
    gusts: UnitGusts,
}

impl Wake {
    /// The wake from its configuration and its own stream (gusts start stationary).
    pub fn new(cfg: &WakeConfig, rng: SimRng) -> Self {
        Self { cfg: cfg.clone(), gusts: UnitGusts::new(cfg.tau_s, rng) }
    }

    /// Advances the gusts by `dt_s` (exact discretisation of the OU process).
    pub fn step(&mut self, dt_s: f64) {
        self.gusts.step(dt_s);
    }

    /// How strong the wake is at a world point: 1 on the deck's top (the cab ahead of it
    /// shelters the bed), fading behind its rear edge, above and beside it; 0 ahead of the
    /// deck's front edge and below the deck.
    pub fn strength_at(&self, deck: &PlatformTruth, pos_in_world_m: &Vector3<f64>) -> f64 {
        let c = &self.cfg;
        let (sh, ch) = deck.heading_rad.sin_cos();
        let d = pos_in_world_m - deck.pos_in_world_m;
        let ahead = d.x * ch + d.y * sh;
        let beside = -d.x * sh + d.y * ch;
        let above = d.z;
        let rear = 0.5 * deck.size_m.x;
        if ahead > rear || above < 0.0 {
            return 0.0;
        }
        let behind = (-ahead - rear).max(0.0);
        (-behind / c.length_m - above / c.height_m - (beside.abs() / c.half_width_m).powi(2)).exp()
    }

    /// The air's velocity the wake adds at a world point, world frame.
    pub fn velocity_at(&self, deck: &PlatformTruth, pos_in_world_m: &Vector3<f64>) -> Vector3<f64> {
        let speed = deck.vel_in_world_mps.xy().norm();
        let k = self.strength_at(deck, pos_in_world_m);
        if k == 0.0 || speed == 0.0 {
            return Vector3::zeros();
        }
        let (sh, ch) = deck.heading_rad.sin_cos();
        let along = Vector3::new(ch, sh, 0.0) * (self.cfg.entrainment * speed);
        (along + self.gusts.value() * (self.cfg.intensity * speed)) * k
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector2;

    use super::*;

    fn deck() -> PlatformTruth {
        PlatformTruth {
            pos_in_world_m: Vector3::new(0.0, 0.0, 1.5),
            heading_rad: std::f64::consts::FRAC_PI_2,
            size_m: Vector2::new(1.2, 1.2),
            vel_in_world_mps: Vector3::new(0.0, 10.0, 0.0),
            ..PlatformTruth::default()
        }
    }

    fn wake(seed: u64) -> Wake {
        let cfg = crate::config::AirsideConfig::defaults().unwrap().truck.wake;
        Wake::new(&cfg, crate::rng::stream(seed, "wake"))
    }

    #[test]
    #[allow(clippy::float_cmp)] // exact: no wake is exactly zero
    fn the_wake_is_strongest_close_behind_and_above_the_bed_and_absent_ahead() {
        let (d, w) = (deck(), wake(1));
        // The truck heads north: behind is south.
        let at = |x: f64, y: f64, z: f64| w.strength_at(&d, &Vector3::new(x, y, z));
        assert!((at(0.0, -0.6, 1.5) - 1.0).abs() < 1e-12);
        assert!(at(0.0, -2.0, 2.0) > at(0.0, -8.0, 2.0));
        assert!(at(0.0, -2.0, 2.0) > at(0.0, -2.0, 6.0));
        assert!(at(0.0, -2.0, 2.0) > at(3.0, -2.0, 2.0));
        assert_eq!(at(0.0, 3.0, 2.0), 0.0, "ahead of the deck");
        assert_eq!(at(0.0, -2.0, 1.0), 0.0, "below the deck");
        // Entrained air moves with the truck, in proportion to its speed.
        let v = w.velocity_at(&d, &Vector3::new(0.0, -0.6, 1.5));
        let still = PlatformTruth { vel_in_world_mps: Vector3::zeros(), ..d };
        assert_eq!(w.velocity_at(&still, &Vector3::new(0.0, -0.6, 1.5)), Vector3::zeros());
        assert!(v.norm() > 0.0);
    }

    #[test]
    fn the_wakes_gusts_have_the_configured_size_behind_the_bed() {
        let (d, mut w) = (deck(), wake(2));
        let cfg = crate::config::AirsideConfig::defaults().unwrap().truck.wake;
        let p = Vector3::new(0.0, -0.6, 1.5);
        let mean_y = cfg.entrainment * 10.0;
        let (mut sum, mut sq, n) = (0.0, 0.0, 400_000);
        for _ in 0..n {
            w.step(0.01);
            let v = w.velocity_at(&d, &p);
            sum += v.y;
            sq += (v.y - mean_y).powi(2);
        }
        let mean = sum / f64::from(n);
        let rms = (sq / f64::from(n)).sqrt();
        let want = cfg.intensity * 10.0;
        assert!((mean - mean_y).abs() < 0.15 * want, "mean {mean} vs {mean_y}");
        assert!((rms / want - 1.0).abs() < 0.15, "rms {rms} vs {want}");
    }
}
