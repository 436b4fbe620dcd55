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

/// What messages call the built-in defaults.
const DEFAULTS: &str = "defaults (assets/airside.toml)";

/// What can be wrong with a configuration. Every variant that comes from a file names the file
/// (`origin`), the line and column where the problem is, and the key.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    /// Not TOML, a value of the wrong type, or a key the schema does not have.
    #[error("config {}: {}{message}", place::describe(.origin, *.at), place::key_prefix(.key.as_deref()))]
    Parse { origin: String, at: Option<place::LineCol>, key: Option<String>, message: String },
    /// A value out of its range. The validators fill `key`, `value` and `reason`; the loader
    /// adds where the value was written (`origin` and `at` stay empty when the value did not come
    /// from a file).
    #[error("config {}key `{key}` = {value}: {reason}", place::describe_prefix(.origin, *.at))]
    Invalid {
        origin: String,
        at: Option<place::LineCol>,
        key: String,
        value: String,
        reason: String,
    },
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

/// Where a key or value is in a TOML text, for error messages: the dotted key at a place and
/// the place of a dotted key (`heli.mass_kg`, `landing.rules[2].max_speed_mps`).
pub mod place {
    use std::ops::Range;

    use toml::de::{DeTable, DeValue};

    /// A place in a text, both 1-based.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub struct LineCol {
        pub line: usize,
        pub column: usize,
    }

    /// The line and column of a byte offset into `text`.
    pub fn line_col(text: &str, offset: usize) -> LineCol {
        let before = &text[..text.floor_char_boundary(offset.min(text.len()))];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        LineCol { line, column }
    }

    /// `origin, line L, column C` (or just `origin` without a place).
    pub fn describe(origin: &str, at: Option<LineCol>) -> String {
        match at {
            Some(LineCol { line, column }) => format!("{origin}, line {line}, column {column}"),
            None => origin.to_string(),
        }
    }

    /// `origin, line L, column C: `, or nothing for a value that came from no file.
    pub fn describe_prefix(origin: &str, at: Option<LineCol>) -> String {
        if origin.is_empty() { String::new() } else { format!("{}: ", describe(origin, at)) }
    }

    /// ``key `k`: `` or nothing.
    pub fn key_prefix(key: Option<&str>) -> String {
        key.map(|k| format!("key `{k}`: ")).unwrap_or_default()
    }

    /// Where the error of `toml::from_str(text)` is: its line and column and its dotted key.
    pub fn locate(text: &str, e: &toml::de::Error) -> (Option<LineCol>, Option<String>) {
        let Some(span) = e.span() else { return (None, None) };
        let key = DeTable::parse(text).ok().and_then(|t| key_at(t.get_ref(), &span));
        (Some(line_col(text, span.start)), key)
    }

    /// Where the value of a dotted key was written in `text`, if it is there.
    pub fn line_of(text: &str, key: &str) -> Option<LineCol> {
        let t = DeTable::parse(text).ok()?;
        span_of(t.get_ref(), key).map(|s| line_col(text, s.start))
    }

    fn contains(outer: &Range<usize>, inner: &Range<usize>) -> bool {
        outer.start <= inner.start && inner.end <= outer.end
    }

    /// The dotted key whose key or value covers `span` most closely.
    pub fn key_at(table: &DeTable<'_>, span: &Range<usize>) -> Option<String> {
        for (k, v) in table {
            let name: &str = k.get_ref();
            if contains(&k.span(), span) {
                return Some(name.to_string());
            }
            // A table's or an array of tables' own span need not cover its contents.
            if contains(&v.span(), span)
                || matches!(v.get_ref(), DeValue::Table(_) | DeValue::Array(_))
            {
                if let Some(inner) = value_key_at(v.get_ref(), span) {
                    return Some(format!("{name}{inner}"));
                }
                if contains(&v.span(), span) {
                    return Some(name.to_string());
                }
            }
        }
        None
    }

    /// The rest of the key (`.b`, `[2].c`) inside a value, if `span` is inside it.
    fn value_key_at(v: &DeValue<'_>, span: &Range<usize>) -> Option<String> {
        match v {
            DeValue::Table(t) => key_at(t, span).map(|k| format!(".{k}")),
            DeValue::Array(items) => items.iter().enumerate().find_map(|(i, item)| {
                if !contains(&item.span(), span) && !matches!(item.get_ref(), DeValue::Table(_)) {
                    return None;
                }
                match value_key_at(item.get_ref(), span) {
                    Some(rest) => Some(format!("[{i}]{rest}")),
                    None => contains(&item.span(), span).then(|| format!("[{i}]")),
                }
            }),
            _ => None,
        }
    }

    /// Where the value of a dotted key (`a.b[2].c`) was written.
    pub fn span_of(table: &DeTable<'_>, key: &str) -> Option<Range<usize>> {
        let mut segments = Vec::new();
        for part in key.split('.') {
            let (name, mut rest) = part.split_once('[').map_or((part, ""), |(n, r)| (n, r));
            segments.push(Segment::Key(name));
            while let Some((index, after)) = rest.split_once(']') {
                segments.push(Segment::Index(index.parse().ok()?));
                rest = after.strip_prefix('[').unwrap_or(after);
            }
        }
        let Some((Segment::Key(first), rest)) = segments.split_first() else { return None };
        let mut value = table.get(*first)?;
        for s in rest {
            value = match (s, value.get_ref()) {
                (Segment::Key(k), DeValue::Table(t)) => t.get(*k)?,
                (Segment::Index(i), DeValue::Array(a)) => a.get(*i)?,
                _ => return None,
            };
        }
        Some(value.span())
    }

    enum Segment<'a> {
        Key(&'a str),
        Index(usize),
    }
}

/// Validation helpers: each names the full key on failure.
pub mod check {
    use super::ConfigError;

    fn invalid(key: &str, value: impl std::fmt::Debug, reason: &str) -> ConfigError {
        ConfigError::Invalid {
            origin: String::new(),
            at: None,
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
