//! The ship's airwake (`[ship.airwake]`): the air over a helideck has flowed past the ship's
//! superstructure (the hangar, forward of the deck), which it leaves slowed, pushed down and
//! churned. Downstream of the hangar's aft face, in the relative wind (the wind less the ship's
//! velocity: a ship under way makes its own wind over the deck), the air keeps only part of its
//! speed relative to the ship (`deficit`), flows down (`downdraft`, a fraction of the relative
//! wind's speed) and carries gusts of `intensity` times that speed (isotropic), slower than the
//! free wind's at the helicopter's scale (`tau_s`). All three fade exponentially with the
//! distance downstream of the hangar face (`length_m`), with the height above the hangar's roof
//! (`hangar_height_m` above the deck) and, squared, across the relative wind beyond the hangar's
//! half-width. Upstream of the hangar (a wind from astern) there is none. An engineering model
//! sized by its parameters, not a flow solution: the defaults (a 5 m hangar 8 m ahead of the
//! board, a 50 % deficit, a downdraft of 15 % of the wind over the deck, i.e. about 8 degrees,
//! and 15 % turbulence against the open sea's 5-10 %) are the magnitudes frigate airwake
//! measurements and simulations report (e.g. the SFS2 studies).
//!
//! The gusts are unit Ornstein-Uhlenbeck processes (one per axis, the airwake's own random
//! stream) scaled by the local intensity, so where the helicopter is changes their size and not
//! their draws. Frames: world ENU; downstream, across and above are in the relative wind's
//! horizontal axes and the world's z, from the hangar face's centre at deck level.

use nalgebra::Vector3;
use serde::Deserialize;

use flight::config::{ConfigError, check};

use super::gusts::UnitGusts;
use super::surface::PlatformTruth;
use crate::rng::SimRng;

/// Below this relative wind speed the wake has no direction to lie in (and scales to nothing).
const CALM_MPS: f64 = 0.5;

/// `[ship.airwake]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirwakeConfig {
    pub enabled: bool,
    /// The hangar's roof above the deck, its aft face ahead of the board's centre, its
    /// half-width.
    pub hangar_height_m: f64,
    pub hangar_ahead_m: f64,
    pub hangar_half_width_m: f64,
    /// E-folding distance downstream of the hangar face.
    pub length_m: f64,
    /// Fraction of the relative wind lost behind the hangar.
    pub deficit: f64,
    /// Downward air speed there as a fraction of the relative wind's speed.
    pub downdraft: f64,
    /// RMS gust there, per axis, as a fraction of the relative wind's speed.
    pub intensity: f64,
    /// Correlation time of the airwake's gusts.
    pub tau_s: f64,
}

impl AirwakeConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "hangar_height_m", self.hangar_height_m, 0.5, 30.0)?;
        check::in_range(s, "hangar_ahead_m", self.hangar_ahead_m, 0.0, 100.0)?;
        check::in_range(s, "hangar_half_width_m", self.hangar_half_width_m, 0.5, 40.0)?;
        check::positive(s, "length_m", self.length_m)?;
        check::in_range(s, "deficit", self.deficit, 0.0, 1.0)?;
        check::in_range(s, "downdraft", self.downdraft, 0.0, 0.5)?;
        check::in_range(s, "intensity", self.intensity, 0.0, 1.0)?;
        check::positive(s, "tau_s", self.tau_s)
    }
}

/// The airwake's state: its unit gusts.
#[derive(Debug, Clone)]
pub struct Airwake {
    cfg: AirwakeConfig,
    gusts: UnitGusts,
}

impl Airwake {
    /// The airwake from its configuration and its own stream (gusts start stationary).
    pub fn new(cfg: &AirwakeConfig, rng: SimRng) -> Self {
        Self { cfg: cfg.clone(), gusts: UnitGusts::new(cfg.tau_s, rng) }
    }

    /// Advances the gusts by `dt_s` (exact discretisation of the OU process).
    pub fn step(&mut self, dt_s: f64) {
        self.gusts.step(dt_s);
    }

    /// How strong the airwake is at a world point in the relative wind `rel_wind_mps` (the
    /// air's velocity relative to the deck, world frame): 1 at the hangar face's foot, fading
    /// downstream, above the roof and across the wind; 0 upstream of the face, ahead of it in the
    /// ship's axes (over the superstructure), and in a calm.
    pub fn strength_at(
        &self,
        deck: &PlatformTruth,
        rel_wind_mps: &Vector3<f64>,
        pos_in_world_m: &Vector3<f64>,
    ) -> f64 {
        let c = &self.cfg;
        let wind_h = rel_wind_mps.xy();
        let speed = wind_h.norm();
        if speed < CALM_MPS {
            return 0.0;
        }
        let (sh, ch) = deck.heading_rad.sin_cos();
        let face = deck.pos_in_world_m + Vector3::new(ch, sh, 0.0) * c.hangar_ahead_m;
        let d = pos_in_world_m - face;
        let ahead_of_face = d.x * ch + d.y * sh;
        let down = wind_h / speed;
        let downstream = d.x * down.x + d.y * down.y;
        if ahead_of_face > 0.0 || downstream < 0.0 {
            return 0.0;
        }
        let across = (-d.x * down.y + d.y * down.x).abs();
        let beyond = (across - c.hangar_half_width_m).max(0.0);
        let above_roof = (d.z - c.hangar_height_m).max(0.0);
        (-downstream / c.length_m
            - above_roof / c.hangar_height_m
            - (beyond / c.hangar_half_width_m).powi(2))
        .exp()
    }

    /// The air's velocity the airwake adds at a world point, given the free wind there (world
    /// frame).
    pub fn velocity_at(
        &self,
        deck: &PlatformTruth,
        wind_mps: &Vector3<f64>,
        pos_in_world_m: &Vector3<f64>,
    ) -> Vector3<f64> {
        let rel = wind_mps - deck.vel_in_world_mps;
        let rel_h = Vector3::new(rel.x, rel.y, 0.0);
        let k = self.strength_at(deck, &rel, pos_in_world_m);
        if k == 0.0 {
            return Vector3::zeros();
        }
        let speed = rel_h.norm();
        let c = &self.cfg;
        (-rel_h * c.deficit - Vector3::z() * (c.downdraft * speed)
            + self.gusts.value() * (c.intensity * speed))
            * k
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector2;

    use super::*;

    /// A deck heading north at 5 m/s in still air: 5 m/s over the deck from ahead.
    fn deck() -> PlatformTruth {
        PlatformTruth {
            pos_in_world_m: Vector3::new(0.0, 0.0, 6.0),
            heading_rad: std::f64::consts::FRAC_PI_2,
            size_m: Vector2::new(1.2, 1.2),
            vel_in_world_mps: Vector3::new(0.0, 5.0, 0.0),
            ..PlatformTruth::default()
        }
    }

    fn cfg() -> AirwakeConfig {
        crate::config::AirsideConfig::defaults().unwrap().ship.airwake
    }

    #[test]
    #[allow(clippy::float_cmp)] // exact: no airwake is exactly zero
    fn the_airwake_lies_downstream_of_the_hangar_and_pushes_down() {
        let (d, w) = (deck(), Airwake::new(&cfg(), crate::rng::stream(1, "airwake")));
        let still = Vector3::zeros();
        let rel = still - d.vel_in_world_mps;
        let at = |x: f64, y: f64, z: f64| w.strength_at(&d, &rel, &Vector3::new(x, y, z));
        let ahead = cfg().hangar_ahead_m;
        // Over the board (south of the hangar face, downstream of it in a headwind).
        assert!(at(0.0, 0.0, 7.0) > 0.5);
        assert!(at(0.0, 0.0, 7.0) > at(0.0, -20.0, 7.0), "fades downstream");
        assert!(at(0.0, 0.0, 7.0) > at(0.0, 0.0, 20.0), "fades above the roof");
        assert!(at(0.0, 0.0, 7.0) > at(15.0, 0.0, 7.0), "fades across the wind");
        assert_eq!(at(0.0, ahead + 1.0, 7.0), 0.0, "over the superstructure");
        // A wind from astern faster than the ship: the deck is upstream of the hangar.
        let tail = Vector3::new(0.0, 8.0, 0.0) - d.vel_in_world_mps;
        assert_eq!(w.strength_at(&d, &tail, &Vector3::new(0.0, 0.0, 7.0)), 0.0);
        // In a calm over the deck (wind with the ship) nothing.
        let with = Vector3::new(0.0, 5.0, 0.0);
        assert_eq!(w.velocity_at(&d, &with, &Vector3::new(0.0, 0.0, 7.0)), Vector3::zeros());
        // The mean: slowed relative flow (air dragged along with the ship) and a downdraft.
        let mut sum = Vector3::zeros();
        let mut w = w;
        let n = 200_000;
        for _ in 0..n {
            w.step(0.01);
            sum += w.velocity_at(&d, &still, &Vector3::new(0.0, 0.0, 6.5));
        }
        let mean = sum / f64::from(n);
        assert!(mean.y > 0.5 && mean.z < -0.2, "mean {mean}");
    }

    #[test]
    fn the_airwakes_gusts_scale_with_the_wind_over_the_deck() {
        let d = deck();
        let rms = |wind: Vector3<f64>| {
            let mut w = Airwake::new(&cfg(), crate::rng::stream(2, "airwake"));
            let p = Vector3::new(0.0, 0.0, 6.5);
            let k = w.strength_at(&d, &(wind - d.vel_in_world_mps), &p);
            let n = 200_000;
            let (mut sum, mut sq) = (0.0, 0.0);
            for _ in 0..n {
                w.step(0.01);
                let v = w.velocity_at(&d, &wind, &p).x;
                sum += v;
                sq += v * v;
            }
            let mean = sum / f64::from(n);
            ((sq / f64::from(n) - mean * mean).sqrt(), k)
        };
        let (slow, k) = rms(Vector3::zeros());
        let (fast, _) = rms(Vector3::new(0.0, -5.0, 0.0));
        let want = cfg().intensity * 5.0 * k;
        assert!((slow / want - 1.0).abs() < 0.15, "rms {slow} vs {want}");
        assert!((fast / slow - 2.0).abs() < 0.3, "twice the wind over the deck: {fast} vs {slow}");
    }
}
