//! What a station asks of the vehicle ([`Command`] in a [`CommandRequest`]), the commands'
//! number ranges ([`limits`]), and the vehicle's answer ([`CommandResult`]).

use serde::{Deserialize, Serialize};

use super::pose::Vec3;
use super::tagged::tagged_map;

/// A command with its id. Ids are per station, start at 1 and increase by one per new
/// command; a retry repeats the id and is never applied twice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandRequest {
    pub id: u64,
    #[serde(deserialize_with = "tagged_map")]
    pub command: Command,
}

/// The high-level mode a station may ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeRequest {
    Assisted,
    Landing,
    /// A mode string this side does not know (read, not refused; the vehicle answers
    /// `unsupported`). Never sent.
    #[serde(other)]
    Unknown,
}

/// What a station can ask of the vehicle. The `kind` key names the variant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Command {
    /// Switch the high-level controller's mode (`landing` starts a landing).
    SetMode { mode: ModeRequest },
    /// Assisted mode: fly to a point and hold there. `yaw_rad: null` keeps the heading.
    GoTo { pos_in_world_m: Vec3, yaw_rad: Option<f64> },
    /// Hold the current estimated position and heading (assisted mode).
    Hold,
    /// Abort a landing: climb back and hold (the vehicle decides how).
    Abort,
    /// The approximate platform position and heading that a landing starts from.
    SetPlatformPrior { pos_in_world_m: Vec3, heading_rad: f64 },
    /// Ask for command authority (granted when no connected station holds it).
    TakeCommand,
    /// Give command authority up.
    ReleaseCommand,
    /// Autonomous take-off from the ground to `height_m` above it (spool-up, climb, settle,
    /// then an assisted hold). Only from the ground with the motor idle.
    TakeOff { height_m: f64 },
    /// A `kind` this side does not know (a newer station's command): read, not refused as
    /// malformed; the vehicle answers `unsupported`. Never sent.
    #[serde(other)]
    Unknown,
}

/// The ranges of the commands' numbers (PROTOCOL.md §4.4); a value outside is rejected
/// `invalid_argument`.
pub mod limits {
    /// `|x|` and `|y|` of a position (world ENU), metres.
    pub const MAX_HORIZONTAL_M: f64 = 10_000.0;
    /// `z` of a position, metres.
    pub const MIN_Z_M: f64 = -10.0;
    pub const MAX_Z_M: f64 = 1_000.0;
    /// `|yaw_rad|` and `|heading_rad|`: any heading, written either way round.
    pub const MAX_ANGLE_RAD: f64 = 2.0 * std::f64::consts::PI;
    /// `take_off.height_m` (a vehicle may allow less above: its `[takeoff] max_height_m`).
    pub const MIN_TAKEOFF_M: f64 = 0.5;
    pub const MAX_TAKEOFF_M: f64 = 100.0;
}

/// A command's number out of [`limits`]: the field, the value, and the range it must be in.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RangeError {
    #[error(
        "{field} {value:?}: must be finite with |x|, |y| <= {} m and {} <= z <= {} m",
        limits::MAX_HORIZONTAL_M,
        limits::MIN_Z_M,
        limits::MAX_Z_M
    )]
    Position { field: &'static str, value: Vec3 },
    #[error(
        "{field} {value}: must be finite within [-{max:.6}, {max:.6}] rad (±2π)",
        max = limits::MAX_ANGLE_RAD
    )]
    Angle { field: &'static str, value: f64 },
    #[error(
        "take_off height_m {value}: must be within [{}, {}] m",
        limits::MIN_TAKEOFF_M,
        limits::MAX_TAKEOFF_M
    )]
    TakeOffHeight { value: f64 },
}

fn check_position(field: &'static str, p: &Vec3) -> Result<(), RangeError> {
    use limits::*;
    let ok = p.iter().all(|v| v.is_finite())
        && p[0].abs() <= MAX_HORIZONTAL_M
        && p[1].abs() <= MAX_HORIZONTAL_M
        && (MIN_Z_M..=MAX_Z_M).contains(&p[2]);
    if ok { Ok(()) } else { Err(RangeError::Position { field, value: *p }) }
}

fn check_angle(field: &'static str, a: f64) -> Result<(), RangeError> {
    let max = limits::MAX_ANGLE_RAD;
    if a.is_finite() && a.abs() <= max {
        Ok(())
    } else {
        Err(RangeError::Angle { field, value: a })
    }
}

impl Command {
    /// Whether this command needs command authority.
    pub fn needs_authority(&self) -> bool {
        !matches!(self, Command::TakeCommand | Command::ReleaseCommand)
    }

    /// Checks every number against [`limits`]; the error names the field and the value.
    pub fn check_ranges(&self) -> Result<(), RangeError> {
        match self {
            Command::GoTo { pos_in_world_m, yaw_rad } => {
                check_position("go_to pos_in_world_m", pos_in_world_m)?;
                yaw_rad.map_or(Ok(()), |y| check_angle("go_to yaw_rad", y))
            }
            Command::SetPlatformPrior { pos_in_world_m, heading_rad } => {
                check_position("set_platform_prior pos_in_world_m", pos_in_world_m)?;
                check_angle("set_platform_prior heading_rad", *heading_rad)
            }
            Command::TakeOff { height_m } => {
                let (lo, hi) = (limits::MIN_TAKEOFF_M, limits::MAX_TAKEOFF_M);
                if height_m.is_finite() && (lo..=hi).contains(height_m) {
                    Ok(())
                } else {
                    Err(RangeError::TakeOffHeight { value: *height_m })
                }
            }
            Command::SetMode { .. }
            | Command::Hold
            | Command::Abort
            | Command::TakeCommand
            | Command::ReleaseCommand
            | Command::Unknown => Ok(()),
        }
    }
}

/// How a command ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Accepted,
    Rejected,
    /// An outcome string this side does not know: read as not accepted. Never sent.
    #[serde(other)]
    Unknown,
}

/// Why a command was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RejectCode {
    /// Another station holds command authority, or this one does not.
    NotCommander,
    /// An argument is out of range or not finite.
    InvalidArgument,
    /// The command makes no sense in the current mode or step.
    WrongMode,
    /// The vehicle does not implement this command (yet).
    Unsupported,
    /// The id is older than the vehicle's remembered window: it may have been applied already.
    StaleId,
    /// The station gave up waiting (client side only, never sent by the vehicle).
    Timeout,
    /// A code this side does not know (a newer vehicle's): read as a rejection for a reason
    /// given in `reason`. Never sent.
    #[serde(other)]
    Unknown,
}

/// The vehicle's answer to one command id.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandResult {
    pub id: u64,
    pub outcome: Outcome,
    pub code: Option<RejectCode>,
    /// Human-readable reason, empty when accepted.
    pub reason: String,
    /// True when this answers a repeated id: the command was not applied again.
    pub duplicate: bool,
}

impl CommandResult {
    pub fn accepted(id: u64) -> Self {
        Self { id, outcome: Outcome::Accepted, code: None, reason: String::new(), duplicate: false }
    }
    pub fn rejected(id: u64, code: RejectCode, reason: impl Into<String>) -> Self {
        Self {
            id,
            outcome: Outcome::Rejected,
            code: Some(code),
            reason: reason.into(),
            duplicate: false,
        }
    }
    pub fn is_accepted(&self) -> bool {
        self.outcome == Outcome::Accepted
    }
}
