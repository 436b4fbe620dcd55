//! Tests of the landing mode: Algorithm 2's rules, the final push (flare, ground contact,
//! go-around, commit), target loss and the search.
//!
//! Frames: world ENU; heights above the estimated platform.

use nalgebra::{Vector2, Vector3};

use super::search::expanding_square;
use super::*;
use crate::fusion::NavState;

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
    l.note_touchdown();
    let mut out = LandingOutput::GiveUp;
    for _ in 0..100 {
        t += 0.01;
        out = l.update(&nav(0.05, 0.2, 0.01), Some(t), t);
    }
    assert_eq!(out, LandingOutput::Idle);
    assert_eq!(l.status().phase, LandingPhase::Landed);
}

/// Reaches the final push and enters the flare with the collective at `start`.
/// Without the skids' contact sensor: the tests of the estimate's own contact rules.
fn into_flare(start: f64) -> (Landing, f64) {
    let mut c = cfg();
    c.contact_sensor = false;
    let mut l = Landing::new(&c, 0.0);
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
fn with_a_contact_sensor_the_estimate_alone_is_not_ground_contact() {
    // The windy tail (seed 205874): thrust off and the estimate at the resting height while the
    // skids are still 0.13 m above the deck. Contact waits for the sensor; without one fitted
    // the estimate decides, as before.
    for fitted in [true, false] {
        let mut c = cfg();
        c.contact_sensor = fitted;
        let mut l = Landing::new(&c, 0.0);
        let mut t = 0.0;
        while l.status().phase != LandingPhase::Final {
            settle_at(&mut l, &mut t, 0.0, 0.0, 0.0);
            assert!(t < 10.0);
        }
        l.set_collective(0.0);
        t += 0.01;
        l.update(&nav(0.0, 0.5, 0.0), None, t);
        assert!(l.status().flare);
        l.set_collective(-2.0 * c.landed_collective_drop);
        let resting = nav(0.0, c.landed_height_m - 0.05, 0.0);
        for _ in 0..100 {
            t += 0.01;
            l.update(&resting, None, t);
        }
        assert_eq!(l.status().ground_contact, !fitted, "sensor fitted: {fitted}");
        assert_eq!(l.status().phase == LandingPhase::Landed, !fitted);
        if fitted {
            // The sensor's touchdown is ground contact at once; landed once the estimate agrees.
            l.note_touchdown();
            t += 0.01;
            l.update(&resting, None, t);
            assert!(l.status().ground_contact);
            for _ in 0..100 {
                t += 0.01;
                l.update(&resting, None, t);
            }
            assert_eq!(l.status().phase, LandingPhase::Landed);
        }
    }
}

#[test]
fn the_skids_felt_in_the_final_push_are_contact_wherever_the_height_estimate_is() {
    // The estimate says 0.8 m, above the flare height, with the skids on the deck (a GPS-run
    // height off by a hand's breadth and more): the flare and contact latch at once.
    let mut l = Landing::new(&cfg(), 0.0);
    let mut t = 0.0;
    while l.status().phase != LandingPhase::Final {
        settle_at(&mut l, &mut t, 0.0, 0.0, 0.0);
        assert!(t < 10.0);
    }
    t += 0.01;
    l.update(&nav(0.0, 0.8, 0.0), Some(t), t);
    assert!(!l.status().flare && !l.status().ground_contact);
    l.note_touchdown();
    t += 0.01;
    l.update(&nav(0.0, 0.8, 0.0), Some(t), t);
    assert!(l.status().flare && l.status().ground_contact);
    assert_eq!(l.status().go_arounds.len(), 0);
}

#[test]
fn a_skid_strike_before_the_final_push_is_not_its_touchdown() {
    // A gust puts a skid on the deck at the commit height (9294, over a truck): the final push
    // that follows starts as any other, neither flared nor on the ground.
    let mut l = Landing::new(&cfg(), 0.0);
    let mut t = 0.0;
    while l.status().rh_m > 1.0 + 1e-9 {
        settle_at(&mut l, &mut t, 0.0, 0.0, 0.0);
        assert!(t < 10.0);
    }
    assert_eq!(l.status().phase, LandingPhase::Descending);
    l.note_touchdown();
    while l.status().phase != LandingPhase::Final {
        settle_at(&mut l, &mut t, 0.0, 0.0, 0.0);
        assert!(t < 20.0);
    }
    t += 0.01;
    l.update(&nav(0.0, 0.8, 0.0), Some(t), t);
    assert!(!l.status().flare && !l.status().ground_contact, "{:?}", l.status());
    // ...and a touchdown in the final push still is.
    l.note_touchdown();
    t += 0.01;
    l.update(&nav(0.0, 0.8, 0.0), Some(t), t);
    assert!(l.status().flare && l.status().ground_contact);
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

/// A landing in its final push over a truck at 8 m/s: matched behind it, then the steps
/// straight above the deck with the pattern in view.
fn into_final_over_a_truck() -> (Landing, f64) {
    let c = cfg();
    let rv = &c.rendezvous;
    let mut l = Landing::new(&c, 0.0);
    let mut t = 0.0;
    let at = |t: f64, rel: Vector3<f64>| moving_nav(t, 8.0, rel, Vector3::zeros(), 0.0, 0.0);
    let point = Vector3::new(-rv.behind_m, 0.0, rv.above_m);
    while l.status().phase == LandingPhase::Rendezvous || t == 0.0 {
        t += 0.01;
        l.update(&at(t, point), None, t);
    }
    while l.status().phase != LandingPhase::Final {
        t += 0.01;
        let rh = l.status().rh_m;
        l.update(&at(t, Vector3::new(0.0, 0.0, rh)), Some(t), t);
        assert!(t < 100.0, "{:?}", l.status());
    }
    (l, t)
}

#[test]
fn over_a_moving_deck_the_committed_push_still_waves_off_on_the_distance() {
    let c = cfg();
    let ga = &c.go_around;
    assert!(ga.moving_wave_off_height_m < c.flare_height_m);
    let h = 0.5 * (ga.moving_wave_off_height_m + c.flare_height_m);
    // In the flare, below the decision height, the camera blind: a drift of 0.4 m/s from
    // 0.25 m off the centre goes around over the truck...
    let drift = |t: f64, h: f64| {
        moving_nav(t, 8.0, Vector3::new(0.25, 0.0, h), Vector3::new(0.4, 0.0, -0.5), 0.0, 0.0)
    };
    let (mut l, mut t) = into_final_over_a_truck();
    let seen = t;
    t += 0.01;
    l.update(&drift(t, h), Some(seen), t);
    assert!(l.status().flare || h < c.flare_height_m);
    t += 0.01;
    l.update(&drift(t, h), Some(seen), t);
    assert_eq!(l.status().phase, LandingPhase::GoAround, "{:?}", l.status());
    assert_eq!(l.status().go_arounds[0].reason, GoAroundReason::Distance);
    // ...as it would not over a still board (`below_the_decision_height_the_landing_commits`);
    // below the wave-off height it commits over the truck too...
    let (mut l, mut t) = into_final_over_a_truck();
    let low = 0.9 * ga.moving_wave_off_height_m;
    for _ in 0..5 {
        t += 0.01;
        l.update(&drift(t, low), Some(seen), t);
    }
    assert!(l.status().go_arounds.is_empty(), "{:?}", l.status());
    assert_eq!(l.status().phase, LandingPhase::Final);
    // ...and near the centre and still, blind as the camera is there, it lands.
    let (mut l, mut t) = into_final_over_a_truck();
    let centred =
        |t: f64| moving_nav(t, 8.0, Vector3::new(0.05, 0.0, h), Vector3::zeros(), 0.0, 0.0);
    for _ in 0..50 {
        t += 0.01;
        l.update(&centred(t), Some(seen), t);
    }
    assert!(l.status().go_arounds.is_empty(), "{:?}", l.status());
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
fn over_a_moving_deck_a_target_lost_below_commit_climbs() {
    let c = cfg();
    let rv = &c.rendezvous;
    let mut l = Landing::new(&c, 0.0);
    let mut t = 0.0;
    let at = |t: f64, rel: Vector3<f64>| moving_nav(t, 8.0, rel, Vector3::zeros(), 0.0, 0.0);
    // Matched behind the truck at 8 m/s, then the steps with the pattern in view, down to
    // below the commit height, 0.3 m off (the last rule waits for 0.06 m).
    let point = Vector3::new(-rv.behind_m, 0.0, rv.above_m);
    while l.status().phase == LandingPhase::Rendezvous || t == 0.0 {
        t += 0.01;
        l.update(&at(t, point), None, t);
    }
    while l.status().rh_m >= c.commit_height_m && t < 100.0 {
        t += 0.01;
        let rh = l.status().rh_m;
        l.update(&at(t, Vector3::new(0.3, 0.0, rh)), Some(t), t);
    }
    let rh = l.status().rh_m;
    assert!(rh <= c.commit_height_m && rh > 0.0, "below the commit height, above the deck: {rh}");
    assert_eq!(l.status().phase, LandingPhase::Descending);
    // The pattern is lost for two seconds.
    let seen = t;
    for _ in 0..200 {
        t += 0.01;
        let r = l.status().rh_m;
        l.update(&at(t, Vector3::new(0.3, 0.0, r)), Some(seen), t);
    }
    let st = l.status();
    assert_eq!(st.phase, LandingPhase::TargetLost, "{st:?}");
    assert!((st.rh_m - (rh + c.lost_climb_m)).abs() < 1e-9, "climbed: {} from {rh}", st.rh_m);
    assert_eq!(st.blockers, vec![Blocker::TargetNotInView]);
    // Over a still board the same loss carries the descent on (the paper's commit):
    // `target_lost_below_commit_carries_on`.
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

/// An estimate over a platform driving east at `v` m/s (accelerating at `acc`, turning at
/// `yaw_rate`), the helicopter at `rel` from it and `rel_v` faster than it.
fn moving_nav(
    t: f64,
    v: f64,
    rel: Vector3<f64>,
    rel_v: Vector3<f64>,
    acc: f64,
    yaw_rate: f64,
) -> NavState {
    let mut n = NavState { time_s: t, ..NavState::default() };
    n.platform.pos_in_world_m = Vector3::new(10.0 + v * t, 5.0, 1.5);
    n.platform.vel_in_world_mps = Vector3::new(v, 0.0, 0.0);
    // Turning, a road vehicle's velocity turns with it: the centripetal acceleration.
    n.platform.acc_in_world_mps2 = Vector3::new(acc, v * yaw_rate, 0.0);
    n.platform.yaw_rate_radps = yaw_rate;
    n.pos_in_world_m = n.platform.pos_in_world_m + rel;
    n.vel_in_world_mps = n.platform.vel_in_world_mps + rel_v;
    n
}

#[test]
fn d_and_s_are_over_the_deck_so_a_helicopter_flying_with_the_truck_steps_down() {
    // Algorithm 2 alone (no rendezvous): 10 m/s with the truck, 0.3 m off, 5 m up.
    let mut c = cfg();
    c.rendezvous.enabled = false;
    let mut l = Landing::new(&c, 0.0);
    let mut t = 0.0;
    for _ in 0..5 {
        t += 0.01;
        let rh = l.status().rh_m;
        let n =
            moving_nav(t, 10.0, Vector3::new(0.3, 0.0, rh), Vector3::new(0.05, 0.0, 0.0), 0.0, 0.0);
        l.update(&n, Some(t), t);
    }
    let st = l.status();
    assert!((st.s_mps - 0.05).abs() < 1e-9, "speed over the deck: {}", st.s_mps);
    assert!((st.d_m - 0.3).abs() < 1e-9);
    assert!(st.rh_m < c.start_height_m, "stepped down: {st:?}");
    // The target moves with the platform: directly above it at the reference height.
    let n = moving_nav(t, 10.0, Vector3::new(0.3, 0.0, 4.0), Vector3::zeros(), 0.0, 0.0);
    let out = l.update(&n, Some(t + 0.01), t + 0.01);
    let LandingOutput::Fly { target_in_world_m, .. } = out else { panic!("{out:?}") };
    let want = n.platform.pos_in_world_m + Vector3::new(0.0, 0.0, l.status().rh_m);
    assert!((target_in_world_m - want).norm() < 1e-9, "{target_in_world_m} {want}");
}

#[test]
fn a_moving_platform_is_met_behind_and_above_then_searched_for() {
    let c = cfg();
    let rv = &c.rendezvous;
    let mut l = Landing::new(&c, 0.0);
    let point = Vector3::new(-rv.behind_m, 0.0, rv.above_m);
    // Far off and slow over the deck: the rendezvous, to the point behind the platform.
    let n = moving_nav(
        0.0,
        8.0,
        Vector3::new(-30.0, 4.0, rv.above_m),
        Vector3::new(-8.0, 0.0, 0.0),
        0.0,
        0.0,
    );
    let out = l.update(&n, None, 0.0);
    assert_eq!(l.status().phase, LandingPhase::Rendezvous);
    assert_eq!(l.status().blockers, vec![Blocker::Distance, Blocker::Speed]);
    let LandingOutput::Fly { target_in_world_m, .. } = out else { panic!("{out:?}") };
    assert!((target_in_world_m - (n.platform.pos_in_world_m + point)).norm() < 1e-9);
    // At the point but still 0.8 m/s slower than the truck: not matched.
    let mut t = 0.0;
    assert!(rv.match_speed_mps < 0.8);
    for _ in 0..300 {
        t += 0.01;
        l.update(&moving_nav(t, 8.0, point, Vector3::new(-0.8, 0.0, 0.0), 0.0, 0.0), None, t);
    }
    assert_eq!(l.status().phase, LandingPhase::Rendezvous);
    assert_eq!(l.status().blockers, vec![Blocker::Speed]);
    // Matched for match_hold_s: the approach over the platform begins (searching for the
    // pattern above it), and with the pattern in view Algorithm 2's steps.
    let hold_ticks = (rv.match_hold_s / 0.01).ceil() as usize;
    for _ in 0..hold_ticks - 5 {
        t += 0.01;
        l.update(&moving_nav(t, 8.0, point, Vector3::new(0.1, 0.0, 0.0), 0.0, 0.0), None, t);
    }
    assert_eq!(l.status().phase, LandingPhase::Rendezvous, "not yet held long enough");
    for _ in 0..10 {
        t += 0.01;
        l.update(&moving_nav(t, 8.0, point, Vector3::new(0.1, 0.0, 0.0), 0.0, 0.0), None, t);
    }
    assert_eq!(l.status().phase, LandingPhase::Searching);
    let n = moving_nav(t + 0.01, 8.0, point, Vector3::zeros(), 0.0, 0.0);
    let out = l.update(&n, None, t + 0.01);
    let LandingOutput::Fly { target_in_world_m, .. } = out else { panic!("{out:?}") };
    let over = target_in_world_m - n.platform.pos_in_world_m;
    assert!(over.xy().norm() < 1e-9, "over the platform now: {over}");
    t += 0.02;
    l.update(
        &moving_nav(t, 8.0, Vector3::new(-2.0, 0.0, 5.0), Vector3::zeros(), 0.0, 0.0),
        Some(t),
        t,
    );
    assert_eq!(l.status().phase, LandingPhase::Descending);
    assert!(l.status().aborts.is_empty());
}

#[test]
fn the_rendezvous_never_descends_before_the_pattern_was_seen() {
    // 8 m above the estimated deck, the pattern never seen: the relative height is GPS against
    // the truck's broadcast, metres off, so the point behind stays at the height begun at...
    let c = cfg();
    let rv = &c.rendezvous;
    assert!(rv.above_m < 8.0);
    let mut l = Landing::new(&c, 0.0);
    let high = Vector3::new(-30.0, 4.0, 8.0);
    let mut t = 0.0;
    for _ in 0..50 {
        t += 0.01;
        let n = moving_nav(t, 8.0, high, Vector3::new(-2.0, 0.0, 0.0), 0.0, 0.0);
        let out = l.update(&n, None, t);
        let LandingOutput::Fly { target_in_world_m, .. } = out else { panic!("{out:?}") };
        let up = target_in_world_m.z - n.platform.pos_in_world_m.z;
        assert!((up - 8.0).abs() < 1e-9, "point {up} m above the deck at {t}");
        assert_eq!(l.status().phase, LandingPhase::Rendezvous);
    }
    // ...and once the camera has seen the board the rendezvous flies at above_m.
    t += 0.01;
    let n = moving_nav(t, 8.0, high, Vector3::new(-2.0, 0.0, 0.0), 0.0, 0.0);
    let out = l.update(&n, Some(t), t);
    let LandingOutput::Fly { target_in_world_m, .. } = out else { panic!("{out:?}") };
    let up = target_in_world_m.z - n.platform.pos_in_world_m.z;
    assert!((up - rv.above_m).abs() < 1e-9, "{up}");
}

#[test]
fn braking_aborts_climbs_away_behind_retries_and_then_holds() {
    let c = cfg();
    let rv = c.rendezvous.clone();
    let mut l = Landing::new(&c, 0.0);
    let mut t = 0.0;
    // Descending over the truck at 10 m/s, after the rendezvous behind it.
    let point = Vector3::new(-rv.behind_m, 0.0, rv.above_m);
    loop {
        t += 0.01;
        l.update(&moving_nav(t, 10.0, point, Vector3::zeros(), 0.0, 0.0), None, t);
        if l.status().phase == LandingPhase::Searching {
            break;
        }
        assert_eq!(l.status().phase, LandingPhase::Rendezvous);
        assert!(t < 10.0, "{:?}", l.status());
    }
    for _ in 0..100 {
        t += 0.01;
        let rh = l.status().rh_m;
        l.update(
            &moving_nav(t, 10.0, Vector3::new(0.1, 0.0, rh), Vector3::zeros(), 0.0, 0.0),
            Some(t),
            t,
        );
    }
    let rh_before = l.status().rh_m;
    assert!(rh_before < c.start_height_m, "descending: {:?}", l.status());
    // A braking just below the limit changes nothing.
    t += 0.01;
    let gentle = -0.9 * rv.max_platform_accel_mps2;
    l.update(
        &moving_nav(t, 10.0, Vector3::new(0.1, 0.0, rh_before), Vector3::zeros(), gentle, 0.0),
        Some(t),
        t,
    );
    assert_eq!(l.status().phase, LandingPhase::Descending);
    // Beyond it for a moment (an estimate's spike): nothing either.
    let hard = -1.2 * rv.max_platform_accel_mps2;
    let at = |t: f64, acc: f64| {
        moving_nav(t, 10.0, Vector3::new(0.1, 0.0, rh_before), Vector3::zeros(), acc, 0.0)
    };
    let spike_ticks = (rv.abort_after_s / 0.01).floor() as usize - 5;
    for _ in 0..spike_ticks {
        t += 0.01;
        l.update(&at(t, hard), Some(t), t);
    }
    assert_eq!(l.status().phase, LandingPhase::Descending);
    t += 0.01;
    l.update(&at(t, 0.0), Some(t), t);
    // Beyond it for abort_after_s: abort, climb away behind the platform.
    let mut out = LandingOutput::Idle;
    let mut n = at(t, hard);
    for _ in 0..((rv.abort_after_s / 0.01).ceil() as usize + 1) {
        t += 0.01;
        n = at(t, hard);
        out = l.update(&n, Some(t), t);
        if l.status().phase == LandingPhase::Aborting {
            break;
        }
    }
    assert_eq!(l.status().phase, LandingPhase::Aborting);
    assert_eq!(l.status().aborts.len(), 1);
    assert_eq!(l.status().aborts[0].reason, AbortReason::Acceleration);
    let LandingOutput::Fly { target_in_world_m, .. } = out else { panic!("{out:?}") };
    let rel = target_in_world_m - n.platform.pos_in_world_m;
    assert!((rel.x + rv.abort_behind_m).abs() < 1e-9 && rel.y.abs() < 1e-9, "behind: {rel}");
    assert!((rel.z - (rh_before + rv.abort_climb_m).max(rv.above_m)).abs() < 1e-9, "above: {rel}");
    // Waits while the braking goes on, and calm_s after it.
    let wait = |l: &mut Landing, t: &mut f64, secs: f64, acc: f64, yaw_rate: f64| {
        let end = *t + secs;
        while *t < end {
            *t += 0.01;
            let n = moving_nav(
                *t,
                10.0,
                Vector3::new(-10.0, 0.0, 6.0),
                Vector3::zeros(),
                acc,
                yaw_rate,
            );
            l.update(&n, None, *t);
        }
    };
    wait(&mut l, &mut t, 2.0, hard, 0.0);
    assert_eq!(l.status().phase, LandingPhase::Aborting);
    wait(&mut l, &mut t, rv.calm_s - 0.1, 0.0, 0.0);
    assert_eq!(l.status().phase, LandingPhase::Aborting, "not calm long enough yet");
    wait(&mut l, &mut t, 0.2, 0.0, 0.0);
    // Retried: a new rendezvous from the top.
    assert_eq!(l.status().phase, LandingPhase::Rendezvous);
    assert!((l.status().rh_m - c.start_height_m).abs() < 1e-12);
    // A turn too sharp aborts as well; after max_retries retries the next abort holds.
    for k in 0..rv.max_retries {
        // (Not much more: 10 m/s at 1.5 times the rate is beyond the acceleration too.)
        let turn = 1.1 * rv.max_turn_rate_dps.to_radians();
        wait(&mut l, &mut t, rv.abort_after_s + 0.05, 0.0, turn);
        if k + 1 < rv.max_retries {
            assert_eq!(l.status().phase, LandingPhase::Aborting);
            wait(&mut l, &mut t, rv.calm_s + 0.2, 0.0, 0.0);
        }
    }
    assert_eq!(l.status().aborts.last().map(|a| a.reason), Some(AbortReason::TurnRate));
    assert_eq!(l.status().aborts.len(), rv.max_retries as usize + 1);
    assert_eq!(l.status().phase, LandingPhase::GaveUp);
    t += 0.01;
    let out = l.update(&moving_nav(t, 10.0, Vector3::zeros(), Vector3::zeros(), 0.0, 0.0), None, t);
    assert_eq!(out, LandingOutput::GiveUp);
}

#[test]
fn the_abort_judges_a_fast_platform_s_turn_by_its_course() {
    let rv = cfg().rendezvous;
    let limit = rv.max_turn_rate_dps.to_radians();
    let at = |v: f64, yaw_rate: f64, lateral: f64| {
        let mut n = moving_nav(0.0, v, Vector3::zeros(), Vector3::zeros(), 0.0, 0.0);
        n.platform.yaw_rate_radps = yaw_rate;
        n.platform.acc_in_world_mps2.y = lateral;
        n.platform
    };
    // 9 m/s straight on (no lateral acceleration), the heading rate's state stale at 1.1 times
    // the limit (vision last saw the deck in a curve): followable.
    assert!(rv.course_rate_above_mps < 9.0);
    assert_eq!(rv.beyond_following(&at(9.0, 1.1 * limit, 0.0)), None);
    // Its course turning at 1.1 times the limit (1.9 m/s² sideways, under the acceleration's
    // limit): beyond, whatever the heading rate's state says.
    let lateral = 9.0 * 1.1 * limit;
    assert!(lateral < rv.max_platform_accel_mps2);
    assert_eq!(rv.beyond_following(&at(9.0, 0.0, lateral)), Some(AbortReason::TurnRate));
    // Slow, the course is noise over the acceleration's error: the heading rate's state decides.
    let slow = 0.5 * rv.course_rate_above_mps;
    assert_eq!(rv.beyond_following(&at(slow, 1.1 * limit, 0.0)), Some(AbortReason::TurnRate));
    assert_eq!(rv.beyond_following(&at(slow, 0.0, 0.3)), None);
}

#[test]
fn a_still_platform_never_meets_the_rendezvous_or_the_abort() {
    let c = cfg();
    let mut l = Landing::new(&c, 0.0);
    let mut t = 0.0;
    for _ in 0..50 {
        settle_at(&mut l, &mut t, 0.0, 0.0, 0.0);
    }
    assert!(l.status().rh_m < c.start_height_m);
    assert!(l.status().aborts.is_empty());
    assert!(!matches!(l.status().phase, LandingPhase::Rendezvous | LandingPhase::Aborting));
}
