//! The entity paths of a recording (the README table lists them with their archetypes).

/// ViewCoordinates (static): ENU, z up.
pub const WORLD: &str = "world";
/// Transform3D: the estimated helicopter pose (what the controllers fly on).
pub const HELI: &str = "world/helicopter";
/// Boxes3D (static): the helicopter's body, skids and rotor disc in its body frame.
pub const HELI_BODY: &str = "world/helicopter/body";
/// Transform3D (static): the camera mount, `body_from_camera`.
pub const CAMERA: &str = "world/helicopter/camera";
/// Pinhole + Image: the camera's image at the resolution it was logged at.
pub const CAMERA_IMAGE: &str = "world/helicopter/camera/image";
/// Points2D: the pattern corners the vision system found in the image.
pub const CAMERA_CORNERS: &str = "world/helicopter/camera/image/corners";
/// Transform3D: the true helicopter pose (simulation only).
pub const TRUE_HELI: &str = "world/truth/helicopter";
/// Boxes3D (static): the true helicopter's outline.
pub const TRUE_HELI_BODY: &str = "world/truth/helicopter/body";
/// Transform3D: the platform pose the estimator holds.
pub const PLATFORM: &str = "world/platform";
/// Boxes3D (static): the dark board and its white rectangles, in the platform frame.
pub const PLATFORM_PATTERN: &str = "world/platform/pattern";
/// Transform3D: the true platform pose (simulation only).
pub const TRUE_PLATFORM: &str = "world/truth/platform";
/// Boxes3D (static): the true board's outline.
pub const TRUE_PLATFORM_BOARD: &str = "world/truth/platform/board";
/// Points3D: GPS fixes.
pub const TRACK_GPS: &str = "world/tracks/gps";
/// Points3D: vision fixes (the camera's position in the world, through the estimated
/// platform pose).
pub const TRACK_VISION: &str = "world/tracks/vision";
/// LineStrips3D: the estimated position.
pub const TRACK_ESTIMATE: &str = "world/tracks/estimate";
/// LineStrips3D: the reference position the low-level controller is given.
pub const TRACK_REFERENCE: &str = "world/tracks/reference";
/// LineStrips3D: the true position (simulation only).
pub const TRACK_TRUTH: &str = "world/tracks/truth";
/// LineStrips3D: the estimated platform centre (a truck's track; a point for a still one).
pub const TRACK_PLATFORM: &str = "world/tracks/platform";
/// Points3D: the platform's own broadcast positions (a truck's GPS). Only with a platform that
/// broadcasts, so not in [`ALL`].
pub const TRACK_PLATFORM_BROADCAST: &str = "world/tracks/platform_broadcast";
/// Arrows3D: the platform's estimated velocity from its centre (world frame, one second of
/// motion; zero for a still platform).
pub const PLATFORM_VELOCITY: &str = "world/platform_velocity";
/// Scalars: the helicopter relative to the platform: horizontal distance and height (m), and
/// horizontal and vertical speed (m/s).
pub const RELATIVE_POSITION: &str = "landing/relative/position";
pub const RELATIVE_SPEED: &str = "landing/relative/speed";
/// Scalars: the landing step's rh, d, s and a (Algorithm 2).
pub const LANDING_RH: &str = "landing/rh";
pub const LANDING_D: &str = "landing/d";
pub const LANDING_S: &str = "landing/s";
pub const LANDING_A: &str = "landing/a";
/// Scalars (east, north, up): the latest GPS fix minus the estimate.
pub const INNOVATION_GPS: &str = "estimator/innovation/gps";
/// Scalars (east, north, up): the latest vision position minus the estimate.
pub const INNOVATION_VISION: &str = "estimator/innovation/vision";
/// Scalars (gate, invalid, stale): rejection counts per source.
pub const GATING_GPS: &str = "estimator/gating/gps";
pub const GATING_COMPASS: &str = "estimator/gating/compass";
pub const GATING_VISION: &str = "estimator/gating/vision";
/// TextLog: vehicle events (mode, step, target lost/found, touchdown, failsafe, command).
pub const EVENTS: &str = "events";

/// Every documented path that carries data in a simulated landing's recording.
pub const ALL: &[&str] = &[
    WORLD,
    HELI,
    HELI_BODY,
    CAMERA,
    CAMERA_IMAGE,
    CAMERA_CORNERS,
    TRUE_HELI,
    TRUE_HELI_BODY,
    PLATFORM,
    PLATFORM_PATTERN,
    TRUE_PLATFORM,
    TRUE_PLATFORM_BOARD,
    TRACK_GPS,
    TRACK_VISION,
    TRACK_ESTIMATE,
    TRACK_REFERENCE,
    TRACK_TRUTH,
    TRACK_PLATFORM,
    PLATFORM_VELOCITY,
    RELATIVE_POSITION,
    RELATIVE_SPEED,
    LANDING_RH,
    LANDING_D,
    LANDING_S,
    LANDING_A,
    INNOVATION_GPS,
    INNOVATION_VISION,
    GATING_GPS,
    GATING_COMPASS,
    GATING_VISION,
    EVENTS,
];
