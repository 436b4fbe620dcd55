//! Positions and attitudes as the wire writes them, and the one reading of them every side
//! uses: world ENU metres; Euler angles ZYX `[roll, pitch, yaw]` in radians, `world_from_body =
//! Rz(yaw) · Ry(pitch) · Rx(roll)` (positive pitch is nose down, positive roll banks right);
//! quaternions `[w, x, y, z]`; the platform frame is the board centre, z up, turned by the
//! platform heading about world z.
//!
//! Plain `f64` arithmetic, no linear-algebra crate: the protocol is what both ends link, and
//! each end turns these into its own types (nalgebra on both today).

/// A 3-vector `[x, y, z]`.
pub type Vec3 = [f64; 3];

/// A unit quaternion `[w, x, y, z]`.
pub type Wxyz = [f64; 4];

/// `world_from_body` for ZYX Euler angles `[roll, pitch, yaw]`: Rz(yaw) · Ry(pitch) · Rx(roll),
/// the same rotation as nalgebra's `UnitQuaternion::from_euler_angles(roll, pitch, yaw)`.
pub fn world_from_body_wxyz(euler_rad: Vec3) -> Wxyz {
    let [(sr, cr), (sp, cp), (sy, cy)] = euler_rad.map(|a| (a / 2.0).sin_cos());
    [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
}

/// `world_from_platform`'s rotation: the heading about world z.
pub fn world_from_platform_wxyz(heading_rad: f64) -> Wxyz {
    let (s, c) = (heading_rad / 2.0).sin_cos();
    [c, 0.0, 0.0, s]
}

/// A point in the platform frame, in the world: `platform_pos + Rz(heading) · p`.
pub fn platform_to_world(
    p_in_platform_m: Vec3,
    platform_pos_in_world_m: Vec3,
    heading_rad: f64,
) -> Vec3 {
    let (s, c) = heading_rad.sin_cos();
    let p = p_in_platform_m;
    [
        platform_pos_in_world_m[0] + c * p[0] - s * p[1],
        platform_pos_in_world_m[1] + s * p[0] + c * p[1],
        platform_pos_in_world_m[2] + p[2],
    ]
}

/// A world point in the platform frame: `Rz(heading)ᵀ · (p - platform_pos)`.
pub fn world_to_platform(
    p_in_world_m: Vec3,
    platform_pos_in_world_m: Vec3,
    heading_rad: f64,
) -> Vec3 {
    let (s, c) = heading_rad.sin_cos();
    let d: Vec3 = std::array::from_fn(|i| p_in_world_m[i] - platform_pos_in_world_m[i]);
    [c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]]
}

/// `v` turned by the unit quaternion `q`: `q · v · q*`.
pub fn rotate(q: Wxyz, v: Vec3) -> Vec3 {
    let [w, x, y, z] = q;
    let u = [x, y, z];
    let cross = |a: Vec3, b: Vec3| {
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    };
    let t = cross(u, v).map(|c| 2.0 * c);
    let ut = cross(u, t);
    std::array::from_fn(|i| v[i] + w * t[i] + ut[i])
}

/// The helicopter's position (the body origin) in the world from one vision pose
/// (`platform_from_camera`: the camera's position and rotation in the platform frame), the
/// platform pose it was taken against, and the camera's mount (`p_body = camera_in_body_m +
/// rotate(body_from_camera_wxyz, p_camera)`): `world_from_platform · platform_from_camera ·
/// body_from_camera⁻¹`, applied to the body origin.
pub fn body_in_world_from_vision(
    camera_in_platform_m: Vec3,
    platform_from_camera_wxyz: Wxyz,
    platform_pos_in_world_m: Vec3,
    platform_heading_rad: f64,
    camera_in_body_m: Vec3,
    body_from_camera_wxyz: Wxyz,
) -> Vec3 {
    let [w, x, y, z] = body_from_camera_wxyz;
    // The body origin in the camera frame: body_from_camera⁻¹ · 0 = -R_bcᵀ · t_bc.
    let in_camera = rotate([w, -x, -y, -z], camera_in_body_m.map(|v| -v));
    let turned = rotate(platform_from_camera_wxyz, in_camera);
    let in_platform: Vec3 = std::array::from_fn(|i| camera_in_platform_m[i] + turned[i]);
    platform_to_world(in_platform, platform_pos_in_world_m, platform_heading_rad)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec3, b: Vec3) -> bool {
        a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn euler_angles_read_as_the_conventions_say() {
        let half_pi = std::f64::consts::FRAC_PI_2;
        // Yaw turns the nose from east to north (counter-clockwise).
        assert!(close(
            rotate(world_from_body_wxyz([0.0, 0.0, half_pi]), [1.0, 0.0, 0.0]),
            [0.0, 1.0, 0.0]
        ));
        // Positive pitch puts the nose down.
        assert!(close(
            rotate(world_from_body_wxyz([0.0, half_pi, 0.0]), [1.0, 0.0, 0.0]),
            [0.0, 0.0, -1.0]
        ));
        // Positive roll banks right: the left side (body +y) goes up.
        assert!(close(
            rotate(world_from_body_wxyz([half_pi, 0.0, 0.0]), [0.0, 1.0, 0.0]),
            [0.0, 0.0, 1.0]
        ));
        // ZYX order: roll first, then pitch, then yaw (about the fixed world axes).
        let (r, p, y) = (0.3, -0.2, 2.5);
        let v = [0.4, -1.1, 0.7];
        let composed = rotate(
            world_from_body_wxyz([0.0, 0.0, y]),
            rotate(
                world_from_body_wxyz([0.0, p, 0.0]),
                rotate(world_from_body_wxyz([r, 0.0, 0.0]), v),
            ),
        );
        assert!(close(rotate(world_from_body_wxyz([r, p, y]), v), composed));
    }

    #[test]
    fn platform_frame_round_trips() {
        let (pos, heading) = ([10.0, 5.0, 0.5], std::f64::consts::FRAC_PI_2);
        let w = platform_to_world([1.0, 0.0, 3.0], pos, heading);
        assert!(close(w, [10.0, 6.0, 3.5]));
        assert!(close(world_to_platform(w, pos, heading), [1.0, 0.0, 3.0]));
        assert!(close(rotate(world_from_platform_wxyz(heading), [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]));
    }

    #[test]
    fn vision_gives_the_helicopter_through_the_mount() {
        // A level helicopter at yaw 0, 3 m above the centre of an unturned platform, its camera
        // 0.1 m forward and 0.2 m below the body origin looking straight down (camera x = body
        // -y, camera y = body -x, camera z = body -z: a half turn about (1, -1, 0) / √2).
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let body_from_camera = [0.0, h, -h, 0.0];
        let mount = [0.1, 0.0, -0.2];
        assert!(close(rotate(body_from_camera, [0.0, 0.0, 1.0]), [0.0, 0.0, -1.0]));
        assert!(close(rotate(body_from_camera, [1.0, 0.0, 0.0]), [0.0, -1.0, 0.0]));
        // The camera in the platform frame: the body's position plus the mount; its rotation
        // there is the mount's (world = platform = body axes here).
        let camera = [0.1, 0.0, 2.8];
        let heli = body_in_world_from_vision(
            camera,
            body_from_camera,
            [0.0; 3],
            0.0,
            mount,
            body_from_camera,
        );
        assert!(close(heli, [0.0, 0.0, 3.0]), "{heli:?}");
    }
}
