//! The timelines of a recording and the one way a failed log call is reported. No frames here.

/// Vehicle time, seconds (a duration timeline).
pub const SIM_TIME: &str = "sim_time";
/// The wall clock (a timestamp timeline).
pub const WALL_TIME: &str = "wall_time";

/// Logging only fails on serialisation of our own well-formed values; a recording must never
/// stop the flight, so such an error is reported once per kind on stderr and dropped.
pub(crate) fn ok(r: Result<(), re_sdk::RecordingStreamError>) {
    if let Err(e) = r {
        use std::sync::atomic::{AtomicBool, Ordering};
        static REPORTED: AtomicBool = AtomicBool::new(false);
        if !REPORTED.swap(true, Ordering::Relaxed) {
            eprintln!("recording: an entity was not logged: {e}");
        }
    }
}
