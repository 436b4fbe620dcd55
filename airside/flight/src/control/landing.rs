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

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, check};
use crate::fusion::NavState;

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

/// The go-around of the final push.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoAroundConfig {
    /// Off: the paper's final push, committed from the last step down.
    pub enabled: bool,
    /// Estimated height of the centre of mass above the platform below which the landing
    /// commits; not below `flare_height_m`, where the camera no longer reads the pattern.
    pub decision_height_m: f64,
    /// Largest horizontal distance to the centre, now or predicted at touchdown, that keeps
    /// the skids on the board with room for what the estimate and the last drift add.
    pub margin_m: f64,
    /// The prediction carries the present horizontal velocity on for the time to touchdown at
    /// the final descent speed, but never longer than this (a noisy velocity extrapolated far
    /// would turn back landings that were fine).
    pub predict_max_s: f64,
    /// Go around too when no vision fix has been fused for this long above the decision height:
    /// a gust the filter's stick model does not expect moves the helicopter, the fixes that see
    /// it fail the filter's gate, and the estimate no longer sees the drift.
    pub vision_timeout_s: f64,
    /// Go-arounds before the landing holds at the last step's height and reports.
    pub max_attempts: u32,
    /// Descent speed below the decision height: the committed part, kept short.
    pub commit_descent_mps: f64,
}

impl GoAroundConfig {
    pub fn validate(&self, s: &str, flare_height_m: f64) -> Result<(), ConfigError> {
        check::in_range(s, "decision_height_m", self.decision_height_m, 0.0, 5.0)?;
        check::rule(
            !self.enabled || self.decision_height_m >= flare_height_m,
            s,
            "decision_height_m",
            self.decision_height_m,
            "must not be below landing.flare_height_m (the camera is blind there)",
        )?;
        check::in_range(s, "margin_m", self.margin_m, 0.01, 5.0)?;
        check::in_range(s, "predict_max_s", self.predict_max_s, 0.0, 10.0)?;
        check::in_range(s, "vision_timeout_s", self.vision_timeout_s, 0.01, 10.0)?;
        check::rule(
            self.max_attempts <= 20,
            s,
            "max_attempts",
            self.max_attempts,
            "must be at most 20",
        )?;
        check::in_range(s, "commit_descent_mps", self.commit_descent_mps, 0.05, 3.0)
    }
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
}

impl LandingConfig {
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
        self.go_around.validate(&format!("{s}.go_around"), self.flare_height_m)
    }
}

/// Where the landing is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LandingPhase {
    /// Flying to the prior and looking for the pattern.
    Searching,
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

/// Why a go-around was flown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GoAroundReason {
    /// The distance, now or predicted at touchdown, passed the margin.
    Distance,
    /// No vision fix was fused for `vision_timeout_s`.
    VisionLost,
}

/// A go-around that was flown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GoAroundEvent {
    pub time_s: f64,
    pub reason: GoAroundReason,
    /// Estimated height above the platform and horizontal distance to it, now and predicted
    /// at touchdown, when it was decided.
    pub h_m: f64,
    pub d_m: f64,
    pub predicted_d_m: f64,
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

/// The landing mode's state machine. Pure: time and the estimate are inputs.
#[derive(Debug, Clone)]
pub struct Landing {
    cfg: LandingConfig,
    status: LandingStatus,
    started_s: f64,
    /// When the target was lost (above the commit height).
    lost_since_s: Option<f64>,
    /// Reference height of the search: the start height, or the height the landing began at
    /// if that was higher. Until the pattern is seen the relative height is the GPS's, metres
    /// off: a blind descent to the start height could fly into the ground.
    search_rh_m: Option<f64>,
    /// `rh` before the climb on target loss, to resume from.
    rh_before_loss_m: f64,
    landed_for_s: f64,
    seen_once: bool,
    /// The collective stick given last, and where it was when the flare began.
    collective: Option<f64>,
    flare_collective: Option<f64>,
    last_s: Option<f64>,
}

impl Landing {
    /// Starts a landing at `now_s`.
    pub fn new(cfg: &LandingConfig, now_s: f64) -> Self {
        Self {
            cfg: cfg.clone(),
            status: LandingStatus {
                phase: LandingPhase::Searching,
                rh_m: cfg.start_height_m,
                d_m: f64::NAN,
                s_mps: f64::NAN,
                a_m: f64::NAN,
                next_rule: None,
                next_thresholds: None,
                blockers: Vec::new(),
                target_in_view: false,
                flare: false,
                ground_contact: false,
                steps: Vec::new(),
                go_arounds: Vec::new(),
                predicted_d_m: f64::NAN,
            },
            started_s: now_s,
            lost_since_s: None,
            search_rh_m: None,
            rh_before_loss_m: cfg.start_height_m,
            landed_for_s: 0.0,
            seen_once: false,
            collective: None,
            flare_collective: None,
            last_s: None,
        }
    }

    /// The collective stick the helicopter was given last (for the ground-contact check).
    pub fn set_collective(&mut self, collective: f64) {
        if collective.is_finite() {
            self.collective = Some(collective);
        }
    }

    pub fn status(&self) -> &LandingStatus {
        &self.status
    }

    pub fn config(&self) -> &LandingConfig {
        &self.cfg
    }

    /// One update from the estimate. `last_vision_s` is the time of the last fused vision fix.
    pub fn update(
        &mut self,
        nav: &NavState,
        last_vision_s: Option<f64>,
        now_s: f64,
    ) -> LandingOutput {
        let dt = self.last_s.map_or(0.0, |t| (now_s - t).max(0.0));
        self.last_s = Some(now_s);
        let cfg = &self.cfg;
        let rel = nav.rel_pos_m();
        let d = Vector2::new(rel.x, rel.y).norm();
        let s = nav.vel_in_world_mps.norm();
        let h = rel.z;
        let in_view = last_vision_s.is_some_and(|t| now_s - t <= cfg.target_timeout_s);
        self.seen_once |= in_view;

        let st = &mut self.status;
        st.d_m = d;
        st.s_mps = s;
        st.a_m = (h - st.rh_m).abs();
        st.target_in_view = in_view;

        let platform = nav.platform.pos_in_world_m;
        let above = |rh: f64| platform + Vector3::new(0.0, 0.0, rh);

        match st.phase {
            LandingPhase::Landed => return LandingOutput::Idle,
            LandingPhase::GaveUp => return LandingOutput::GiveUp,
            LandingPhase::Searching => {
                if in_view {
                    st.phase = LandingPhase::Descending;
                } else {
                    let waited = now_s - self.started_s;
                    if waited > cfg.search_give_up_s {
                        st.phase = LandingPhase::GaveUp;
                        st.blockers = vec![Blocker::TargetNotInView];
                        return LandingOutput::GiveUp;
                    }
                    st.blockers = vec![Blocker::TargetNotInView];
                    st.next_rule = None;
                    st.next_thresholds = None;
                    let offset = if waited > cfg.search_after_s {
                        expanding_square(
                            waited - cfg.search_after_s,
                            cfg.search_spacing_m,
                            cfg.max_speed_mps * 0.5,
                        )
                    } else {
                        Vector2::zeros()
                    };
                    let rh = *self.search_rh_m.get_or_insert(st.rh_m.max(h));
                    let target = above(rh) + Vector3::new(offset.x, offset.y, 0.0);
                    return LandingOutput::Fly {
                        target_in_world_m: target,
                        max_descent_mps: cfg.step_descent_mps,
                    };
                }
            }
            LandingPhase::TargetLost => {
                if in_view {
                    st.phase = LandingPhase::Descending;
                    st.rh_m = self.rh_before_loss_m;
                    self.lost_since_s = None;
                } else if now_s - self.lost_since_s.unwrap_or(now_s) > cfg.lost_give_up_s {
                    st.phase = LandingPhase::GaveUp;
                    return LandingOutput::GiveUp;
                } else {
                    st.blockers = vec![Blocker::TargetNotInView];
                    return LandingOutput::Fly {
                        target_in_world_m: above(st.rh_m),
                        max_descent_mps: cfg.step_descent_mps,
                    };
                }
            }
            LandingPhase::GoAround => {
                // Back at the last step's height: Algorithm 2 takes over again from there.
                let tol =
                    next_rule(&cfg.rules, st.rh_m).map_or(0.2, |i| cfg.rules[i].max_height_error_m);
                if st.a_m < tol {
                    st.phase = LandingPhase::Descending;
                } else {
                    st.blockers = vec![Blocker::HeightError];
                    return LandingOutput::Fly {
                        target_in_world_m: above(st.rh_m),
                        max_descent_mps: cfg.step_descent_mps,
                    };
                }
            }
            LandingPhase::Descending | LandingPhase::Final => {}
        }

        // Descending or final.
        if st.phase == LandingPhase::Descending && !in_view && st.rh_m > cfg.commit_height_m {
            st.phase = LandingPhase::TargetLost;
            self.lost_since_s = Some(now_s);
            self.rh_before_loss_m = st.rh_m;
            st.rh_m = (st.rh_m + cfg.lost_climb_m).min(cfg.start_height_m.max(st.rh_m));
            st.blockers = vec![Blocker::TargetNotInView];
            return LandingOutput::Fly {
                target_in_world_m: above(st.rh_m),
                max_descent_mps: cfg.step_descent_mps,
            };
        }

        st.a_m = (h - st.rh_m).abs();
        let next = next_rule(&cfg.rules, st.rh_m);
        st.next_rule = next;
        st.next_thresholds = next.map(|i| cfg.rules[i]);
        st.blockers.clear();
        if let Some(i) = next {
            let r = cfg.rules[i];
            if d >= r.max_distance_m {
                st.blockers.push(Blocker::Distance);
            }
            if s >= r.max_speed_mps {
                st.blockers.push(Blocker::Speed);
            }
            if st.a_m >= r.max_height_error_m {
                st.blockers.push(Blocker::HeightError);
            }
            // Above the commit height a step needs the target in view; below it the estimate
            // carries the descent on.
            if !in_view && st.rh_m > cfg.commit_height_m {
                st.blockers.push(Blocker::TargetNotInView);
            }
            if st.blockers.is_empty() {
                let from = st.rh_m;
                st.rh_m = match r.action {
                    RuleAction::StepDown { step_m } => from - step_m,
                    RuleAction::SetTo { height_m } => height_m,
                };
                st.steps.push(StepEvent {
                    time_s: now_s,
                    rule: i,
                    rh_from_m: from,
                    rh_to_m: st.rh_m,
                });
                if next_rule(&cfg.rules, st.rh_m).is_none() {
                    st.phase = LandingPhase::Final;
                }
                st.a_m = (h - st.rh_m).abs();
                let n = next_rule(&cfg.rules, st.rh_m);
                st.next_rule = n;
                st.next_thresholds = n.map(|k| cfg.rules[k]);
            }
        }

        // The flare latches: once the camera is too close to see, the height estimate runs on
        // GPS and may wander back above the flare height; the collective must not come back up.
        st.flare = st.phase == LandingPhase::Final && (st.flare || h < cfg.flare_height_m);
        if !st.flare {
            self.flare_collective = None;
        } else if self.flare_collective.is_none() {
            self.flare_collective = self.collective;
        }
        st.predicted_d_m = f64::NAN;
        if st.phase == LandingPhase::Final {
            let v = nav.vel_in_world_mps;
            let ga = &cfg.go_around;
            // Not once the flare has latched: the height then runs on GPS and may wander back
            // above the decision height with the skids already near the board.
            if ga.enabled && h > ga.decision_height_m && !st.flare {
                let to_go_s = ((h - cfg.landed_height_m).max(0.0) / cfg.final_descent_mps)
                    .min(ga.predict_max_s);
                let predicted = (rel.xy() + v.xy() * to_go_s).norm();
                st.predicted_d_m = predicted;
                let blind = !last_vision_s.is_some_and(|t| now_s - t <= ga.vision_timeout_s);
                let reason = if d.max(predicted) > ga.margin_m {
                    Some(GoAroundReason::Distance)
                } else if blind {
                    Some(GoAroundReason::VisionLost)
                } else {
                    None
                };
                if let Some(reason) = reason {
                    st.go_arounds.push(GoAroundEvent {
                        time_s: now_s,
                        reason,
                        h_m: h,
                        d_m: d,
                        predicted_d_m: predicted,
                    });
                    st.flare = false;
                    st.ground_contact = false;
                    self.flare_collective = None;
                    self.landed_for_s = 0.0;
                    // The height the last rule fired from, to step down again from there.
                    let back = st.steps.last().map_or(cfg.start_height_m, |e| e.rh_from_m);
                    st.rh_m = back;
                    st.a_m = (h - back).abs();
                    let n = next_rule(&cfg.rules, back);
                    st.next_rule = n;
                    st.next_thresholds = n.map(|k| cfg.rules[k]);
                    st.blockers = vec![Blocker::Distance];
                    if st.go_arounds.len() > ga.max_attempts as usize {
                        st.phase = LandingPhase::GaveUp;
                        return LandingOutput::GiveUp;
                    }
                    st.phase = LandingPhase::GoAround;
                    return LandingOutput::Fly {
                        target_in_world_m: above(back),
                        max_descent_mps: cfg.step_descent_mps,
                    };
                }
            }
            let thrust_off = match (self.flare_collective, self.collective) {
                (Some(start), Some(now)) => start - now >= cfg.landed_collective_drop,
                _ => false,
            };
            // Thrust short of the weight without a descent is ground contact wherever the
            // (GPS-only) height estimate has wandered to.
            let resting =
                h < cfg.landed_height_m && v.xy().norm() < cfg.landed_horizontal_speed_mps;
            // Thrust short of the weight with the estimate already at the resting height is
            // ground contact too, whatever the estimated vertical speed says: with the camera
            // too close to see, the filter takes the low collective for a fall the GPS is too
            // slow to deny, and its descent runs on through the board for a second or more.
            let sunk = st.flare && thrust_off && h < cfg.landed_height_m;
            let down = (v.z.abs() < cfg.landed_speed_mps && (resting || thrust_off)) || sunk;
            // Latched: once on the skids the cyclic stays off the position loop, which would
            // rock the helicopter from skid to skid after a wandering estimate.
            st.ground_contact = st.ground_contact || (st.flare && down);
            self.landed_for_s = if down { self.landed_for_s + dt } else { 0.0 };
            if self.landed_for_s >= cfg.landed_hold_s {
                st.phase = LandingPhase::Landed;
                return LandingOutput::Idle;
            }
            let committed = ga.enabled && h <= ga.decision_height_m;
            return LandingOutput::Fly {
                target_in_world_m: above(st.rh_m),
                max_descent_mps: if committed {
                    ga.commit_descent_mps
                } else {
                    cfg.final_descent_mps
                },
            };
        }
        LandingOutput::Fly {
            target_in_world_m: above(st.rh_m),
            max_descent_mps: cfg.step_descent_mps,
        }
    }
}

/// The rule that would fire next at reference height `rh`.
fn next_rule(rules: &[StepRule], rh: f64) -> Option<usize> {
    rules.iter().position(|r| rh > r.while_rh_above_m)
}

/// Offset of an expanding-square search `t_s` seconds in, flown at `speed_mps` with legs growing
/// by `spacing_m` every second leg (a lawn-mower spiral around the prior).
fn expanding_square(t_s: f64, spacing_m: f64, speed_mps: f64) -> Vector2<f64> {
    let mut remaining = t_s * speed_mps;
    let mut pos = Vector2::zeros();
    let dirs = [
        Vector2::new(1.0, 0.0),
        Vector2::new(0.0, 1.0),
        Vector2::new(-1.0, 0.0),
        Vector2::new(0.0, -1.0),
    ];
    for leg in 0..400usize {
        let len = spacing_m * ((leg / 2) + 1) as f64;
        let dir = dirs[leg % 4];
        if remaining <= len {
            return pos + dir * remaining;
        }
        pos += dir * len;
        remaining -= len;
    }
    pos
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> LandingConfig {
        crate::testkit::default_section("landing")
    }

    /// An estimate `h` above the platform at horizontal offset `d`, moving at `s`.
    fn nav(d: f64, h: f64, s: f64) -> NavState {
        let mut n = NavState::default();
        n.platform.pos_in_world_m = Vector3::new(10.0, 5.0, 0.0);
        n.pos_in_world_m = Vector3::new(10.0 + d, 5.0, h);
        n.vel_in_world_mps = Vector3::new(s, 0.0, 0.0);
        n
    }

    /// Drives the landing at 100 Hz with vision in view, the estimate at `rh` + `a_off`.
    fn settle_at(l: &mut Landing, t: &mut f64, d: f64, a_off: f64, s: f64) {
        let rh = l.status().rh_m;
        *t += 0.01;
        l.update(&nav(d, rh + a_off, s), Some(*t), *t);
    }

    #[test]
    fn each_rule_fires_at_its_thresholds_and_not_before() {
        let c = cfg();
        let mut l = Landing::new(&c, 0.0);
        let mut t = 0.0;
        // Rule 1 at 5, 4, 3: blocked by each condition in turn, then fires.
        for expect_from in [5.0, 4.0, 3.0] {
            assert!((l.status().rh_m - expect_from).abs() < 1e-12);
            settle_at(&mut l, &mut t, 0.75, 0.0, 0.0);
            assert_eq!(l.status().blockers, vec![Blocker::Distance]);
            settle_at(&mut l, &mut t, 0.5, 0.0, 0.25);
            assert_eq!(l.status().blockers, vec![Blocker::Speed]);
            settle_at(&mut l, &mut t, 0.5, 0.25, 0.1);
            assert_eq!(l.status().blockers, vec![Blocker::HeightError]);
            assert_eq!(l.status().next_rule, Some(0));
            settle_at(&mut l, &mut t, 0.65, -0.15, 0.15);
            assert!((l.status().rh_m - (expect_from - 1.0)).abs() < 1e-12, "{:?}", l.status());
        }
        // Rule 2 at 2.0 and 1.5: d < 0.5, s < 0.15.
        for expect_from in [2.0, 1.5] {
            assert!((l.status().rh_m - expect_from).abs() < 1e-12);
            assert_eq!(l.status().next_rule, Some(1));
            settle_at(&mut l, &mut t, 0.6, 0.0, 0.0);
            assert_eq!(l.status().blockers, vec![Blocker::Distance]);
            settle_at(&mut l, &mut t, 0.3, 0.0, 0.17);
            assert_eq!(l.status().blockers, vec![Blocker::Speed]);
            settle_at(&mut l, &mut t, 0.45, 0.1, 0.1);
            assert!((l.status().rh_m - (expect_from - 0.5)).abs() < 1e-12, "{:?}", l.status());
        }
        // Rule 3 at 1.0: d < 0.2, s < 0.1, then rh = -3 and the final push.
        assert_eq!(l.status().next_rule, Some(2));
        settle_at(&mut l, &mut t, 0.25, 0.0, 0.0);
        assert_eq!(l.status().blockers, vec![Blocker::Distance]);
        settle_at(&mut l, &mut t, 0.05, 0.0, 0.12);
        assert_eq!(l.status().blockers, vec![Blocker::Speed]);
        settle_at(&mut l, &mut t, 0.05, 0.0, 0.05);
        assert!((l.status().rh_m + 3.0).abs() < 1e-12);
        assert_eq!(l.status().phase, LandingPhase::Final);
        assert_eq!(l.status().next_rule, None);
        let steps: Vec<(f64, f64)> =
            l.status().steps.iter().map(|s| (s.rh_from_m, s.rh_to_m)).collect();
        assert_eq!(
            steps,
            vec![(5.0, 4.0), (4.0, 3.0), (3.0, 2.0), (2.0, 1.5), (1.5, 1.0), (1.0, -3.0)]
        );
    }

    #[test]
    fn final_phase_lands_when_down_and_still() {
        let c = cfg();
        let mut l = Landing::new(&c, 0.0);
        let mut t = 0.0;
        while l.status().phase != LandingPhase::Final {
            settle_at(&mut l, &mut t, 0.0, 0.0, 0.0);
            assert!(t < 10.0);
        }
        let mut out = LandingOutput::GiveUp;
        for _ in 0..100 {
            t += 0.01;
            out = l.update(&nav(0.05, 0.2, 0.01), Some(t), t);
        }
        assert_eq!(out, LandingOutput::Idle);
        assert_eq!(l.status().phase, LandingPhase::Landed);
    }

    /// Reaches the final push and enters the flare with the collective at `start`.
    fn into_flare(start: f64) -> (Landing, f64) {
        let mut l = Landing::new(&cfg(), 0.0);
        let mut t = 0.0;
        while l.status().phase != LandingPhase::Final {
            settle_at(&mut l, &mut t, 0.0, 0.0, 0.0);
            assert!(t < 10.0);
        }
        l.set_collective(start);
        t += 0.01;
        l.update(&nav(0.0, 0.5, 0.0), None, t);
        assert!(l.status().flare, "below the flare height in the final push");
        (l, t)
    }

    #[test]
    fn thrust_short_of_the_weight_without_a_descent_is_ground_contact() {
        // The height estimate has wandered to 0.7 m (above the landed height, above the flare
        // height even): the flare stays latched, and a collective 0.3 below where the flare
        // began with no vertical speed is the ground carrying the helicopter.
        let (mut l, mut t) = into_flare(0.0);
        let mut nav_up = nav(0.0, 0.7, 0.25);
        nav_up.vel_in_world_mps = Vector3::new(0.25, 0.0, 0.02);
        l.set_collective(-0.3);
        let mut out = LandingOutput::GiveUp;
        for _ in 0..100 {
            t += 0.01;
            out = l.update(&nav_up, None, t);
            assert!(l.status().flare);
        }
        assert_eq!(out, LandingOutput::Idle);
    }

    #[test]
    fn thrust_cut_while_still_descending_is_not_landed() {
        let (mut l, mut t) = into_flare(0.0);
        let mut falling = nav(0.0, 0.4, 0.0);
        falling.vel_in_world_mps = Vector3::new(0.0, 0.0, -0.5);
        l.set_collective(-0.3);
        for _ in 0..200 {
            t += 0.01;
            assert!(matches!(l.update(&falling, None, t), LandingOutput::Fly { .. }));
        }
        // A collective only slightly below the flare's start is not enough either.
        let (mut l, mut t) = into_flare(0.0);
        l.set_collective(-0.5 * cfg().landed_collective_drop);
        let still = nav(0.0, 0.6, 0.4);
        for _ in 0..200 {
            t += 0.01;
            assert!(matches!(l.update(&still, None, t), LandingOutput::Fly { .. }));
        }
    }

    #[test]
    fn thrust_off_at_the_resting_height_is_contact_whatever_the_estimated_fall() {
        // On the skids, with the camera blind: the filter takes the low collective for a fall
        // and its vertical speed runs away, but the estimate is at the resting height and the
        // thrust is off. That is ground contact, latched, and then the landing.
        let c = cfg();
        let (mut l, mut t) = into_flare(0.0);
        l.set_collective(-2.0 * c.landed_collective_drop);
        let mut sinking = nav(0.0, c.landed_height_m - 0.1, 0.0);
        sinking.vel_in_world_mps = Vector3::new(0.0, 0.0, -3.0);
        t += 0.01;
        l.update(&sinking, None, t);
        assert!(l.status().ground_contact);
        let mut out = LandingOutput::GiveUp;
        for _ in 0..100 {
            t += 0.01;
            out = l.update(&sinking, None, t);
        }
        assert_eq!(out, LandingOutput::Idle);
        // Above the resting height the same fall is still a fall.
        let (mut l, mut t) = into_flare(0.0);
        l.set_collective(-2.0 * c.landed_collective_drop);
        let mut falling = nav(0.0, c.landed_height_m + 0.1, 0.0);
        falling.vel_in_world_mps = Vector3::new(0.0, 0.0, -3.0);
        t += 0.01;
        l.update(&falling, None, t);
        assert!(!l.status().ground_contact);
    }

    /// Into the final push, the estimate over the centre at the last step's height.
    fn into_final() -> (Landing, f64) {
        let mut l = Landing::new(&cfg(), 0.0);
        let mut t = 0.0;
        while l.status().phase != LandingPhase::Final {
            settle_at(&mut l, &mut t, 0.0, 0.0, 0.0);
            assert!(t < 10.0);
        }
        (l, t)
    }

    #[test]
    fn a_drift_above_the_decision_height_goes_around_and_the_last_one_holds() {
        let c = cfg();
        let ga = &c.go_around;
        let (mut l, mut t) = into_final();
        let back = l.status().steps.last().unwrap().rh_from_m;
        for attempt in 1..=ga.max_attempts + 1 {
            // Drifting at 0.3 m/s, 0.2 m off, 0.9 m up: predicted past the margin.
            let mut n = nav(0.2, 0.9, 0.0);
            n.vel_in_world_mps = Vector3::new(0.3, 0.0, -0.5);
            t += 0.01;
            let out = l.update(&n, Some(t), t);
            assert_eq!(l.status().go_arounds.len(), attempt as usize);
            assert_eq!(l.status().go_arounds[0].reason, GoAroundReason::Distance);
            if attempt <= ga.max_attempts {
                assert_eq!(l.status().phase, LandingPhase::GoAround);
                match out {
                    LandingOutput::Fly { target_in_world_m, .. } => {
                        assert!((target_in_world_m.z - back).abs() < 1e-12)
                    }
                    o => panic!("{o:?}"),
                }
                // Back up at the last step's height and over the centre: the rule fires again.
                while l.status().phase != LandingPhase::Final {
                    settle_at(&mut l, &mut t, 0.0, 0.0, 0.0);
                }
            } else {
                assert_eq!(out, LandingOutput::GiveUp);
                assert_eq!(l.status().phase, LandingPhase::GaveUp);
            }
        }
    }

    #[test]
    fn below_the_decision_height_the_landing_commits() {
        let c = cfg();
        let (mut l, mut t) = into_final();
        let mut n = nav(0.25, c.go_around.decision_height_m - 0.05, 0.0);
        n.vel_in_world_mps = Vector3::new(0.3, 0.0, -0.5);
        t += 0.01;
        let out = l.update(&n, None, t);
        assert!(l.status().go_arounds.is_empty(), "{:?}", l.status());
        assert_eq!(l.status().phase, LandingPhase::Final);
        match out {
            LandingOutput::Fly { max_descent_mps, .. } => {
                assert!((max_descent_mps - c.go_around.commit_descent_mps).abs() < 1e-12)
            }
            o => panic!("{o:?}"),
        }
    }

    #[test]
    fn blind_above_the_decision_height_goes_around_and_a_still_push_does_not() {
        let c = cfg();
        let (mut l, mut t) = into_final();
        let seen = t;
        // Over the centre, still, with fresh fixes: no go-around.
        for _ in 0..10 {
            t += 0.01;
            l.update(&nav(0.01, 0.95, 0.0), Some(t), t);
        }
        assert!(l.status().go_arounds.is_empty());
        // No fix fused for longer than the timeout: go around.
        t = seen + c.go_around.vision_timeout_s + 0.2;
        l.update(&nav(0.01, 0.9, 0.0), Some(seen), t);
        assert_eq!(l.status().phase, LandingPhase::GoAround);
        assert_eq!(l.status().go_arounds[0].reason, GoAroundReason::VisionLost);
        // Switched off, the same is the paper's committed push.
        let mut off = cfg();
        off.go_around.enabled = false;
        let mut l = Landing::new(&off, 0.0);
        let mut t = 0.0;
        while l.status().phase != LandingPhase::Final {
            settle_at(&mut l, &mut t, 0.0, 0.0, 0.0);
        }
        let mut n = nav(0.3, 0.9, 0.0);
        n.vel_in_world_mps = Vector3::new(0.5, 0.0, -0.5);
        l.update(&n, None, t + 1.0);
        assert_eq!(l.status().phase, LandingPhase::Final);
    }

    #[test]
    fn no_step_without_the_target_in_view_above_commit_height() {
        let c = cfg();
        let mut l = Landing::new(&c, 0.0);
        for k in 1..100 {
            let t = f64::from(k) * 0.01;
            l.update(&nav(0.0, 5.0, 0.0), None, t);
        }
        assert_eq!(l.status().phase, LandingPhase::Searching);
        assert!((l.status().rh_m - 5.0).abs() < 1e-12);
        assert_eq!(l.status().blockers, vec![Blocker::TargetNotInView]);
    }

    #[test]
    fn searching_flies_an_expanding_square_then_gives_up() {
        let c = cfg();
        let mut l = Landing::new(&c, 0.0);
        let mut far = 0.0f64;
        let mut t = 0.0;
        let mut last = LandingOutput::Idle;
        while t < c.search_give_up_s + 1.0 {
            t += 0.1;
            last = l.update(&nav(0.0, 5.0, 0.0), None, t);
            if let LandingOutput::Fly { target_in_world_m, .. } = last {
                far = far.max((target_in_world_m.xy() - Vector2::new(10.0, 5.0)).norm());
            }
        }
        assert!(far > c.search_spacing_m, "searched only {far} m out");
        assert_eq!(last, LandingOutput::GiveUp);
        assert_eq!(l.status().phase, LandingPhase::GaveUp);
    }

    #[test]
    fn target_lost_above_commit_climbs_waits_and_resumes() {
        let c = cfg();
        let mut l = Landing::new(&c, 0.0);
        let mut t = 0.0;
        // Two steps down to rh = 3.
        while l.status().rh_m > 3.5 {
            settle_at(&mut l, &mut t, 0.0, 0.0, 0.0);
        }
        let last_seen = t;
        t += c.target_timeout_s + 0.1;
        let out = l.update(&nav(0.0, 3.0, 0.0), Some(last_seen), t);
        assert_eq!(l.status().phase, LandingPhase::TargetLost);
        let climbed = (3.0 + c.lost_climb_m).min(c.start_height_m);
        assert!((l.status().rh_m - climbed).abs() < 1e-12, "{:?}", l.status());
        match out {
            LandingOutput::Fly { target_in_world_m, .. } => {
                assert!((target_in_world_m.z - climbed).abs() < 1e-12)
            }
            o => panic!("{o:?}"),
        }
        // Seen again: the descent resumes from where it paused.
        t += 1.0;
        l.update(&nav(0.0, climbed, 0.0), Some(t), t);
        assert_eq!(l.status().phase, LandingPhase::Descending);
        assert!((l.status().rh_m - 3.0).abs() < 1e-12);
    }

    #[test]
    fn target_lost_too_long_gives_up() {
        let c = cfg();
        let mut l = Landing::new(&c, 0.0);
        let mut t = 0.0;
        settle_at(&mut l, &mut t, 0.0, 0.0, 0.0);
        let seen = t;
        let mut out = LandingOutput::Idle;
        while t < seen + c.target_timeout_s + c.lost_give_up_s + 1.0 {
            t += 0.05;
            out = l.update(&nav(0.0, 4.0, 0.0), Some(seen), t);
        }
        assert_eq!(out, LandingOutput::GiveUp);
        assert_eq!(l.status().phase, LandingPhase::GaveUp);
    }

    #[test]
    fn target_lost_below_commit_carries_on() {
        let c = cfg();
        let mut l = Landing::new(&c, 0.0);
        let mut t = 0.0;
        while l.status().rh_m > c.commit_height_m {
            settle_at(&mut l, &mut t, 0.0, 0.0, 0.0);
        }
        let seen = t;
        let rh = l.status().rh_m;
        for _ in 0..200 {
            t += 0.01;
            let r = l.status().rh_m;
            l.update(&nav(0.0, r, 0.0), Some(seen), t);
        }
        assert_ne!(l.status().phase, LandingPhase::TargetLost);
        assert!(l.status().rh_m < rh, "kept descending on the estimate: {:?}", l.status());
    }

    #[test]
    fn expanding_square_grows() {
        let a = expanding_square(0.0, 2.0, 1.0);
        assert!(a.norm() < 1e-12);
        let b = expanding_square(2.0, 2.0, 1.0);
        assert!((b - Vector2::new(2.0, 0.0)).norm() < 1e-12);
        let c = expanding_square(3.0, 2.0, 1.0);
        assert!((c - Vector2::new(2.0, 1.0)).norm() < 1e-12);
    }
}
