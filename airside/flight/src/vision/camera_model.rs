//! The camera's intrinsics (`assets/camera.toml`): a pinhole with OpenCV's radial distortion.
//!
//! Frames: camera = OpenCV axes (x right, y down, z along the optical axis), metres; image pixels
//! (u right, v down) with integer coordinates at pixel centres. Normalised coordinates are
//! `(x/z, y/z)` before distortion; distortion scales them by `1 + k1 r² + k2 r⁴`.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix2x3, Point2, Vector3};
use serde::Deserialize;

use crate::config::place::{self, LineCol};

/// The default camera, compiled in so the binary runs from anywhere.
pub const DEFAULT_TOML: &str = include_str!("../../../../assets/camera.toml");

/// What can be wrong with a camera file.
#[derive(Debug, thiserror::Error)]
pub enum CameraModelError {
    #[error("cannot read camera file {path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    #[error("camera file {}: {}{message}", place::describe(.origin, *.at), place::key_prefix(.key.as_deref()))]
    Parse { origin: String, at: Option<LineCol>, key: Option<String>, message: String },
    #[error("camera file {}: key `{key}` = {value}: {reason}", place::describe(.origin, *.at))]
    Invalid { origin: String, at: Option<LineCol>, key: String, value: String, reason: String },
}

/// Pinhole intrinsics with radial distortion, as in the file.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraModel {
    pub width_px: u32,
    pub height_px: u32,
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    pub k1: f64,
    pub k2: f64,
}

impl CameraModel {
    /// The compiled-in default (`assets/camera.toml`).
    pub fn default_camera() -> Result<Self, CameraModelError> {
        Self::from_toml_str("defaults (assets/camera.toml)", DEFAULT_TOML)
    }

    /// The camera in the file at `path`, or the default when `None`.
    pub fn load(path: Option<&Path>) -> Result<Self, CameraModelError> {
        match path {
            None => Self::default_camera(),
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .map_err(|error| CameraModelError::Io { path: p.to_path_buf(), error })?;
                Self::from_toml_str(&p.display().to_string(), &text)
            }
        }
    }

    pub fn from_toml_str(origin: &str, text: &str) -> Result<Self, CameraModelError> {
        let cam: CameraModel = toml::from_str(text).map_err(|e| {
            let (at, key) = place::locate(text, &e);
            CameraModelError::Parse {
                origin: origin.to_string(),
                at,
                key,
                message: e.message().to_string(),
            }
        })?;
        cam.validate().map_err(|(key, value, reason)| CameraModelError::Invalid {
            origin: origin.to_string(),
            at: place::line_of(text, key),
            key: key.to_string(),
            value,
            reason,
        })?;
        Ok(cam)
    }

    /// Checks every value: `(key, value, reason)` of the first bad one.
    pub fn validate(&self) -> Result<(), (&'static str, String, String)> {
        let bad = |k: &'static str, v: f64, r: &str| Err((k, format!("{v}"), r.to_string()));
        for (k, v) in [("width_px", self.width_px), ("height_px", self.height_px)] {
            if !(16..=8192).contains(&v) {
                return bad(k, f64::from(v), "must be within [16, 8192]");
            }
        }
        for (k, v) in [("fx_px", self.fx_px), ("fy_px", self.fy_px)] {
            if !(v.is_finite() && v > 1.0) {
                return bad(k, v, "must be a focal length in pixels greater than 1");
            }
        }
        if !(self.cx_px.is_finite() && (0.0..=f64::from(self.width_px)).contains(&self.cx_px)) {
            return bad("cx_px", self.cx_px, "must lie within the image width");
        }
        if !(self.cy_px.is_finite() && (0.0..=f64::from(self.height_px)).contains(&self.cy_px)) {
            return bad("cy_px", self.cy_px, "must lie within the image height");
        }
        for (k, v) in [("k1", self.k1), ("k2", self.k2)] {
            if !(v.is_finite() && v.abs() <= 2.0) {
                return bad(k, v, "must be a finite coefficient within [-2, 2]");
            }
        }
        // The distorted radius must grow with the true radius out to the image's corners, or
        // the model cannot be inverted there.
        let r_max = self.max_normalised_radius() * 1.1;
        for i in 1..=100 {
            let r = r_max * f64::from(i) / 100.0;
            let r2 = r * r;
            let slope = 1.0 + 3.0 * self.k1 * r2 + 5.0 * self.k2 * r2 * r2;
            if slope <= 0.05 {
                return bad("k1", self.k1, "with k2, the distortion folds over inside the image");
            }
        }
        Ok(())
    }

    /// Largest normalised (undistorted, approximately) radius of the image's corners.
    fn max_normalised_radius(&self) -> f64 {
        let w = f64::from(self.width_px);
        let h = f64::from(self.height_px);
        let dx = self.cx_px.max(w - self.cx_px) / self.fx_px;
        let dy = self.cy_px.max(h - self.cy_px) / self.fy_px;
        dx.hypot(dy)
    }

    /// Horizontal field of view, radians (pinhole part).
    pub fn hfov_rad(&self) -> f64 {
        2.0 * (0.5 * f64::from(self.width_px) / self.fx_px).atan()
    }

    pub fn has_distortion(&self) -> bool {
        self.k1 != 0.0 || self.k2 != 0.0
    }

    /// Distortion factor at normalised radius² `r2`.
    fn factor(&self, r2: f64) -> f64 {
        1.0 + self.k1 * r2 + self.k2 * r2 * r2
    }

    /// Normalised coordinates to pixels (distortion applied).
    pub fn distort_to_pixel(&self, n: &Point2<f64>) -> Point2<f64> {
        let d = self.factor(n.x * n.x + n.y * n.y);
        Point2::new(self.fx_px * n.x * d + self.cx_px, self.fy_px * n.y * d + self.cy_px)
    }

    /// Pixels to normalised coordinates (distortion removed by Newton iterations on the radius).
    pub fn pixel_to_normalised(&self, p: &Point2<f64>) -> Point2<f64> {
        let xd = (p.x - self.cx_px) / self.fx_px;
        let yd = (p.y - self.cy_px) / self.fy_px;
        if !self.has_distortion() {
            return Point2::new(xd, yd);
        }
        // Not hypot: this runs for every pixel of the renderer's ray table.
        let rd = (xd * xd + yd * yd).sqrt();
        if rd < 1e-12 {
            return Point2::new(xd, yd);
        }
        // Solve r (1 + k1 r² + k2 r⁴) = rd.
        let mut r = rd;
        for _ in 0..12 {
            let r2 = r * r;
            let f = r * self.factor(r2) - rd;
            let df = 1.0 + 3.0 * self.k1 * r2 + 5.0 * self.k2 * r2 * r2;
            if df.abs() < 1e-9 {
                break;
            }
            let step = f / df;
            r -= step;
            if step.abs() < 1e-13 {
                break;
            }
        }
        let s = r / rd;
        Point2::new(xd * s, yd * s)
    }

    /// A point in camera axes to pixels; `None` behind or too close to the camera's plane.
    pub fn project(&self, p_camera: &Vector3<f64>) -> Option<Point2<f64>> {
        if p_camera.z <= 1e-6 || !p_camera.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(self.distort_to_pixel(&Point2::new(p_camera.x / p_camera.z, p_camera.y / p_camera.z)))
    }

    /// The viewing ray (unit z) through a pixel, camera axes.
    pub fn unproject(&self, p: &Point2<f64>) -> Vector3<f64> {
        let n = self.pixel_to_normalised(p);
        Vector3::new(n.x, n.y, 1.0)
    }

    /// Pixel and its Jacobian with respect to the camera-frame point.
    pub fn project_with_jacobian(
        &self,
        p_camera: &Vector3<f64>,
    ) -> Option<(Point2<f64>, Matrix2x3<f64>)> {
        let z = p_camera.z;
        if z <= 1e-6 {
            return None;
        }
        let x = p_camera.x / z;
        let y = p_camera.y / z;
        let r2 = x * x + y * y;
        let d = self.factor(r2);
        let dd = 2.0 * self.k1 + 4.0 * self.k2 * r2; // ∂d/∂(r²) · 2
        let du_dx = self.fx_px * (d + x * dd * x);
        let du_dy = self.fx_px * x * dd * y;
        let dv_dx = self.fy_px * y * dd * x;
        let dv_dy = self.fy_px * (d + y * dd * y);
        let iz = 1.0 / z;
        // ∂(x, y)/∂(X, Y, Z)
        let j_n = Matrix2x3::new(iz, 0.0, -x * iz, 0.0, iz, -y * iz);
        let j_d = nalgebra::Matrix2::new(du_dx, du_dy, dv_dx, dv_dy);
        let uv = Point2::new(self.fx_px * x * d + self.cx_px, self.fy_px * y * d + self.cy_px);
        Some((uv, j_d * j_n))
    }

    /// Whether a pixel lies at least `margin` pixels inside the image.
    pub fn in_image(&self, p: &Point2<f64>, margin: f64) -> bool {
        p.x >= margin
            && p.y >= margin
            && p.x <= f64::from(self.width_px) - 1.0 - margin
            && p.y <= f64::from(self.height_px) - 1.0 - margin
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_about_70_degrees() {
        let c = CameraModel::default_camera().unwrap();
        let fov = c.hfov_rad().to_degrees();
        assert!((fov - 70.0).abs() < 1.0, "{fov}");
    }

    #[test]
    fn project_unproject_round_trip() {
        let c = CameraModel::default_camera().unwrap();
        for (u, v) in [(0.0, 0.0), (639.0, 479.0), (320.0, 100.0), (17.3, 400.2)] {
            let p = Point2::new(u, v);
            let ray = c.unproject(&p);
            let q = c.project(&(ray * 3.7)).unwrap();
            assert!((q - p).norm() < 1e-9, "{p} -> {q}");
        }
    }

    #[test]
    fn jacobian_matches_differences() {
        let c = CameraModel::default_camera().unwrap();
        let p = Vector3::new(0.3, -0.2, 1.1);
        let (uv, j) = c.project_with_jacobian(&p).unwrap();
        for k in 0..3 {
            let mut q = p;
            q[k] += 1e-6;
            let d = (c.project(&q).unwrap() - uv) / 1e-6;
            assert!((d - j.column(k)).norm() < 1e-3, "{k}: {d} vs {}", j.column(k));
        }
    }

    #[test]
    fn bad_values_are_named() {
        let text = DEFAULT_TOML.replace("fx_px = 457.0", "fx_px = -3.0");
        let e = CameraModel::from_toml_str("t", &text).unwrap_err().to_string();
        assert!(e.contains("fx_px"), "{e}");
        let text = DEFAULT_TOML.replace("k1 = -0.05", "k1 = -1.5");
        let e = CameraModel::from_toml_str("t", &text).unwrap_err().to_string();
        assert!(e.contains("k1"), "{e}");
        let line = text.lines().position(|l| l.starts_with("k1 =")).unwrap() + 1;
        assert!(e.starts_with(&format!("camera file t, line {line}, column 6: key `k1`")), "{e}");
    }

    #[test]
    fn a_wrong_type_or_a_missing_key_names_file_line_and_key() {
        let text = DEFAULT_TOML.replace("fy_px = 457.0", "fy_px = \"457\"");
        let line = text.lines().position(|l| l.starts_with("fy_px")).unwrap() + 1;
        let e = CameraModel::from_toml_str("cam.toml", &text).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("camera file cam.toml, line {line}, column 9: key `fy_px`: ")),
            "{e}"
        );
        let e = CameraModel::from_toml_str("cam.toml", "width_px = 640\n").unwrap_err().to_string();
        assert!(e.contains("cam.toml") && e.contains("missing field `height_px`"), "{e}");
    }
}
