//! Acceptance tests of the simulated world and the low-level control (issue: the airside's
//! simulated world), flown with the true state in the loop.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use airside::config::AirsideConfig;
use airside::control::Sticks;
use airside::control::assisted::GoTo;
use airside::flight_plan::{FlightPlan, fly};
use airside::runtime::Vehicle;
use airside::sim::{HeliState, World, ground_effect_ratio};
use nalgebra::Vector3;

fn cfg(overlay: &str) -> AirsideConfig {
    let base = "[sim]\nestimator = \"truth\"\ncamera_in_loop = false\n";
    let text = format!("{base}{overlay}");
    AirsideConfig::from_overlay_str(Some(("test", &text))).unwrap()
}

const WINDY: &str = "[wind]\nmean_mps = [2.1213, 2.1213, 0.0]\ngust_sigma_mps = 1.0\ngust_sigma_vertical_mps = 0.3\ngust_tau_s = 3.0\n";

#[test]
fn hover_at_5m_in_3mps_wind_with_gusts() {
    let c = cfg(WINDY);
    for seed in [1, 2, 3] {
        let s = fly(&c, seed, &FlightPlan { gotos: vec![], duration_s: 65.0 });
        eprintln!(
            "seed {seed}: hover RMS horizontal {:.3} m, vertical {:.3} m, max tilt {:.1} deg",
            s.hover_rms_horizontal_m, s.hover_rms_vertical_m, s.max_tilt_deg
        );
        assert!(s.hover_rms_horizontal_m < 0.15, "{s:?}");
        assert!(s.hover_rms_vertical_m < 0.10, "{s:?}");
    }
}

#[test]
fn ten_metre_goto_step() {
    let c = cfg("");
    let mut v = Vehicle::new(&c, 4);
    let start = v.truth().heli.pos_in_world_m;
    let target = start + Vector3::new(10.0, 0.0, 0.0);
    v.go_to(GoTo { pos_in_world_m: target, yaw_rad: 0.0 }).unwrap();
    let mut max_x = f64::MIN;
    let mut last_outside = 0.0;
    let t0 = v.time_s();
    while v.time_s() - t0 < 20.0 {
        v.step();
        let p = v.truth().heli.pos_in_world_m;
        max_x = max_x.max(p.x - start.x);
        if (p - target).norm() >= 0.2 {
            last_outside = v.time_s() - t0;
        }
    }
    let overshoot = (max_x - 10.0).max(0.0) / 10.0;
    eprintln!(
        "10 m step: overshoot {:.1} %, inside 0.2 m after {last_outside:.2} s",
        overshoot * 100.0
    );
    assert!(overshoot < 0.10, "overshoot {overshoot}");
    assert!(last_outside < 10.0, "settled after {last_outside} s");
}

#[test]
fn ground_effect_shows_in_the_hover_collective() {
    // The hover collective c gives out-of-ground-effect thrust W (1 + c); holding height it
    // must equal W / ratio, the Cheeseman-Bennett amount.
    let c = cfg("");
    let r = c.heli.rotor_radius_m;
    let mut measured = Vec::new();
    for rotor_height in [0.55, 0.65, 0.8, 1.2, 5.0] {
        let com_z = rotor_height - c.heli.rotor_hub_above_com_m;
        let text = format!("[initial]\nposition_m = [30.0, 30.0, {com_z}]\n");
        let mut v = Vehicle::new(&cfg(&text), 5);
        v.run_for(12.0);
        assert_eq!(v.truth().contact.points_in_contact, 0, "the skids must hover clear");
        let (mut sum, mut n) = (0.0, 0);
        for _ in 0..4000 {
            v.step();
            sum += v.sticks().collective;
            n += 1;
        }
        let mean = sum / f64::from(n);
        let expected =
            1.0 / ground_effect_ratio(
                v.world().rotor_height_m(),
                r,
                c.ground_effect.min_height_over_radius,
            ) - 1.0;
        eprintln!(
            "rotor at {rotor_height:.2} m: hover collective {mean:+.4}, formula {expected:+.4}"
        );
        assert!((mean - expected).abs() < 0.002, "at {rotor_height} m: {mean} vs {expected}");
        measured.push(mean);
    }
    // Less collective the closer to the ground.
    assert!(measured.windows(2).all(|w| w[0] < w[1]), "{measured:?}");
    assert!(measured[4] - measured[0] > 0.08, "{measured:?}");
}

/// Drops the helicopter level onto the surface below it with fixed sticks; returns the highest
/// skid clearance after the first contact, the deepest penetration and the world at the end.
fn drop_test(
    overlay: &str,
    start_z: f64,
    vz: f64,
    collective: f64,
    seconds: f64,
) -> (f64, f64, World) {
    let c = cfg(overlay);
    let mut w = World::new(c.plant(), 1);
    let x = w.truth().platform.pos_in_world_m;
    w.set_heli_state(HeliState {
        pos_in_world_m: Vector3::new(x.x, x.y, start_z),
        vel_in_world_mps: Vector3::new(0.0, 0.0, vz),
        ..HeliState::default()
    });
    let drop = c.heli.skid_drop_m;
    let surface = w.truth().platform.pos_in_world_m.z;
    let (mut touched, mut max_clearance, mut max_depth) = (false, 0.0f64, 0.0f64);
    let steps = (seconds / w.dt_s()) as usize;
    for _ in 0..steps {
        w.step(Sticks { collective, ..Sticks::CENTRED });
        let skid = w.truth().heli.pos_in_world_m.z - drop - surface;
        touched |= w.truth().contact.points_in_contact > 0;
        if touched {
            max_clearance = max_clearance.max(skid);
        }
        max_depth = max_depth.max(-skid);
    }
    (max_clearance, max_depth, w)
}

#[test]
fn one_mps_touchdown_settles_without_bounce() {
    let (clearance, depth, w) = drop_test("[wind]\ngust_sigma_mps = 0.0\n", 0.26, -1.0, -0.3, 3.0);
    eprintln!("1 m/s touchdown: bounce {:.3} m, penetration {:.3} m", clearance, depth);
    assert!(clearance < 0.05, "bounced {clearance} m");
    let t = w.truth();
    assert!(t.contact.settled(), "{:?}", t.contact);
    assert!((t.contact.touchdown_vz_mps + 1.0).abs() < 0.1, "{:?}", t.contact);
    assert!(t.contact.touchdown_at_s.is_some());
}

#[test]
fn no_tunnelling_at_3mps_onto_raised_platform_and_ground() {
    for (overlay, label) in
        [("[platform]\nheight_m = 0.15\n", "raised platform"), ("", "platform on the ground")]
    {
        let (_, depth, w) = drop_test(overlay, 1.5, -3.0, -1.0, 3.0);
        let t = w.truth();
        let skid = t.heli.pos_in_world_m.z - 0.22 - t.platform.pos_in_world_m.z;
        eprintln!("3 m/s onto {label}: deepest penetration {depth:.3} m, rests at {skid:+.4} m");
        assert!(depth < 0.08, "{label}: penetrated {depth} m");
        assert!(skid.abs() < 0.02, "{label}: rests at {skid} m from the surface");
        assert!(t.contact.on_platform, "{label}: not on the board");
        assert!(t.contact.settled(), "{label}: {:?}", t.contact);
    }
}

#[test]
fn same_seed_same_run_other_seed_other_run() {
    let c = cfg(WINDY);
    let run = |seed| {
        let mut v = Vehicle::new(&c, seed);
        v.go_to(GoTo { pos_in_world_m: Vector3::new(3.0, -2.0, 4.0), yaw_rad: 1.0 }).unwrap();
        v.run_for(15.0);
        let t = v.truth();
        (t.heli.pos_in_world_m, t.heli.world_from_body.coords, v.gps_bias_m())
    };
    let bits = |r: (Vector3<f64>, nalgebra::Vector4<f64>, Vector3<f64>)| -> Vec<u64> {
        r.0.iter().chain(r.1.iter()).chain(r.2.iter()).map(|x| x.to_bits()).collect()
    };
    let a = bits(run(11));
    let b = bits(run(11));
    let c2 = bits(run(12));
    assert_eq!(a, b, "same seed must give a bit-identical run");
    assert_ne!(a, c2, "another seed must give another run");
}

/// A truck driving east on a straight road at `speed_mps`, braking at `decel_mps2` from
/// `brake_at_s` (never, if that is past the test), in still air.
fn truck_cfg(speed_mps: f64, brake_at_s: f64, decel_mps2: f64) -> AirsideConfig {
    cfg(&format!(
        "[truck]\nenabled = true\npath = [[5000.0, 0.0]]\nstart_m = [0.0, 0.0]\n\
         start_heading_deg = 0.0\n[truck.speed]\nkind = \"brake\"\nspeed_mps = {speed_mps}\n\
         at_s = {brake_at_s}\ndecel_mps2 = {decel_mps2}\n"
    ))
}

/// A world with the helicopter set on the deck, level with it, its skids `gap_m` above the deck
/// (negative: pressed into it, resting from the start), moving with the deck plus `rel_vel_mps`
/// (deck-relative, world axes) and the motor off.
fn set_down_on_deck(c: &AirsideConfig, gap_m: f64, rel_vel_mps: Vector3<f64>) -> World {
    let mut w = World::new(c.plant(), 1);
    let p = w.truth().platform;
    let q = nalgebra::UnitQuaternion::from_euler_angles(p.roll_rad, p.pitch_rad, p.heading_rad);
    let pos = p.pos_in_world_m + p.normal() * (c.heli.skid_drop_m + gap_m);
    w.set_heli_state(HeliState {
        pos_in_world_m: pos,
        vel_in_world_mps: p.velocity_at(&pos) + rel_vel_mps,
        world_from_body: q,
        ..HeliState::default()
    });
    w
}

const MOTOR_OFF: Sticks = Sticks { collective: -1.0, ..Sticks::CENTRED };

#[test]
fn a_helicopter_at_rest_on_a_moving_deck_is_carried_with_it_through_braking() {
    // 10 m/s, then braking at 3 m/s^2 (below friction's 0.6 g) from 2 s to a stop at 5.3 s.
    let c = truck_cfg(10.0, 2.0, 3.0);
    // On the deck, 1 mm into it. The world starts with hover thrust, which lifts it a little
    // (ground effect) until the rotor has run down: it is at rest on the deck from 0.5 s.
    let mut w = set_down_on_deck(&c, -0.001, Vector3::zeros());
    let mut start = None;
    let mut max_rel_speed: f64 = 0.0;
    for _ in 0..(7.0 / w.dt_s()) as usize {
        w.step(MOTOR_OFF);
        let t = w.truth();
        let rel = t.heli.vel_in_world_mps - t.platform.velocity_at(&t.heli.pos_in_world_m);
        if t.time_s >= 0.5 {
            start.get_or_insert(t.platform.to_deck(&t.heli.pos_in_world_m));
            max_rel_speed = max_rel_speed.max(rel.xy().norm());
        }
    }
    let start = start.unwrap();
    let t = w.truth();
    let moved = (t.platform.to_deck(&t.heli.pos_in_world_m) - start).xy().norm();
    eprintln!(
        "carried: truck at {:.2} m/s after {:.1} m, helicopter moved {moved:.3} m over the deck, \
         max deck-relative speed {max_rel_speed:.3} m/s, {:?}",
        t.platform.vel_in_world_mps.x, t.platform.pos_in_world_m.x, t.contact
    );
    assert!(t.platform.vel_in_world_mps.x.abs() < 1e-9, "the truck has stopped");
    // 20 m at 10 m/s, then 16.7 m braking.
    assert!((t.platform.pos_in_world_m.x - 36.67).abs() < 0.05, "the truck drove");
    assert!(t.contact.on_platform && t.contact.points_in_contact == 4, "{:?}", t.contact);
    assert!(t.contact.settled(), "{:?}", t.contact);
    // Regularised friction creeps at F / (mu N) * slip speed under the air's drag (the truck
    // drives through still air), and the vibration rocks it on its skids: centimetres, not the
    // metres a slip would give.
    assert!(moved < 0.02, "slipped {moved} m over the deck");
    assert!(max_rel_speed < 0.05, "slipping at {max_rel_speed} m/s");
}

#[test]
fn set_down_with_sideways_speed_on_a_moving_deck_it_slides_and_the_score_says_so() {
    let c = truck_cfg(10.0, 1e4, 1.0);
    // 1 m/s to the truck's left, relative to the deck.
    let mut w = set_down_on_deck(&c, 0.002, Vector3::new(0.0, 1.0, 0.0));
    let mut deck = airside::mission::DeckTracker::default();
    for _ in 0..(4.0 / w.dt_s()) as usize {
        w.step(MOTOR_OFF);
        deck.observe(w.truth());
    }
    let t = w.truth();
    let score = deck.score(t, false);
    eprintln!("sideways 1 m/s: {score:?}, contact {:?}", t.contact);
    // The air's drag acts on it while the thrust decays before the skids touch.
    assert!((score.touchdown_horizontal_mps - 1.0).abs() < 0.1, "{score:?}");
    assert!(score.touchdown_vertical_mps.abs() < 0.5, "{score:?}");
    assert!(score.slid, "{score:?}");
    // Coulomb friction stops 1 m/s in about v^2 / (2 mu g) = 8.5 cm; the tilt and the air add.
    assert!(score.slide_m > 0.06 && score.slide_m < 0.3, "{score:?}");
}

/// The airframe's top speed in still air at full forward cyclic (the stabiliser's maximum tilt),
/// height held by a simple loop on the collective: what a truck the modelled helicopter can
/// follow (README, BENCHMARKS).
#[test]
fn top_speed_at_full_tilt_in_still_air() {
    let c = cfg("[initial]\nposition_m = [0.0, 0.0, 100.0]\n");
    let mut w = World::new(c.plant(), 1);
    let z0 = w.truth().heli.pos_in_world_m.z;
    let hover = 1.0 / 20f64.to_radians().cos() - 1.0;
    let mut speeds = Vec::new();
    for k in 0..(60.0 / w.dt_s()) as usize {
        let h = &w.truth().heli;
        let collective = hover + 0.2 * (z0 - h.pos_in_world_m.z) - 0.3 * h.vel_in_world_mps.z;
        w.step(Sticks { elevate: 1.0, collective, ..Sticks::CENTRED });
        if k % 1000 == 0 {
            speeds.push(w.truth().heli.vel_in_world_mps.xy().norm());
        }
    }
    let h = &w.truth().heli;
    let top = h.vel_in_world_mps.xy().norm();
    let tilt = airside::frames::tilt_of(&h.world_from_body).to_degrees();
    eprintln!(
        "top speed at {tilt:.1} deg tilt: {top:.2} m/s ({:.1} km/h), height held to {:.2} m; \
         speed each 5 s: {:?}",
        top * 3.6,
        h.pos_in_world_m.z - z0,
        speeds.iter().step_by(5).map(|s| format!("{s:.2}")).collect::<Vec<_>>()
    );
    assert!((tilt - 20.0).abs() < 0.5, "at full cyclic: {tilt} deg");
    assert!((h.pos_in_world_m.z - z0).abs() < 1.0);
    // Terminal: no faster in the last 10 s than 0.5 % more.
    assert!((top - speeds[speeds.len() - 10]).abs() < 0.005 * top, "{speeds:?}");
    // The figure README and BENCHMARKS give.
    assert!((10.0..10.5).contains(&top), "{top}");
}

#[test]
fn the_trucks_broadcast_arrives_at_its_rate_and_latency_from_its_own_stream() {
    let truck = "[truck]\nenabled = true\n[truck.speed]\nkind = \"constant\"\nspeed_mps = 8.0\n";
    let with = cfg(&format!("{truck}[truck_broadcast]\nenabled = true\n"));
    let without = cfg(truck);
    let (mut a, mut b) = (Vehicle::new(&with, 3), Vehicle::new(&without, 3));
    let (mut count, mut max_err, mut max_vel_err) = (0, 0.0f64, 0.0f64);
    let mut platform_at = std::collections::BTreeMap::new();
    for _ in 0..(20.0 / a.world().dt_s()) as usize {
        a.step();
        b.step();
        let t = a.truth();
        platform_at.insert((t.time_s * 1000.0).round() as i64, t.platform);
        // Having the broadcast changes no other sensor's draws.
        assert_eq!(a.delivered().gps, b.delivered().gps);
        assert!(b.delivered().broadcast.is_none());
        if let Some(m) = &a.delivered().broadcast {
            count += 1;
            let late = t.time_s - m.valid_at_s;
            assert!((late - with.truck_broadcast.latency_s).abs() < 2e-3, "{late}");
            let p = platform_at[&((m.valid_at_s * 1000.0).round() as i64)];
            max_err = max_err.max((m.value.pos_in_world_m - p.pos_in_world_m).xy().norm());
            max_vel_err = max_vel_err.max((m.value.vel_in_world_mps - p.vel_in_world_mps).norm());
            assert_eq!(a.last_platform_broadcast(), Some(m));
        }
    }
    let bias = a.broadcast_bias_m().unwrap();
    eprintln!(
        "broadcast: {count} in 20 s, max position error {max_err:.2} m (bias {:.2} m), max velocity error {max_vel_err:.2} m/s",
        bias.xy().norm()
    );
    assert!((99..=100).contains(&count), "{count} broadcasts at 5 Hz over 20 s, less the latency");
    // Bias plus noise (0.5 m per axis): within the bias and four sigmas.
    assert!(max_err < bias.xy().norm() + 4.0 * 0.5 * 2f64.sqrt(), "{max_err}");
    assert!(max_err > 0.05, "the broadcast has noise and bias");
    assert!(max_vel_err < 4.0 * 0.1 * 3f64.sqrt(), "{max_vel_err}");
}
