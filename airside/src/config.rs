//! The airside configuration: one TOML schema, defaults in `assets/airside.toml`.
//!
//! A user's file overlays the defaults table by table (only the keys it names change), then the
//! whole is deserialised with unknown keys refused and every value validated. An error names the
//! key and the bad value. Angles are in degrees here (keys end in `_deg`) and radians inside.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::control::landing::LandingConfig;
use crate::control::low_level::ControlConfig;
use crate::control::takeoff::TakeoffConfig;
use crate::fusion::ekf::EkfConfig;
use crate::runtime::PilotConfig;
use crate::sensors::camera::CameraConfig;
use crate::sensors::compass::CompassConfig;
use crate::sensors::gps::GpsConfig;
use crate::sim::{
    ContactConfig, GroundEffectConfig, HeliConfig, InitialConfig, PlatformConfig, SimConfig,
    WindConfig,
};

/// The defaults, compiled in so the binary runs from anywhere.
pub const DEFAULT_TOML: &str = include_str!("../../assets/airside.toml");

/// What can be wrong with a configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("config {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("config key `{key}` = {value}: {reason}")]
    Invalid { key: String, value: String, reason: String },
}

/// The whole airside configuration.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirsideConfig {
    pub sim: SimConfig,
    pub heli: HeliConfig,
    pub wind: WindConfig,
    pub ground_effect: GroundEffectConfig,
    pub contact: ContactConfig,
    pub platform: PlatformConfig,
    pub initial: InitialConfig,
    pub gps: GpsConfig,
    pub compass: CompassConfig,
    pub camera: CameraConfig,
    pub vision: crate::vision::VisionLoopConfig,
    pub control: ControlConfig,
    pub landing: LandingConfig,
    pub takeoff: TakeoffConfig,
    pub pilot: PilotConfig,
    pub ekf: EkfConfig,
}

impl AirsideConfig {
    /// The compiled-in defaults.
    pub fn defaults() -> Result<Self, ConfigError> {
        Self::from_overlay_str(None)
    }

    /// Defaults overlaid with the file at `path`, if any.
    pub fn load(path: Option<&Path>) -> Result<Self, ConfigError> {
        let overlay = read_overlay(path)?;
        Self::from_overlay_str(overlay.as_ref().map(|(o, t)| (o.as_str(), t.as_str())))
    }

    /// Like [`load`](Self::load), and with it the configuration as one TOML text: the defaults
    /// with the file laid over them. Two runs given the same text fly the same configuration
    /// (a campaign's shards are checked by it, see [`crate::shard::CampaignId`]).
    pub fn load_resolved(path: Option<&Path>) -> Result<(Self, String), ConfigError> {
        let overlay = read_overlay(path)?;
        let (cfg, table) = Self::resolve(overlay.as_ref().map(|(o, t)| (o.as_str(), t.as_str())))?;
        let resolved = toml::to_string(&table).map_err(|e| ConfigError::Parse {
            origin: "the resolved configuration".to_string(),
            message: e.to_string(),
        })?;
        Ok((cfg, resolved))
    }

    /// Defaults overlaid with `overlay` (its origin for messages, and its TOML text).
    pub fn from_overlay_str(overlay: Option<(&str, &str)>) -> Result<Self, ConfigError> {
        Self::resolve(overlay).map(|(cfg, _)| cfg)
    }

    /// The configuration and the table it was read from.
    fn resolve(overlay: Option<(&str, &str)>) -> Result<(Self, toml::Table), ConfigError> {
        let mut table = parse_table("defaults (assets/airside.toml)", DEFAULT_TOML)?;
        let origin = match overlay {
            Some((origin, text)) => {
                let user = parse_table(origin, text)?;
                merge(&mut table, user);
                origin.to_string()
            }
            None => "defaults (assets/airside.toml)".to_string(),
        };
        let cfg: AirsideConfig =
            toml::Value::Table(table.clone()).try_into().map_err(|e: toml::de::Error| {
                ConfigError::Parse { origin, message: e.message().to_string() }
            })?;
        cfg.validate()?;
        Ok((cfg, table))
    }

    /// Makes the simulated board the size of the pattern's board (`assets/platform.toml` is the
    /// authority on the board; `[platform] board_size_m` is only its default).
    pub fn use_pattern_board(&mut self, pattern: &crate::vision::Pattern) {
        self.platform.board_size_m = pattern.board_size_m;
    }

    /// Checks every value; the first bad one is reported with its key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.sim.validate("sim")?;
        self.heli.validate("heli")?;
        self.wind.validate("wind")?;
        self.ground_effect.validate("ground_effect")?;
        self.contact.validate("contact")?;
        self.platform.validate("platform")?;
        self.initial.validate("initial")?;
        self.gps.validate("gps")?;
        self.compass.validate("compass")?;
        self.camera.validate("camera")?;
        self.vision.validate("vision")?;
        self.control.validate("control")?;
        self.landing.validate("landing")?;
        self.takeoff.validate("takeoff")?;
        self.pilot.validate("pilot")?;
        self.ekf.validate("ekf")?;
        Ok(())
    }
}

/// The file at `path`, if any: its name for messages and its text.
fn read_overlay(path: Option<&Path>) -> Result<Option<(String, String)>, ConfigError> {
    path.map(|p| {
        std::fs::read_to_string(p)
            .map(|text| (p.display().to_string(), text))
            .map_err(|source| ConfigError::Io { path: p.to_path_buf(), source })
    })
    .transpose()
}

fn parse_table(origin: &str, text: &str) -> Result<toml::Table, ConfigError> {
    text.parse::<toml::Table>()
        .map_err(|e| ConfigError::Parse { origin: origin.to_string(), message: e.to_string() })
}

/// Overlays `top` onto `base`: tables merge key by key, anything else replaces.
fn merge(base: &mut toml::Table, top: toml::Table) {
    for (k, v) in top {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(t)) => merge(b, t),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Validation helpers: each names the full key on failure.
pub mod check {
    use super::ConfigError;

    fn invalid(key: &str, value: impl std::fmt::Debug, reason: &str) -> ConfigError {
        ConfigError::Invalid {
            key: key.to_string(),
            value: format!("{value:?}"),
            reason: reason.to_string(),
        }
    }

    pub fn key(section: &str, name: &str) -> String {
        format!("{section}.{name}")
    }

    pub fn finite(section: &str, name: &str, v: f64) -> Result<(), ConfigError> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(invalid(&key(section, name), v, "must be a finite number"))
        }
    }

    pub fn positive(section: &str, name: &str, v: f64) -> Result<(), ConfigError> {
        finite(section, name, v)?;
        if v > 0.0 {
            Ok(())
        } else {
            Err(invalid(&key(section, name), v, "must be greater than zero"))
        }
    }

    pub fn non_negative(section: &str, name: &str, v: f64) -> Result<(), ConfigError> {
        finite(section, name, v)?;
        if v >= 0.0 { Ok(()) } else { Err(invalid(&key(section, name), v, "must not be negative")) }
    }

    pub fn in_range(
        section: &str,
        name: &str,
        v: f64,
        lo: f64,
        hi: f64,
    ) -> Result<(), ConfigError> {
        finite(section, name, v)?;
        if (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(invalid(&key(section, name), v, &format!("must be within [{lo}, {hi}]")))
        }
    }

    pub fn all_finite(section: &str, name: &str, v: &[f64]) -> Result<(), ConfigError> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(invalid(&key(section, name), v, "every element must be finite"))
        }
    }

    pub fn all_non_negative(section: &str, name: &str, v: &[f64]) -> Result<(), ConfigError> {
        all_finite(section, name, v)?;
        if v.iter().all(|x| *x >= 0.0) {
            Ok(())
        } else {
            Err(invalid(&key(section, name), v, "no element may be negative"))
        }
    }

    pub fn all_positive(section: &str, name: &str, v: &[f64]) -> Result<(), ConfigError> {
        all_finite(section, name, v)?;
        if v.iter().all(|x| *x > 0.0) {
            Ok(())
        } else {
            Err(invalid(&key(section, name), v, "every element must be greater than zero"))
        }
    }

    pub fn rule(
        ok: bool,
        section: &str,
        name: &str,
        v: impl std::fmt::Debug,
        reason: &str,
    ) -> Result<(), ConfigError> {
        if ok { Ok(()) } else { Err(invalid(&key(section, name), v, reason)) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        AirsideConfig::defaults().unwrap();
    }

    #[test]
    fn default_board_agrees_with_the_default_pattern() {
        let mut cfg = AirsideConfig::defaults().unwrap();
        let pattern = crate::vision::Pattern::default_pattern().unwrap();
        let same =
            |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12;
        assert!(same(cfg.platform.board_size_m, pattern.board_size_m), "assets disagree");
        cfg.platform.board_size_m = [1.0, 1.0];
        cfg.use_pattern_board(&pattern);
        assert!(same(cfg.platform.board_size_m, pattern.board_size_m));
    }

    #[test]
    fn unknown_key_is_named() {
        let e = AirsideConfig::from_overlay_str(Some(("t.toml", "[heli]\nmas_kg = 5.0\n")))
            .unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("mas_kg"), "{msg}");
    }

    #[test]
    fn negative_mass_is_named() {
        let e = AirsideConfig::from_overlay_str(Some(("t.toml", "[heli]\nmass_kg = -5.0\n")))
            .unwrap_err();
        assert!(e.to_string().contains("heli.mass_kg"), "{e}");
    }

    #[test]
    fn nan_gain_is_named() {
        let e =
            AirsideConfig::from_overlay_str(Some(("t.toml", "[control.collective]\nkp = nan\n")))
                .unwrap_err();
        assert!(e.to_string().contains("control.collective.kp"), "{e}");
    }

    #[test]
    fn estimator_key_selects_and_rejects() {
        let c = AirsideConfig::defaults().unwrap();
        assert_eq!(c.sim.estimator, crate::sim::EstimatorKind::Ekf);
        let c = AirsideConfig::from_overlay_str(Some(("t.toml", "[sim]\nestimator = \"truth\"\n")))
            .unwrap();
        assert_eq!(c.sim.estimator, crate::sim::EstimatorKind::Truth);
        let e = AirsideConfig::from_overlay_str(Some(("t.toml", "[sim]\nestimator = \"magic\"\n")))
            .unwrap_err();
        assert!(e.to_string().contains("magic"), "{e}");
    }

    #[test]
    fn bad_ekf_gate_is_named() {
        let e = AirsideConfig::from_overlay_str(Some((
            "t.toml",
            "[ekf]\nvision_gate_probability = 1.5\n",
        )))
        .unwrap_err();
        assert!(e.to_string().contains("ekf.vision_gate_probability"), "{e}");
    }

    #[test]
    fn bad_vision_loop_value_is_named() {
        let e =
            AirsideConfig::from_overlay_str(Some(("t.toml", "[vision]\nlost_search_every = 0\n")))
                .unwrap_err();
        assert!(e.to_string().contains("vision.lost_search_every"), "{e}");
        let e = AirsideConfig::from_overlay_str(Some(("t.toml", "[vision]\nlost_search = 2\n")))
            .unwrap_err();
        assert!(e.to_string().contains("lost_search"), "{e}");
    }

    #[test]
    fn overlay_changes_only_named_keys() {
        let base = AirsideConfig::defaults().unwrap();
        let c = AirsideConfig::from_overlay_str(Some((
            "t.toml",
            "[wind]\nmean_mps = [1.0, 2.0, 0.0]\n",
        )))
        .unwrap();
        assert!(
            (c.wind.mean_mps[1] - 2.0).abs() < 1e-12 && (c.wind.mean_mps[0] - 1.0).abs() < 1e-12
        );
        assert!((c.heli.mass_kg - base.heli.mass_kg).abs() < 1e-12);
    }
}
