//! Something that happened on the vehicle: an [`Event`] of an [`EventKind`], and its words for
//! people ([`event_text`]), the one table the station's event log, its alerts and the Rerun
//! recordings all read.

use serde::{Deserialize, Serialize};

use super::tagged::tagged_map;
use super::telemetry::ModeWire;

/// Something that happened on the vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Increases by one per event of this vehicle process.
    pub seq: u64,
    pub time_s: f64,
    #[serde(deserialize_with = "tagged_map")]
    pub kind: EventKind,
}

/// The kinds of [`Event`]. The `kind` key names the variant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EventKind {
    ModeChanged {
        from: ModeWire,
        to: ModeWire,
        /// Why, when it was not a command: a landing's end (`landed`, `gave up: …`,
        /// `aborted: …`), the pilot's switch. Empty otherwise; absent from older vehicles.
        #[serde(default)]
        reason: String,
    },
    /// The landing step (reference height above the platform) changed.
    StepChanged {
        from_rh_m: f64,
        to_rh_m: f64,
    },
    /// The vision system stopped seeing the platform.
    TargetLost,
    /// The vision system sees the platform (again).
    TargetFound,
    Touchdown {
        vz_mps: f64,
        on_platform: bool,
    },
    /// The commanding station's link was lost; `action` is what the vehicle does about it.
    Failsafe {
        action: String,
    },
    /// Command authority changed hands (`null`: nobody).
    CommanderChanged {
        commander: Option<u64>,
    },
    /// A kind this side does not know (a newer vehicle's event): read and ignored, not refused
    /// as malformed. Never sent.
    #[serde(other)]
    Unknown,
}

/// The level of an event's text: what an operator must notice.
pub const LEVEL_WARN: &str = "WARN";
/// The level of an event's text: the rest.
pub const LEVEL_INFO: &str = "INFO";

/// An event's text and its level ([`LEVEL_WARN`] for what an operator must notice, else
/// [`LEVEL_INFO`]; the names are Rerun's text-log levels).
pub fn event_text(e: &Event) -> (String, &'static str) {
    match &e.kind {
        EventKind::ModeChanged { from, to, reason } if reason.is_empty() => {
            (format!("mode {from:?} -> {to:?}"), LEVEL_INFO)
        }
        // A landing that ended without landing is what an operator must notice.
        EventKind::ModeChanged { from, to, reason } => (
            format!("mode {from:?} -> {to:?}: {reason}"),
            if *from == ModeWire::Landing && *to != ModeWire::Idle {
                LEVEL_WARN
            } else {
                LEVEL_INFO
            },
        ),
        // Steps go down. The reference climbs from below the platform only in a go-around of
        // the final push, and from above it when the target is lost.
        EventKind::StepChanged { from_rh_m, to_rh_m } if to_rh_m > from_rh_m => (
            if *from_rh_m < 0.0 {
                format!("go-around: the final push drifted off, climbing back to rh {to_rh_m:.2} m")
            } else {
                format!("climbing to rh {to_rh_m:.2} m to look for the platform")
            },
            LEVEL_WARN,
        ),
        EventKind::StepChanged { from_rh_m, to_rh_m } => {
            (format!("step rh {from_rh_m:.2} m -> {to_rh_m:.2} m"), LEVEL_INFO)
        }
        EventKind::TargetLost => ("vision lost the platform".into(), LEVEL_WARN),
        EventKind::TargetFound => ("vision found the platform".into(), LEVEL_INFO),
        EventKind::Touchdown { vz_mps, on_platform } => (
            format!(
                "touchdown at {vz_mps:.2} m/s, {}",
                if *on_platform { "on the platform" } else { "OFF the platform" }
            ),
            if *on_platform { LEVEL_INFO } else { LEVEL_WARN },
        ),
        EventKind::Failsafe { action } => (format!("failsafe: {action}"), LEVEL_WARN),
        EventKind::CommanderChanged { commander } => (
            match commander {
                Some(id) => format!("command held by station {id:016x}"),
                None => "nobody holds command".into(),
            },
            LEVEL_INFO,
        ),
        EventKind::Unknown => ("an event of a kind this build does not know".into(), LEVEL_INFO),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(kind: EventKind) -> Event {
        Event { seq: 1, time_s: 2.0, kind }
    }

    #[test]
    fn what_an_operator_must_notice_is_a_warning() {
        let gave_up = at(EventKind::ModeChanged {
            from: ModeWire::Landing,
            to: ModeWire::Assisted,
            reason: "gave up".into(),
        });
        assert_eq!(event_text(&gave_up), ("mode Landing -> Assisted: gave up".into(), LEVEL_WARN));
        let landed = at(EventKind::ModeChanged {
            from: ModeWire::Landing,
            to: ModeWire::Idle,
            reason: "landed".into(),
        });
        assert_eq!(event_text(&landed).1, LEVEL_INFO);
        let go_around = at(EventKind::StepChanged { from_rh_m: -0.1, to_rh_m: 1.5 });
        assert!(event_text(&go_around).0.starts_with("go-around"));
        assert_eq!(event_text(&go_around).1, LEVEL_WARN);
        let off = at(EventKind::Touchdown { vz_mps: 0.3, on_platform: false });
        assert_eq!(event_text(&off).1, LEVEL_WARN);
    }
}
