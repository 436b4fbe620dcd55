//! The messages the vehicle streams, built from the link's telemetry (the estimate the flight
//! stack flies on, never the simulated truth), and their rates (`SET_MESSAGE_INTERVAL`).
//!
//! Frames: telemetry is world ENU with ZYX Euler angles on body FLU; everything built here is
//! MAVLink's local NED (same origin as the world) or geodetic through [`GeoConfig`], with Euler
//! angles on body FRD (see [`crate::geo`]).

use mavlink::dialects::common::*;
use nalgebra::{UnitQuaternion, Vector3};
use protocol::msg::{ControlWire, ModeWire, Telemetry, VisionSample};

use crate::geo::{self, GeoConfig};

/// The vehicle's custom modes (HEARTBEAT `custom_mode`, `MAV_CMD_DO_SET_MODE` param 2).
pub mod custom_mode {
    pub const IDLE: u32 = 0;
    pub const TAKING_OFF: u32 = 1;
    pub const ASSISTED: u32 = 2;
    pub const LANDING: u32 = 3;
    pub const MANUAL: u32 = 4;
}

/// What the streams need besides the latest telemetry.
#[derive(Debug, Clone)]
pub struct StreamContext {
    pub geo: GeoConfig,
    /// Whether a camera and the vision system are in the loop (SYS_STATUS).
    pub vision_in_loop: bool,
    /// The pattern's board, metres (LANDING_TARGET's angular size).
    pub board_size_m: [f64; 2],
    /// Dropped frames so far, for SYS_STATUS: unsigned, wrongly signed, replayed, malformed.
    pub dropped: [u64; 4],
    /// A failsafe acted and no station has taken command since.
    pub failsafe: bool,
}

/// Where the helicopter last stood (HOME_POSITION): the estimate while on the ground, or below
/// the first estimate when it started in the air. World ENU metres.
#[derive(Debug, Clone, Default)]
pub struct Home {
    pub pos_in_world_m: Option<Vector3<f64>>,
}

impl Home {
    pub fn update(&mut self, t: &Telemetry) {
        let p = v3(t.state.pos_in_world_m);
        if t.mode == ModeWire::Idle || self.pos_in_world_m.is_none() {
            self.pos_in_world_m = Some(Vector3::new(p.x, p.y, 0.0));
        }
    }
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn ms(t_s: f64) -> u32 {
    (t_s.max(0.0) * 1000.0) as u32
}

fn us(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e6) as u64
}

fn deg_e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

/// A heading in centidegrees, [0, 36000).
fn cdeg(heading_rad: f64) -> u16 {
    (heading_rad.to_degrees().rem_euclid(360.0) * 100.0).round() as u16 % 36000
}

fn sat_u16(x: u64) -> u16 {
    x.min(u64::from(u16::MAX)) as u16
}

/// The vehicle's mode as HEARTBEAT's custom mode.
pub fn custom_mode_of(mode: ModeWire) -> u32 {
    match mode {
        ModeWire::Idle => custom_mode::IDLE,
        ModeWire::TakingOff => custom_mode::TAKING_OFF,
        ModeWire::Assisted => custom_mode::ASSISTED,
        ModeWire::Landing => custom_mode::LANDING,
        ModeWire::Manual => custom_mode::MANUAL,
        // A mode this build does not know: as the station reads it.
        ModeWire::Other => custom_mode::ASSISTED,
    }
}

pub fn heartbeat(t: &Telemetry, ctx: &StreamContext) -> MavMessage {
    let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if t.mode != ModeWire::Idle {
        // The rotor turns: what MAVLink calls armed.
        base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    match t.control {
        ControlWire::Pilot => {
            base |= MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
                | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
        }
        _ if t.mode != ModeWire::Idle => {
            base |= MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
                | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
        }
        _ => {}
    }
    let status = if ctx.failsafe && t.mode != ModeWire::Idle {
        MavState::MAV_STATE_CRITICAL
    } else if t.mode == ModeWire::Idle {
        MavState::MAV_STATE_STANDBY
    } else {
        MavState::MAV_STATE_ACTIVE
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: custom_mode_of(t.mode),
        mavtype: MavType::MAV_TYPE_HELICOPTER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
        base_mode: base,
        system_status: status,
        mavlink_version: 3,
    })
}

/// The sensors and subsystems the vehicle has, and which are working: GPS, compass and vision
/// are the estimator's aid sources (healthy while their last measurement was fused recently);
/// the EKF is the AHRS; there is no IMU, barometer or battery in the simulation, so none is
/// reported.
pub fn sys_status(t: &Telemetry, ctx: &StreamContext, fresh: &Freshness) -> MavMessage {
    use mavlink::dialects::common::MavSysStatusSensor as S;
    let flying = t.mode != ModeWire::Idle;
    let mut present = S::MAV_SYS_STATUS_SENSOR_GPS
        | S::MAV_SYS_STATUS_SENSOR_3D_MAG
        | S::MAV_SYS_STATUS_AHRS
        | S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        | S::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL;
    if ctx.vision_in_loop {
        present |= S::MAV_SYS_STATUS_SENSOR_VISION_POSITION;
    }
    let mut enabled = present;
    if !flying || t.control == ControlWire::Pilot {
        enabled &= !(S::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
            | S::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL);
    }
    let mut health = present;
    if !fresh.gps {
        health &= !S::MAV_SYS_STATUS_SENSOR_GPS;
    }
    if !fresh.compass {
        health &= !S::MAV_SYS_STATUS_SENSOR_3D_MAG;
    }
    if !fresh.vision {
        health &= !S::MAV_SYS_STATUS_SENSOR_VISION_POSITION;
    }
    let [unsigned, bad_sig, replayed, malformed] = ctx.dropped;
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: present,
        onboard_control_sensors_enabled: enabled,
        onboard_control_sensors_health: health,
        load: 0,
        // No battery is simulated: the spec's "unknown" values.
        voltage_battery: u16::MAX,
        current_battery: -1,
        battery_remaining: -1,
        drop_rate_comm: 0,
        errors_comm: sat_u16(unsigned + bad_sig + replayed + malformed),
        errors_count1: sat_u16(unsigned),
        errors_count2: sat_u16(bad_sig),
        errors_count3: sat_u16(replayed),
        errors_count4: sat_u16(malformed),
        onboard_control_sensors_present_extended: MavSysStatusSensorExtended::empty(),
        onboard_control_sensors_enabled_extended: MavSysStatusSensorExtended::empty(),
        onboard_control_sensors_health_extended: MavSysStatusSensorExtended::empty(),
    })
}

/// Which aid sources had a measurement fused lately (from the diagnostics' counts).
#[derive(Debug, Clone, Default)]
pub struct Freshness {
    pub gps: bool,
    pub compass: bool,
    pub vision: bool,
    last: Option<(f64, [u64; 3])>,
    changed_at_s: [f64; 3],
}

impl Freshness {
    /// A source counts as working while its fused count grew within the last second of
    /// vehicle time (GPS 5 Hz, compass 20 Hz, vision 30 Hz when it sees the platform).
    pub fn update(&mut self, t: &Telemetry) {
        let d = &t.diagnostics;
        let now = [d.gps.fused, d.compass.fused, d.vision.fused];
        if let Some((_, before)) = self.last {
            for i in 0..3 {
                if now[i] > before[i] {
                    self.changed_at_s[i] = t.time_s;
                }
            }
        }
        self.last = Some((t.time_s, now));
        let ok = |i: usize| now[i] > 0 && t.time_s - self.changed_at_s[i] <= 1.0;
        self.gps = ok(0);
        self.compass = ok(1);
        self.vision = ok(2);
    }
}

pub fn attitude(t: &Telemetry) -> MavMessage {
    let e = geo::euler_enu_to_ned(&v3(t.state.euler_rad));
    let r = geo::euler_rate_enu_to_ned(&v3(t.state.euler_rate_radps));
    MavMessage::ATTITUDE(ATTITUDE_DATA {
        time_boot_ms: ms(t.time_s),
        roll: e.x as f32,
        pitch: e.y as f32,
        yaw: e.z as f32,
        rollspeed: r.x as f32,
        pitchspeed: r.y as f32,
        yawspeed: r.z as f32,
    })
}

pub fn global_position(t: &Telemetry, ctx: &StreamContext, home: &Home) -> MavMessage {
    let p = v3(t.state.pos_in_world_m);
    let g = ctx.geo.to_geodetic(&p);
    let v = geo::enu_to_ned(&v3(t.state.vel_in_world_mps));
    let home_z = home.pos_in_world_m.map_or(0.0, |h| h.z);
    MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms: ms(t.time_s),
        lat: deg_e7(g.lat_deg),
        lon: deg_e7(g.lon_deg),
        alt: (g.alt_m * 1000.0).round() as i32,
        relative_alt: ((p.z - home_z) * 1000.0).round() as i32,
        vx: (v.x * 100.0).round() as i16,
        vy: (v.y * 100.0).round() as i16,
        vz: (v.z * 100.0).round() as i16,
        hdg: cdeg(geo::yaw_enu_to_ned(t.state.euler_rad[2])),
    })
}

pub fn local_position(t: &Telemetry) -> MavMessage {
    let p = geo::enu_to_ned(&v3(t.state.pos_in_world_m));
    let v = geo::enu_to_ned(&v3(t.state.vel_in_world_mps));
    MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
        time_boot_ms: ms(t.time_s),
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        vx: v.x as f32,
        vy: v.y as f32,
        vz: v.z as f32,
    })
}

/// The last GPS fix delivered to the estimator (a measurement, not the estimate).
pub fn gps_raw(fix: &protocol::msg::GpsSample, ctx: &StreamContext) -> MavMessage {
    let g = ctx.geo.to_geodetic(&v3(fix.pos_in_world_m));
    let v = v3(fix.vel_in_world_mps);
    let speed = v.xy().norm();
    MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
        time_usec: us(fix.valid_at_s),
        fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
        lat: deg_e7(g.lat_deg),
        lon: deg_e7(g.lon_deg),
        alt: (g.alt_m * 1000.0).round() as i32,
        // Unknown: the simulated receiver reports no dilution, satellites or accuracies.
        eph: u16::MAX,
        epv: u16::MAX,
        vel: (speed * 100.0).round().min(65534.0) as u16,
        cog: if speed > 0.1 { cdeg(v.x.atan2(v.y)) } else { u16::MAX },
        satellites_visible: u8::MAX,
        ..Default::default()
    })
}

pub fn home_position(t: &Telemetry, ctx: &StreamContext, home: &Home) -> Option<MavMessage> {
    let h = home.pos_in_world_m?;
    let g = ctx.geo.to_geodetic(&h);
    let n = geo::enu_to_ned(&h);
    Some(MavMessage::HOME_POSITION(HOME_POSITION_DATA {
        latitude: deg_e7(g.lat_deg),
        longitude: deg_e7(g.lon_deg),
        altitude: (g.alt_m * 1000.0).round() as i32,
        x: n.x as f32,
        y: n.y as f32,
        z: n.z as f32,
        q: [1.0, 0.0, 0.0, 0.0],
        time_usec: us(t.time_s),
        ..Default::default()
    }))
}

pub fn landed_state(t: &Telemetry) -> MavLandedState {
    match t.mode {
        ModeWire::Idle => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
        ModeWire::TakingOff => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
        ModeWire::Landing => MavLandedState::MAV_LANDED_STATE_LANDING,
        _ => MavLandedState::MAV_LANDED_STATE_IN_AIR,
    }
}

pub fn extended_sys_state(t: &Telemetry) -> MavMessage {
    MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
        vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
        landed_state: landed_state(t),
    })
}

/// The estimator's state as ESTIMATOR_STATUS: the solution flags it can honestly claim (an
/// attitude, velocity and absolute position from GPS and compass; a relative position once the
/// platform is known) and the position's standard deviations. No innovation test ratios: the
/// EKF gates on chi-square probabilities, which have no one-to-one ratio.
pub fn estimator_status(t: &Telemetry, fresh: &Freshness) -> MavMessage {
    use mavlink::dialects::common::EstimatorStatusFlags as F;
    let mut flags = F::ESTIMATOR_ATTITUDE
        | F::ESTIMATOR_VELOCITY_HORIZ
        | F::ESTIMATOR_VELOCITY_VERT
        | F::ESTIMATOR_POS_VERT_ABS;
    if fresh.gps {
        flags |= F::ESTIMATOR_POS_HORIZ_ABS | F::ESTIMATOR_PRED_POS_HORIZ_ABS;
    }
    if t.state.platform_known {
        flags |= F::ESTIMATOR_POS_HORIZ_REL | F::ESTIMATOR_PRED_POS_HORIZ_REL;
    }
    let s = t.state.pos_std_m;
    MavMessage::ESTIMATOR_STATUS(ESTIMATOR_STATUS_DATA {
        time_usec: us(t.time_s),
        flags,
        pos_horiz_accuracy: s[0].hypot(s[1]) as f32,
        pos_vert_accuracy: s[2] as f32,
        ..Default::default()
    })
}

/// A vision fix as LANDING_TARGET, in the two forms precision landing consumes: the angles and
/// distance of the platform's centre in the camera image (ArduPilot's; camera x right, y down),
/// and the platform's position and heading in the local NED frame with `position_valid` (PX4's,
/// which reads the target's pose in its own local frame: here the estimate's, the platform as
/// the estimator holds it once the fix is fused).
pub fn landing_target(fix: &VisionSample, t: &Telemetry, ctx: &StreamContext) -> MavMessage {
    let [w, x, y, z] = fix.platform_from_camera_wxyz;
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
    // The platform's centre in the camera frame.
    let c = -(q.inverse() * v3(fix.camera_in_platform_m));
    let distance = c.norm();
    let size = |m: f64| if distance > 0.0 { 2.0 * (0.5 * m / distance).atan() } else { 0.0 };
    let p = geo::enu_to_ned(&v3(t.state.platform_pos_in_world_m));
    let heading = geo::yaw_enu_to_ned(t.state.platform_heading_rad);
    let (s, co) = (0.5 * heading).sin_cos();
    MavMessage::LANDING_TARGET(LANDING_TARGET_DATA {
        time_usec: us(fix.valid_at_s),
        target_num: 0,
        frame: MavFrame::MAV_FRAME_LOCAL_NED,
        angle_x: c.x.atan2(c.z) as f32,
        angle_y: c.y.atan2(c.z) as f32,
        distance: distance as f32,
        size_x: size(ctx.board_size_m[0]) as f32,
        size_y: size(ctx.board_size_m[1]) as f32,
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        q: [co as f32, 0.0, 0.0, s as f32],
        mavtype: LandingTargetType::LANDING_TARGET_TYPE_VISION_FIDUCIAL,
        position_valid: MavBool::MAV_BOOL_TRUE,
    })
}

/// AUTOPILOT_VERSION: what this vehicle speaks (MAVLink 2, COMMAND_INT, position targets,
/// parameters as plain floats).
pub fn autopilot_version(system_id: u8) -> MavMessage {
    use mavlink::dialects::common::MavProtocolCapability as C;
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: C::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | C::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | C::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
            | C::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT,
        uid: u64::from(system_id),
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::fixtures;

    fn ctx() -> StreamContext {
        StreamContext {
            geo: GeoConfig { origin_lat_deg: 47.0, origin_lon_deg: 8.0, origin_alt_m: 400.0 },
            vision_in_loop: true,
            board_size_m: [1.2, 1.2],
            dropped: [1, 2, 3, 4],
            failsafe: false,
        }
    }

    fn telemetry() -> Telemetry {
        let mut t = fixtures::telemetry_minimal();
        t.mode = ModeWire::Assisted;
        t.state.pos_in_world_m = [10.0, 20.0, 5.0];
        t.state.vel_in_world_mps = [1.0, 2.0, -0.5];
        t.state.euler_rad = [0.1, 0.2, 0.0];
        t
    }

    #[test]
    fn local_position_is_ned() {
        let MavMessage::LOCAL_POSITION_NED(p) = local_position(&telemetry()) else { panic!() };
        assert_eq!((p.x, p.y, p.z), (20.0, 10.0, -5.0));
        assert_eq!((p.vx, p.vy, p.vz), (2.0, 1.0, 0.5));
    }

    #[test]
    fn global_position_agrees_with_the_geodetic_origin() {
        let c = ctx();
        let mut home = Home::default();
        let mut t = telemetry();
        t.mode = ModeWire::Idle;
        t.state.pos_in_world_m = [0.0, 0.0, 0.2];
        home.update(&t);
        let t = telemetry();
        home.update(&t);
        let MavMessage::GLOBAL_POSITION_INT(g) = global_position(&t, &c, &home) else { panic!() };
        let back = c.geo.to_world(f64::from(g.lat) / 1e7, f64::from(g.lon) / 1e7, 0.0);
        assert!((back.x - 10.0).abs() < 0.02 && (back.y - 20.0).abs() < 0.02, "{back}");
        assert_eq!(g.alt, 405_000);
        assert_eq!(g.relative_alt, 5000);
        assert_eq!(g.hdg, 9000, "yaw 0 (east) is heading 90°");
        assert_eq!((g.vx, g.vy, g.vz), (200, 100, 50));
    }

    #[test]
    fn attitude_pitch_is_nose_up_positive() {
        let MavMessage::ATTITUDE(a) = attitude(&telemetry()) else { panic!() };
        assert!((a.roll - 0.1).abs() < 1e-6 && (a.pitch + 0.2).abs() < 1e-6);
        assert!((a.yaw - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
    }

    #[test]
    fn heartbeat_and_landed_state_follow_the_mode() {
        let mut t = telemetry();
        let MavMessage::HEARTBEAT(h) = heartbeat(&t, &ctx()) else { panic!() };
        assert_eq!(h.mavtype, MavType::MAV_TYPE_HELICOPTER);
        assert_eq!(h.custom_mode, custom_mode::ASSISTED);
        assert_eq!(h.system_status, MavState::MAV_STATE_ACTIVE);
        assert!(h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
        t.mode = ModeWire::Idle;
        let MavMessage::HEARTBEAT(h) = heartbeat(&t, &ctx()) else { panic!() };
        assert_eq!(h.system_status, MavState::MAV_STATE_STANDBY);
        assert!(!h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
        assert_eq!(landed_state(&t), MavLandedState::MAV_LANDED_STATE_ON_GROUND);
        t.mode = ModeWire::Landing;
        assert_eq!(landed_state(&t), MavLandedState::MAV_LANDED_STATE_LANDING);
    }

    #[test]
    fn sys_status_reports_no_battery_and_the_drop_counts() {
        let t = telemetry();
        let MavMessage::SYS_STATUS(s) = sys_status(&t, &ctx(), &Freshness::default()) else {
            panic!()
        };
        assert_eq!(s.voltage_battery, u16::MAX);
        assert_eq!(s.battery_remaining, -1);
        assert_eq!((s.errors_comm, s.errors_count1, s.errors_count4), (10, 1, 4));
        assert!(
            !s.onboard_control_sensors_present
                .contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO)
        );
        assert!(
            !s.onboard_control_sensors_health
                .contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS)
        );
    }

    /// The camera 2 m straight above the board centre, looking down: the target dead ahead.
    #[test]
    fn a_fix_from_straight_above_is_a_target_at_the_image_centre() {
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let fix = VisionSample {
            valid_at_s: 1.0,
            camera_in_platform_m: [0.0, 0.0, 2.0],
            platform_from_camera_wxyz: [down.w, down.i, down.j, down.k],
            pos_std_m: [0.01; 3],
            corners: 40,
            reprojection_rms_px: 0.3,
        };
        let MavMessage::LANDING_TARGET(l) = landing_target(&fix, &telemetry(), &ctx()) else {
            panic!()
        };
        assert!(l.angle_x.abs() < 1e-6 && l.angle_y.abs() < 1e-6, "{l:?}");
        assert!((l.distance - 2.0).abs() < 1e-6);
        assert_eq!(l.position_valid, MavBool::MAV_BOOL_TRUE);
        assert_eq!(l.frame, MavFrame::MAV_FRAME_LOCAL_NED);
    }
}
