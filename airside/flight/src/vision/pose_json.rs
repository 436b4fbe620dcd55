//! The pose as the commands' JSON writes it (`airside vision`, `airside render`): the rotation
//! by rows and the translation, checked to be a rotation when read.
//!
//! Frames: `platform_from_camera` (`p_platform = R p_camera + t`, metres).

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// The pose as the commands' JSON writes it: `R_platform_camera` (rows) and `t_platform_camera`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseJson {
    #[serde(rename = "t_platform_camera")]
    pub t_platform_camera: [f64; 3],
    #[serde(rename = "R_platform_camera")]
    pub r_platform_camera: [[f64; 3]; 3],
}

impl PoseJson {
    pub fn from_isometry(p: &Isometry3<f64>) -> Self {
        let r = p.rotation.to_rotation_matrix().into_inner();
        let t = p.translation.vector;
        Self {
            t_platform_camera: [t.x, t.y, t.z],
            r_platform_camera: [
                [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
                [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
                [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
            ],
        }
    }

    /// The pose; the rotation must be orthonormal with determinant +1 (to 1e-3) and every value
    /// finite.
    pub fn to_isometry(&self) -> Result<Isometry3<f64>, String> {
        let r = &self.r_platform_camera;
        let m = Matrix3::new(
            r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
        );
        let t = Vector3::from(self.t_platform_camera);
        if !(m.iter().all(|v| v.is_finite()) && t.iter().all(|v| v.is_finite())) {
            return Err("every value of the pose must be finite".into());
        }
        let err = (m.transpose() * m - Matrix3::identity()).abs().max();
        if err > 1e-3 || m.determinant() < 0.0 {
            return Err(format!(
                "R_platform_camera is not a rotation (|RᵀR - I| = {err:.2e}, det = {:.3})",
                m.determinant()
            ));
        }
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&m));
        Ok(Isometry3::from_parts(Translation3::from(t), rot))
    }
}
