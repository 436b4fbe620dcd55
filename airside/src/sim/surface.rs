//! What the skids touch: the platform as it truly is (the board's top, its extent and heading,
//! the ground around it) and the state of the contact between skids and surface.
//!
//! Frames: world ENU, metres; the deck frame (the platform frame): origin at the board's
//! centre on its top, the world rotated by heading about z, then pitch about y, then roll about
//! x (ZYX). A still platform has roll and pitch zero and no motion.

use nalgebra::{Rotation3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::frames::rot_z;

/// The platform as it truly is: its pose and, on a moving vehicle, its motion.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PlatformTruth {
    /// Centre of the top surface, world frame.
    pub pos_in_world_m: Vector3<f64>,
    pub heading_rad: f64,
    pub size_m: Vector2<f64>,
    /// The deck's roll and pitch (ZYX, after the heading).
    #[serde(default)]
    pub roll_rad: f64,
    #[serde(default)]
    pub pitch_rad: f64,
    /// Velocity and acceleration of the board's centre, world frame.
    #[serde(default)]
    pub vel_in_world_mps: Vector3<f64>,
    #[serde(default)]
    pub acc_in_world_mps2: Vector3<f64>,
    /// The deck's angular velocity, world axes.
    #[serde(default)]
    pub rate_in_world_radps: Vector3<f64>,
}

impl PlatformTruth {
    /// Level: no roll or pitch (a still platform always is). The level case keeps the
    /// arithmetic of the still platform exactly, so static runs stay bit for bit the same.
    pub fn is_level(&self) -> bool {
        self.roll_rad == 0.0 && self.pitch_rad == 0.0
    }

    /// The deck frame's orientation in the world.
    pub fn world_from_deck(&self) -> Rotation3<f64> {
        Rotation3::from_euler_angles(self.roll_rad, self.pitch_rad, self.heading_rad)
    }

    /// The deck's upward normal, world frame.
    pub fn normal(&self) -> Vector3<f64> {
        if self.is_level() { Vector3::z() } else { self.world_from_deck() * Vector3::z() }
    }

    /// A world point in the deck frame.
    pub fn to_deck(&self, pos_in_world_m: &Vector3<f64>) -> Vector3<f64> {
        self.world_from_deck().inverse() * (pos_in_world_m - self.pos_in_world_m)
    }

    /// The world velocity of the deck's material point at (or nearest to) a world point.
    pub fn velocity_at(&self, pos_in_world_m: &Vector3<f64>) -> Vector3<f64> {
        self.vel_in_world_mps
            + self.rate_in_world_radps.cross(&(pos_in_world_m - self.pos_in_world_m))
    }

    /// Whether a world point lies over the board (projected along the deck's normal).
    pub fn covers(&self, pos_in_world_m: &Vector3<f64>) -> bool {
        let local = if self.is_level() {
            let d = pos_in_world_m - self.pos_in_world_m;
            rot_z(-self.heading_rad) * Vector3::new(d.x, d.y, 0.0)
        } else {
            self.to_deck(pos_in_world_m)
        };
        local.x.abs() <= 0.5 * self.size_m.x && local.y.abs() <= 0.5 * self.size_m.y
    }

    /// Height of the surface (board top or ground) under a world point.
    pub fn surface_height_m(&self, pos_in_world_m: &Vector3<f64>) -> f64 {
        if !self.covers(pos_in_world_m) {
            0.0
        } else if self.is_level() {
            self.pos_in_world_m.z
        } else {
            // The deck's plane at the point's x/y.
            let n = self.normal();
            let d = pos_in_world_m - self.pos_in_world_m;
            self.pos_in_world_m.z - (n.x * d.x + n.y * d.y) / n.z
        }
    }

    /// How far a world point lies below the deck's plane, along its normal (negative: above).
    pub fn depth_below_deck_m(&self, pos_in_world_m: &Vector3<f64>) -> f64 {
        if self.is_level() {
            self.pos_in_world_m.z - pos_in_world_m.z
        } else {
            self.normal().dot(&(self.pos_in_world_m - pos_in_world_m))
        }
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
    /// The vertical speed at that touchdown relative to the surface touched, along its normal
    /// (the deck's on a moving platform; positive up).
    pub touchdown_vz_mps: f64,
    /// The horizontal speed then relative to the surface, in its plane.
    #[serde(default)]
    pub touchdown_horizontal_mps: f64,
    /// Time since all skid points have rested on the surface with the body nearly still
    /// relative to it (on a moving deck: moving with the deck).
    pub settled_for_s: f64,
    /// Time since the last skid left the surface (0 while touching).
    pub airborne_for_s: f64,
    /// Touchdowns so far (airborne to touching), bounces included.
    pub touchdowns: u32,
    /// The deck's tilt from level at that touchdown (0 on the ground and on a still board).
    #[serde(default)]
    pub touchdown_deck_tilt_rad: f64,
    /// The ship's deck lock (`[ship.lock]`): not fitted elsewhere.
    #[serde(default)]
    pub lock: DeckLock,
}

/// The state of a deck lock (a harpoon and grid), judged once, at the first touchdown on the
/// board.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeckLock {
    /// No lock on this platform.
    #[default]
    NotFitted,
    /// Waiting for the skids to touch the board.
    Open,
    /// Engaged at a touchdown within its limits: the helicopter is held down onto the deck.
    Locked,
    /// Touched faster onto the deck than the lock's limit: a hard landing.
    HardVerticalSpeed,
    /// Touched sliding over the deck faster than the limit: a failed landing.
    FailedSidewaysSpeed,
    /// Touched while the deck was tilted past the limit: a failed landing.
    FailedDeckTilt,
}

impl DeckLock {
    /// Whether the lock refused a touchdown (hard or failed).
    pub fn refused(self) -> bool {
        matches!(self, Self::HardVerticalSpeed | Self::FailedSidewaysSpeed | Self::FailedDeckTilt)
    }

    /// Whether a landing may count as landed: no lock fitted, or the lock engaged.
    pub fn permits_landing(self) -> bool {
        matches!(self, Self::NotFitted | Self::Locked)
    }

    /// The verdict's two words for reports: the outcome (`none`, `open`, `locked`, `hard`,
    /// `failed`) and the reason of a refusal (`-` for none).
    pub fn words(self) -> (&'static str, &'static str) {
        match self {
            Self::NotFitted => ("none", "-"),
            Self::Open => ("open", "-"),
            Self::Locked => ("locked", "-"),
            Self::HardVerticalSpeed => ("hard", "vertical_speed"),
            Self::FailedSidewaysSpeed => ("failed", "sideways_speed"),
            Self::FailedDeckTilt => ("failed", "deck_tilt"),
        }
    }
}

impl ContactState {
    /// Resting on the surface: all skids down and still for half a second.
    pub fn settled(&self) -> bool {
        self.settled_for_s >= 0.5
    }
}
