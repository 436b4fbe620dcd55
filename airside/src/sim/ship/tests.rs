//! The sea and the deck's motion measured from long simulated series (their significant
//! heights, periods, lulls), the deck's kinematics, replay, and the deck lock.
//!
//! Frames: world ENU, ship axes and the deck frame (see the parent module).

use nalgebra::{Vector2, Vector3};

use super::*;
use crate::config::AirsideConfig;
use crate::sim::DeckLock;

const BOARD: Vector2<f64> = Vector2::new(1.2, 1.2);

/// Half an hour at 10 Hz: about 200 waves at sea state 4.
const RECORD_S: f64 = 1800.0;
const RATE_HZ: f64 = 10.0;

fn cfg(sea_state: u8, speed_mps: f64, wave_heading_deg: f64) -> ShipConfig {
    let mut c = AirsideConfig::defaults().unwrap().ship;
    c.enabled = true;
    c.waves.sea_state = sea_state;
    c.speed_mps = speed_mps;
    c.waves.heading_deg = wave_heading_deg;
    c
}

fn ship(c: &ShipConfig, seed: u64) -> Ship {
    Ship::new(c, &mut crate::rng::stream(seed, "ship"))
}

/// What a record says of the sea and the deck.
#[derive(Debug)]
struct Record {
    /// 4 standard deviations of the sea surface at the centre of motion.
    sea_hs_m: f64,
    /// Significant amplitudes (2 standard deviations) of the deck's heave (about its mean
    /// height), roll and pitch, and their largest.
    heave_m: f64,
    roll_deg: f64,
    pitch_deg: f64,
    max_heave_m: f64,
    max_roll_deg: f64,
    max_pitch_deg: f64,
    /// Mean zero up-crossing periods.
    heave_tz_s: f64,
    roll_tz_s: f64,
    /// Fraction of 10-s windows whose largest |roll| is under half the significant roll
    /// amplitude (a lull), and over one and a half times it (a group of big rolls).
    quiet_windows: f64,
    wild_windows: f64,
    /// The smallest of the 10-s windows' largest |roll|.
    min_window_roll_deg: f64,
}

fn std_of(x: &[f64]) -> f64 {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
}

fn zero_up_period_s(x: &[f64]) -> f64 {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let ups = x.windows(2).filter(|w| w[0] - mean < 0.0 && w[1] - mean >= 0.0).count();
    x.len() as f64 / RATE_HZ / ups as f64
}

fn record(s: &Ship) -> Record {
    let n = (RECORD_S * RATE_HZ) as usize;
    let (mut sea, mut heave, mut roll, mut pitch) = (vec![], vec![], vec![], vec![]);
    for i in 0..n {
        let t = i as f64 / RATE_HZ;
        let d = s.platform_at(t, BOARD);
        sea.push(s.sea_surface_m(t));
        heave.push(d.pos_in_world_m.z);
        roll.push(d.roll_rad.to_degrees());
        pitch.push(d.pitch_rad.to_degrees());
    }
    let mean_z = heave.iter().sum::<f64>() / n as f64;
    let amax = |x: &[f64], m: f64| x.iter().fold(0.0f64, |a, v| a.max((v - m).abs()));
    let roll_sig = 2.0 * std_of(&roll);
    let window = (10.0 * RATE_HZ) as usize;
    let maxima: Vec<f64> = roll.chunks_exact(window).map(|w| amax(w, 0.0)).collect();
    let frac = |f: &dyn Fn(f64) -> bool| {
        maxima.iter().filter(|m| f(**m)).count() as f64 / maxima.len() as f64
    };
    Record {
        sea_hs_m: 4.0 * std_of(&sea),
        heave_m: 2.0 * std_of(&heave),
        roll_deg: roll_sig,
        pitch_deg: 2.0 * std_of(&pitch),
        max_heave_m: amax(&heave, mean_z),
        max_roll_deg: amax(&roll, 0.0),
        max_pitch_deg: amax(&pitch, 0.0),
        heave_tz_s: zero_up_period_s(&heave),
        roll_tz_s: zero_up_period_s(&roll),
        quiet_windows: frac(&|m| m < 0.5 * roll_sig),
        wild_windows: frac(&|m| m > 1.5 * roll_sig),
        min_window_roll_deg: maxima.iter().copied().fold(f64::INFINITY, f64::min),
    }
}

#[test]
fn the_simulated_sea_has_the_configured_significant_wave_height_at_every_sea_state() {
    for (ss, seed) in [(2, 1), (3, 2), (4, 3), (5, 4)] {
        let c = cfg(ss, 5.0, 150.0);
        let (hs, _) = c.waves.hs_tp();
        let r = record(&ship(&c, seed));
        // Half an hour holds 150-250 waves: the measured Hs is within a few per cent.
        assert!((r.sea_hs_m / hs - 1.0).abs() < 0.08, "sea state {ss}: Hs {} vs {hs}", r.sea_hs_m);
    }
    // Hs and Tp given directly override the sea state's.
    let mut c = cfg(2, 0.0, 90.0);
    (c.waves.significant_height_m, c.waves.peak_period_s) = (2.5, 11.0);
    assert_eq!(c.waves.hs_tp(), (2.5, 11.0));
    let r = record(&ship(&c, 5));
    assert!((r.sea_hs_m / 2.5 - 1.0).abs() < 0.08, "Hs {}", r.sea_hs_m);
}

#[test]
fn sea_state_4_moves_the_deck_about_a_metre_five_degrees_of_roll_two_of_pitch() {
    // Beam seas (waves from starboard) at 5 m/s, where a ship rolls most.
    let r = record(&ship(&cfg(4, 5.0, 90.0), 7));
    // Significant amplitudes (2 sigma) against the issue's "about +-1 m, +-5 deg, +-2 deg,
    // roughly": this hull (120 m in waves about as long) pitches about 1 deg significant, 2 at
    // most.
    assert!((0.7..=1.4).contains(&r.heave_m), "{r:?}");
    assert!((3.5..=8.0).contains(&r.roll_deg), "{r:?}");
    assert!((0.7..=2.5).contains(&r.pitch_deg) && r.max_pitch_deg <= 3.5, "{r:?}");
    // Periods: roll near its natural period, heave the waves' as met.
    assert!((8.0..=14.0).contains(&r.roll_tz_s), "{r:?}");
    assert!((6.0..=10.0).contains(&r.heave_tz_s), "{r:?}");
    // The deck heave's significant height is the response's, not the sea's.
    assert!(4.0 * r.heave_m / 2.0 > 0.3 * r.sea_hs_m, "{r:?}");
}

#[test]
fn the_deck_has_lulls_and_groups_not_one_sinusoid() {
    let r = record(&ship(&cfg(4, 5.0, 90.0), 8));
    // A sinusoid's 10-s windows all peak at 1.41 sigma (0.71 of its significant amplitude):
    // none quiet, none wild. The seaway's envelope wanders: there are quiescent windows to land
    // in, and groups of big rolls.
    assert!((0.05..=0.6).contains(&r.quiet_windows), "{r:?}");
    assert!(r.wild_windows > 0.01, "{r:?}");
    // Lulls in absolute terms too: windows whose roll stays within 1.5 deg.
    assert!(r.min_window_roll_deg < 1.5, "{r:?}");
}

#[test]
fn roll_and_heave_periods_stay_realistic_over_headings_and_speeds() {
    for (speed, heading, seed) in
        [(0.0, 90.0, 11), (8.0, 180.0, 12), (8.0, 30.0, 13), (4.0, 120.0, 14)]
    {
        let r = record(&ship(&cfg(4, speed, heading), seed));
        assert!((7.0..=15.0).contains(&r.roll_tz_s), "{speed} m/s, {heading} deg: {r:?}");
        assert!((4.0..=14.0).contains(&r.heave_tz_s), "{speed} m/s, {heading} deg: {r:?}");
    }
}

#[test]
#[allow(clippy::float_cmp)] // exact: the same seed gives the same sea bit for bit
fn the_same_seed_gives_the_same_deck_and_another_seed_another() {
    let c = cfg(4, 6.0, 100.0);
    let (a, b, other) = (ship(&c, 21), ship(&c, 21), ship(&c, 22));
    for k in 0..500 {
        let t = 3.7 * f64::from(k);
        assert_eq!(a.platform_at(t, BOARD), b.platform_at(t, BOARD));
    }
    assert_ne!(a.platform_at(100.0, BOARD), other.platform_at(100.0, BOARD));
}

#[test]
fn the_decks_velocity_acceleration_and_rate_are_the_derivatives_of_its_pose() {
    let s = ship(&cfg(5, 8.0, 60.0), 31);
    let h = 1e-4;
    for k in 0..40 {
        let t = 5.0 + 13.3 * f64::from(k);
        let (a, b, m) =
            (s.platform_at(t - h, BOARD), s.platform_at(t + h, BOARD), s.platform_at(t, BOARD));
        let vel = (b.pos_in_world_m - a.pos_in_world_m) / (2.0 * h);
        let acc = (b.vel_in_world_mps - a.vel_in_world_mps) / (2.0 * h);
        assert!((vel - m.vel_in_world_mps).norm() < 1e-5, "t {t}: {vel} vs {}", m.vel_in_world_mps);
        assert!((acc - m.acc_in_world_mps2).norm() < 1e-5, "t {t}: {acc}");
        // The rotation over 2h is the rate times 2h.
        let turn = b.world_from_deck() * a.world_from_deck().inverse();
        let rate = turn.scaled_axis() / (2.0 * h);
        assert!((rate - m.rate_in_world_radps).norm() < 1e-6, "t {t}: {rate}");
        // Under way at its course's speed.
        assert!((m.vel_in_world_mps.xy().norm() - 8.0).abs() < 2.0);
    }
}

/// A world with the ship and the helicopter resting `gap_m` above the deck's centre, moving
/// with the deck plus `rel_vel_mps` (world axes), with the lock's limits as configured.
fn world_over_deck(
    rel_vel_mps: Vector3<f64>,
    sea_state: u8,
    tune: impl FnOnce(&mut AirsideConfig),
) -> crate::sim::World {
    let mut c = AirsideConfig::defaults().unwrap();
    c.ship.enabled = true;
    c.ship.waves.sea_state = sea_state;
    c.wind.gust_sigma_mps = 0.0;
    c.wind.gust_sigma_vertical_mps = 0.0;
    c.ship.airwake.enabled = false;
    tune(&mut c);
    let deck = ship(&c.ship, 41).platform_at(0.0, BOARD);
    let above = deck.normal() * (c.heli.skid_drop_m + 0.05);
    let p = deck.pos_in_world_m + above;
    c.initial.position_m = p.into();
    c.initial.velocity_mps = (deck.velocity_at(&p) + rel_vel_mps).into();
    c.initial.yaw_deg = deck.heading_rad.to_degrees();
    c.validate().unwrap();
    crate::sim::World::new(c.plant(), 41)
}

/// The sticks of a helicopter whose rotor has been idled.
const IDLE: crate::control::Sticks =
    crate::control::Sticks { roll: 0.0, elevate: 0.0, collective: -1.0, yaw: 0.0 };

#[test]
fn a_gentle_touchdown_locks_and_the_helicopter_then_moves_with_the_deck() {
    let mut w = world_over_deck(Vector3::new(0.0, 0.0, -0.4), 5, |_| {});
    assert_eq!(w.truth().contact.lock, DeckLock::Open);
    for _ in 0..1000 {
        w.step(IDLE);
    }
    assert_eq!(w.truth().contact.lock, DeckLock::Locked, "{:?}", w.truth().contact);
    let start = w.truth().platform.to_deck(&w.truth().heli.pos_in_world_m);
    let mut worst: f64 = 0.0;
    // Half a minute of sea state 5 on the deck.
    for _ in 0..30_000 {
        w.step(IDLE);
        let t = w.truth();
        worst = worst.max((t.platform.to_deck(&t.heli.pos_in_world_m) - start).norm());
        assert_eq!(t.contact.points_in_contact, 4, "all skids stay down");
    }
    assert!(worst < 0.02, "moved {worst} m over the deck");
    assert!(w.truth().contact.settled());
}

#[test]
fn a_touchdown_outside_the_limits_is_hard_or_failed_with_its_reason() {
    let fly = |rel: Vector3<f64>, tune: fn(&mut AirsideConfig)| {
        let mut w = world_over_deck(rel, 4, tune);
        for _ in 0..500 {
            w.step(IDLE);
        }
        w.truth().contact.lock
    };
    assert_eq!(fly(Vector3::new(0.0, 0.0, -2.0), |_| {}), DeckLock::HardVerticalSpeed);
    assert_eq!(fly(Vector3::new(0.8, 0.5, -0.3), |_| {}), DeckLock::FailedSidewaysSpeed);
    let strict: fn(&mut AirsideConfig) = |c| c.ship.lock.max_tilt_deg = 0.5;
    assert_eq!(fly(Vector3::new(0.0, 0.0, -0.3), strict), DeckLock::FailedDeckTilt);
    // Without a lock fitted the contact is the truck's and the still platform's.
    let none: fn(&mut AirsideConfig) = |c| c.ship.lock.enabled = false;
    assert_eq!(fly(Vector3::new(0.0, 0.0, -0.3), none), DeckLock::NotFitted);
}

#[test]
fn the_locks_verdict_takes_vertical_speed_first_then_sideways_speed_then_tilt() {
    let l = AirsideConfig::defaults().unwrap().ship.lock;
    let tilt = (l.max_tilt_deg + 1.0).to_radians();
    let judge = super::super::heli::judge_lock;
    assert_eq!(judge(&l, l.max_vertical_mps + 0.1, 9.0, tilt), DeckLock::HardVerticalSpeed);
    assert_eq!(judge(&l, 0.0, l.max_sideways_mps + 0.1, tilt), DeckLock::FailedSidewaysSpeed);
    assert_eq!(judge(&l, 0.0, 0.0, tilt), DeckLock::FailedDeckTilt);
    assert_eq!(judge(&l, l.max_vertical_mps, l.max_sideways_mps, 0.0), DeckLock::Locked);
    assert!(DeckLock::Locked.permits_landing() && DeckLock::NotFitted.permits_landing());
    assert!(!DeckLock::HardVerticalSpeed.permits_landing());
}

#[test]
fn a_ship_and_a_truck_together_are_refused_naming_the_key() {
    let toml = "[ship]\nenabled = true\n[truck]\nenabled = true\n";
    let e = AirsideConfig::from_overlay_str(Some(("both.toml", toml))).unwrap_err().to_string();
    assert!(e.contains("ship.enabled") && e.contains("not both"), "{e}");
    let bad = "[ship.waves]\nsea_state = 7\n";
    let e = AirsideConfig::from_overlay_str(Some(("ss.toml", bad))).unwrap_err().to_string();
    assert!(e.contains("ship.waves.sea_state"), "{e}");
    let unknown = "[ship.lock]\nmax_roll_deg = 3.0\n";
    assert!(AirsideConfig::from_overlay_str(Some(("u.toml", unknown))).is_err());
}

/// The table of README.md: `cargo test --release -p airside --lib sea_state_table -- --ignored
/// --nocapture`.
#[test]
#[ignore = "prints the README's table of sea states"]
fn sea_state_table() {
    for ss in 2..=5 {
        for (speed, heading) in [(5.0, 180.0), (5.0, 150.0), (5.0, 90.0), (5.0, 30.0), (0.0, 90.0)]
        {
            let r = record(&ship(&cfg(ss, speed, heading), 100 + u64::from(ss)));
            println!(
                "ss {ss} {speed} m/s waves {heading:>5} deg: sea Hs {:.2} m | deck heave {:.2} m (max {:.2}) Tz {:.1} s | roll {:.1} deg (max {:.1}) Tz {:.1} s | pitch {:.1} deg (max {:.1}) | quiet {:.2} wild {:.3}",
                r.sea_hs_m,
                r.heave_m,
                r.max_heave_m,
                r.heave_tz_s,
                r.roll_deg,
                r.max_roll_deg,
                r.roll_tz_s,
                r.pitch_deg,
                r.max_pitch_deg,
                r.quiet_windows,
                r.wild_windows
            );
        }
    }
}
