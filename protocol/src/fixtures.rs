//! Filled-in messages for tests, one source for all of them: the codec's tests, the schema and
//! test-vector checks (`tests/schema.rs`; PROTOCOL.md §8's telemetry vectors are encoded from
//! these, so changing a value changes the vectors), and whoever else needs a valid sample.
//! Frames and units: as in [`crate::msg`].

use crate::msg::{
    ControlWire, EstimatorDiagnostics, GpsSample, LandingStep, ModeWire, ReferenceWire,
    SourceCountsWire, StateEstimate, Telemetry, TrueState, VisionSample,
};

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
    }
}

/// Every optional part filled in.
pub fn telemetry_full() -> Telemetry {
    Telemetry {
        mode: ModeWire::Landing,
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
        ..telemetry_minimal()
    }
}
