//! What the vehicle says about itself: its camera (pinhole and mount), the platform pattern it
//! looks for and its airframe's size, as the protocol carries them (`welcome`'s `camera`,
//! `platform`, `airframe`), and the recordings' scene made of the same, so a recording made
//! beside the vehicle and the station's, made from its `welcome`, draw one vehicle.
//!
//! Frames: the camera's mount maps OpenCV camera axes into the body (FLU); the pattern is in the
//! platform frame (board centre, z up); the airframe's sizes are in the body frame.

use protocol::msg::{AirframeInfo, CameraInfo, PlatformInfo, RectangleInfo};
use recorder::Scene;

use crate::config::AirsideConfig;
use crate::runtime::Vehicle;
use crate::vision::{CameraModel, CameraModelError, Pattern, PatternError};

/// A camera model on the configuration's mount.
pub fn camera(c: &CameraModel, cfg: &AirsideConfig) -> CameraInfo {
    let mount = cfg.camera.body_from_camera();
    let (t, q) = (mount.translation.vector, mount.rotation);
    CameraInfo {
        width_px: c.width_px,
        height_px: c.height_px,
        fx_px: c.fx_px,
        fy_px: c.fy_px,
        cx_px: c.cx_px,
        cy_px: c.cy_px,
        camera_in_body_m: [t.x, t.y, t.z],
        body_from_camera_wxyz: [q.w, q.i, q.j, q.k],
    }
}

/// A pattern as the protocol describes it.
pub fn platform(p: &Pattern) -> PlatformInfo {
    PlatformInfo {
        board_size_m: p.board_size_m,
        rectangles: p
            .rectangles
            .iter()
            .map(|r| RectangleInfo { center_m: [r.center_m.x, r.center_m.y], size_m: r.size_m })
            .collect(),
    }
}

/// The configured helicopter's size.
pub fn airframe(cfg: &AirsideConfig) -> AirframeInfo {
    let h = &cfg.heli;
    AirframeInfo {
        skid_half_length_m: h.skid_half_length_m,
        skid_half_width_m: h.skid_half_width_m,
        skid_drop_m: h.skid_drop_m,
        rotor_radius_m: h.rotor_radius_m,
        rotor_hub_above_com_m: h.rotor_hub_above_com_m,
    }
}

/// The vehicle's description for `welcome`: the camera it renders and sees with on its
/// configured mount (none without a camera in the loop), the pattern its camera sees (the
/// compiled-in one without a camera), its airframe.
pub fn vehicle(v: &Vehicle, cfg: &AirsideConfig) -> Scene {
    let renderer = v.camera_renderer();
    let pattern = match renderer {
        Some(r) => Some(platform(r.pattern())),
        None => Pattern::default_pattern().ok().map(|p| platform(&p)),
    };
    Scene {
        camera: renderer.map(|r| camera(r.camera(), cfg)),
        platform: pattern,
        airframe: Some(airframe(cfg)),
    }
}

/// Why the recordings' scene could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error(transparent)]
    Pattern(#[from] PatternError),
    #[error(transparent)]
    Camera(#[from] CameraModelError),
}

/// The scene of a recording made beside the vehicle: the compiled-in pattern and camera (the
/// ones the vehicle flies with) on the configuration's mount, and its airframe.
pub fn scene(cfg: &AirsideConfig) -> Result<Scene, SceneError> {
    Ok(Scene {
        camera: Some(camera(&CameraModel::default_camera()?, cfg)),
        platform: Some(platform(&Pattern::default_pattern()?)),
        airframe: Some(airframe(cfg)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A station that draws the simulated vehicle's `welcome` draws what a recording beside it
    /// draws.
    #[test]
    fn the_welcome_and_the_recordings_describe_one_vehicle() {
        let mut cfg = AirsideConfig::defaults().expect("defaults");
        cfg.sim.camera_in_loop = true;
        let described = vehicle(&Vehicle::new(&cfg, 1), &cfg);
        assert_eq!(described, scene(&cfg).expect("scene"));
        assert!(described.camera.is_some() && described.platform.is_some());
    }
}
