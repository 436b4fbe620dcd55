//! Filled-in messages for tests, one source for all of them: the codec's tests, the schema and
//! test-vector checks (`tests/schema.rs`; PROTOCOL.md §8's telemetry vectors are encoded from
//! these, so changing a value changes the vectors), and whoever else needs a valid sample.
//! Frames and units: as in [`crate::msg`].

use crate::msg::{
    AirframeInfo, CameraInfo, ControlWire, EstimatorDiagnostics, FEATURE_PILOT, FEATURE_TAKE_OFF,
    GpsSample, LandingStep, MavlinkDropsWire, MavlinkPeerWire, MavlinkWire, ModeWire,
    PlatformBroadcastSample, PlatformInfo, RectangleInfo, ReferenceWire, SourceCountsWire,
    StateEstimate, Telemetry, TrueState, VisionSample, Welcome,
};

/// A 640 x 480 camera 0.12 m below the body origin, looking straight down with the image's
/// top towards the nose (camera x = body -y, camera y = body -x).
pub fn camera() -> CameraInfo {
    CameraInfo {
        width_px: 640,
        height_px: 480,
        fx_px: 500.0,
        fy_px: 500.0,
        cx_px: 319.5,
        cy_px: 239.5,
        camera_in_body_m: [0.0, 0.0, -0.12],
        body_from_camera_wxyz: [
            0.0,
            -std::f64::consts::FRAC_1_SQRT_2,
            std::f64::consts::FRAC_1_SQRT_2,
            0.0,
        ],
    }
}

/// A board of 1.2 m x 1.0 m with two rectangles.
pub fn platform() -> PlatformInfo {
    PlatformInfo {
        board_size_m: [1.2, 1.0],
        rectangles: vec![
            RectangleInfo { center_m: [-0.3, 0.2], size_m: [0.2, 0.3] },
            RectangleInfo { center_m: [0.35, -0.25], size_m: [0.25, 0.2] },
        ],
    }
}

/// A small helicopter.
pub fn airframe() -> AirframeInfo {
    AirframeInfo {
        skid_half_length_m: 0.35,
        skid_half_width_m: 0.2,
        skid_drop_m: 0.3,
        rotor_radius_m: 0.9,
        rotor_hub_above_com_m: 0.35,
    }
}

/// A welcome with every optional part filled in.
pub fn welcome_full() -> Welcome {
    Welcome {
        version: crate::PROTOCOL_VERSION,
        vehicle_name: "heliland-sim".into(),
        simulated: true,
        commander: Some(7),
        last_command_id: 3,
        features: vec![FEATURE_PILOT.into(), FEATURE_TAKE_OFF.into()],
        camera: Some(camera()),
        platform: Some(platform()),
        airframe: Some(airframe()),
    }
}

/// An estimate with every field set.
pub fn state() -> StateEstimate {
    StateEstimate {
        pos_in_world_m: [1.0, 2.0, 5.0],
        vel_in_world_mps: [0.0, 0.5, -0.25],
        acc_in_world_mps2: [0.0; 3],
        euler_rad: [0.0, 0.0, 1.5],
        euler_rate_radps: [0.0; 3],
        pos_std_m: [0.5; 3],
        rel_pos_std_m: [0.25; 3],
        platform_pos_in_world_m: [12.0, 6.0, 0.0],
        platform_heading_rad: 0.5,
        platform_known: true,
        platform_vel_in_world_mps: None,
    }
}

/// Counts of one source, some of each.
pub fn counts() -> SourceCountsWire {
    SourceCountsWire { fused: 3, rejected_gate: 1, rejected_invalid: 0, rejected_stale: 0 }
}

/// The smallest telemetry: no samples, no landing, no truth.
pub fn telemetry_minimal() -> Telemetry {
    Telemetry {
        seq: 1,
        time_s: 0.5,
        wall_time_us: 0,
        mode: ModeWire::Idle,
        state: state(),
        reference: ReferenceWire {
            pos_in_world_m: [1.0, 2.0, 5.0],
            vel_in_world_mps: [0.0; 3],
            yaw_rad: 1.5,
        },
        landing: None,
        landed: false,
        gps: Vec::new(),
        vision: Vec::new(),
        diagnostics: EstimatorDiagnostics::default(),
        truth: None,
        commander: None,
        stations: 1,
        control: ControlWire::Computer,
        pilot_age_s: None,
        mavlink: None,
        platform_broadcast: Vec::new(),
    }
}

/// Every optional part filled in.
pub fn telemetry_full() -> Telemetry {
    Telemetry {
        mode: ModeWire::Landing,
        state: StateEstimate { platform_vel_in_world_mps: Some([2.0, 0.5, 0.0]), ..state() },
        platform_broadcast: vec![PlatformBroadcastSample {
            valid_at_s: 0.38,
            pos_in_world_m: [12.3, 6.1, 1.5],
            vel_in_world_mps: [2.1, 0.4, 0.0],
        }],
        landing: Some(LandingStep {
            rh_m: 2.0,
            d_m: 0.3,
            s_mps: 0.1,
            a_m: 0.05,
            d_max_m: Some(0.5),
            s_max_mps: Some(0.15),
            a_max_m: Some(0.2),
            blocked_by: "distance,speed".into(),
        }),
        gps: vec![GpsSample {
            valid_at_s: 0.4,
            pos_in_world_m: [1.1, 2.1, 5.2],
            vel_in_world_mps: [0.0, 0.1, 0.0],
        }],
        vision: vec![VisionSample {
            valid_at_s: 0.45,
            camera_in_platform_m: [0.1, -0.2, 4.9],
            platform_from_camera_wxyz: [0.0, 1.0, 0.0, 0.0],
            pos_std_m: [0.01, 0.01, 0.02],
            corners: 48,
            reprojection_rms_px: 0.3,
        }],
        diagnostics: EstimatorDiagnostics {
            gps: counts(),
            compass: counts(),
            vision: counts(),
            last_vision_s: Some(0.45),
            last_rejection: Some("gps: gate".into()),
        },
        truth: Some(TrueState {
            pos_in_world_m: [1.0, 2.0, 5.0],
            vel_in_world_mps: [0.0; 3],
            euler_rad: [0.0; 3],
            platform_pos_in_world_m: [12.0, 6.0, 0.0],
            platform_heading_rad: 0.5,
            wind_in_world_mps: [1.0, 0.0, 0.0],
            points_in_contact: 0,
            on_platform: false,
            touchdown_at_s: Some(40.0),
        }),
        commander: Some(7),
        control: ControlWire::Pilot,
        pilot_age_s: Some(0.02),
        mavlink: Some(MavlinkWire {
            dropped: MavlinkDropsWire {
                unsigned: 3,
                wrongly_signed: 1,
                replayed: 0,
                malformed: 2,
                unknown_id: 1,
                refused: 1,
            },
            peers: vec![MavlinkPeerWire {
                system_id: 255,
                component_id: 190,
                address: "127.0.0.1:14550".into(),
                signed: true,
                station_id: 0x4d41_564c_0000_ffbe,
                commander: true,
                connected: true,
                heartbeat_age_s: 0.4,
            }],
        }),
        ..telemetry_minimal()
    }
}
