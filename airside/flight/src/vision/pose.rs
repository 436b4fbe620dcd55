//! The 6-DOF pose from corner correspondences: a homography start, Levenberg-Marquardt on the
//! reprojection error (pixels, distortion included), corners that do not fit dropped, and the
//! covariance `σ² (JᵀJ)⁻¹`.
//!
//! Frames: the unknown is `platform_from_camera` (`p_platform = R p_camera + t`, camera in OpenCV
//! axes). Its perturbation is the [`crate::measure::VisionFix`] convention: `[δt; δθ]` in
//! platform axes with `t_true = t + δt`, `R_true = exp([δθ]×) · R`. Pattern points are in the
//! platform frame (board top, z = 0); pixels are distorted image coordinates.

use nalgebra::{
    Isometry3, Matrix3, Matrix6, Point2, Point3, Rotation3, SMatrix, SVector, Translation3,
    UnitQuaternion, Vector3, Vector6,
};

use super::camera_model::CameraModel;

/// One pattern point and where it was seen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correspondence {
    pub pattern_m: Point3<f64>,
    pub pixel: Point2<f64>,
}

/// Tuning of the solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseParams {
    /// A corner further than this from its reprojection (and than `outlier_sigmas` robust
    /// standard deviations) is dropped.
    pub outlier_px: f64,
    pub outlier_sigmas: f64,
    /// Lower bound of the pixel noise used for the covariance.
    pub sigma_floor_px: f64,
    pub max_iterations: usize,
}

impl Default for PoseParams {
    fn default() -> Self {
        Self { outlier_px: 1.5, outlier_sigmas: 4.0, sigma_floor_px: 0.1, max_iterations: 30 }
    }
}

/// A solved pose.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseSolution {
    pub platform_from_camera: Isometry3<f64>,
    /// Covariance of `[δt; δθ]` (VisionFix convention).
    pub covariance: Matrix6<f64>,
    /// Which correspondences were kept.
    pub inliers: Vec<bool>,
    pub rms_px: f64,
}

/// Homography `dst ~ H src` by the normalised DLT; `None` if degenerate.
pub fn homography(src: &[Point2<f64>], dst: &[Point2<f64>]) -> Option<Matrix3<f64>> {
    if src.len() < 4 || src.len() != dst.len() {
        return None;
    }
    let ts = normaliser(src)?;
    let td = normaliser(dst)?;
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for (s, d) in src.iter().zip(dst) {
        let a = ts * Vector3::new(s.x, s.y, 1.0);
        let b = td * Vector3::new(d.x, d.y, 1.0);
        let (x, y) = (a.x / a.z, a.y / a.z);
        let (u, v) = (b.x / b.z, b.y / b.z);
        let r1 =
            SVector::<f64, 9>::from_column_slice(&[-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u]);
        let r2 =
            SVector::<f64, 9>::from_column_slice(&[0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v]);
        ata += r1 * r1.transpose() + r2 * r2.transpose();
    }
    let h = smallest_eigenvector(&ata)?;
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let h = td.try_inverse()? * hn * ts;
    if !h.iter().all(|v| v.is_finite()) || h.norm() < 1e-12 {
        return None;
    }
    Some(h / h.norm())
}

/// The unit eigenvector of the smallest eigenvalue of a positive semi-definite matrix, by inverse
/// iteration: the homography's normal matrix has one eigenvalue far below the others (zero for
/// exact correspondences), so a few solves converge to machine precision, at a fraction of a
/// full eigen-decomposition's cost (this runs for every hypothesis of the search). Falls back to
/// the decomposition if the shifted matrix cannot be factored.
fn smallest_eigenvector(m: &SMatrix<f64, 9, 9>) -> Option<SVector<f64, 9>> {
    // A shift far below the working eigenvalues keeps the factorisation regular when the
    // smallest one is zero, and changes no eigenvector.
    let shift = 1e-12 * m.trace().max(f64::MIN_POSITIVE);
    let lu = (m + SMatrix::<f64, 9, 9>::identity() * shift).lu();
    let mut v = SVector::<f64, 9>::repeat(1.0 / 3.0);
    let mut converged = false;
    for _ in 0..6 {
        let Some(next) = lu.solve(&v) else { break };
        let norm = next.norm();
        if !(norm.is_finite() && norm > 0.0) {
            break;
        }
        let next = next / norm;
        // The sign is free: compare up to it.
        let change = (next - v).norm().min((next + v).norm());
        v = next;
        if change < 1e-14 {
            converged = true;
            break;
        }
    }
    if converged {
        return Some(v);
    }
    let eig = m.symmetric_eigen();
    let imin = (0..9).min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))?;
    Some(eig.eigenvectors.column(imin).into_owned())
}

/// Hartley's normalisation: centroid to the origin, mean distance √2.
fn normaliser(p: &[Point2<f64>]) -> Option<Matrix3<f64>> {
    let n = p.len() as f64;
    let c = p.iter().fold(Vector3::zeros(), |a, q| a + Vector3::new(q.x, q.y, 0.0)) / n;
    let d = p.iter().map(|q| (q.x - c.x).hypot(q.y - c.y)).sum::<f64>() / n;
    if !(d.is_finite() && d > 1e-12) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / d;
    Some(Matrix3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0))
}

/// Applies a homography to a point.
pub fn apply(h: &Matrix3<f64>, p: &Point2<f64>) -> Option<Point2<f64>> {
    let q = h * Vector3::new(p.x, p.y, 1.0);
    if q.z.abs() < 1e-12 {
        return None;
    }
    Some(Point2::new(q.x / q.z, q.y / q.z))
}

/// The pose of a homography from board (x, y) metres to normalised image coordinates, with how
/// well it fits a rigid pose: the ratio of the two column norms (1 for a true view) and the
/// cosine between them (0 for a true view).
pub fn pose_from_homography(h: &Matrix3<f64>) -> Option<(Isometry3<f64>, f64, f64)> {
    let h1 = h.column(0).into_owned();
    let h2 = h.column(1).into_owned();
    let h3 = h.column(2).into_owned();
    let (n1, n2) = (h1.norm(), h2.norm());
    if n1 < 1e-12 || n2 < 1e-12 {
        return None;
    }
    let mut s = 2.0 / (n1 + n2);
    if h3.z * s < 0.0 {
        s = -s;
    }
    let r1 = h1 * s;
    let r2 = h2 * s;
    let t = h3 * s;
    let r3 = r1.cross(&r2);
    let m = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        let mut u2 = u;
        u2.column_mut(2).neg_mut();
        r = u2 * vt;
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let camera_from_platform = Isometry3::from_parts(Translation3::from(t), rot);
    let ratio = n1 / n2;
    let cos = h1.dot(&h2) / (n1 * n2);
    Some((camera_from_platform.inverse(), ratio, cos))
}

/// The pose from ≥ 4 correspondences by a homography on the board plane.
pub fn initial_pose(cam: &CameraModel, corr: &[Correspondence]) -> Option<Isometry3<f64>> {
    let src: Vec<Point2<f64>> =
        corr.iter().map(|c| Point2::new(c.pattern_m.x, c.pattern_m.y)).collect();
    let dst: Vec<Point2<f64>> = corr.iter().map(|c| cam.pixel_to_normalised(&c.pixel)).collect();
    let h = homography(&src, &dst)?;
    pose_from_homography(&h).map(|(p, _, _)| p)
}

/// Residual (measured − predicted) and its Jacobian with respect to `[δt; δθ]` of the predicted
/// pixel, for one correspondence.
fn residual_and_jacobian(
    cam: &CameraModel,
    pose: &Isometry3<f64>,
    c: &Correspondence,
) -> Option<(nalgebra::Vector2<f64>, SMatrix<f64, 2, 6>)> {
    let r_t = pose.rotation.to_rotation_matrix().matrix().transpose();
    let d = c.pattern_m.coords - pose.translation.vector;
    let p_cam = r_t * d;
    let (uv, jp) = cam.project_with_jacobian(&p_cam)?;
    let mut dp = SMatrix::<f64, 3, 6>::zeros();
    dp.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-r_t));
    dp.fixed_view_mut::<3, 3>(0, 3).copy_from(&(r_t * d.cross_matrix()));
    Some((c.pixel - uv, jp * dp))
}

/// Reprojection residual norms, pixels (`None` for a point behind the camera).
pub fn residuals(
    cam: &CameraModel,
    pose: &Isometry3<f64>,
    corr: &[Correspondence],
) -> Vec<Option<f64>> {
    corr.iter()
        .map(|c| {
            let p = pose.inverse_transform_point(&c.pattern_m);
            cam.project(&p.coords).map(|uv| (c.pixel - uv).norm())
        })
        .collect()
}

fn perturb(pose: &Isometry3<f64>, delta: &Vector6<f64>) -> Isometry3<f64> {
    let dt = Vector3::new(delta[0], delta[1], delta[2]);
    let dth = Vector3::new(delta[3], delta[4], delta[5]);
    let rot = UnitQuaternion::from_scaled_axis(dth) * pose.rotation;
    Isometry3::from_parts(Translation3::from(pose.translation.vector + dt), rot)
}

/// Sum of squared residuals, normal matrix and gradient over the active correspondences.
fn normal_equations(
    cam: &CameraModel,
    pose: &Isometry3<f64>,
    corr: &[Correspondence],
    active: &[bool],
) -> Option<(f64, Matrix6<f64>, Vector6<f64>)> {
    let mut rss = 0.0;
    let mut jtj = Matrix6::zeros();
    let mut jtr = Vector6::zeros();
    for (c, _) in corr.iter().zip(active).filter(|(_, a)| **a) {
        let (r, j) = residual_and_jacobian(cam, pose, c)?;
        rss += r.norm_squared();
        jtj += j.transpose() * j;
        jtr += j.transpose() * r;
    }
    Some((rss, jtj, jtr))
}

/// Levenberg-Marquardt from `start` over the active correspondences: the pose and its sum of
/// squared residuals.
pub fn refine(
    cam: &CameraModel,
    corr: &[Correspondence],
    active: &[bool],
    start: &Isometry3<f64>,
    max_iterations: usize,
) -> Option<(Isometry3<f64>, f64)> {
    let mut pose = *start;
    let (mut rss, mut jtj, mut jtr) = normal_equations(cam, &pose, corr, active)?;
    let mut lambda = 1e-3;
    for _ in 0..max_iterations {
        let mut a = jtj;
        for i in 0..6 {
            a[(i, i)] += lambda * jtj[(i, i)].max(1e-9);
        }
        let Some(delta) = a.cholesky().map(|ch| ch.solve(&jtr)) else {
            lambda *= 10.0;
            continue;
        };
        let cand = perturb(&pose, &delta);
        match normal_equations(cam, &cand, corr, active) {
            Some((r2, j2, g2)) if r2 <= rss => {
                let small = delta.norm() < 1e-10 || (rss - r2) < 1e-12 * rss.max(1e-12);
                pose = cand;
                rss = r2;
                jtj = j2;
                jtr = g2;
                lambda = (lambda * 0.3).max(1e-9);
                if small {
                    break;
                }
            }
            _ => {
                lambda *= 10.0;
                if lambda > 1e8 {
                    break;
                }
            }
        }
    }
    Some((pose, rss))
}

/// A robust start: the pose of every rectangle alone (consecutive groups of four
/// correspondences are one rectangle's corners), the one most other corners agree with, and the
/// corners that agree. With fewer than two rectangles, the homography of all.
fn consensus_start(
    cam: &CameraModel,
    corr: &[Correspondence],
    params: &PoseParams,
) -> Option<(Isometry3<f64>, Vec<bool>)> {
    let all = vec![true; corr.len()];
    if corr.len() < 8 || !corr.len().is_multiple_of(4) {
        return Some((initial_pose(cam, corr)?, all));
    }
    let agree_px = 2.0 * params.outlier_px;
    let mut best: Option<(usize, f64, Isometry3<f64>)> = None;
    for group in corr.chunks_exact(4) {
        let Some(p) = initial_pose(cam, group) else {
            continue;
        };
        let res = residuals(cam, &p, corr);
        let agree = res.iter().filter(|r| r.is_some_and(|r| r <= agree_px)).count();
        let spread: f64 = res.iter().flatten().filter(|r| **r <= agree_px).sum();
        if best.as_ref().is_none_or(|(n, s, _)| agree > *n || (agree == *n && spread < *s)) {
            best = Some((agree, spread, p));
        }
    }
    let Some((_, _, p)) = best else {
        return Some((initial_pose(cam, corr)?, all));
    };
    // Refine on the agreeing corners, then keep those within the outlier distance.
    let res = residuals(cam, &p, corr);
    let active: Vec<bool> = res.iter().map(|r| r.is_some_and(|r| r <= agree_px)).collect();
    if active.iter().filter(|a| **a).count() < 4 {
        return Some((initial_pose(cam, corr)?, all));
    }
    let (p, _) = refine(cam, corr, &active, &p, params.max_iterations)?;
    let res = residuals(cam, &p, corr);
    let active = res.iter().map(|r| r.is_some_and(|r| r <= agree_px)).collect();
    Some((p, active))
}

/// The full solve: a robust start (or `start`), LM, outliers dropped one by one, covariance.
/// `None` with fewer than `min_corners` corners left or a degenerate geometry.
pub fn solve(
    cam: &CameraModel,
    corr: &[Correspondence],
    start: Option<&Isometry3<f64>>,
    min_corners: usize,
    params: &PoseParams,
) -> Option<PoseSolution> {
    let min_corners = min_corners.max(4);
    if corr.len() < min_corners {
        return None;
    }
    let (initial, mut active) = match start {
        Some(p) => (*p, vec![true; corr.len()]),
        None => consensus_start(cam, corr, params)?,
    };
    if active.iter().filter(|a| **a).count() < min_corners {
        return None;
    }
    let (mut pose, mut rss) = refine(cam, corr, &active, &initial, params.max_iterations)?;
    // Take back the corners the start left out that fit the refined pose.
    let res = residuals(cam, &pose, corr);
    let mut changed = false;
    for (a, r) in active.iter_mut().zip(&res) {
        if !*a && r.is_some_and(|r| r <= params.outlier_px) {
            *a = true;
            changed = true;
        }
    }
    if changed {
        (pose, rss) = refine(cam, corr, &active, &pose, params.max_iterations)?;
    }
    loop {
        let res = residuals(cam, &pose, corr);
        let mut norms: Vec<f64> =
            res.iter().zip(&active).filter(|(_, a)| **a).filter_map(|(r, _)| *r).collect();
        norms.sort_by(f64::total_cmp);
        let median = norms.get(norms.len() / 2).copied().unwrap_or(0.0);
        // The median of a 2-D Gaussian residual's norm is about 1.18 σ.
        let limit = params.outlier_px.max(params.outlier_sigmas * median / 1.18);
        let worst = res
            .iter()
            .enumerate()
            .filter(|(i, _)| active[*i])
            .map(|(i, r)| (i, r.unwrap_or(f64::INFINITY)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        match worst {
            Some((i, r)) if r > limit => {
                active[i] = false;
                if active.iter().filter(|a| **a).count() < min_corners {
                    return None;
                }
                let (p, r2) = refine(cam, corr, &active, &pose, params.max_iterations)?;
                pose = p;
                rss = r2;
            }
            _ => break,
        }
    }
    let n = active.iter().filter(|a| **a).count();
    let (_, jtj, _) = normal_equations(cam, &pose, corr, &active)?;
    let dof = (2 * n).saturating_sub(6).max(1) as f64;
    let sigma2 = (rss / dof).max(params.sigma_floor_px * params.sigma_floor_px);
    let inv = jtj.try_inverse()?;
    let mut cov = inv * sigma2;
    cov = 0.5 * (cov + cov.transpose());
    if !cov.iter().all(|v| v.is_finite()) || (0..6).any(|i| cov[(i, i)] <= 0.0) {
        return None;
    }
    Some(PoseSolution {
        platform_from_camera: pose,
        covariance: cov,
        inliers: active,
        rms_px: (rss / n as f64).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn look_down(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
        // Camera x = platform -y rotated by yaw, optical axis down.
        let base = Rotation3::from_matrix_unchecked(Matrix3::new(
            0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0,
        ));
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw) * base;
        Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_rotation_matrix(&r))
    }

    fn grid() -> Vec<Point3<f64>> {
        let mut v = Vec::new();
        for i in 0..5 {
            for j in 0..4 {
                v.push(Point3::new(0.2 * f64::from(i) - 0.4, 0.25 * f64::from(j) - 0.35, 0.0));
            }
        }
        v
    }

    #[test]
    fn exact_points_give_the_pose_and_an_outlier_is_dropped() {
        let cam = CameraModel::default_camera().unwrap();
        let truth =
            look_down(0.3, -0.2, 3.0, 0.7) * UnitQuaternion::from_euler_angles(0.1, -0.15, 0.05);
        let mut corr: Vec<Correspondence> = grid()
            .into_iter()
            .filter_map(|p| {
                let uv = cam.project(&truth.inverse_transform_point(&p).coords)?;
                Some(Correspondence { pattern_m: p, pixel: uv })
            })
            .collect();
        assert_eq!(corr.len(), 20);
        corr[5].pixel.x += 6.0;
        let s = solve(&cam, &corr, None, 4, &PoseParams::default()).unwrap();
        assert!(!s.inliers[5]);
        assert_eq!(s.inliers.iter().filter(|a| **a).count(), 19);
        let e = s.platform_from_camera.inverse() * truth;
        assert!(e.translation.vector.norm() < 1e-6, "{e}");
        assert!(e.rotation.angle() < 1e-6);
        assert!(s.rms_px < 1e-6);
        // Covariance at the floor σ is symmetric positive definite.
        assert!(s.covariance.cholesky().is_some());
    }

    #[test]
    fn inverse_iteration_finds_the_decomposition_s_smallest_eigenvector() {
        let mut rng = crate::testkit::TestRng::new(9);
        // Homography-like normal matrices: well separated smallest eigenvalue, exactly zero, and
        // a near-degenerate pair (where the iteration hands over to the decomposition).
        for smallest in [1e-3, 0.0, 0.9] {
            let q = SMatrix::<f64, 9, 9>::from_fn(|_, _| rng.uniform() - 0.5).qr().q();
            let mut d = SVector::<f64, 9>::from_fn(|i, _| 1.0 + i as f64);
            d[4] = smallest;
            let m = q * SMatrix::from_diagonal(&d) * q.transpose();
            let v = smallest_eigenvector(&m).unwrap();
            let want = q.column(4);
            let err = (v - want).norm().min((v + want).norm());
            assert!(err < 1e-9, "smallest {smallest}: {err}");
        }
    }

    #[test]
    fn covariance_matches_monte_carlo_spread() {
        let cam = CameraModel::default_camera().unwrap();
        let truth = look_down(0.1, 0.1, 2.0, 0.3);
        let mut rng = crate::testkit::TestRng::new(3);
        let mut errs = Vec::new();
        let mut predicted = Matrix6::zeros();
        for _ in 0..200 {
            let corr: Vec<Correspondence> = grid()
                .into_iter()
                .map(|p| {
                    let uv = cam.project(&truth.inverse_transform_point(&p).coords).unwrap();
                    let n = nalgebra::Vector2::new(rng.normal(0.5), rng.normal(0.5));
                    Correspondence { pattern_m: p, pixel: uv + n }
                })
                .collect();
            let s =
                solve(&cam, &corr, None, 4, &PoseParams { outlier_px: 10.0, ..Default::default() })
                    .unwrap();
            let dt = truth.translation.vector - s.platform_from_camera.translation.vector;
            let dth = (truth.rotation * s.platform_from_camera.rotation.inverse()).scaled_axis();
            errs.push(Vector6::new(dt.x, dt.y, dt.z, dth.x, dth.y, dth.z));
            predicted += s.covariance / 200.0;
        }
        let emp = errs.iter().fold(Matrix6::zeros(), |a, e| a + e * e.transpose()) / 200.0;
        for i in 0..6 {
            let ratio = emp[(i, i)] / predicted[(i, i)];
            assert!((0.6..1.6).contains(&ratio), "axis {i}: empirical/predicted {ratio}");
        }
    }
}
