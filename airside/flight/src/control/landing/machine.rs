//! The landing mode's state machine (Algorithm 2 and what this project adds to it): from the
//! estimate and the time of the last fused vision fix, each tick, the phase, the reference
//! height and the target to fly to. Searching before the first sighting, stepping down by the
//! rules, pausing and climbing on target loss, the final push with its flare, ground contact and
//! go-around, landed or given up. Pure: time and the estimate are inputs.
//!
//! Frames: world ENU (the estimate, the targets); heights above the estimated platform; the
//! distance `d` and the speed `s` relative to the estimated platform (its velocity is zero
//! when the filter holds it still, and the arithmetic is then the paper's).

use nalgebra::{Vector2, Vector3};

use super::config::{LandingConfig, RuleAction, StepRule};
use super::go_around::{FinalPush, GoAroundEvent};
use super::rendezvous::{AbortEvent, behind_point};
use super::search::expanding_square;
use super::status::{Blocker, LandingOutput, LandingPhase, LandingStatus, StepEvent};
use crate::fusion::NavState;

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
    /// The skids' contact sensor reported a touchdown in this final push.
    skids_touched: bool,
    /// How long the platform has been beyond what the helicopter can follow.
    beyond_for_s: f64,
    last_s: Option<f64>,
    /// The rendezvous: how long the helicopter has been matched at the point, whether it is
    /// done for this try; after an abort, the height to hold and how long the platform has been
    /// followable again.
    matched_for_s: f64,
    rendezvous_done: bool,
    /// The rendezvous point's height above the estimated deck before the pattern was ever seen:
    /// `above_m`, or the height the rendezvous began at if that was higher. Until then the
    /// relative height is two receivers' difference, their biases metres apart: a rendezvous
    /// that descended to `above_m` on it flew a helicopter 1.4 m below a truck's deck height,
    /// 0.6 m above the road, until it touched it.
    rendezvous_rh_m: Option<f64>,
    abort_rh_m: f64,
    calm_for_s: f64,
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
                aborts: Vec::new(),
            },
            started_s: now_s,
            lost_since_s: None,
            search_rh_m: None,
            rh_before_loss_m: cfg.start_height_m,
            landed_for_s: 0.0,
            seen_once: false,
            collective: None,
            flare_collective: None,
            skids_touched: false,
            beyond_for_s: 0.0,
            last_s: None,
            matched_for_s: 0.0,
            rendezvous_done: false,
            rendezvous_rh_m: None,
            abort_rh_m: cfg.start_height_m,
            calm_for_s: 0.0,
        }
    }

    /// The collective stick the helicopter was given last (for the ground-contact check).
    pub fn set_collective(&mut self, collective: f64) {
        if collective.is_finite() {
            self.collective = Some(collective);
        }
    }

    /// The skids' contact sensor reported a touchdown. Counted only in the final push: a skid
    /// that strikes the deck on the way down (a gust at the commit height over a truck) is not
    /// the landing, and latched it made the next final push a flare with ground contact at once,
    /// the collective cut a metre above the deck (a 3.4 m/s touchdown).
    pub fn note_touchdown(&mut self) {
        if self.status.phase == LandingPhase::Final {
            self.skids_touched = true;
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
        // Algorithm 2's speed is the helicopter's over the deck.
        let rel_vel = nav.vel_in_world_mps - nav.platform.vel_in_world_mps;
        let s = rel_vel.norm();
        let h = rel.z;
        let in_view = cfg.target_in_view(last_vision_s, now_s);
        self.seen_once |= in_view;

        let st = &mut self.status;
        st.d_m = d;
        st.s_mps = s;
        st.a_m = (h - st.rh_m).abs();
        st.target_in_view = in_view;

        let platform = nav.platform.pos_in_world_m;
        let above = |rh: f64| platform + Vector3::new(0.0, 0.0, rh);

        // A moving platform (never a still one): the abort, the wait behind it, the rendezvous.
        let rv = &cfg.rendezvous;
        let flying = !matches!(
            st.phase,
            LandingPhase::Landed | LandingPhase::GaveUp | LandingPhase::Aborting
        );
        let beyond =
            if flying && !st.ground_contact { rv.beyond_following(&nav.platform) } else { None };
        // For a while, not on one estimate: a first vision fix over a stopped truck corrects the
        // platform at once and its estimated heading rate and acceleration spike with it.
        self.beyond_for_s = if beyond.is_some() { self.beyond_for_s + dt } else { 0.0 };
        if let Some(reason) = beyond
            && self.beyond_for_s >= rv.abort_after_s
        {
            self.beyond_for_s = 0.0;
            st.aborts.push(AbortEvent { time_s: now_s, reason, h_m: h, d_m: d });
            if st.aborts.len() > rv.max_retries as usize {
                st.phase = LandingPhase::GaveUp;
                return LandingOutput::GiveUp;
            }
            st.phase = LandingPhase::Aborting;
            st.flare = false;
            self.flare_collective = None;
            self.landed_for_s = 0.0;
            self.abort_rh_m = (h + rv.abort_climb_m).max(rv.above_m);
            self.calm_for_s = 0.0;
        }
        if st.phase == LandingPhase::Aborting {
            let calm = rv.beyond_following(&nav.platform).is_none();
            self.calm_for_s = if calm { self.calm_for_s + dt } else { 0.0 };
            if self.calm_for_s < rv.calm_s || !calm {
                st.blockers.clear();
                st.next_rule = None;
                st.next_thresholds = None;
                let target = behind_point(
                    &nav.platform,
                    rv.abort_behind_m,
                    self.abort_rh_m,
                    rv.min_speed_mps,
                );
                return LandingOutput::Fly {
                    target_in_world_m: target,
                    max_descent_mps: cfg.step_descent_mps,
                };
            }
            // Followable again: the landing starts over, with a new rendezvous.
            st.rh_m = cfg.start_height_m;
            st.a_m = (h - st.rh_m).abs();
            self.rendezvous_done = false;
            self.matched_for_s = 0.0;
            self.search_rh_m = None;
            self.started_s = now_s;
            st.phase = LandingPhase::Searching;
        }
        if st.phase == LandingPhase::Searching && !self.rendezvous_done && rv.moving(&nav.platform)
        {
            st.phase = LandingPhase::Rendezvous;
            self.matched_for_s = 0.0;
        }
        if st.phase == LandingPhase::Rendezvous {
            if rv.moving(&nav.platform) {
                let above = if self.seen_once {
                    rv.above_m
                } else {
                    *self.rendezvous_rh_m.get_or_insert(rv.above_m.max(h))
                };
                let target = behind_point(&nav.platform, rv.behind_m, above, rv.min_speed_mps);
                let near = (nav.pos_in_world_m - target).norm() < rv.match_distance_m;
                // Horizontally: the deck's vibration and the hold's height corrections put
                // tenths of a m/s into the vertical that say nothing about matching the platform.
                let slow = rel_vel.xy().norm() < rv.match_speed_mps;
                self.matched_for_s = if near && slow { self.matched_for_s + dt } else { 0.0 };
                if self.matched_for_s < rv.match_hold_s || !(near && slow) {
                    st.blockers.clear();
                    if !near {
                        st.blockers.push(Blocker::Distance);
                    }
                    if !slow {
                        st.blockers.push(Blocker::Speed);
                    }
                    st.next_rule = None;
                    st.next_thresholds = None;
                    return LandingOutput::Fly {
                        target_in_world_m: target,
                        max_descent_mps: cfg.step_descent_mps,
                    };
                }
            }
            // Matched (or the platform stopped): Algorithm 2 from here, over the platform.
            self.rendezvous_done = true;
            self.started_s = now_s;
            self.search_rh_m = None;
            st.phase = LandingPhase::Searching;
        }

        match st.phase {
            LandingPhase::Landed => return LandingOutput::Idle,
            LandingPhase::GaveUp => return LandingOutput::GiveUp,
            // Handled above: they return before this.
            LandingPhase::Rendezvous | LandingPhase::Aborting => {}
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

        // Descending or final. Over a still board the estimate carries a descent below the commit
        // height on; over a moving deck it does not: there the relative estimate without the
        // pattern is two receivers' difference and the deck's speed, and it drifted metres
        // within seconds while a helicopter held "1 m above the deck" at a truck's side.
        let needs_view = st.rh_m > cfg.commit_height_m || rv.moving(&nav.platform);
        if st.phase == LandingPhase::Descending && !in_view && needs_view {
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
            // Above the commit height (and over a moving deck at any height) a step needs the
            // target in view; below it the estimate carries the descent on.
            if !in_view && needs_view {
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
        // The skids' sensor feeling the deck in the final push is the flare and ground contact
        // at once, wherever the height estimate is.
        let felt = cfg.contact_sensor && self.skids_touched;
        st.flare = st.phase == LandingPhase::Final && (st.flare || felt || h < cfg.flare_height_m);
        if !st.flare {
            self.flare_collective = None;
        } else if self.flare_collective.is_none() {
            self.flare_collective = self.collective;
        }
        st.predicted_d_m = f64::NAN;
        if st.phase == LandingPhase::Final {
            let v = rel_vel;
            let ga = &cfg.go_around;
            let push = FinalPush {
                h_m: h,
                d_m: d,
                rel_xy_m: rel.xy(),
                vel_xy_mps: v.xy(),
                to_go_s: (h - cfg.landed_height_m).max(0.0) / cfg.final_descent_mps,
                flare: st.flare,
                moving: rv.moving(&nav.platform),
                contact: st.ground_contact,
            };
            if let Some(look) = ga.look(&push, last_vision_s, now_s) {
                st.predicted_d_m = look.predicted_d_m;
                if let Some(reason) = look.reason {
                    st.go_arounds.push(GoAroundEvent {
                        time_s: now_s,
                        reason,
                        h_m: h,
                        d_m: d,
                        predicted_d_m: look.predicted_d_m,
                    });
                    st.flare = false;
                    st.ground_contact = false;
                    self.flare_collective = None;
                    self.landed_for_s = 0.0;
                    self.skids_touched = false;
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
            let skids = !cfg.contact_sensor || self.skids_touched;
            let down =
                skids && ((v.z.abs() < cfg.landed_speed_mps && (resting || thrust_off)) || sunk);
            // Latched: once on the skids the cyclic stays off the position loop, which would
            // rock the helicopter from skid to skid after a wandering estimate, and the weight
            // goes onto them before the wind slides a helicopter that barely presses on the deck.
            st.ground_contact = st.ground_contact || (st.flare && (down || felt));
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
