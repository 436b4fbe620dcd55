//! The ground effect's model: how much more thrust the rotor gives near a surface. The
//! take-off's feed-forward takes out what it saves; the simulated world (`airside::sim`) flies
//! the same formula.
//!
//! Frames: heights along world z, from the surface under the rotor.

/// Cheeseman-Bennett ground effect: T_IGE / T_OGE = 1 / (1 - (R / 4z)²), with the height
/// clamped to `min_height_over_radius · R` where the formula stops holding.
#[inline]
pub fn ground_effect_ratio(
    rotor_height_m: f64,
    rotor_radius_m: f64,
    min_height_over_radius: f64,
) -> f64 {
    let z = rotor_height_m.max(min_height_over_radius * rotor_radius_m);
    let r = rotor_radius_m / (4.0 * z);
    1.0 / (1.0 - r * r)
}
