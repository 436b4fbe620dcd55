//! What the flight stack measures: each measurement with the time it is valid at. A simulated
//! sensor (`airside::sensors`) or a real driver produces these; the estimator consumes them.
//!
//! Frames: GPS position and velocity in the world frame (ENU, metres); the compass reports yaw
//! (counter-clockwise from east, radians); the attitude reference reports roll and pitch (ZYX
//! Euler, radians); the vision pose is the camera in the platform frame
//! (OpenCV camera axes).

use nalgebra::{Isometry3, Matrix6, Vector3};
use serde::{Deserialize, Serialize};

/// A measurement with the time it describes (`valid_at_s`), in simulation seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Timestamped<T> {
    pub valid_at_s: f64,
    pub value: T,
}

/// A GPS fix: position and velocity of the antenna (taken at the helicopter's centre).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GpsFix {
    pub pos_in_world_m: Vector3<f64>,
    pub vel_in_world_mps: Vector3<f64>,
}

/// A compass reading: the helicopter's yaw, counter-clockwise from east.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CompassReading {
    pub yaw_rad: f64,
}

/// An attitude reference's reading (the stabiliser's IMU, or an AHRS): the helicopter's roll
/// and pitch, ZYX Euler angles in radians, as the gravity direction it tracks gives them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AttitudeReading {
    pub roll_rad: f64,
    pub pitch_rad: f64,
}

/// A pose from the vision system: the camera in the platform frame,
/// `p_platform = platform_from_camera * p_camera` (OpenCV camera axes).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VisionFix {
    pub platform_from_camera: Isometry3<f64>,
    /// Covariance of `[t_x, t_y, t_z, δθ_x, δθ_y, δθ_z]`: the translation in platform axes
    /// (metres) and a small rotation vector in platform axes (radians) such that
    /// `R_true = exp([δθ]×) · R_measured`.
    pub covariance: Matrix6<f64>,
    /// Corner correspondences used by the pose solve.
    pub corners: usize,
    pub reprojection_rms_px: f64,
}

/// What the skids' contact sensor (weight on skids) reports when they meet a surface after a
/// flight: the vertical speed then relative to the surface (along its normal: world z for the
/// ground and a still board, the deck's normal on a moving one; negative down) and whether the
/// surface is the platform. Bounces within a landing are not new touchdowns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Touchdown {
    pub vz_mps: f64,
    pub on_platform: bool,
}

/// What the vehicle carrying the platform broadcasts (a truck's own GPS, as Borowczyk et al.'s
/// phone on the car did): the board's position and velocity by its receiver, world frame
/// (ENU, metres), with that receiver's own noise and bias, and the 1σ per world axis it states
/// for them (covering its bias, as a receiver's reported accuracy does).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlatformBroadcast {
    pub pos_in_world_m: Vector3<f64>,
    pub vel_in_world_mps: Vector3<f64>,
    pub pos_sigma_m: Vector3<f64>,
    pub vel_sigma_mps: Vector3<f64>,
}
