//! `[camera]` of the airside config: where the camera sits on the helicopter and how its image
//! looks ([`ImageLook`], the photometric side that the renderer takes).
//!
//! Frames: body FLU; camera OpenCV axes (x right, y down, z optical axis). The nominal mount
//! looks straight down with the top of the image forward: camera x = body -y, camera y =
//! body -x, camera z = body -z; `mount_rpy_deg` is a small rotation from that, roll/pitch/yaw
//! about the camera's own x/y/z axes (ZYX order), in degrees as the config gives it.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use flight::config::{ConfigError, check};

/// `[camera]`: the mount and the image's look.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Optical centre in body FLU axes, metres from the centre of mass.
    pub mount_position_m: [f64; 3],
    /// Rotation from the nominal straight-down mount, degrees (roll, pitch, yaw about camera
    /// x, y, z).
    pub mount_rpy_deg: [f64; 3],
    pub rate_hz: f64,
    pub latency_s: f64,
    /// Exposure time (for motion blur).
    pub exposure_s: f64,
    /// Standard deviation of the sensor noise, grey levels.
    pub noise_sigma: f64,
    /// Overall brightness (exposure gain), 1 = nominal.
    pub brightness: f64,
    /// Relative frame-to-frame brightness change (1 σ), e.g. 0.02 for 2 %.
    pub brightness_jitter: f64,
    /// Darkening at the image corners, 0 = none, 0.3 = 30 %.
    pub vignetting: f64,
    /// Optical blur added to the anti-aliasing, pixels.
    pub blur_px: f64,
    pub motion_blur: bool,
    /// Grey levels of the dark board and the white rectangles at nominal brightness.
    pub board_grey: f64,
    pub white_grey: f64,
}

impl CameraConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::all_finite(s, "mount_position_m", &self.mount_position_m)?;
        for v in self.mount_position_m {
            check::rule(
                v.abs() <= 2.0,
                s,
                "mount_position_m",
                self.mount_position_m,
                "must be within 2 m of the centre of mass",
            )?;
        }
        check::all_finite(s, "mount_rpy_deg", &self.mount_rpy_deg)?;
        for v in self.mount_rpy_deg {
            check::rule(
                v.abs() <= 30.0,
                s,
                "mount_rpy_deg",
                self.mount_rpy_deg,
                "each angle must be within 30 degrees of the nominal downward mount",
            )?;
        }
        check::in_range(s, "rate_hz", self.rate_hz, 1.0, 200.0)?;
        check::in_range(s, "latency_s", self.latency_s, 0.0, 1.0)?;
        check::in_range(s, "exposure_s", self.exposure_s, 0.0, 1.0 / self.rate_hz)?;
        check::in_range(s, "noise_sigma", self.noise_sigma, 0.0, 64.0)?;
        check::in_range(s, "brightness", self.brightness, 0.05, 2.0)?;
        check::in_range(s, "brightness_jitter", self.brightness_jitter, 0.0, 0.5)?;
        check::in_range(s, "vignetting", self.vignetting, 0.0, 0.9)?;
        check::in_range(s, "blur_px", self.blur_px, 0.0, 5.0)?;
        check::in_range(s, "board_grey", self.board_grey, 0.0, 255.0)?;
        check::in_range(s, "white_grey", self.white_grey, 0.0, 255.0)?;
        check::rule(
            self.white_grey >= self.board_grey + 40.0,
            s,
            "white_grey",
            self.white_grey,
            "must be at least 40 grey levels above board_grey",
        )
    }

    /// `body_from_camera`: maps camera-axis vectors and points to body FLU.
    pub fn body_from_camera(&self) -> Isometry3<f64> {
        let nominal = Rotation3::from_matrix_unchecked(Matrix3::new(
            0.0, -1.0, 0.0, //
            -1.0, 0.0, 0.0, //
            0.0, 0.0, -1.0,
        ));
        let [r, p, y] = self.mount_rpy_deg.map(f64::to_radians);
        let offset = Rotation3::from_euler_angles(r, p, y);
        Isometry3::from_parts(
            Translation3::from(Vector3::from(self.mount_position_m)),
            UnitQuaternion::from_rotation_matrix(&(nominal * offset)),
        )
    }

    /// The look of the image.
    pub fn look(&self) -> ImageLook {
        ImageLook {
            noise_sigma: self.noise_sigma,
            brightness: self.brightness,
            brightness_jitter: self.brightness_jitter,
            vignetting: self.vignetting,
            blur_px: self.blur_px,
            motion_blur: self.motion_blur,
            exposure_s: self.exposure_s,
            board_grey: self.board_grey,
            white_grey: self.white_grey,
        }
    }
}

/// The photometric side of the camera simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageLook {
    pub noise_sigma: f64,
    pub brightness: f64,
    pub brightness_jitter: f64,
    pub vignetting: f64,
    pub blur_px: f64,
    pub motion_blur: bool,
    pub exposure_s: f64,
    pub board_grey: f64,
    pub white_grey: f64,
}

impl Default for ImageLook {
    fn default() -> Self {
        Self {
            noise_sigma: 3.0,
            brightness: 1.0,
            brightness_jitter: 0.0,
            vignetting: 0.25,
            blur_px: 0.5,
            motion_blur: false,
            exposure_s: 0.008,
            board_grey: 25.0,
            white_grey: 235.0,
        }
    }
}
