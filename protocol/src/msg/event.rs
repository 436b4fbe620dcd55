//! Something that happened on the vehicle: an [`Event`] of an [`EventKind`].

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
