//! `[landing]`: where the descent starts, Algorithm 2's rules (what fires a step, what it does to
//! the reference height), speeds, the target-loss and search behaviour, when the landing counts
//! as landed, the flare and the ground contact; each value validated, an error naming its key.
//! The go-around's own section is `go_around`'s.
//!
//! Frames: heights above the estimated platform; distances and speeds horizontal or vertical in
//! the world frame (ENU).

use serde::{Deserialize, Serialize};

use super::go_around::GoAroundConfig;
use super::rendezvous::RendezvousConfig;
use crate::config::{ConfigError, check};

/// The cyclic on the ground before the landing is declared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactCyclic {
    /// The position loop as in flight.
    Track,
    /// Centred: the stabiliser holds the helicopter level.
    Level,
    /// The position loop's integrators only: the tilt that held the helicopter against the
    /// mean wind, kept while the rotor still carries most of the weight.
    Trim,
}

/// What a rule does to the reference height when it fires.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RuleAction {
    /// `rh -= step_m`.
    StepDown { step_m: f64 },
    /// `rh = height_m` (the paper's final -3 m).
    SetTo { height_m: f64 },
}

/// One line of Algorithm 2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepRule {
    pub max_distance_m: f64,
    pub max_speed_mps: f64,
    pub max_height_error_m: f64,
    /// The rule applies while `rh` is above this.
    pub while_rh_above_m: f64,
    pub action: RuleAction,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandingConfig {
    /// Reference height above the platform the descent starts from.
    pub start_height_m: f64,
    /// Algorithm 2's rules, checked in order; the first that holds fires.
    pub rules: Vec<StepRule>,
    /// Horizontal speed and acceleration of the shaped reference while landing.
    pub max_speed_mps: f64,
    pub max_accel_mps2: f64,
    /// Vertical speed of the shaped reference between steps, and in the final push.
    pub step_descent_mps: f64,
    pub final_descent_mps: f64,
    /// The target counts as in view while its last vision fix is younger than this.
    pub target_timeout_s: f64,
    /// Below this reference height a lost target no longer stops the descent.
    pub commit_height_m: f64,
    /// On target loss above the commit height: climb this much (up to the start height)...
    pub lost_climb_m: f64,
    /// ...and wait this long for the target before giving up to an assisted hold.
    pub lost_give_up_s: f64,
    /// Before the first sighting: seconds over the prior before searching around it, the leg
    /// spacing of the expanding square, and the seconds after which the search gives up.
    pub search_after_s: f64,
    pub search_spacing_m: f64,
    pub search_give_up_s: f64,
    /// Landed when the estimated height of the centre of mass above the platform is below this,
    /// the estimated vertical speed below `landed_speed_mps` and the horizontal speed below
    /// `landed_horizontal_speed_mps`, for `landed_hold_s`.
    pub landed_height_m: f64,
    pub landed_speed_mps: f64,
    pub landed_horizontal_speed_mps: f64,
    pub landed_hold_s: f64,
    /// In the final push below this estimated height above the platform (where the camera is
    /// too close to read the pattern), the collective only goes down: a touchdown the estimate
    /// has not caught up with yet cannot throw the helicopter back up.
    pub flare_height_m: f64,
    /// Ground contact in the flare: the collective this far below where the flare began while
    /// the estimated vertical speed stays under `landed_speed_mps` (thrust short of the weight,
    /// yet no descent: the ground carries the helicopter). Counts instead of the horizontal
    /// speed, which GPS noise shakes once the camera is too close to see the pattern.
    pub landed_collective_drop: f64,
    /// The skids carry a contact sensor (weight on skids) whose touchdown the autopilot is told
    /// of: ground contact in the flare then waits for it. Without one the estimate's rules alone
    /// decide, and the height estimate, which the camera no longer corrects this low, can put
    /// the skids on the deck while they are still a hand's breadth above it: the contact's fast
    /// collective then drops the helicopter the rest of the way.
    pub contact_sensor: bool,
    /// The cyclic once the flare sees ground contact (thrust short of the weight without a
    /// descent, or resting low and still): the position loop would chase a position the camera
    /// can no longer see, and a tilt slides a helicopter that barely presses on the board.
    pub contact_cyclic: ContactCyclic,
    /// Once the flare sees ground contact, the collective comes down at least this fast (per
    /// second): the weight onto the skids before the wind slides a helicopter that barely
    /// presses on the board. 0: no faster than in the flare.
    pub contact_collective_rate_per_s: f64,
    /// In the flare the collective comes down at least this fast (per second): the weight goes
    /// onto the skids soon after they touch, and friction holds the helicopter where it
    /// touched. 0: as fast as the height controller takes it down.
    pub flare_collective_rate_per_s: f64,
    /// `[control.landing_horizontal]`'s firmer gains fly once the reference height is at or
    /// below this: over the board, where gust drift decides the touchdown error. Higher up, far
    /// from the centre, they tilted the helicopter until the camera lost the board.
    pub firm_gains_below_rh_m: f64,
    /// Height above the platform an abort climbs back to.
    pub abort_height_m: f64,
    /// 1σ of the approximate platform position given before the flight.
    pub prior_sigma_m: f64,
    pub go_around: GoAroundConfig,
    pub rendezvous: RendezvousConfig,
}

impl LandingConfig {
    /// Whether the target is in view at `now_s`: a vision fix was fused within
    /// `target_timeout_s`. The one test of it: the landing steps on it, the camera tracks
    /// while it holds, and the target found / lost events say when it changes.
    pub fn target_in_view(&self, last_vision_s: Option<f64>, now_s: f64) -> bool {
        last_vision_s.is_some_and(|t| now_s - t <= self.target_timeout_s)
    }

    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "start_height_m", self.start_height_m, 0.5, 50.0)?;
        check::rule(
            !self.rules.is_empty(),
            s,
            "rules",
            self.rules.len(),
            "needs at least one rule",
        )?;
        for (i, r) in self.rules.iter().enumerate() {
            let k = format!("{s}.rules[{i}]");
            check::positive(&k, "max_distance_m", r.max_distance_m)?;
            check::positive(&k, "max_speed_mps", r.max_speed_mps)?;
            check::positive(&k, "max_height_error_m", r.max_height_error_m)?;
            check::finite(&k, "while_rh_above_m", r.while_rh_above_m)?;
            match r.action {
                RuleAction::StepDown { step_m } => check::positive(&k, "action.step_m", step_m)?,
                RuleAction::SetTo { height_m } => check::rule(
                    height_m.is_finite() && height_m < r.while_rh_above_m,
                    &k,
                    "action.height_m",
                    height_m,
                    "must be finite and below while_rh_above_m",
                )?,
            }
        }
        check::positive(s, "max_speed_mps", self.max_speed_mps)?;
        check::positive(s, "max_accel_mps2", self.max_accel_mps2)?;
        check::in_range(s, "step_descent_mps", self.step_descent_mps, 0.05, 3.0)?;
        check::in_range(s, "final_descent_mps", self.final_descent_mps, 0.05, 3.0)?;
        check::positive(s, "target_timeout_s", self.target_timeout_s)?;
        check::non_negative(s, "commit_height_m", self.commit_height_m)?;
        check::non_negative(s, "lost_climb_m", self.lost_climb_m)?;
        check::positive(s, "lost_give_up_s", self.lost_give_up_s)?;
        check::positive(s, "search_after_s", self.search_after_s)?;
        check::positive(s, "search_spacing_m", self.search_spacing_m)?;
        check::positive(s, "search_give_up_s", self.search_give_up_s)?;
        check::positive(s, "landed_height_m", self.landed_height_m)?;
        check::positive(s, "landed_speed_mps", self.landed_speed_mps)?;
        check::positive(s, "landed_horizontal_speed_mps", self.landed_horizontal_speed_mps)?;
        check::non_negative(s, "flare_height_m", self.flare_height_m)?;
        check::in_range(s, "landed_collective_drop", self.landed_collective_drop, 0.01, 2.0)?;
        check::in_range(
            s,
            "flare_collective_rate_per_s",
            self.flare_collective_rate_per_s,
            0.0,
            5.0,
        )?;
        check::in_range(
            s,
            "contact_collective_rate_per_s",
            self.contact_collective_rate_per_s,
            0.0,
            20.0,
        )?;

        check::positive(s, "landed_hold_s", self.landed_hold_s)?;
        check::in_range(s, "firm_gains_below_rh_m", self.firm_gains_below_rh_m, -10.0, 50.0)?;
        check::positive(s, "abort_height_m", self.abort_height_m)?;
        check::positive(s, "prior_sigma_m", self.prior_sigma_m)?;
        self.rendezvous.validate(&format!("{s}.rendezvous"))?;
        self.go_around.validate(&format!("{s}.go_around"), self.flare_height_m)
    }
}
