//! One whole autonomous landing, headless, with everything in the loop, scored on the truth as
//! the paper measured it: the horizontal distance from the helicopter's centre to the platform's
//! centre once settled. What `airside land` runs and each run of a campaign.
//!
//! Frames: world ENU; the landing offset is reported in world axes (east, north) from the
//! platform centre. On a moving platform (`[truck]`, `[ship]`) the landing is also scored in the
//! deck's frame (board centre, x along the vehicle's heading, tilted with the deck):
//! [`DeckScore`]. On a ship's helideck with its deck lock (`[ship.lock]`) a landing counts only
//! once the lock engaged; a touchdown it refuses ends the landing there, crashed, with the
//! lock's verdict (hard: too fast onto the deck; failed: too fast over it, or the deck too
//! tilted) in the deck's score.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::config::AirsideConfig;
use crate::control::landing::{LandingPhase, StepEvent};
use crate::frames::tilt_of;
use crate::runtime::{LandingEndKind, Vehicle, VehicleEvent};
use crate::sim::{DeckLock, WorldTruth};

/// The platform position the landing is given before the flight (metres off, as GPS is).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlatformPrior {
    pub pos_in_world_m: Vector3<f64>,
    pub heading_rad: f64,
}

/// How a landing ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Settled with all four skids on the board.
    Landed,
    /// The landing mode gave up (target not found, or lost too long) and handed back to hold.
    Aborted,
    /// The final push drifted past the go-around margin more often than `max_attempts`: the
    /// helicopter holds above the board, unharmed (`[landing.go_around]`).
    Held,
    /// Tipped over, hit too hard, or came to rest off the board.
    Crashed,
    /// None of the above within the time limit.
    TimedOut,
}

/// A landing to fly.
#[derive(Debug, Clone)]
pub struct LandingRun {
    pub cfg: AirsideConfig,
    pub seed: u64,
    pub prior: PlatformPrior,
    /// Hover this long in assisted mode before landing mode is commanded.
    pub hover_before_s: f64,
    /// Give up scoring after this long in landing mode.
    pub max_time_s: f64,
    /// Hand a copy of every n-th camera frame to the observer, for a recording to develop whole
    /// on its own thread (see [`Vehicle::set_camera_tap_every`]); 0: none. The vehicle itself
    /// develops only the pixels its vision system reads.
    pub camera_tap_every: u64,
}

/// The report of one landing (`airside land --json` prints it; campaigns keep it whole in
/// `reports.cbor`, see [`crate::shard`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LandingReport {
    pub seed: u64,
    pub outcome: Outcome,
    /// Horizontal distance from the helicopter's centre to the platform's centre once settled.
    pub error_m: f64,
    /// From the landing command to settled on the surface.
    pub time_s: f64,
    /// Vertical speed at the first skid contact (positive down).
    pub touchdown_speed_mps: f64,
    pub max_tilt_deg: f64,
    pub steps: Vec<StepEvent>,
    /// Where it came to rest, east and north of the platform centre.
    pub offset_m: [f64; 2],
    /// Distance of the prior from the true platform.
    pub prior_error_m: f64,
    /// Horizontal distance of the estimated platform from the true one at the end, world frame:
    /// the paper's filter keeps the platform in the GPS's biased frame, the bias states do not.
    pub platform_estimate_error_m: f64,
    /// Simulated seconds flown.
    pub sim_time_s: f64,
    /// Go-arounds flown in the final push.
    #[serde(default)]
    pub go_arounds: u32,
    /// Where the touchdown error came from (NaN fields when the skids never touched).
    #[serde(default)]
    pub budget: ErrorBudget,
    /// The landing in the deck's frame: error, deck-relative touchdown speeds, slide, tip.
    #[serde(default)]
    pub deck: DeckScore,
}

/// The landing scored in the deck's frame, as a moving platform must be (for a still one the
/// same figures in the board's axes). NaN fields where there was nothing to measure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeckScore {
    /// Distance from the helicopter's centre to the board's centre in the deck's plane, at the
    /// end (once at rest, when it landed).
    pub error_m: f64,
    /// Speed relative to the deck at the first skid contact: along the deck's normal (positive
    /// down) and in its plane.
    pub touchdown_vertical_mps: f64,
    pub touchdown_horizontal_mps: f64,
    /// How far the helicopter moved over the deck from the first contact to the end.
    pub slide_m: f64,
    /// It slid: moved more than [`SLID_M`] over the deck after the first contact.
    pub slid: bool,
    /// It tipped over (tilt past the crash limit).
    pub tipped: bool,
    /// The deck's tilt from level at the first skid contact, degrees.
    #[serde(default = "nan")]
    pub touchdown_tilt_deg: f64,
    /// The deck lock's verdict (not fitted but on a ship's helideck).
    #[serde(default)]
    pub lock: DeckLock,
}

fn nan() -> f64 {
    f64::NAN
}

impl Default for DeckScore {
    fn default() -> Self {
        Self {
            error_m: f64::NAN,
            touchdown_vertical_mps: f64::NAN,
            touchdown_horizontal_mps: f64::NAN,
            slide_m: f64::NAN,
            slid: false,
            tipped: false,
            touchdown_tilt_deg: f64::NAN,
            lock: DeckLock::NotFitted,
        }
    }
}

/// A slide over the deck longer than this after the first contact is scored as one: a
/// touchdown with the deck's velocity rests within a few centimetres of where it touched.
pub const SLID_M: f64 = 0.05;

/// Follows a landing in the deck's frame: where the helicopter first touched, and the score at
/// the end.
#[derive(Debug, Clone, Copy, Default)]
pub struct DeckTracker {
    contact_in_deck_m: Option<Vector3<f64>>,
}

impl DeckTracker {
    /// Call after every step; notes the first skid contact.
    pub fn observe(&mut self, truth: &WorldTruth) {
        if self.contact_in_deck_m.is_none() && truth.contact.touchdown_at_s.is_some() {
            self.contact_in_deck_m = Some(truth.platform.to_deck(&truth.heli.pos_in_world_m));
        }
    }

    /// The score at the end of the landing.
    pub fn score(&self, truth: &WorldTruth, tipped: bool) -> DeckScore {
        let now = truth.platform.to_deck(&truth.heli.pos_in_world_m);
        let c = &truth.contact;
        let touched = c.touchdown_at_s.is_some();
        let slide_m = self.contact_in_deck_m.map_or(f64::NAN, |at| (now - at).xy().norm());
        DeckScore {
            error_m: now.xy().norm(),
            touchdown_vertical_mps: if touched { -c.touchdown_vz_mps } else { f64::NAN },
            touchdown_horizontal_mps: if touched { c.touchdown_horizontal_mps } else { f64::NAN },
            slide_m,
            slid: slide_m > SLID_M,
            tipped,
            touchdown_tilt_deg: if touched {
                c.touchdown_deck_tilt_rad.to_degrees()
            } else {
                f64::NAN
            },
            lock: c.lock,
        }
    }
}

/// The touchdown error split by where it came from, horizontal, world frame, taken at the first
/// skid contact. The helicopter's true offset from the platform centre is exactly
/// `reference_offset + tracking - estimate_error` (as vectors); the fields are their lengths.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorBudget {
    /// True horizontal distance to the centre when the final push began (the last rule fired).
    pub final_start_m: f64,
    /// True horizontal distance to the centre at the first skid contact.
    pub contact_m: f64,
    /// The estimated helicopter-to-platform offset minus the true one.
    pub estimate_error_m: f64,
    /// The reference's offset from the estimated platform centre.
    pub reference_offset_m: f64,
    /// The estimated helicopter's offset from the reference: the low-level hold's tracking.
    pub tracking_m: f64,
    /// How far the helicopter moved on the board from the first contact to rest.
    pub slide_m: f64,
}

impl Default for ErrorBudget {
    fn default() -> Self {
        Self {
            final_start_m: f64::NAN,
            contact_m: f64::NAN,
            estimate_error_m: f64::NAN,
            reference_offset_m: f64::NAN,
            tracking_m: f64::NAN,
            slide_m: f64::NAN,
        }
    }
}

/// The budget's parts at one instant, from the vehicle's estimate and reference and the truth.
fn budget_now(v: &Vehicle, budget: &mut ErrorBudget) -> nalgebra::Vector2<f64> {
    let t = v.truth();
    let nav = v.estimate();
    let true_rel = (t.heli.pos_in_world_m - t.platform.pos_in_world_m).xy();
    let est_rel = nav.rel_pos_m().xy();
    let reference = v.reference().pos_in_world_m.xy();
    budget.contact_m = true_rel.norm();
    budget.estimate_error_m = (est_rel - true_rel).norm();
    budget.reference_offset_m = (reference - nav.platform.pos_in_world_m.xy()).norm();
    budget.tracking_m = (nav.pos_in_world_m.xy() - reference).norm();
    t.heli.pos_in_world_m.xy()
}

/// Tilt past which a helicopter has tipped over.
const CRASH_TILT_DEG: f64 = 60.0;
/// Touchdown speed past which the landing gear would break.
const CRASH_TOUCHDOWN_MPS: f64 = 2.5;

/// Flies the landing; `observe` sees the vehicle after every physics tick with the events of
/// that tick (recordings). The report is scored on the truth: the events are the observer's.
pub fn run_landing(
    run: &LandingRun,
    mut observe: impl FnMut(&mut Vehicle, &[VehicleEvent]),
) -> LandingReport {
    let mut v = Vehicle::new(&run.cfg, run.seed);
    v.set_camera_complete_every(0);
    v.set_camera_tap_every(run.camera_tap_every);
    let prior_ok = v.set_platform_prior(run.prior.pos_in_world_m, run.prior.heading_rad).is_ok();
    let mut max_tilt: f64 = 0.0;
    let steps_hover = (run.hover_before_s / v.world().dt_s()).round() as u64;
    for _ in 0..steps_hover {
        v.step();
        let events = v.drain_events();
        observe(&mut v, &events);
    }
    let t_land = v.time_s();
    let land_ok = prior_ok && v.land().is_ok();
    let mut outcome = if land_ok { Outcome::TimedOut } else { Outcome::Aborted };
    let mut budget = ErrorBudget::default();
    let mut in_final = false;
    let mut contact_at: Option<nalgebra::Vector2<f64>> = None;
    let mut deck = DeckTracker::default();
    let mut tipped = false;
    while land_ok && v.time_s() - t_land < run.max_time_s {
        v.step();
        let events = v.drain_events();
        observe(&mut v, &events);
        let final_now = v.landing_status().is_some_and(|s| s.phase == LandingPhase::Final);
        if final_now && !in_final {
            let t = v.truth();
            budget.final_start_m = (t.heli.pos_in_world_m - t.platform.pos_in_world_m).xy().norm();
        }
        in_final = final_now;
        if contact_at.is_none() && v.truth().contact.touchdown_at_s.is_some() {
            contact_at = Some(budget_now(&v, &mut budget));
        }
        let t = v.truth();
        deck.observe(t);
        let tilt = tilt_of(&t.heli.world_from_body).to_degrees();
        max_tilt = max_tilt.max(tilt);
        if tilt > CRASH_TILT_DEG {
            tipped = true;
            outcome = Outcome::Crashed;
            break;
        }
        // Skids on the ground beside the board, or over its edge, at any moment of the landing:
        // the landing has failed, wherever it comes to rest.
        if t.contact.points_in_contact > 0 && !all_skids_on_board(&v) {
            outcome = Outcome::Crashed;
            break;
        }
        // A ship's deck lock refused the touchdown: the helicopter is loose on a moving deck, the
        // landing has failed (the report's deck score says why).
        if t.contact.lock.refused() {
            outcome = Outcome::Crashed;
            break;
        }
        if t.contact.settled() {
            let on_board = t.contact.on_platform && all_skids_on_board(&v);
            let hard = -t.contact.touchdown_vz_mps > CRASH_TOUCHDOWN_MPS;
            // Landed on a ship's helideck only once its lock holds the helicopter.
            let held = t.contact.lock.permits_landing();
            outcome = if on_board && !hard && held { Outcome::Landed } else { Outcome::Crashed };
            // Let the landing mode idle the motor so the time includes its own detection.
            if v.is_landed() || !on_board {
                break;
            }
        }
        // Neither landing nor landed: the landing mode gave up and handed back to a hold.
        if !v.is_landing() && !v.is_landed() {
            let went_around = v.landing_status().is_some_and(|s| !s.go_arounds.is_empty());
            let gave_up = v.landing_end().is_some_and(|e| e.kind == LandingEndKind::GaveUp);
            outcome = if went_around && gave_up { Outcome::Held } else { Outcome::Aborted };
            break;
        }
    }
    if let Some(at) = contact_at {
        budget.slide_m = (v.truth().heli.pos_in_world_m.xy() - at).norm();
    }
    let go_arounds =
        v.landing_status().map_or(0, |s| u32::try_from(s.go_arounds.len()).unwrap_or(u32::MAX));
    // The vehicle keeps the last landing's status after it ends: read the steps once.
    let steps = v.landing_status().map(|st| st.steps.clone()).unwrap_or_default();
    let t = v.truth();
    let rel = t.heli.pos_in_world_m - t.platform.pos_in_world_m;
    let contact = t.contact;
    LandingReport {
        seed: run.seed,
        outcome,
        error_m: if matches!(outcome, Outcome::Landed | Outcome::Crashed) {
            rel.xy().norm()
        } else {
            f64::NAN
        },
        time_s: v.time_s() - t_land,
        touchdown_speed_mps: if contact.touchdown_at_s.is_some() {
            -contact.touchdown_vz_mps
        } else {
            f64::NAN
        },
        max_tilt_deg: max_tilt,
        steps,
        offset_m: [rel.x, rel.y],
        prior_error_m: (run.prior.pos_in_world_m - t.platform.pos_in_world_m).xy().norm(),
        platform_estimate_error_m: (v.estimate().platform.pos_in_world_m
            - t.platform.pos_in_world_m)
            .xy()
            .norm(),
        sim_time_s: v.time_s(),
        go_arounds,
        budget,
        deck: deck.score(t, tipped),
    }
}

/// Whether all four skid ends are over the board (the truth).
pub fn all_skids_on_board(v: &Vehicle) -> bool {
    v.world().skid_points_in_world().iter().all(|p| v.truth().platform.covers(p))
}
