//! Tests of the vision's closed-loop throttle.

use super::*;

#[test]
fn the_search_slows_down_while_it_keeps_failing() {
    let cfg = VisionLoopConfig { lost_search_frames: 3, lost_search_every: 5 };
    // The first three frames without a fix are all searched.
    assert!((0..3).all(|failed| cfg.search_now(failed, 0)));
    // Then one frame in five.
    let searched: Vec<bool> = (0..10).map(|since| cfg.search_now(3, since)).collect();
    assert_eq!(searched.iter().filter(|s| **s).count(), 6, "{searched:?}");
    assert!(!cfg.search_now(3, 0) && !cfg.search_now(40, 3) && cfg.search_now(40, 4));
    // Every frame when the slow-down is off.
    let every = VisionLoopConfig { lost_search_frames: 0, lost_search_every: 1 };
    assert!((0..10).all(|since| every.search_now(100, since)));
}
