//! The parameter protocol: the vehicle's configuration as MAVLink parameters (names within
//! MAVLink's 16 characters, the mapping in [`TABLE`] and MAVLINK.md), read-only but for the
//! endpoint's own heartbeat timeout and the few flight keys that are safe to change in flight.
//!
//! Which keys can be set, and why so few: a configuration value is mostly read when the vehicle
//! builds its parts (the estimator, the controllers), and changing one under a running vehicle
//! would fly a configuration nobody validated as a whole (the filter's noises and rates, the
//! plant, the camera, the platform, `[geo]`). The settable ones are the landing's and the
//! take-off's speeds, heights and margins: each landing and take-off copies them when it starts,
//! so a change applies from the next one (never half-way through a manoeuvre) and the rest of
//! the configuration stays as it was validated. A change is validated exactly as the TOML file
//! is (the whole configuration with the new value, [`AirsideConfig::validate`], whose error
//! names the key).
//!
//! Units: as the TOML keys (metres, m/s, seconds); values cross MAVLink as `REAL32`.

use protocol::msg::ModeWire;

use crate::config::AirsideConfig;

/// One parameter: its MAVLink name, the TOML key it shows, and its value.
#[derive(Debug, Clone)]
pub struct Param {
    pub name: &'static str,
    pub key: &'static str,
    pub value: f32,
    pub settable: Settable,
}

/// What a `PARAM_SET` may do with a parameter.
#[derive(Debug, Clone, Copy)]
pub enum Settable {
    No,
    /// The endpoint's own value, within this range.
    Range(f32, f32),
    /// A flight key of the configuration: validated as the TOML file is, applied by the
    /// vehicle.
    Config(Set),
}

/// The heartbeat timeout's parameter (the only one the endpoint owns).
pub const HEARTBEAT_TIMEOUT: &str = "MAV_HB_TMO_S";

type Get = fn(&AirsideConfig) -> f64;
/// Writes a value into a configuration (a settable flight key).
pub type Set = fn(&mut AirsideConfig, f64);

/// MAVLink name, TOML key, value (all read-only; [`SETTABLE`] follows them).
pub const TABLE: &[(&str, &str, Get)] = &[
    ("SIM_PHYS_HZ", "sim.physics_rate_hz", |c| c.sim.physics_rate_hz),
    ("SIM_CTRL_HZ", "sim.control_rate_hz", |c| c.sim.control_rate_hz),
    ("SIM_CAMERA", "sim.camera_in_loop", |c| f64::from(u8::from(c.sim.camera_in_loop))),
    ("HELI_MASS_KG", "heli.mass_kg", |c| c.heli.mass_kg),
    ("HELI_TILT_DEG", "heli.max_tilt_deg", |c| c.heli.max_tilt_deg),
    ("PLAT_X_M", "platform.position_m[0]", |c| c.platform.position_m[0]),
    ("PLAT_Y_M", "platform.position_m[1]", |c| c.platform.position_m[1]),
    ("PLAT_HDG_DEG", "platform.heading_deg", |c| c.platform.heading_deg),
    ("GPS_RATE_HZ", "gps.rate_hz", |c| c.gps.rate_hz),
    ("GPS_LATENCY_S", "gps.latency_s", |c| c.gps.latency_s),
    ("GPS_NOISE_H_M", "gps.noise_horizontal_m", |c| c.gps.noise_horizontal_m),
    ("GPS_NOISE_V_M", "gps.noise_vertical_m", |c| c.gps.noise_vertical_m),
    ("CMP_RATE_HZ", "compass.rate_hz", |c| c.compass.rate_hz),
    ("CAM_RATE_HZ", "camera.rate_hz", |c| c.camera.rate_hz),
    ("CAM_LATENCY_S", "camera.latency_s", |c| c.camera.latency_s),
    ("LND_TGT_TMO_S", "landing.target_timeout_s", |c| c.landing.target_timeout_s),
    ("PIL_STALE_S", "pilot.stale_after_s", |c| c.pilot.stale_after_s),
    ("GEO_LAT_DEG", "geo.origin_lat_deg", |c| c.geo.origin_lat_deg),
    ("GEO_LON_DEG", "geo.origin_lon_deg", |c| c.geo.origin_lon_deg),
    ("GEO_ALT_M", "geo.origin_alt_m", |c| c.geo.origin_alt_m),
];

/// The flight keys safe to change in flight (see the module's doc): MAVLink name, TOML key,
/// value, setter. Each is copied by a landing or take-off when it starts.
pub const SETTABLE: &[(&str, &str, Get, Set)] = &[
    (
        "LND_START_H_M",
        "landing.start_height_m",
        |c| c.landing.start_height_m,
        |c, v| c.landing.start_height_m = v,
    ),
    (
        "LND_MAX_SPD_MPS",
        "landing.max_speed_mps",
        |c| c.landing.max_speed_mps,
        |c, v| c.landing.max_speed_mps = v,
    ),
    (
        "LND_STEP_DSC_MPS",
        "landing.step_descent_mps",
        |c| c.landing.step_descent_mps,
        |c, v| c.landing.step_descent_mps = v,
    ),
    (
        "LND_FIN_DSC_MPS",
        "landing.final_descent_mps",
        |c| c.landing.final_descent_mps,
        |c, v| c.landing.final_descent_mps = v,
    ),
    (
        "LND_GA_MARGIN_M",
        "landing.go_around.margin_m",
        |c| c.landing.go_around.margin_m,
        |c, v| c.landing.go_around.margin_m = v,
    ),
    ("TKO_CLIMB_MPS", "takeoff.climb_mps", |c| c.takeoff.climb_mps, |c, v| c.takeoff.climb_mps = v),
    (
        "TKO_MAX_H_M",
        "takeoff.max_height_m",
        |c| c.takeoff.max_height_m,
        |c, v| c.takeoff.max_height_m = v,
    ),
];

/// The range of [`HEARTBEAT_TIMEOUT`], seconds: at least a few of the ground stations' 1 Hz
/// heartbeats, at most a minute.
pub const HEARTBEAT_TIMEOUT_RANGE_S: (f32, f32) = (2.0, 60.0);

/// Why a `PARAM_SET` was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetError {
    #[error("no parameter {0}")]
    Unknown(String),
    #[error("{0} is read-only in flight (set `{1}` in the TOML configuration)")]
    ReadOnly(String, &'static str),
    #[error("{name} = {value}: must be within [{lo}, {hi}]")]
    OutOfRange { name: String, value: f32, lo: f32, hi: f32 },
    /// The configuration's own validation refused the value (its message names the key).
    #[error("{name}: {error}")]
    Config { name: String, error: String },
    /// The vehicle did not take it (another station commands).
    #[error("{name}: {why}")]
    Vehicle { name: String, why: String },
}

/// What a flight key set now does to the manoeuvre under way (`mode`, as telemetry gives it):
/// nothing, for a key that manoeuvre copied when it started; said in the `PARAM_SET`'s
/// STATUSTEXT, so that an operator who sets `LND_GA_MARGIN_M` mid-landing does not read what the
/// landing then does (its go-arounds, its give-up reason) as the new value's doing. `None` when
/// nothing that started with the old value is under way.
pub fn under_way_note(name: &str, mode: ModeWire, old: f32, new: f32) -> Option<String> {
    let what = match (name, mode) {
        ("TKO_CLIMB_MPS", ModeWire::TakingOff) => "take-off",
        (n, ModeWire::Landing) if n.starts_with("LND_") => "landing",
        _ => return None,
    };
    Some(format!("{name} {new}: from the next {what}; the {what} under way keeps {old}"))
}

/// The parameters of a configuration, with the endpoint's heartbeat timeout last.
#[derive(Debug, Clone)]
pub struct Params {
    list: Vec<Param>,
}

impl Params {
    pub fn new(cfg: &AirsideConfig, heartbeat_timeout_s: f32) -> Self {
        let mut list: Vec<Param> = TABLE
            .iter()
            .map(|&(name, key, get)| Param {
                name,
                key,
                value: get(cfg) as f32,
                settable: Settable::No,
            })
            .collect();
        list.extend(SETTABLE.iter().map(|&(name, key, get, set)| Param {
            name,
            key,
            value: get(cfg) as f32,
            settable: Settable::Config(set),
        }));
        list.push(Param {
            name: HEARTBEAT_TIMEOUT,
            key: "--mavlink heartbeat timeout",
            value: heartbeat_timeout_s,
            settable: Settable::Range(HEARTBEAT_TIMEOUT_RANGE_S.0, HEARTBEAT_TIMEOUT_RANGE_S.1),
        });
        Self { list }
    }

    pub fn len(&self) -> usize {
        self.list.len()
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    pub fn get(&self, index: usize) -> Option<&Param> {
        self.list.get(index)
    }

    /// The index and parameter of a name.
    pub fn find(&self, name: &str) -> Option<(usize, &Param)> {
        self.list.iter().enumerate().find(|(_, p)| p.name == name)
    }

    pub fn value(&self, name: &str) -> Option<f32> {
        self.find(name).map(|(_, p)| p.value)
    }

    /// `PARAM_SET` of the endpoint's own value: the new value in force, or why not (the old
    /// value stays). A flight key is [`Self::stage`]d instead.
    pub fn set(&mut self, name: &str, value: f32) -> Result<(usize, &Param), SetError> {
        let (i, p) = self.find(name).ok_or_else(|| SetError::Unknown(name.to_string()))?;
        let (lo, hi) = match p.settable {
            Settable::Range(lo, hi) => (lo, hi),
            Settable::No | Settable::Config(_) => {
                return Err(SetError::ReadOnly(name.to_string(), p.key));
            }
        };
        // NaN fails both comparisons.
        if !(value >= lo && value <= hi) {
            return Err(SetError::OutOfRange { name: name.to_string(), value, lo, hi });
        }
        self.list[i].value = value;
        Ok((i, &self.list[i]))
    }

    /// `PARAM_SET` of a flight key: the whole configuration `cfg` with the new value, validated
    /// as the TOML file is, for the vehicle to take; `cfg` itself is left alone.
    pub fn stage(
        &self,
        cfg: &AirsideConfig,
        name: &str,
        value: f32,
    ) -> Result<AirsideConfig, SetError> {
        let (_, p) = self.find(name).ok_or_else(|| SetError::Unknown(name.to_string()))?;
        let Settable::Config(set) = p.settable else {
            return Err(SetError::ReadOnly(name.to_string(), p.key));
        };
        let mut staged = cfg.clone();
        set(&mut staged, f64::from(value));
        staged
            .validate()
            .map_err(|e| SetError::Config { name: name.to_string(), error: e.to_string() })?;
        Ok(staged)
    }

    /// The values of `cfg` (after a flight key changed), the endpoint's own kept.
    pub fn refresh(&mut self, cfg: &AirsideConfig) {
        let fresh = Self::new(cfg, 0.0);
        for (p, f) in self.list.iter_mut().zip(fresh.list) {
            if !matches!(p.settable, Settable::Range(..)) {
                p.value = f.value;
            }
        }
    }
}

/// A parameter name from MAVLink's 16-byte field (NUL-padded, or all 16 used).
pub fn name_of(raw: &[u8]) -> String {
    let end = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
    String::from_utf8_lossy(&raw[..end]).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> Params {
        Params::new(&AirsideConfig::defaults().unwrap(), 5.0)
    }

    #[test]
    fn a_change_during_the_manoeuvre_that_copied_it_says_it_waits_for_the_next() {
        let note = under_way_note("LND_GA_MARGIN_M", ModeWire::Landing, 0.3, 0.5).unwrap();
        assert_eq!(
            note,
            "LND_GA_MARGIN_M 0.5: from the next landing; the landing under way keeps 0.3"
        );
        let note = under_way_note("TKO_CLIMB_MPS", ModeWire::TakingOff, 1.0, 2.0).unwrap();
        assert!(note.contains("the take-off under way keeps 1"), "{note}");
        // Nothing under way started with the old value.
        assert_eq!(under_way_note("LND_GA_MARGIN_M", ModeWire::Assisted, 0.3, 0.5), None);
        assert_eq!(under_way_note("TKO_CLIMB_MPS", ModeWire::Landing, 1.0, 2.0), None);
        // Read by every take-off command, not copied by one.
        assert_eq!(under_way_note("TKO_MAX_H_M", ModeWire::TakingOff, 100.0, 8.0), None);
    }

    #[test]
    fn names_fit_and_are_unique() {
        let p = params();
        for i in 0..p.len() {
            let a = p.get(i).unwrap();
            assert!(a.name.len() <= 16 && a.name.is_ascii(), "{}", a.name);
            assert_eq!(p.find(a.name).unwrap().0, i, "{} twice", a.name);
        }
    }

    #[test]
    fn values_are_the_configuration() {
        let p = params();
        assert_eq!(p.value("TKO_MAX_H_M"), Some(100.0));
        assert_eq!(p.value("PLAT_X_M"), Some(12.0));
        assert_eq!(p.value("SIM_CAMERA"), Some(1.0));
    }

    #[test]
    fn only_the_timeout_is_set_here_and_only_in_range() {
        let mut p = params();
        assert!(matches!(p.set("GPS_RATE_HZ", 10.0), Err(SetError::ReadOnly(..))));
        assert!(matches!(p.set("TKO_MAX_H_M", 10.0), Err(SetError::ReadOnly(..))), "staged");
        assert!(matches!(p.set("NOPE", 1.0), Err(SetError::Unknown(_))));
        assert!(matches!(p.set(HEARTBEAT_TIMEOUT, f32::NAN), Err(SetError::OutOfRange { .. })));
        assert!(matches!(p.set(HEARTBEAT_TIMEOUT, 0.5), Err(SetError::OutOfRange { .. })));
        assert_eq!(p.value(HEARTBEAT_TIMEOUT), Some(5.0));
        assert!((p.set(HEARTBEAT_TIMEOUT, 8.0).unwrap().1.value - 8.0).abs() < 1e-6);
        assert_eq!(name_of(b"MAV_HB_TMO_S\0\0\0\0"), HEARTBEAT_TIMEOUT);
        assert_eq!(name_of(b"ABCDEFGHIJKLMNOP"), "ABCDEFGHIJKLMNOP");
    }

    #[test]
    fn flight_keys_are_validated_as_the_toml_file_is() {
        let cfg = AirsideConfig::defaults().unwrap();
        let mut p = params();
        // Read-only keys stay so, whatever the value.
        let e = p.stage(&cfg, "HELI_MASS_KG", 3.0).unwrap_err();
        assert!(matches!(e, SetError::ReadOnly(_, "heli.mass_kg")), "{e}");
        assert!(matches!(p.stage(&cfg, "NOPE", 1.0), Err(SetError::Unknown(_))));
        // The configuration's validation: its error names the TOML key.
        for (name, bad, key) in [
            ("TKO_MAX_H_M", 0.1, "takeoff.max_height_m"),
            ("TKO_MAX_H_M", f32::NAN, "takeoff.max_height_m"),
            ("TKO_CLIMB_MPS", 9.0, "takeoff.climb_mps"),
            ("LND_MAX_SPD_MPS", -1.0, "landing.max_speed_mps"),
            ("LND_GA_MARGIN_M", f32::INFINITY, "landing.go_around.margin_m"),
        ] {
            let e = p.stage(&cfg, name, bad).unwrap_err().to_string();
            assert!(e.contains(key) && e.starts_with(name), "{name} = {bad}: {e}");
        }
        // A good value: the whole configuration with it, the original untouched.
        let staged = p.stage(&cfg, "TKO_MAX_H_M", 20.0).unwrap();
        assert_eq!(staged.takeoff.max_height_m.to_bits(), 20f64.to_bits());
        assert_eq!(cfg.takeoff.max_height_m.to_bits(), 100f64.to_bits());
        let staged = p.stage(&staged, "LND_MAX_SPD_MPS", 1.0).unwrap();
        let both = (staged.landing.max_speed_mps.to_bits(), staged.takeoff.max_height_m.to_bits());
        assert_eq!(both, (1f64.to_bits(), 20f64.to_bits()));
        // The list shows it once the vehicle took it; the endpoint's own value stays.
        p.set(HEARTBEAT_TIMEOUT, 9.0).unwrap();
        p.refresh(&staged);
        assert_eq!(p.value("TKO_MAX_H_M"), Some(20.0));
        assert_eq!(p.value("LND_MAX_SPD_MPS"), Some(1.0));
        assert_eq!(p.value(HEARTBEAT_TIMEOUT), Some(9.0));
        assert_eq!(p.value("HELI_MASS_KG"), Some(cfg.heli.mass_kg as f32));
    }
}
