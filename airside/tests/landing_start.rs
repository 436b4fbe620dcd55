//! A landing needs something to land on, and a landing that ends without landing says why
//! (issue 17: a Land with no platform prior and no vision fix was accepted and searched around
//! a placeholder at the origin).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use airside::config::AirsideConfig;
use airside::runtime::{CommandError, LandingEndKind, Vehicle};
use nalgebra::Vector3;

/// The EKF without the camera: nothing but a prior can place the platform.
fn blind(give_up_s: f64) -> Vehicle {
    let overlay =
        format!("[sim]\ncamera_in_loop = false\n[landing]\nsearch_give_up_s = {give_up_s}\n");
    let cfg = AirsideConfig::from_overlay_str(Some(("test", &overlay))).unwrap();
    Vehicle::new(&cfg, 4)
}

#[test]
fn a_landing_without_a_platform_is_refused_and_a_give_up_says_why() {
    let mut v = blind(2.0);
    v.run_for(2.0);
    assert!(!v.platform_known());
    assert_eq!(v.land(), Err(CommandError::NoPlatform));
    assert!(!v.is_landing());
    assert!(v.landing_end().is_none());
    // A prior far from the board: the landing starts, finds nothing and gives up.
    v.set_platform_prior(Vector3::new(40.0, 40.0, 0.0), 0.0).unwrap();
    assert!(v.platform_known());
    v.land().unwrap();
    assert!(v.is_landing());
    v.run_for(4.0);
    assert!(!v.is_landing(), "gave up after 2 s of searching");
    let end = v.landing_end().unwrap();
    assert_eq!(end.kind, LandingEndKind::GaveUp);
    assert!(end.reason.contains("not found within 2 s"), "{}", end.reason);
}

#[test]
fn an_abort_ends_the_landing_with_its_reason() {
    let mut v = blind(90.0);
    v.run_for(2.0);
    assert_eq!(v.abort(), Err(CommandError::NotLanding));
    v.set_platform_prior(Vector3::new(12.0, 6.0, 0.0), 0.5).unwrap();
    v.land().unwrap();
    v.run_for(1.0);
    v.abort().unwrap();
    let end = v.landing_end().unwrap();
    assert_eq!(end.kind, LandingEndKind::Aborted);
    assert!(!v.is_landing());
}
