//! The search before the first sighting: an expanding square flown around the prior platform
//! position, its legs growing by the spacing every second leg.
//!
//! Frames: the offset is horizontal, in the world frame (ENU: x east, y north), from the prior.

use nalgebra::Vector2;

/// Offset of an expanding-square search `t_s` seconds in, flown at `speed_mps` with legs growing
/// by `spacing_m` every second leg (a lawn-mower spiral around the prior).
pub(super) fn expanding_square(t_s: f64, spacing_m: f64, speed_mps: f64) -> Vector2<f64> {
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
