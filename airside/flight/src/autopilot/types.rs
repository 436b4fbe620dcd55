//! What crosses the autopilot's seam besides the measurements and the sticks: its modes and
//! authority, the pilot's receiver, the refusals of commands, the landing's end, and the events.
//! A leaf below the autopilot (it imports nothing of it).
//!
//! Frames: none (times in vehicle seconds).

use serde::{Deserialize, Serialize};

use crate::control::Sticks;

/// The high-level controller's mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// On the ground, motor at idle.
    Idle,
    /// Autonomous take-off to a height.
    TakingOff,
    /// Fly to the operator's go-to and hold.
    Assisted,
    /// Algorithm 2: find the platform and land on it.
    Landing,
    /// The safety pilot flies (switch in manual): no autonomous mode is active.
    Manual,
}

/// Who flies: the computer, or the safety pilot through the switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Authority {
    Autonomous,
    Manual,
}

/// What an RC receiver gives: the pilot's sticks and the autonomous/manual switch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PilotInput {
    pub sticks: Sticks,
    pub manual: bool,
}

/// Why the autopilot refused a command.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CommandError {
    #[error("the safety pilot has control (switch in manual)")]
    ManualControl,
    #[error("on the ground: take off first")]
    OnGround,
    #[error("already flying: take-off is only from the ground")]
    Airborne,
    #[error("not landing: nothing to abort")]
    NotLanding,
    #[error(
        "no platform to land on: give a platform prior (set_platform_prior) first, or fly \
         where the camera sees the platform"
    )]
    NoPlatform,
    #[error("invalid argument: {0}")]
    Invalid(String),
}

/// How a landing ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LandingEndKind {
    /// Down on the platform, motor at idle.
    Landed,
    /// The landing mode gave up (platform not found, or lost too long) and holds.
    GaveUp,
    /// A station aborted it (or the link-loss failsafe did): climb back and hold.
    Aborted,
    /// Another command (hold, go-to) or the safety pilot's switch took over.
    Superseded,
}

/// The end of the last landing, kept for the station (its event carries the reason) and
/// reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LandingEnd {
    pub time_s: f64,
    pub kind: LandingEndKind,
    pub reason: String,
}

/// Something that happened, when (vehicle seconds): the one record of the vehicle's events.
/// The autopilot pushes it where it happens (a command, the pilot's switch, the control tick, a
/// touchdown measured) and whoever steps it drains them (`Autopilot::drain_events`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleEvent {
    pub time_s: f64,
    pub kind: VehicleEventKind,
}

/// What happened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum VehicleEventKind {
    /// The mode changed; `reason` says why when it was not a command: a landing's end
    /// ([`LandingEnd::reason`]) or the safety pilot's switch. Empty otherwise.
    ModeChanged { from: Mode, to: Mode, reason: String },
    /// The safety pilot's switch moved.
    AuthorityChanged { authority: Authority },
    /// The landing's reference height above the platform changed: a step of Algorithm 2, the
    /// climb on target loss and the return from it, a go-around.
    StepChanged { from_rh_m: f64, to_rh_m: f64 },
    /// A vision fix within `[landing] target_timeout_s` (the landing's own test), in any mode.
    TargetFound,
    /// None for longer than `[landing] target_timeout_s`.
    TargetLost,
    /// The skids met a surface after a flight (a [`crate::measure::Touchdown`] measured).
    Touchdown { vz_mps: f64, on_platform: bool },
    /// The take-off's spool-up ended and the climb began.
    TookOff,
}
