//! What the landing shows and asks for: its phase, the reference height and the quantities
//! Algorithm 2's rules test with what holds the next step back, the steps and go-arounds flown
//! (`LandingStatus`, for the station and the reports), and each tick's request to the
//! helicopter (`LandingOutput`).
//!
//! Frames: heights above the estimated platform; the target of `LandingOutput::Fly` in the world
//! frame (ENU).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::config::StepRule;
use super::go_around::GoAroundEvent;
use super::rendezvous::AbortEvent;

/// Where the landing is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LandingPhase {
    /// Flying to the prior and looking for the pattern.
    Searching,
    /// A moving platform: flying to the point behind and above it and matching its velocity
    /// (`[landing.rendezvous]`), before looking for the pattern.
    Rendezvous,
    /// The platform braked or turned beyond what the helicopter can follow: climbing away
    /// behind it, waiting for it to drive calmly again.
    Aborting,
    /// Stepping down per Algorithm 2.
    Descending,
    /// Target lost above the commit height: descent paused.
    TargetLost,
    /// The last rule fired: pushing through the ground effect.
    Final,
    /// The final push drifted past the margin above the decision height: climbing back to the
    /// last step's height, to step down again from there.
    GoAround,
    /// On the platform, motor at idle.
    Landed,
    /// The target was not found (or not found again) in time, or the go-arounds ran out:
    /// handed back to assisted hold.
    GaveUp,
}

/// Why the next step does not fire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Blocker {
    Distance,
    Speed,
    HeightError,
    TargetNotInView,
}

/// A step that fired.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepEvent {
    pub time_s: f64,
    pub rule: usize,
    pub rh_from_m: f64,
    pub rh_to_m: f64,
}

/// The landing's state, as the station and the reports show it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LandingStatus {
    pub phase: LandingPhase,
    /// Reference height above the platform.
    pub rh_m: f64,
    /// Horizontal distance to the platform, speed, and height error |h - rh|.
    pub d_m: f64,
    pub s_mps: f64,
    pub a_m: f64,
    /// The rule that applies next (index into the rules), if any.
    pub next_rule: Option<usize>,
    pub next_thresholds: Option<StepRule>,
    /// What holds the next step back.
    pub blockers: Vec<Blocker>,
    pub target_in_view: bool,
    /// In the final push below `flare_height_m`: the collective may only go down.
    pub flare: bool,
    /// In the flare, the ground seems to carry the helicopter (see `landed_collective_drop`).
    #[serde(default)]
    pub ground_contact: bool,
    pub steps: Vec<StepEvent>,
    /// The go-arounds flown, in order.
    #[serde(default)]
    pub go_arounds: Vec<GoAroundEvent>,
    /// The final push's horizontal distance predicted at touchdown (NaN outside it).
    #[serde(default = "nan")]
    pub predicted_d_m: f64,
    /// The aborts over a moving platform, in order (not sent while there are none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub aborts: Vec<AbortEvent>,
}

fn nan() -> f64 {
    f64::NAN
}

/// What the landing mode asks of the helicopter this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LandingOutput {
    /// Fly toward this target (world frame) through the landing's reference shaping, at the
    /// given vertical speed limit.
    Fly { target_in_world_m: Vector3<f64>, max_descent_mps: f64 },
    /// Landed: idle the motor.
    Idle,
    /// Give up: hold where the helicopter is, in assisted mode.
    GiveUp,
}
