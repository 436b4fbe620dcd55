//! The truck's path, speed profiles, vibration and the deck's truth.
//!
//! Frames: world ENU, the deck frame (see the parent module).

use nalgebra::{Vector2, Vector3};

use super::*;
use crate::config::AirsideConfig;

fn cfg() -> TruckConfig {
    let mut c = AirsideConfig::defaults().unwrap().truck;
    c.enabled = true;
    c.start_m = [0.0, 0.0];
    c.start_heading_deg = 0.0;
    c.path = vec![[50.0, 0.0], [100.0, 40.0], [30.0, 0.0], [80.0, -35.0]];
    c
}

fn truck(c: &TruckConfig, seed: u64) -> Truck {
    Truck::new(c, &mut crate::rng::stream(seed, "truck"))
}

const BOARD: Vector2<f64> = Vector2::new(1.2, 1.2);

#[test]
fn an_arc_keeps_its_radius_about_its_centre_and_turns_by_length_over_radius() {
    let t = truck(&cfg(), 1);
    // The left arc starts at (50, 0) heading east: its centre is 40 m to the left.
    let centre = Vector2::new(50.0, 40.0);
    // Its end (150 m) belongs to the straight after it.
    for k in 0..20 {
        let s = 50.0 + 100.0 * f64::from(k) / 20.0;
        let p = t.path_at(s);
        assert!(((p.xy - centre).norm() - 40.0).abs() < 1e-9, "s {s}: {:?}", p.xy);
        assert!((p.heading_rad - (s - 50.0) / 40.0).abs() < 1e-12);
        assert!((p.curvature - 1.0 / 40.0).abs() < 1e-15);
    }
    // The right arc (radius -35) turns back by 80 / 35 rad.
    let end = t.path_at(260.0);
    assert!((end.heading_rad - (100.0 / 40.0 - 80.0 / 35.0)).abs() < 1e-12);
}

#[test]
fn the_path_is_continuous_in_position_and_heading_and_its_tangent_is_its_heading() {
    let t = truck(&cfg(), 1);
    for boundary in [50.0, 150.0, 180.0, 260.0] {
        let (a, b) = (t.path_at(boundary - 1e-7), t.path_at(boundary + 1e-7));
        assert!((a.xy - b.xy).norm() < 1e-6, "jump at {boundary}");
        assert!((a.heading_rad - b.heading_rad).abs() < 1e-8, "heading jump at {boundary}");
    }
    for k in 0..300 {
        let s = f64::from(k) + 0.5;
        let (a, b) = (t.path_at(s - 1e-4), t.path_at(s + 1e-4));
        let tangent = (b.xy - a.xy) / 2e-4;
        let h = t.path_at(s).heading_rad;
        assert!((tangent - Vector2::new(h.cos(), h.sin())).norm() < 1e-6, "s {s}");
    }
}

#[test]
#[allow(clippy::float_cmp)] // exact: zero speeds, set accelerations and heights are returned as they are
fn speed_profiles_give_the_speeds_and_distances_they_promise() {
    let mut c = cfg();
    c.speed.kind = SpeedKind::Constant;
    c.speed.speed_mps = 7.0;
    let a = truck(&c, 1).along_track(12.0);
    assert_eq!((a.speed_mps, a.acc_mps2), (7.0, 0.0));
    assert!((a.dist_m - 84.0).abs() < 1e-12);

    // Braking from 10 m/s at 2 m/s^2 from t = 5 s: 5 s to a stop, 25 m of braking.
    c.speed.kind = SpeedKind::Brake;
    c.speed.speed_mps = 10.0;
    c.speed.at_s = 5.0;
    c.speed.decel_mps2 = 2.0;
    let t = truck(&c, 1);
    assert!((t.along_track(6.0).speed_mps - 8.0).abs() < 1e-12);
    assert_eq!(t.along_track(6.0).acc_mps2, -2.0);
    let stopped = t.along_track(30.0);
    assert_eq!((stopped.speed_mps, stopped.acc_mps2), (0.0, 0.0));
    assert!((stopped.dist_m - (50.0 + 25.0)).abs() < 1e-9);

    // Accelerating from 0 to 15 m/s at 1.5 m/s^2 from t = 2 s: at speed from 12 s on.
    c.speed.kind = SpeedKind::Accelerate;
    c.speed.speed_mps = 0.0;
    c.speed.to_mps = 15.0;
    c.speed.at_s = 2.0;
    c.speed.accel_mps2 = 1.5;
    let t = truck(&c, 1);
    assert_eq!(t.along_track(1.0).speed_mps, 0.0);
    assert!((t.along_track(7.0).speed_mps - 7.5).abs() < 1e-12);
    assert!((t.along_track(20.0).speed_mps - 15.0).abs() < 1e-12);
    assert!((t.along_track(20.0).dist_m - (75.0 + 15.0 * 8.0)).abs() < 1e-9);

    // Stop and go: 10 s at 6 m/s, 3 s braking, 4 s standing, 6 s accelerating, again.
    c.speed.kind = SpeedKind::StopAndGo;
    c.speed.speed_mps = 6.0;
    c.speed.go_s = 10.0;
    c.speed.decel_mps2 = 2.0;
    c.speed.stop_s = 4.0;
    c.speed.accel_mps2 = 1.0;
    let t = truck(&c, 1);
    let cycle = 23.0;
    for n in 0..3 {
        let t0 = f64::from(n) * cycle;
        assert!((t.along_track(t0 + 5.0).speed_mps - 6.0).abs() < 1e-9, "cycle {n}");
        assert_eq!(t.along_track(t0 + 15.0).speed_mps, 0.0, "cycle {n}");
        assert!((t.along_track(t0 + 20.0).speed_mps - 3.0).abs() < 1e-9, "cycle {n}");
        // Per cycle: 60 m cruising, 9 m braking, 18 m accelerating.
        assert!((t.along_track(t0 + cycle).dist_m - 87.0 * f64::from(n + 1)).abs() < 1e-6);
    }
}

#[test]
fn the_decks_velocity_acceleration_and_rates_are_the_derivatives_of_its_pose() {
    let mut c = cfg();
    c.speed.kind = SpeedKind::Brake;
    c.speed.speed_mps = 12.0;
    c.speed.at_s = 8.0;
    let t = truck(&c, 3);
    let h = 1e-5;
    for k in 0..60 {
        // Through straights, both arcs and the braking; clear of the kinks in acceleration.
        let ts = 0.37 + 0.25 * f64::from(k);
        let (a, b, m) =
            (t.platform_at(ts - h, BOARD), t.platform_at(ts + h, BOARD), t.platform_at(ts, BOARD));
        let vel = (b.pos_in_world_m - a.pos_in_world_m) / (2.0 * h);
        assert!(
            (vel - m.vel_in_world_mps).norm() < 1e-5,
            "t {ts}: {vel} vs {}",
            m.vel_in_world_mps
        );
        let acc = (b.vel_in_world_mps - a.vel_in_world_mps) / (2.0 * h);
        assert!(
            (acc - m.acc_in_world_mps2).norm() < 1e-3,
            "t {ts}: {acc} vs {}",
            m.acc_in_world_mps2
        );
        let yaw_rate = (b.heading_rad - a.heading_rad) / (2.0 * h);
        assert!((yaw_rate - m.rate_in_world_radps.z).abs() < 1e-6, "t {ts}");
        let roll_rate = (b.roll_rad - a.roll_rad) / (2.0 * h);
        let pitch_rate = (b.pitch_rad - a.pitch_rad) / (2.0 * h);
        let in_truck =
            Rotation3::from_axis_angle(&Vector3::z_axis(), -m.heading_rad) * m.rate_in_world_radps;
        assert!((in_truck.x - roll_rate).abs() < 1e-6 && (in_truck.y - pitch_rate).abs() < 1e-6);
    }
    // On the 40 m arc at 12 m/s: 3.6 m/s^2 towards the centre.
    let on_arc = t.platform_at(6.0, BOARD);
    assert!(t.along_track(6.0).dist_m > 50.0 && t.along_track(6.0).dist_m < 150.0);
    let lateral = on_arc.acc_in_world_mps2.xy().norm();
    assert!((lateral - 3.6).abs() < 0.2, "{lateral}");
}

#[test]
#[allow(clippy::float_cmp)] // exact: zero speeds, set accelerations and heights are returned as they are
fn vibration_has_its_configured_rms_and_deck_height() {
    let c = cfg();
    let t = truck(&c, 5);
    let n = 40_000;
    let (mut heave, mut roll, mut pitch) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let p = t.platform_at(f64::from(k) * 0.01, BOARD);
        heave += (p.pos_in_world_m.z - c.deck_height_m).powi(2);
        roll += p.roll_rad.powi(2);
        pitch += p.pitch_rad.powi(2);
    }
    let rms = |s: f64| (s / f64::from(n)).sqrt();
    let want = [
        c.vibration.heave_m,
        c.vibration.roll_deg.to_radians(),
        c.vibration.pitch_deg.to_radians(),
    ];
    for (got, want) in [rms(heave), rms(roll), rms(pitch)].into_iter().zip(want) {
        assert!((got / want - 1.0).abs() < 0.1, "rms {got} vs {want}");
    }
    let mut still = c.clone();
    still.vibration.heave_m = 0.0;
    still.vibration.roll_deg = 0.0;
    still.vibration.pitch_deg = 0.0;
    let p = truck(&still, 5).platform_at(17.3, BOARD);
    assert_eq!(p.pos_in_world_m.z, c.deck_height_m);
    assert!(p.is_level());
}

#[test]
#[allow(clippy::float_cmp)] // exact: zero speeds, set accelerations and heights are returned as they are
fn the_same_seed_gives_the_same_truck_and_another_seed_another_road() {
    let c = cfg();
    let (a, b, other) = (truck(&c, 9), truck(&c, 9), truck(&c, 10));
    for k in 0..50 {
        let ts = 0.3 * f64::from(k);
        assert_eq!(a.platform_at(ts, BOARD), b.platform_at(ts, BOARD));
    }
    let (pa, po) = (a.platform_at(4.0, BOARD), other.platform_at(4.0, BOARD));
    assert_ne!(pa.roll_rad, po.roll_rad);
    // The path and speed are not random.
    assert_eq!(pa.pos_in_world_m.xy(), po.pos_in_world_m.xy());
}

#[test]
#[allow(clippy::float_cmp)] // exact: zero speeds, set accelerations and heights are returned as they are
fn a_tilted_deck_covers_and_supports_points_in_its_own_plane() {
    let p = PlatformTruth {
        pos_in_world_m: Vector3::new(3.0, -2.0, 1.5),
        heading_rad: 0.8,
        size_m: BOARD,
        roll_rad: 0.05,
        pitch_rad: -0.04,
        ..PlatformTruth::default()
    };
    let r = p.world_from_deck();
    // A point on the deck 0.5 m along its x: on the plane, covered, at the plane's height.
    let on = p.pos_in_world_m + r * Vector3::new(0.5, 0.0, 0.0);
    assert!(p.covers(&on));
    assert!(p.depth_below_deck_m(&on).abs() < 1e-12);
    assert!((p.surface_height_m(&on) - on.z).abs() < 1e-12);
    assert!((p.to_deck(&on) - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-12);
    // Just outside along the deck's y: not covered, the road's height.
    let off = p.pos_in_world_m + r * Vector3::new(0.0, 0.61, 0.0);
    assert!(!p.covers(&off));
    assert_eq!(p.surface_height_m(&off), 0.0);
    // 10 cm below the deck along its normal.
    let below = on - p.normal() * 0.1;
    assert!((p.depth_below_deck_m(&below) - 0.1).abs() < 1e-12);
}

#[test]
fn bad_truck_values_are_refused_by_key() {
    let mut c = cfg();
    c.path.push([20.0, 25.0]);
    let e = c.validate("truck").unwrap_err().to_string();
    assert!(e.contains("truck.path") && e.contains("30 m"), "{e}");
    let mut c = cfg();
    c.deck_height_m = 0.5;
    assert!(c.validate("truck").unwrap_err().to_string().contains("truck.deck_height_m"));
    let mut c = cfg();
    c.speed.decel_mps2 = 0.0;
    assert!(c.validate("truck").unwrap_err().to_string().contains("truck.speed.decel_mps2"));
}
