//! The go-around of the final push (issue 15): a gust pushed into the final push must turn the
//! landing back, not put the skids over the board's edge; one that comes after the landing has
//! committed must be seen and held against. The same landing with the go-around
//! switched off is flown too, so the gust is shown to be one that puts it off the board.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use airside::config::AirsideConfig;
use airside::control::landing::LandingPhase;
use airside::mission::all_skids_on_board;
use airside::runtime::{LandingEndKind, Vehicle};
use nalgebra::Vector3;

/// What happened after the gust.
#[derive(Debug)]
struct Flown {
    go_arounds: usize,
    /// A skid touched while another was off the board.
    touched_off_board: bool,
    landed_on_board: bool,
    end: Option<LandingEndKind>,
}

/// A calm landing on the default board; once the final push has begun and the helicopter is
/// `gust_at_h_m` above the platform, a steady gust of `gust_mps` blows across it for `gust_s`.
fn fly(go_around: bool, gust_mps: f64, gust_at_h_m: f64, gust_s: f64) -> Flown {
    fly_with(
        &format!("[landing.go_around]\nenabled = {go_around}\n"),
        gust_mps,
        gust_at_h_m,
        gust_s,
    )
}

fn fly_with(overlay: &str, gust_mps: f64, gust_at_h_m: f64, gust_s: f64) -> Flown {
    let cfg = AirsideConfig::from_overlay_str(Some(("test", overlay))).unwrap();
    let mut v = Vehicle::new(&cfg, 7);
    let platform = Vector3::new(cfg.platform.position_m[0], cfg.platform.position_m[1], 0.0);
    v.set_platform_prior(platform + Vector3::new(0.8, -0.5, 0.0), 0.5).unwrap();
    v.run_for(3.0);
    v.land().unwrap();
    let mut gust_until: Option<f64> = None;
    let mut gusts = 0;
    let mut touched_off_board = false;
    while v.time_s() < 200.0 {
        v.step();
        let final_push = v.landing_status().is_some_and(|s| s.phase == LandingPhase::Final);
        let h = v.truth().heli.pos_in_world_m.z - v.truth().platform.pos_in_world_m.z;
        let blowing = gust_until.is_some_and(|t| v.time_s() <= t);
        if !blowing && gusts == 0 && final_push && h < gust_at_h_m {
            v.world_mut().impose_gust(Vector3::new(gust_mps, 0.0, 0.0));
            gust_until = Some(v.time_s() + gust_s);
            gusts += 1;
        }
        if gust_until.is_some_and(|t| v.time_s() > t) {
            v.world_mut().impose_gust(Vector3::zeros());
        }
        if v.truth().contact.points_in_contact > 0 && !all_skids_on_board(&v) {
            touched_off_board = true;
            break;
        }
        if v.is_landed() || (!v.is_landing() && v.landing_end().is_some()) {
            break;
        }
    }
    assert!(gust_until.is_some(), "the final push was never reached");
    Flown {
        go_arounds: v.landing_status().map_or(0, |s| s.go_arounds.len()),
        touched_off_board,
        landed_on_board: v.is_landed() && all_skids_on_board(&v),
        end: v.landing_end().map(|e| e.kind),
    }
}

#[test]
fn a_gust_in_the_final_push_turns_the_landing_back_and_it_lands_on_the_board_after() {
    // Without the go-around this gust carries the helicopter over the edge: the test's gust is
    // one that matters.
    // (9 m/s: since the disturbance observer, the low level alone holds 8 m/s on the board.)
    let blind = fly(false, 9.0, 0.95, 2.5);
    assert!(blind.touched_off_board, "the gust should push a committed landing off: {blind:?}");

    let f = fly(true, 9.0, 0.95, 2.5);
    assert!(f.go_arounds >= 1, "{f:?}");
    assert!(!f.touched_off_board, "{f:?}");
    assert!(f.landed_on_board, "landed on the board once the gust had passed: {f:?}");
    assert_eq!(f.end, Some(LandingEndKind::Landed));
}

/// A gust that starts just above the decision height, or below it, once the landing has
/// committed: too late for a go-around to be decided on the drift, so the estimate must follow
/// the push (the vision fixes that see it are fused as a manoeuvre, `[ekf] vision_maneuver_*`)
/// and the hold must fight it. Without the manoeuvre the filter gates the fixes out, flies blind
/// on its prediction and the skids come down over the edge.
#[test]
fn a_gust_at_or_below_the_decision_height_is_held_against_and_the_skids_stay_on_the_board() {
    let blind = fly_with("[ekf]\nvision_maneuver_jerk_psd = 0.0\n", 5.0, 0.85, 2.5);
    assert!(blind.touched_off_board, "without the manoeuvre this gust should win: {blind:?}");
    for (gust_mps, at_m) in [(5.0, 0.85), (7.0, 0.85), (6.0, 0.75), (7.0, 0.7)] {
        let f = fly_with("", gust_mps, at_m, 2.5);
        assert!(!f.touched_off_board, "{gust_mps} m/s from {at_m} m: {f:?}");
        assert!(f.landed_on_board, "{gust_mps} m/s from {at_m} m: {f:?}");
    }
}
