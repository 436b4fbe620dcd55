//! The 3D view's geometry, built on the CPU each frame in the world frame: coloured triangles
//! (platform, helicopter, ghosts) and coloured line segments (grid, tracks, frustum, axes).
//!
//! Frames: world ENU z-up metres; the helicopter mesh is made in the body frame (FLU: x
//! forward, y left, z up, origin at the centre of mass) and placed by `world_from_body`
//! (Euler ZYX); the platform in the platform frame (board centre, z up) placed by the platform
//! position and heading; the camera frustum in OpenCV camera axes (x right, y down, z forward).
//!
//! Shading is baked into the vertex colours (a fixed light), so the GPU side is one flat shader.

use nalgebra::{Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::pattern::Pattern;

/// One vertex: world position and straight (non-premultiplied) sRGB colour with alpha.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    pub pos: [f32; 3],
    pub color: [f32; 4],
}

/// A rigid transform from a local frame to the world.
pub type Pose = nalgebra::Isometry3<f32>;

/// Everything to draw this frame.
#[derive(Debug, Default, Clone)]
pub struct Geometry {
    /// Opaque triangles, three vertices each.
    pub tris: Vec<Vertex>,
    /// Translucent triangles (ghosts, rotor disc), drawn after the opaque ones.
    pub translucent: Vec<Vertex>,
    /// Line segments, two vertices each.
    pub lines: Vec<Vertex>,
}

/// The direction light comes from (world frame), for the baked shading.
fn light() -> Vector3<f32> {
    Vector3::new(0.4, 0.3, 0.85).normalize()
}

fn shade(color: [f32; 4], normal: &Vector3<f32>) -> [f32; 4] {
    // Half ambient, half Lambert: faces turned away stay readable.
    let k = 0.55 + 0.45 * normal.dot(&light()).max(0.0);
    [color[0] * k, color[1] * k, color[2] * k, color[3]]
}

impl Geometry {
    pub fn clear(&mut self) {
        self.tris.clear();
        self.translucent.clear();
        self.lines.clear();
    }

    pub fn vertex_count(&self) -> usize {
        self.tris.len() + self.translucent.len() + self.lines.len()
    }

    fn tri_list(&mut self, translucent: bool) -> &mut Vec<Vertex> {
        if translucent { &mut self.translucent } else { &mut self.tris }
    }

    /// A triangle with a flat shade from its normal.
    pub fn triangle(&mut self, a: Point3<f32>, b: Point3<f32>, c: Point3<f32>, color: [f32; 4]) {
        let n = (b - a).cross(&(c - a));
        let n = if n.norm() > 0.0 { n.normalize() } else { Vector3::z() };
        let col = shade(color, &n);
        let list = self.tri_list(color[3] < 1.0);
        for p in [a, b, c] {
            list.push(Vertex { pos: [p.x, p.y, p.z], color: col });
        }
    }

    /// A quad `a b c d` (counter-clockwise seen from its front).
    pub fn quad(
        &mut self,
        a: Point3<f32>,
        b: Point3<f32>,
        c: Point3<f32>,
        d: Point3<f32>,
        color: [f32; 4],
    ) {
        self.triangle(a, b, c, color);
        self.triangle(a, c, d, color);
    }

    pub fn line(&mut self, a: [f32; 3], b: [f32; 3], color: [f32; 4]) {
        self.lines.push(Vertex { pos: a, color });
        self.lines.push(Vertex { pos: b, color });
    }

    /// A small three-axis cross of half-size `r` at `p`.
    pub fn cross(&mut self, p: [f32; 3], r: f32, color: [f32; 4]) {
        for k in 0..3 {
            let (mut a, mut b) = (p, p);
            a[k] -= r;
            b[k] += r;
            self.line(a, b, color);
        }
    }

    /// An arrow from `from` along `vector` (its length in metres), with a head of two short
    /// barbs beside its tip, sideways in the ground plane.
    pub fn arrow(&mut self, from: [f32; 3], vector: [f32; 3], color: [f32; 4]) {
        let to = [from[0] + vector[0], from[1] + vector[1], from[2] + vector[2]];
        self.line(from, to, color);
        let len = (vector[0].powi(2) + vector[1].powi(2) + vector[2].powi(2)).sqrt();
        if len <= f32::EPSILON {
            return;
        }
        let back = vector.map(|v| -v / len * (0.25 * len).min(0.4));
        // Sideways in the ground plane, or along x for a vertical arrow.
        let h = vector[0].hypot(vector[1]);
        let side =
            if h > f32::EPSILON { [-vector[1] / h, vector[0] / h, 0.0] } else { [1.0, 0.0, 0.0] };
        let w = 0.5 * (0.25 * len).min(0.4);
        for sign in [-1.0, 1.0] {
            let barb = std::array::from_fn(|i| to[i] + back[i] + sign * w * side[i]);
            self.line(to, barb, color);
        }
    }

    /// A polyline as segments.
    pub fn polyline(&mut self, pts: &[[f32; 3]], color: [f32; 4]) {
        for w in pts.windows(2) {
            self.line(w[0], w[1], color);
        }
    }

    /// An axis-aligned box in a local frame (`center`, full `size`), placed by `pose`.
    pub fn cuboid(&mut self, pose: &Pose, center: [f32; 3], size: [f32; 3], color: [f32; 4]) {
        let h = [size[0] / 2.0, size[1] / 2.0, size[2] / 2.0];
        let corner = |sx: f32, sy: f32, sz: f32| {
            pose * Point3::new(center[0] + sx * h[0], center[1] + sy * h[1], center[2] + sz * h[2])
        };
        let p = [
            corner(-1.0, -1.0, -1.0),
            corner(1.0, -1.0, -1.0),
            corner(1.0, 1.0, -1.0),
            corner(-1.0, 1.0, -1.0),
            corner(-1.0, -1.0, 1.0),
            corner(1.0, -1.0, 1.0),
            corner(1.0, 1.0, 1.0),
            corner(-1.0, 1.0, 1.0),
        ];
        // Faces wound counter-clockwise seen from outside.
        for [a, b, c, d] in
            [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [3, 0, 4, 7]]
        {
            self.quad(p[a], p[b], p[c], p[d], color);
        }
    }

    /// A flat disc of `radius` at height `z` of the local frame, facing up (and down).
    pub fn disc(&mut self, pose: &Pose, z: f32, radius: f32, segments: usize, color: [f32; 4]) {
        let c = pose * Point3::new(0.0, 0.0, z);
        let at = |i: usize| {
            let a = i as f32 / segments as f32 * std::f32::consts::TAU;
            pose * Point3::new(radius * a.cos(), radius * a.sin(), z)
        };
        for i in 0..segments {
            self.triangle(c, at(i), at(i + 1), color);
        }
    }

    /// The ground grid around `center` (snapped to whole metres so it does not swim).
    pub fn grid(&mut self, center: [f32; 2], half_extent_m: i32) {
        let (cx, cy) = (center[0].round() as i32, center[1].round() as i32);
        let e = half_extent_m;
        for i in -e..=e {
            let (x, y) = ((cx + i) as f32, (cy + i) as f32);
            let major = |v: i32| v % 10 == 0;
            let cxl = if major(cx + i) { [0.42, 0.45, 0.5, 1.0] } else { [0.27, 0.29, 0.32, 1.0] };
            let cyl = if major(cy + i) { [0.42, 0.45, 0.5, 1.0] } else { [0.27, 0.29, 0.32, 1.0] };
            self.line([x, (cy - e) as f32, 0.0], [x, (cy + e) as f32, 0.0], cxl);
            self.line([(cx - e) as f32, y, 0.0], [(cx + e) as f32, y, 0.0], cyl);
        }
        // World axes at the origin: east red, north green, up blue, a metre each.
        self.line([0.0, 0.0, 0.01], [1.0, 0.0, 0.01], [0.95, 0.3, 0.3, 1.0]);
        self.line([0.0, 0.0, 0.01], [0.0, 1.0, 0.01], [0.3, 0.9, 0.3, 1.0]);
        self.line([0.0, 0.0, 0.01], [0.0, 0.0, 1.0], [0.35, 0.5, 1.0, 1.0]);
    }

    /// The platform: the dark board with its white rectangles, at `pose` (platform frame to
    /// world). A ghost is drawn as outlines only.
    pub fn platform(&mut self, pose: &Pose, pattern: &Pattern, ghost: bool) {
        let [bw, bh] = pattern.board_size_m.map(|v| v as f32);
        if ghost {
            let color = [0.85, 0.85, 0.85, 0.9];
            let c = |x: f32, y: f32| {
                let p = pose * Point3::new(x, y, 0.01);
                [p.x, p.y, p.z]
            };
            let (hx, hy) = (bw / 2.0, bh / 2.0);
            self.polyline(&[c(-hx, -hy), c(hx, -hy), c(hx, hy), c(-hx, hy), c(-hx, -hy)], color);
            // The heading as an arrow along platform x.
            self.line(c(0.0, 0.0), c(hx, 0.0), color);
            return;
        }
        // The board's top surface sits at the platform position; a thin slab below it.
        self.cuboid(pose, [0.0, 0.0, -0.02], [bw, bh, 0.04], [0.08, 0.08, 0.1, 1.0]);
        for r in &pattern.rectangles {
            let [cx, cy] = r.center_m.map(|v| v as f32);
            let [w, h] = r.size_m.map(|v| v as f32);
            // Raised a few millimetres over the board so depth precision never mixes them.
            let z = 0.004;
            let p = |x: f32, y: f32| pose * Point3::new(cx + x, cy + y, z);
            self.quad(
                p(-w / 2.0, -h / 2.0),
                p(w / 2.0, -h / 2.0),
                p(w / 2.0, h / 2.0),
                p(-w / 2.0, h / 2.0),
                [0.95, 0.95, 0.95, 1.0],
            );
        }
        // A red mark on the board's +x edge shows the heading.
        self.cuboid(
            pose,
            [bw / 2.0 - 0.03, 0.0, 0.003],
            [0.06, 0.1, 0.006],
            [0.85, 0.15, 0.15, 1.0],
        );
    }

    /// The helicopter at `pose` (body to world): fuselage, tail boom and fin, skids with struts,
    /// and the rotor disc. A ghost is translucent grey.
    pub fn helicopter(&mut self, pose: &Pose, rotor_radius_m: f32, ghost: bool) {
        let (body, dark, disc) = if ghost {
            ([0.8, 0.8, 0.8, 0.35], [0.8, 0.8, 0.8, 0.35], [0.8, 0.8, 0.8, 0.15])
        } else {
            ([0.92, 0.72, 0.15, 1.0], [0.2, 0.2, 0.22, 1.0], [0.6, 0.65, 0.7, 0.35])
        };
        self.cuboid(pose, [0.05, 0.0, 0.02], [0.55, 0.2, 0.24], body);
        self.cuboid(pose, [-0.5, 0.0, 0.08], [0.6, 0.05, 0.05], body);
        self.cuboid(pose, [-0.78, 0.0, 0.16], [0.1, 0.02, 0.18], body);
        // The mast up to the hub.
        self.cuboid(pose, [0.0, 0.0, 0.19], [0.03, 0.03, 0.12], dark);
        for y in [-0.12f32, 0.12] {
            self.cuboid(pose, [0.0, y, -0.22], [0.42, 0.02, 0.02], dark);
            for x in [-0.1f32, 0.1] {
                self.cuboid(pose, [x, y * 0.8, -0.15], [0.015, 0.015, 0.14], dark);
            }
        }
        self.disc(pose, 0.25, rotor_radius_m, 32, disc);
    }

    /// A camera frustum `length_m` deep from `world_from_camera` (OpenCV axes), with
    /// half-angles from the horizontal field of view and the image aspect (width / height).
    pub fn frustum(
        &mut self,
        world_from_camera: &Pose,
        hfov_rad: f32,
        aspect: f32,
        length_m: f32,
        color: [f32; 4],
    ) {
        let tx = (hfov_rad / 2.0).tan() * length_m;
        let ty = tx / aspect.max(0.1);
        let o = world_from_camera * Point3::origin();
        let c = |x: f32, y: f32| world_from_camera * Point3::new(x, y, length_m);
        let corners = [c(-tx, -ty), c(tx, -ty), c(tx, ty), c(-tx, ty)];
        let arr = |p: Point3<f32>| [p.x, p.y, p.z];
        for (i, k) in corners.iter().enumerate() {
            self.line(arr(o), arr(*k), color);
            self.line(arr(*k), arr(corners[(i + 1) % 4]), color);
        }
        // A tick on the image's top edge (v decreasing) tells up from down.
        self.line(arr(c(0.0, -ty)), arr(c(0.0, -ty * 1.3)), color);
    }
}

/// A pose from a wire position and a wire quaternion `[w, x, y, z]`.
fn pose_of(pos: [f64; 3], wxyz: [f64; 4]) -> Pose {
    let [w, x, y, z] = wxyz.map(|v| v as f32);
    Pose::from_parts(
        Translation3::new(pos[0] as f32, pos[1] as f32, pos[2] as f32),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
    )
}

/// `world_from_body` from a position and Euler angles `[roll, pitch, yaw]` (ZYX, read as the
/// protocol defines them: [`protocol::msg::world_from_body_wxyz`]).
pub fn body_pose(pos: [f64; 3], euler_rad: [f64; 3]) -> Pose {
    pose_of(pos, protocol::msg::world_from_body_wxyz(euler_rad))
}

/// `world_from_platform` from the platform position and heading about world z.
pub fn platform_pose(pos: [f64; 3], heading_rad: f64) -> Pose {
    pose_of(pos, protocol::msg::world_from_platform_wxyz(heading_rad))
}

/// `world_from_camera` from a vision pose: `world_from_platform * platform_from_camera`.
pub fn camera_pose_from_vision(
    world_from_platform: &Pose,
    camera_in_platform_m: [f64; 3],
    wxyz: [f64; 4],
) -> Pose {
    world_from_platform * pose_of(camera_in_platform_m, wxyz)
}

/// `body_from_camera` from the vehicle's `welcome`: its camera's mount.
pub fn mount_pose(camera: &protocol::msg::CameraInfo) -> Pose {
    pose_of(camera.camera_in_body_m, camera.body_from_camera_wxyz)
}

/// `world_from_camera` for a camera looking straight down from the body origin with the
/// image's top towards the nose: camera z = body −z, camera x (right) = body −y, camera y
/// (down) = body −x. Used when neither a vision pose nor the vehicle's `welcome` says where the
/// camera is (an older vehicle).
pub fn downward_camera(world_from_body: &Pose) -> Pose {
    let m = nalgebra::Matrix3::new(0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    let body_from_camera =
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    world_from_body * Pose::from_parts(Translation3::identity(), body_from_camera)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn helicopter_mesh_sits_at_its_pose() {
        let mut g = Geometry::default();
        let pose = body_pose([10.0, 5.0, 3.0], [0.0, 0.0, 1.0]);
        g.helicopter(&pose, 0.67, false);
        assert!(!g.tris.is_empty() && !g.translucent.is_empty());
        assert_eq!(g.tris.len() % 3, 0);
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for v in g.tris.iter().chain(&g.translucent) {
            for k in 0..3 {
                lo[k] = lo[k].min(v.pos[k]);
                hi[k] = hi[k].max(v.pos[k]);
            }
        }
        assert!(lo[2] > 2.7 && hi[2] < 3.3, "{lo:?} {hi:?}");
        assert!((lo[0] + hi[0]) / 2.0 > 9.0 && (lo[0] + hi[0]) / 2.0 < 11.0);
    }

    /// The frustum of a connected vehicle is drawn from its `welcome`: the mount the default
    /// vehicle announces looks down with the nose at the image's top, as the guess for an older
    /// vehicle does, from where the configuration puts the camera.
    #[test]
    #[cfg(feature = "embedded")]
    fn the_announced_mount_is_the_configured_one() {
        let mut cfg = airside::config::AirsideConfig::defaults().unwrap();
        cfg.sim.camera_in_loop = true;
        let vehicle = airside::runtime::Vehicle::new(&cfg, 1);
        let info = airside::link::server::camera_info(&vehicle, &cfg).expect("a camera");
        let body = body_pose([0.0, 0.0, 5.0], [0.0, 0.0, 0.0]);
        let (cam, guess) = (body * mount_pose(&info), downward_camera(&body));
        let axis = |p: &Pose, v: Vector3<f32>| p * v;
        assert!(axis(&cam, Vector3::z()).dot(&axis(&guess, Vector3::z())) > 0.99);
        assert!(axis(&cam, -Vector3::y()).dot(&axis(&guess, -Vector3::y())) > 0.99);
        let at = cam * Point3::origin();
        let want = cfg.camera.mount_position_m;
        assert!(
            (at.x - want[0] as f32).abs() < 1e-5 && (at.z - (5.0 + want[2] as f32)).abs() < 1e-5
        );
        assert!(info.hfov_rad() > 0.3 && info.hfov_rad() < 2.5, "{}", info.hfov_rad());
    }

    #[test]
    fn downward_camera_looks_down_with_nose_up_in_image() {
        let pose = downward_camera(&body_pose([0.0, 0.0, 5.0], [0.0, 0.0, 0.0]));
        let ahead = pose * Point3::new(0.0, 0.0, 1.0);
        assert!((ahead.z - 4.0).abs() < 1e-5);
        // Image up (−y) points to the nose (+x body = +x world here).
        let up = pose * Point3::new(0.0, -1.0, 0.0) - pose * Point3::origin();
        assert!((up.x - 1.0).abs() < 1e-5);
    }
}
