//! Positions and attitudes as the wire writes them: world ENU metres, Euler angles ZYX
//! `[roll, pitch, yaw]` in radians, quaternions `[w, x, y, z]`.

/// A 3-vector `[x, y, z]`.
pub type Vec3 = [f64; 3];
