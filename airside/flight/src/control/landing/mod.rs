//! Landing mode (paper, Section III, Algorithm 2), with the target-loss behaviour of PX4 and
//! ArduPilot added.
//!
//! The horizontal reference is the estimated platform position; the reference height above the
//! platform `rh` starts at 5 m and steps down when the horizontal distance `d`, the speed `s`
//! and the height error `a` pass a rule's thresholds. The paper's rules are the defaults,
//!
//! | rule | d < | s < | \|a\| < | while rh > | then |
//! |------|-----|-----|--------|-----------|------|
//! | 1 | 0.7 m | 0.2 m/s | 0.2 m | 2.0 m | rh -= 1.0 m |
//! | 2 | 0.5 m | 0.15 m/s | 0.2 m | 1.0 m | rh -= 0.5 m |
//! | 3 | 0.2 m | 0.1 m/s | 0.2 m | 0.0 m | rh = -3.0 m |
//!
//! except rule 3's distance, 0.06 m by default: the final push starts where rule 3 lets it, and
//! at 0.2 m that was most of the touchdown error (BENCHMARKS.md, the error budget).
//! The last step sets the reference below the platform to push through the ground effect.
//! Beyond the paper: a step down also needs the target in view (a fresh vision fix); above the
//! commit height a lost target pauses the descent, climbs and waits, then gives up to an
//! assisted hold; below it the descent carries on on the estimate. Before the first sighting the
//! helicopter searches an expanding square around the prior.
//!
//! Algorithm 2 commits blind once its last rule fires; this one looks back during the final
//! push (`[landing.go_around]`): while the estimated height above the platform is above the
//! decision height, a distance to the centre (now, or carried on at the present velocity to
//! touchdown) past the margin, or no vision fix fused for `vision_timeout_s` (the filter gates
//! out fixes that see a drift its model did not expect), stops the descent and climbs back to
//! the last step's height to try again, up to `max_attempts` times, then holds. Below the decision height the landing
//! commits and descends at `commit_descent_mps`, so the exposure that is left is short.
//!
//! Frames: world ENU; heights are above the estimated platform.
//!
//! A moving platform (`[landing.rendezvous]`, `rendezvous`): `d` and `s` are relative to the
//! platform, and before the steps the helicopter flies to a point behind and above it and matches
//! its velocity; a platform braking or turning beyond what the helicopter can follow aborts the
//! landing (climb away behind it, retry, then hold). A still platform never triggers either.
//!
//! The pieces: `config` (`[landing]` and its validation, Algorithm 2's rules), `machine` (the
//! state machine, `Landing`), `status` (what it shows and asks for each tick), `go_around`
//! (`[landing.go_around]`, the final push's look back, its events) and `search` (the expanding
//! square before the first sighting). They are private and re-exported here, so their items keep
//! their paths (`flight::control::landing::Landing`, ...); they import one another, never this
//! module.

mod config;
mod go_around;
mod machine;
mod rendezvous;
mod search;
mod status;

pub use config::{ContactCyclic, LandingConfig, RuleAction, StepRule};
pub use go_around::{GoAroundConfig, GoAroundEvent, GoAroundReason};
pub use machine::Landing;
pub use rendezvous::{AbortEvent, AbortReason, RendezvousConfig, backwards, behind_point};
pub use status::{Blocker, LandingOutput, LandingPhase, LandingStatus, StepEvent};

#[cfg(test)]
mod tests;
