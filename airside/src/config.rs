//! The airside configuration: one TOML schema, defaults in `assets/airside.toml`.
//!
//! A user's file overlays the defaults table by table (only the keys it names change), then the
//! whole is deserialised with unknown keys refused and every value validated. An error names the
//! key and the bad value. Angles are in degrees here (keys end in `_deg`) and radians inside.

use std::path::Path;

use serde::Deserialize;

pub use flight::config::{ConfigError, check, place};

use crate::autopilot::{AutopilotConfig, RotorGeometry};
use crate::control::landing::LandingConfig;
use crate::control::low_level::ControlConfig;
use crate::control::takeoff::TakeoffConfig;
use crate::fusion::ekf::EkfConfig;
use crate::pilot::PilotConfig;
use crate::sensors::ahrs::AhrsConfig;
use crate::sensors::camera::CameraConfig;
use crate::sensors::compass::CompassConfig;
use crate::sensors::gps::GpsConfig;
use crate::sim::config::{
    ContactConfig, GroundEffectConfig, HeliConfig, InitialConfig, PlantConfig, PlatformConfig,
    SimConfig, WindConfig,
};
use crate::sim::truck::TruckConfig;

/// The defaults, compiled in so the binary runs from anywhere.
pub const DEFAULT_TOML: &str = include_str!("../../assets/airside.toml");

/// What messages call the built-in defaults.
const DEFAULTS: &str = "defaults (assets/airside.toml)";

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
    /// The vehicle the platform rides on (off: the platform stands still).
    pub truck: TruckConfig,
    /// The truck's broadcast of its own GPS (only with a truck).
    pub truck_broadcast: crate::sensors::broadcast::BroadcastConfig,
    /// The ship the platform rides on instead (off: no ship; exclusive with the truck).
    pub ship: crate::sim::ship::ShipConfig,
    pub gps: GpsConfig,
    pub compass: CompassConfig,
    pub ahrs: AhrsConfig,
    pub camera: CameraConfig,
    pub vision: crate::vision::VisionLoopConfig,
    pub control: ControlConfig,
    pub landing: LandingConfig,
    pub takeoff: TakeoffConfig,
    pub pilot: PilotConfig,
    pub ekf: EkfConfig,
    /// Where the world's origin is on the Earth (MAVLink's geodetic positions).
    pub geo: crate::geo::GeoConfig,
}

impl AirsideConfig {
    /// The plant's tables: what the simulated world is built from.
    pub fn plant(&self) -> PlantConfig<'_> {
        PlantConfig {
            sim: &self.sim,
            heli: &self.heli,
            wind: &self.wind,
            ground_effect: &self.ground_effect,
            contact: &self.contact,
            platform: &self.platform,
            initial: &self.initial,
            truck: &self.truck,
            ship: &self.ship,
        }
    }

    /// The flight stack's tables: what the autopilot is built from.
    pub fn autopilot(&self) -> AutopilotConfig {
        AutopilotConfig {
            control: self.control.clone(),
            landing: self.landing.clone(),
            takeoff: self.takeoff.clone(),
            vision: self.vision,
            pilot: self.pilot.clone(),
            rotor: RotorGeometry {
                radius_m: self.heli.rotor_radius_m,
                hub_above_com_m: self.heli.rotor_hub_above_com_m,
                min_height_over_radius: self.ground_effect.min_height_over_radius,
                ground_effect: self.ground_effect.enabled,
            },
            body_from_camera: self.camera.body_from_camera(),
            step_rate_hz: self.sim.physics_rate_hz,
            control_rate_hz: self.sim.control_rate_hz,
        }
    }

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
        let overlay = overlay.as_ref().map(|(o, t)| (o.as_str(), t.as_str()));
        let cfg = Self::from_overlay_str(overlay)?;
        let mut merged = parse_spanned(DEFAULTS, DEFAULT_TOML)?;
        if let Some((origin, text)) = overlay {
            merge(&mut merged, parse_spanned(origin, text)?);
        }
        let resolved_error = |message: String| ConfigError::Parse {
            origin: "the resolved configuration".to_string(),
            at: None,
            key: None,
            message,
        };
        let de = toml::de::Deserializer::from(toml::Spanned::new(0..0, merged));
        let table = toml::Table::deserialize(de).map_err(|e| resolved_error(e.to_string()))?;
        let resolved = toml::to_string(&table).map_err(|e| resolved_error(e.to_string()))?;
        Ok((cfg, resolved))
    }

    /// Defaults overlaid with `overlay` (its origin for messages, and its TOML text).
    ///
    /// The two texts are parsed keeping where every key and value was written, merged, and
    /// deserialised from the merged tree: a wrong type or an unknown key is reported at its
    /// line in the file it came from, and so is a value the validation refuses.
    pub fn from_overlay_str(overlay: Option<(&str, &str)>) -> Result<Self, ConfigError> {
        let defaults = parse_spanned(DEFAULTS, DEFAULT_TOML)?;
        let user = match overlay {
            Some((origin, text)) => Some((origin, text, parse_spanned(origin, text)?)),
            None => None,
        };
        let mut merged = defaults.clone();
        if let Some((_, _, u)) = &user {
            merge(&mut merged, u.clone());
        }
        // Every value the user did not write is a default, and the defaults deserialise (a
        // test holds that): so a deserialisation error is about something the user wrote.
        let (err_origin, err_text, err_table) = match &user {
            Some((origin, text, table)) => (*origin, *text, table),
            None => (DEFAULTS, DEFAULT_TOML, &defaults),
        };
        let de = toml::de::Deserializer::from(toml::Spanned::new(0..0, merged));
        let cfg = AirsideConfig::deserialize(de).map_err(|e| {
            let span = e.span();
            ConfigError::Parse {
                origin: err_origin.to_string(),
                at: span.as_ref().map(|s| place::line_col(err_text, s.start)),
                key: span.as_ref().and_then(|s| place::key_at(err_table, s)),
                message: e.message().to_string(),
            }
        })?;
        cfg.validate().map_err(|e| match e {
            ConfigError::Invalid { key, value, reason, .. } => {
                // Where the refused value was written: the user's file, else the defaults.
                let (origin, at) = user
                    .as_ref()
                    .and_then(|(o, text, t)| {
                        place::span_of(t, &key).map(|s| (*o, place::line_col(text, s.start)))
                    })
                    .or_else(|| {
                        place::span_of(&defaults, &key)
                            .map(|s| (DEFAULTS, place::line_col(DEFAULT_TOML, s.start)))
                    })
                    .map_or((String::new(), None), |(o, at)| (o.to_string(), Some(at)));
                ConfigError::Invalid { origin, at, key, value, reason }
            }
            other => other,
        })?;
        Ok(cfg)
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
        self.truck.validate("truck")?;
        self.truck_broadcast.validate("truck_broadcast")?;
        self.ship.validate("ship")?;
        check::rule(
            !(self.ship.enabled && self.truck.enabled),
            "ship",
            "enabled",
            self.ship.enabled,
            "the platform rides on a truck or a ship, not both: [truck] enabled is true too",
        )?;
        self.gps.validate("gps")?;
        self.compass.validate("compass")?;
        self.ahrs.validate("ahrs")?;
        self.camera.validate("camera")?;
        self.vision.validate("vision")?;
        self.control.validate("control")?;
        self.landing.validate("landing")?;
        self.takeoff.validate("takeoff")?;
        self.pilot.validate("pilot")?;
        self.ekf.validate("ekf")?;
        self.geo.validate("geo")?;
        Ok(())
    }
}

/// The file at `path`, if any: its name for messages and its text.
fn read_overlay(path: Option<&Path>) -> Result<Option<(String, String)>, ConfigError> {
    path.map(|p| {
        std::fs::read_to_string(p)
            .map(|text| (p.display().to_string(), text))
            .map_err(|error| ConfigError::Io { path: p.to_path_buf(), error })
    })
    .transpose()
}

/// Parses TOML keeping the place of every key and value; a syntax error names the line.
fn parse_spanned<'a>(origin: &str, text: &'a str) -> Result<toml::de::DeTable<'a>, ConfigError> {
    toml::de::DeTable::parse(text).map(toml::Spanned::into_inner).map_err(|e| ConfigError::Parse {
        origin: origin.to_string(),
        at: e.span().map(|s| place::line_col(text, s.start)),
        key: None,
        message: e.message().to_string(),
    })
}

/// Overlays `top` onto `base`: tables merge key by key, anything else replaces (and keeps the
/// place it was written at in `top`).
fn merge<'a>(base: &mut toml::de::DeTable<'a>, top: toml::de::DeTable<'a>) {
    use toml::de::DeValue;
    for (k, v) in top {
        let name: &str = k.get_ref();
        let tables = matches!(v.get_ref(), DeValue::Table(_))
            && matches!(base.get(name).map(|b| b.get_ref()), Some(DeValue::Table(_)));
        if tables {
            if let (Some(b), DeValue::Table(t)) = (base.get_mut(name), v.into_inner())
                && let DeValue::Table(b) = b.get_mut()
            {
                merge(b, t);
            }
            continue;
        }
        base.remove(name);
        base.insert(k, v);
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

    /// `[heli] mass_kg = "five"`: the file, the line and column, the key and what was wrong.
    #[test]
    fn a_wrong_type_names_file_line_and_key() {
        let e = AirsideConfig::from_overlay_str(Some((
            "my.toml",
            "# a comment\n[heli]\nmass_kg = \"five\"\n",
        )))
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            "config my.toml, line 3, column 11: key `heli.mass_kg`: invalid type: string \"five\", \
             expected f64"
        );
    }

    #[test]
    fn a_typo_in_a_nested_table_names_its_line() {
        let text = "[control.collective]\nkp = 1.0\nkpp = 2.0\n";
        let e = AirsideConfig::from_overlay_str(Some(("c.toml", text))).unwrap_err().to_string();
        assert!(
            e.starts_with("config c.toml, line 3, column 1: key `control.collective.kpp`: "),
            "{e}"
        );
        assert!(e.contains("unknown field `kpp`"), "{e}");
    }

    /// A table the schema does not have (a typo'd or missing table name) is refused where it is
    /// written; a file that leaves a table out simply keeps its defaults.
    #[test]
    fn an_unknown_table_is_refused_and_a_missing_one_keeps_its_defaults() {
        let e = AirsideConfig::from_overlay_str(Some(("c.toml", "\n\n[helli]\nmass_kg = 5.0\n")))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("config c.toml, line 3, column 2: key `helli`: unknown field"),
            "{e}"
        );
        let c = AirsideConfig::from_overlay_str(Some((
            "c.toml",
            "[wind]\nmean_mps = [1.0, 0.0, 0.0]\n",
        )))
        .unwrap();
        assert!((c.heli.mass_kg - AirsideConfig::defaults().unwrap().heli.mass_kg).abs() < 1e-12);
        let e = AirsideConfig::from_overlay_str(Some(("c.toml", "heli = 5\n"))).unwrap_err();
        assert!(e.to_string().starts_with("config c.toml, line 1, column 8: key `heli`: "), "{e}");
    }

    #[test]
    fn a_refused_value_and_a_syntax_error_name_their_line() {
        let e = AirsideConfig::from_overlay_str(Some(("c.toml", "[heli]\n\nmass_kg = -5.0\n")))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "config c.toml, line 3, column 11: key `heli.mass_kg` = -5.0: must be greater than zero"
        );
        let e = AirsideConfig::from_overlay_str(Some((
            "c.toml",
            "[[landing.rules]]\nmax_distance_m = -1.0\nmax_speed_mps = 0.2\n\
             max_height_error_m = 0.2\nwhile_rh_above_m = 0.0\n\
             action = { set_to = { height_m = -3.0 } }\n",
        )))
        .unwrap_err()
        .to_string();
        assert!(e.contains("line 2") && e.contains("landing.rules[0].max_distance_m"), "{e}");
        let e = AirsideConfig::from_overlay_str(Some(("c.toml", "[heli]\nmass_kg = = 5\n")))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("config c.toml, line 2, column "), "{e}");
    }

    /// The cause is said once (not again as the error's source, which `{:#}` would repeat).
    #[test]
    fn a_missing_file_says_why_once() {
        let e = AirsideConfig::load(Some(Path::new("/nonexistent/heliland.toml"))).unwrap_err();
        let chain = format!("{:#}", anyhow::Error::new(e));
        assert_eq!(chain.matches("No such file").count(), 1, "{chain}");
        assert!(chain.contains("/nonexistent/heliland.toml"), "{chain}");
    }

    #[test]
    fn a_bad_geodetic_origin_is_named() {
        let e = AirsideConfig::from_overlay_str(Some(("t.toml", "[geo]\norigin_lat_deg = 95.0\n")))
            .unwrap_err();
        assert!(e.to_string().contains("geo.origin_lat_deg"), "{e}");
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
