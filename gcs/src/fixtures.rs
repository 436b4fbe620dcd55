//! Synthetic telemetry for tests and benchmarks: a helicopter circling near the platform at
//! 50 Hz with one GPS fix every tenth sample and vision while close, shaped like the wire
//! messages the vehicle sends. Frames: as in [`protocol::msg`].

use protocol::{
    EstimatorDiagnostics, GpsSample, LandingStep, ModeWire, ReferenceWire, StateEstimate,
    Telemetry, TrueState, VisionSample,
};

/// Sample `seq` at vehicle time `seq / 50` seconds.
pub fn telemetry(seq: u64) -> Telemetry {
    let t = seq as f64 / 50.0;
    let (s, c) = (t * 0.05).sin_cos();
    let pos = [12.0 + 3.0 * c, 6.0 + 3.0 * s, 3.0 + 0.5 * (t * 0.1).sin()];
    let platform = [12.0, 6.0, 0.0];
    let heading = 30f64.to_radians();
    let gps = if seq.is_multiple_of(10) {
        vec![GpsSample {
            valid_at_s: t - 0.1,
            pos_in_world_m: [pos[0] + 0.8, pos[1] - 0.5, pos[2] + 0.3],
            vel_in_world_mps: [0.0; 3],
        }]
    } else {
        Vec::new()
    };
    let vision = if seq.is_multiple_of(2) {
        // The camera relative to the platform, in the platform frame.
        let d = [pos[0] - platform[0], pos[1] - platform[1]];
        let (hs, hc) = heading.sin_cos();
        vec![VisionSample {
            valid_at_s: t - 0.04,
            camera_in_platform_m: [hc * d[0] + hs * d[1], -hs * d[0] + hc * d[1], pos[2]],
            platform_from_camera_wxyz: [0.0, 1.0, 0.0, 0.0],
            pos_std_m: [0.02; 3],
            corners: 48,
            reprojection_rms_px: 0.4,
        }]
    } else {
        Vec::new()
    };
    Telemetry {
        seq,
        time_s: t,
        wall_time_us: 0,
        mode: ModeWire::Landing,
        state: StateEstimate {
            pos_in_world_m: pos,
            vel_in_world_mps: [-0.15 * s, 0.15 * c, 0.0],
            acc_in_world_mps2: [0.0; 3],
            euler_rad: [0.02, -0.01, t * 0.05 + 1.57],
            euler_rate_radps: [0.0; 3],
            pos_std_m: [0.3; 3],
            rel_pos_std_m: [0.05; 3],
            platform_pos_in_world_m: platform,
            platform_heading_rad: heading,
            platform_known: true,
            platform_vel_in_world_mps: None,
        },
        reference: ReferenceWire {
            pos_in_world_m: [platform[0], platform[1], 5.0],
            vel_in_world_mps: [0.0; 3],
            yaw_rad: 0.0,
        },
        landing: Some(LandingStep {
            rh_m: 5.0,
            d_m: 3.0,
            s_mps: 0.15,
            a_m: 2.0,
            d_max_m: Some(0.7),
            s_max_mps: Some(0.2),
            a_max_m: Some(0.2),
            blocked_by: String::new(),
        }),
        landed: false,
        gps,
        vision,
        diagnostics: EstimatorDiagnostics::default(),
        truth: Some(TrueState {
            pos_in_world_m: [pos[0] - 0.05, pos[1] + 0.03, pos[2]],
            vel_in_world_mps: [0.0; 3],
            euler_rad: [0.0, 0.0, t * 0.05 + 1.57],
            platform_pos_in_world_m: platform,
            platform_heading_rad: heading,
            wind_in_world_mps: [0.0; 3],
            points_in_contact: 0,
            on_platform: false,
            touchdown_at_s: None,
        }),
        commander: None,
        stations: 1,
        control: protocol::msg::ControlWire::Computer,
        pilot_age_s: None,
        mavlink: None,
        platform_broadcast: Vec::new(),
    }
}
