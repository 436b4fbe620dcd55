//! Frame and angle helpers shared by every module.
//!
//! Conventions: world ENU, body FLU, Euler ZYX. `world_from_body` maps a vector in body axes to
//! world axes: `v_world = world_from_body * v_body`. A heading (yaw) is measured counter-clockwise
//! from world x (east) about world z, in radians; the compass reports this same angle.

use nalgebra::{Rotation3, UnitQuaternion, Vector2, Vector3};

/// Wraps an angle to (-π, π].
pub fn wrap_pi(angle_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut a = angle_rad % two_pi;
    if a <= -std::f64::consts::PI {
        a += two_pi;
    } else if a > std::f64::consts::PI {
        a -= two_pi;
    }
    a
}

/// `world_from_body` for ZYX Euler angles: R = Rz(yaw) · Ry(pitch) · Rx(roll).
pub fn world_from_body_euler(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(roll_rad, pitch_rad, yaw_rad)
}

/// ZYX Euler angles `[roll, pitch, yaw]` of `world_from_body`.
pub fn euler_of(world_from_body: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (r, p, y) = world_from_body.euler_angles();
    Vector3::new(r, p, y)
}

/// Rotation about world z by `yaw_rad`.
pub fn rot_z(yaw_rad: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), yaw_rad)
}

/// A horizontal world vector expressed in the heading frame (x along the heading, y to its left).
pub fn world_to_heading(v_world: Vector2<f64>, yaw_rad: f64) -> Vector2<f64> {
    let (s, c) = yaw_rad.sin_cos();
    Vector2::new(c * v_world.x + s * v_world.y, -s * v_world.x + c * v_world.y)
}

/// Tilt of the body z axis from world z, radians.
pub fn tilt_of(world_from_body: &UnitQuaternion<f64>) -> f64 {
    let z = world_from_body * Vector3::z();
    z.z.clamp(-1.0, 1.0).acos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_keeps_range() {
        for k in -20..20 {
            let a = f64::from(k) * 0.77;
            let w = wrap_pi(a);
            assert!(w > -std::f64::consts::PI && w <= std::f64::consts::PI);
            // The same angle: the difference is a whole number of turns.
            let turns = (a - w) / std::f64::consts::TAU;
            assert!((turns - turns.round()).abs() < 1e-9, "{a} wrapped to {w}");
        }
    }

    #[test]
    fn positive_pitch_tilts_thrust_forward_positive_roll_to_the_right() {
        let q = world_from_body_euler(0.0, 0.2, 0.0);
        assert!((q * Vector3::z()).x > 0.1);
        let q = world_from_body_euler(0.2, 0.0, 0.0);
        assert!((q * Vector3::z()).y < -0.1);
        let e = euler_of(&world_from_body_euler(0.1, -0.2, 2.5));
        assert!((e - Vector3::new(0.1, -0.2, 2.5)).norm() < 1e-12);
    }

    #[test]
    fn heading_frame() {
        let v = world_to_heading(Vector2::new(0.0, 1.0), std::f64::consts::FRAC_PI_2);
        assert!((v - Vector2::new(1.0, 0.0)).norm() < 1e-12);
    }
}
