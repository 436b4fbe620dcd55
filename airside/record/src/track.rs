//! A bounded, decimated track of world positions (ENU metres), re-logged whole as a strip.
//!
//! Why not the station's `gcs::tracks`: those keep 30 minutes at the full 50 Hz with their times,
//! for the live view's zoom and its GPS-against-vision comparison; a Rerun strip is re-sent whole
//! each time it grows, so this one keeps at most [`TRACK_POINTS`], 0.1 s apart, and no times.

use std::collections::VecDeque;

/// Tracks keep at most this many points each (older ones drop out of the drawn strip).
pub const TRACK_POINTS: usize = 3000;
/// Track points closer in vehicle time than this are merged (one kept).
pub(crate) const TRACK_SPACING_S: f64 = 0.1;

/// A bounded, decimated track of world positions.
#[derive(Debug, Clone, Default)]
pub(crate) struct Track {
    pub(crate) points: VecDeque<[f32; 3]>,
    last_s: Option<f64>,
    pub(crate) dirty: bool,
}

impl Track {
    pub(crate) fn push(&mut self, time_s: f64, p: [f64; 3]) {
        if self.last_s.is_some_and(|t| time_s - t < TRACK_SPACING_S && time_s >= t) {
            return;
        }
        if !p.iter().all(|x| x.is_finite()) {
            return;
        }
        if self.points.len() == TRACK_POINTS {
            self.points.pop_front();
        }
        self.points.push_back(p.map(|x| x as f32));
        self.last_s = Some(time_s);
        self.dirty = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracks_decimate_and_stay_bounded() {
        let mut t = Track::default();
        for k in 0..(TRACK_POINTS * 20) {
            t.push(k as f64 * 0.02, [k as f64, 0.0, 1.0]);
        }
        assert_eq!(t.points.len(), TRACK_POINTS);
        // 0.02 s apart, one kept per 0.1 s: every fifth (sixth where rounding falls short).
        let a = t.points[0][0];
        let b = t.points[1][0];
        assert!((5.0..=6.0).contains(&(b - a)), "{a} {b}");
    }

    #[test]
    fn non_finite_points_are_dropped() {
        let mut t = Track::default();
        t.push(0.0, [f64::NAN, 0.0, 0.0]);
        assert!(t.points.is_empty());
    }
}
