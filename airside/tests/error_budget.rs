//! The touchdown error budget of a landing report (issue 15): its parts add up to the error
//! they explain, and each part is what its name says.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use airside::campaign::{Profile, draw_run};
use airside::config::AirsideConfig;
use airside::mission::{Outcome, run_landing};

fn land(overlay: &str, seed: u64) -> airside::mission::LandingReport {
    let base = AirsideConfig::from_overlay_str(Some(("test", overlay))).unwrap();
    let (run, _) = draw_run(&base, Profile::Default, seed, 0.0);
    run_landing(&run, |_, _| {})
}

#[test]
fn the_budget_adds_up_to_the_touchdown_error() {
    let r = land("", 1001);
    assert_eq!(r.outcome, Outcome::Landed, "{r:?}");
    let b = r.budget;
    for (name, x) in [
        ("final_start", b.final_start_m),
        ("contact", b.contact_m),
        ("estimate", b.estimate_error_m),
        ("reference", b.reference_offset_m),
        ("tracking", b.tracking_m),
        ("slide", b.slide_m),
    ] {
        assert!(x.is_finite() && x >= 0.0, "{name}: {x} in {b:?}");
    }
    // The true offset is reference + tracking - estimate error, as vectors: its length is
    // within the sum of theirs, and the rest position within the slide of the contact.
    assert!(
        b.contact_m <= b.reference_offset_m + b.tracking_m + b.estimate_error_m + 1e-9,
        "{b:?}"
    );
    assert!((r.error_m - b.contact_m).abs() <= b.slide_m + 1e-9, "{r:?}");
    // The final push starts within Algorithm 2's last threshold of the estimated centre.
    assert!(b.final_start_m < 0.2 + b.estimate_error_m + 0.2, "{b:?}");
    // The EKF's relative estimate is good to centimetres near the board, not to micrometres.
    assert!(b.estimate_error_m > 1e-4 && b.estimate_error_m < 0.3, "{b:?}");
}

#[test]
fn flown_on_the_truth_the_estimate_has_no_share() {
    let r = land("[sim]\nestimator = \"truth\"\n", 1001);
    assert_eq!(r.outcome, Outcome::Landed, "{r:?}");
    let b = r.budget;
    assert!(b.estimate_error_m < 1e-9, "{b:?}");
    // With no estimate error the offset is reference + tracking exactly: within their sum, and
    // at least their difference.
    assert!(b.contact_m <= b.reference_offset_m + b.tracking_m + 1e-9, "{b:?}");
    assert!(b.contact_m >= (b.reference_offset_m - b.tracking_m).abs() - 1e-9, "{b:?}");
}
