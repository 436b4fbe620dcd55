//! What the skids touch: the platform as it truly is (the board's top, its extent and heading,
//! the ground around it) and the state of the contact between skids and surface.
//!
//! Frames: world ENU, metres; the board's heading about world z.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::frames::rot_z;

/// The platform as it truly is.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PlatformTruth {
    /// Centre of the top surface, world frame.
    pub pos_in_world_m: Vector3<f64>,
    pub heading_rad: f64,
    pub size_m: Vector2<f64>,
}

impl PlatformTruth {
    /// Whether a world point's x/y lies over the board.
    pub fn covers(&self, pos_in_world_m: &Vector3<f64>) -> bool {
        let d = pos_in_world_m - self.pos_in_world_m;
        let local = rot_z(-self.heading_rad) * Vector3::new(d.x, d.y, 0.0);
        local.x.abs() <= 0.5 * self.size_m.x && local.y.abs() <= 0.5 * self.size_m.y
    }

    /// Height of the surface (board top or ground) under a world point.
    pub fn surface_height_m(&self, pos_in_world_m: &Vector3<f64>) -> f64 {
        if self.covers(pos_in_world_m) { self.pos_in_world_m.z } else { 0.0 }
    }
}

/// Contact between the skids and the surface.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactState {
    /// Skid points touching the surface now (0 to 4).
    pub points_in_contact: u8,
    /// Whether any touching point is on the platform.
    pub on_platform: bool,
    /// First touchdown after being airborne, and the vertical speed then.
    pub touchdown_at_s: Option<f64>,
    pub touchdown_vz_mps: f64,
    /// Time since all skid points have rested on the surface with the body nearly still.
    pub settled_for_s: f64,
    /// Time since the last skid left the surface (0 while touching).
    pub airborne_for_s: f64,
    /// Touchdowns so far (airborne to touching), bounces included.
    pub touchdowns: u32,
}

impl ContactState {
    /// Resting on the surface: all skids down and still for half a second.
    pub fn settled(&self) -> bool {
        self.settled_for_s >= 0.5
    }
}
