//! Landing campaigns: Monte Carlo sets of landings whose conditions are drawn from a profile,
//! and the statistics and plot that score them.
//!
//! A profile draws, per run seed: mean wind and gusts, the GPS's noise, bias and jumps, compass
//! noise, the platform's heading, the prior's error, the start offset, and the camera's lighting;
//! the truck profiles put the platform on a truck, the ship profiles on a ship's helideck.
//! Everything is drawn from the run's own stream, so a run can be replayed alone from its seed.
//! Frames: world ENU.

use nalgebra::Vector3;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::config::AirsideConfig;
use crate::mission::{LandingReport, LandingRun, Outcome, PlatformPrior};
use crate::rng;
use crate::stats::percentile_of_sorted;

/// The conditions a campaign draws from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// Light air, a good GPS, a close prior.
    Calm,
    /// At least as hard as the paper's field.
    Default,
    /// The default with gusts to 6 m/s.
    Windy,
    /// The default's wind, GPS and lighting, the platform on a truck at 0-10 m/s on a path with
    /// curves, braking to a stop in a third of the runs.
    Truck,
    /// As `truck`, at 10-15 m/s.
    TruckFast,
    /// The default's wind, GPS and lighting, the platform on a ship's helideck at sea state 4,
    /// the ship at 0-8 m/s on any heading to the waves, in its airwake, with its deck lock.
    Ship,
    /// As `ship`, at sea state 5.
    ShipSs5,
}

/// What a profile drew for one run (also the campaign CSV's condition columns).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Conditions {
    pub wind_mps: f64,
    pub wind_from_deg: f64,
    pub gust_sigma_mps: f64,
    pub gps_noise_m: f64,
    pub gps_bias_sigma_m: f64,
    /// Size of the scheduled GPS jump, 0 if none.
    pub gps_jump_m: f64,
    pub gps_jump_at_s: f64,
    pub compass_noise_deg: f64,
    pub prior_error_m: f64,
    pub start_distance_m: f64,
    pub brightness: f64,
    pub image_noise: f64,
    /// How the flown helicopter differs from the configured one (`--model-spread`).
    #[serde(default)]
    pub model: ModelDraw,
    /// The truck's speed at the start (0 for a still platform), when it brakes to a stop (NaN:
    /// it does not) and the deck's height (the still platform's height without a truck).
    #[serde(default)]
    pub truck: TruckDraw,
    /// The ship's sea state, sea, speed and the waves' heading (a ship profile's; sea state 0
    /// and NaN otherwise).
    #[serde(default)]
    pub ship: ShipDraw,
}

/// What a ship profile drew (no ship otherwise: sea state 0, NaN figures).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShipDraw {
    pub sea_state: u8,
    /// The sea's significant wave height and peak period.
    pub hs_m: f64,
    pub tp_s: f64,
    pub speed_mps: f64,
    /// The way the waves travel relative to the ship's heading, towards port positive (0
    /// following seas, 180 head seas), degrees.
    pub wave_heading_deg: f64,
}

impl Default for ShipDraw {
    fn default() -> Self {
        Self {
            sea_state: 0,
            hs_m: f64::NAN,
            tp_s: f64::NAN,
            speed_mps: f64::NAN,
            wave_heading_deg: f64::NAN,
        }
    }
}

/// What a truck profile drew (a still platform's values otherwise).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruckDraw {
    pub speed_mps: f64,
    pub brake_at_s: f64,
    pub decel_mps2: f64,
    pub deck_height_m: f64,
}

impl Default for TruckDraw {
    fn default() -> Self {
        Self { speed_mps: 0.0, brake_at_s: f64::NAN, decel_mps2: f64::NAN, deck_height_m: 0.0 }
    }
}

/// The flown helicopter's parameters as multiples of the configured ones (all 1 without a
/// model spread). The flight stack keeps the configured model: its filter's stick model and
/// its gains were identified on the nominal helicopter, as a real one's are on one airframe.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModelDraw {
    pub mass: f64,
    /// Inertia about every axis.
    pub inertia: f64,
    /// Linear and quadratic drag on every axis.
    pub drag: f64,
    /// The stabiliser's attitude time constant.
    pub attitude_tau: f64,
    pub rotor_lag: f64,
    /// The servos' delay.
    pub servo_delay: f64,
    pub camera_rate: f64,
    pub camera_latency: f64,
}

impl Default for ModelDraw {
    fn default() -> Self {
        Self {
            mass: 1.0,
            inertia: 1.0,
            drag: 1.0,
            attitude_tau: 1.0,
            rotor_lag: 1.0,
            servo_delay: 1.0,
            camera_rate: 1.0,
            camera_latency: 1.0,
        }
    }
}

/// The largest model spread a campaign accepts: beyond +-50 % the configured helicopter is not
/// the one flown at all.
pub const MAX_MODEL_SPREAD: f64 = 0.5;

/// `--model-spread`: a fraction from 0 to [`MAX_MODEL_SPREAD`] (clap's parser, for every
/// command that takes it).
pub fn parse_model_spread(s: &str) -> Result<f64, String> {
    let f: f64 = s.parse().map_err(|e| format!("{s:?} is not a number: {e}"))?;
    if (0.0..=MAX_MODEL_SPREAD).contains(&f) {
        Ok(f)
    } else {
        Err(format!("{f} is not a fraction between 0 and {MAX_MODEL_SPREAD}"))
    }
}

impl ModelDraw {
    /// The factors in the order of `runs.csv`'s columns: mass, inertia, drag, attitude time
    /// constant, rotor lag, servo delay, camera rate, camera latency.
    pub fn factors(&self) -> [f64; 8] {
        [
            self.mass,
            self.inertia,
            self.drag,
            self.attitude_tau,
            self.rotor_lag,
            self.servo_delay,
            self.camera_rate,
            self.camera_latency,
        ]
    }

    /// Each factor drawn uniformly in `[1 - spread, 1 + spread]`, from the run's own stream (so
    /// the conditions the profile draws stay those of the run without a spread).
    pub fn draw(seed: u64, spread: f64) -> Self {
        if spread <= 0.0 {
            return Self::default();
        }
        let mut g = rng::stream(seed, "campaign-model-spread");
        let mut f = || g.random_range(1.0 - spread..=1.0 + spread);
        Self {
            mass: f(),
            inertia: f(),
            drag: f(),
            attitude_tau: f(),
            rotor_lag: f(),
            servo_delay: f(),
            camera_rate: f(),
            camera_latency: f(),
        }
    }

    /// The flown world's configuration: the plant's parameters scaled, nothing of the flight
    /// stack's own configuration touched.
    pub fn apply(&self, cfg: &mut AirsideConfig) {
        let h = &mut cfg.heli;
        h.mass_kg *= self.mass;
        h.inertia_kgm2 = h.inertia_kgm2.map(|i| i * self.inertia);
        h.drag_linear_ns_per_m = h.drag_linear_ns_per_m.map(|d| d * self.drag);
        h.drag_quadratic_ns2_per_m2 = h.drag_quadratic_ns2_per_m2.map(|d| d * self.drag);
        h.attitude_tau_s *= self.attitude_tau;
        h.rotor_lag_s *= self.rotor_lag;
        h.actuator_delay_s *= self.servo_delay;
        cfg.camera.rate_hz *= self.camera_rate;
        cfg.camera.latency_s *= self.camera_latency;
    }
}

/// The profile's name as on the command line (`--profile`).
impl std::fmt::Display for Profile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match clap::ValueEnum::to_possible_value(self) {
            Some(v) => f.write_str(v.get_name()),
            None => write!(f, "{self:?}"),
        }
    }
}

struct Ranges {
    wind: (f64, f64),
    gust: (f64, f64),
    gps_noise: (f64, f64),
    gps_bias: (f64, f64),
    jump_probability: f64,
    jump: (f64, f64),
    compass_noise_deg: (f64, f64),
    prior: (f64, f64),
    start: (f64, f64),
    brightness: (f64, f64),
    image_noise: f64,
}

impl Profile {
    fn ranges(self) -> Ranges {
        let default = Ranges {
            wind: (0.0, 4.0),
            gust: (1.0, 1.5),
            gps_noise: (0.5, 0.8),
            gps_bias: (1.5, 2.5),
            jump_probability: 0.5,
            jump: (1.0, 3.0),
            compass_noise_deg: (2.0, 3.0),
            prior: (1.0, 3.0),
            start: (2.0, 6.0),
            brightness: (0.4, 1.0),
            image_noise: 8.0,
        };
        match self {
            Profile::Default => default,
            Profile::Calm => Ranges {
                wind: (0.0, 1.0),
                gust: (0.1, 0.3),
                gps_noise: (0.3, 0.5),
                gps_bias: (0.5, 1.0),
                jump_probability: 0.0,
                prior: (0.5, 1.5),
                brightness: (0.7, 1.0),
                image_noise: 4.0,
                ..default
            },
            Profile::Windy => Ranges { wind: (2.0, 4.0), gust: (1.5, 2.0), ..default },
            // The truck's own draws are `draw_truck`'s, the ship's `draw_ship`'s.
            Profile::Truck | Profile::TruckFast | Profile::Ship | Profile::ShipSs5 => default,
        }
    }

    /// The truck's speed range, for the profiles with a truck.
    fn truck_speed(self) -> Option<(f64, f64)> {
        match self {
            Profile::Truck => Some((0.0, 10.0)),
            Profile::TruckFast => Some((10.0, 15.0)),
            Profile::Calm
            | Profile::Default
            | Profile::Windy
            | Profile::Ship
            | Profile::ShipSs5 => None,
        }
    }

    /// The sea state, for the profiles with a ship.
    fn sea_state(self) -> Option<u8> {
        match self {
            Profile::Ship => Some(4),
            Profile::ShipSs5 => Some(5),
            Profile::Calm
            | Profile::Default
            | Profile::Windy
            | Profile::Truck
            | Profile::TruckFast => None,
        }
    }
}

/// Puts the platform on a ship's helideck for a ship profile, from the run's own `campaign-ship`
/// stream (drawn after everything else, so the other conditions are those the default profile
/// draws for the seed): the sea state's sea (its significant height and peak period), the
/// ship's speed (0-8 m/s) on the platform's drawn heading, the waves' heading relative to the
/// ship (any). The helicopter starts 8-15 m astern of the deck and 5-6 m above it, flying with
/// the ship's course and speed; the prior is the deck's position when the landing is commanded,
/// off by the prior error drawn. The filter models a moving platform, as for a truck.
fn draw_ship(
    cfg: &mut AirsideConfig,
    seed: u64,
    sea_state: u8,
    heading_deg: f64,
    hover_before_s: f64,
    prior_offset_m: Vector3<f64>,
) -> (ShipDraw, PlatformPrior) {
    let mut g = rng::stream(seed, "campaign-ship");
    cfg.ekf.platform_motion = crate::fusion::ekf_config::PlatformMotion::Moving;
    let s = &mut cfg.ship;
    s.enabled = true;
    s.start_m = cfg.platform.position_m;
    s.heading_deg = heading_deg;
    s.speed_mps = g.random_range(0.0..=8.0);
    s.waves.sea_state = sea_state;
    s.waves.significant_height_m = 0.0;
    s.waves.peak_period_s = 0.0;
    s.waves.heading_deg = g.random_range(0.0..360.0);
    // The world's ship, evaluated where it will be (its sea is drawn from the stream the world
    // uses, so this is the deck the run flies to).
    let ship = crate::sim::Ship::new(&cfg.ship, &mut rng::stream(seed, "ship"));
    let (hs_m, tp_s) = ship.sea();
    let drawn = ShipDraw {
        sea_state,
        hs_m,
        tp_s,
        speed_mps: cfg.ship.speed_mps,
        wave_heading_deg: cfg.ship.waves.heading_deg,
    };
    let size = nalgebra::Vector2::from(cfg.platform.board_size_m);
    let start = Start {
        deck: ship.platform_at(0.0, size),
        course_rad: heading_deg.to_radians(),
        velocity_mps: ship.course_velocity_mps(),
        heading_deg,
    };
    let at_land = ship.platform_at(hover_before_s, size);
    (drawn, start_behind_and_above(cfg, &mut g, &start, &at_land, prior_offset_m))
}

/// Puts the platform on a truck for a truck profile, from the run's own `campaign-truck` stream
/// (drawn after everything else, so the other conditions are those the default profile draws
/// for the seed): the path (a straight, an arc of 30-80 m radius turning 30-90 deg either way, a
/// straight, an arc back, a long straight), the speed, braking to a stop in a third of the runs,
/// the deck's height. The helicopter starts 8-15 m behind the deck and 5-6 m above it, flying
/// with the truck's velocity; the prior is the truck's position when the landing is commanded,
/// off by the prior error drawn.
fn draw_truck(
    cfg: &mut AirsideConfig,
    seed: u64,
    speed: (f64, f64),
    heading_deg: f64,
    hover_before_s: f64,
    prior_offset_m: Vector3<f64>,
) -> (TruckDraw, PlatformPrior) {
    let mut g = rng::stream(seed, "campaign-truck");
    // The operator knows the board rides on a vehicle: the filter models its motion.
    cfg.ekf.platform_motion = crate::fusion::ekf_config::PlatformMotion::Moving;
    let t = &mut cfg.truck;
    t.enabled = true;
    t.deck_height_m = g.random_range(1.0..=3.0);
    t.start_m = cfg.platform.position_m;
    t.start_heading_deg = heading_deg;
    let arc = |g: &mut rng::SimRng, sign: f64| {
        let r: f64 = g.random_range(30.0..=80.0);
        let turn = g.random_range(30f64..=90.0).to_radians();
        [r * turn, sign * r]
    };
    let first = if g.random::<bool>() { 1.0 } else { -1.0 };
    let (l1, l2) = (g.random_range(40.0..=120.0), g.random_range(60.0..=150.0));
    let (a1, a2) = (arc(&mut g, first), arc(&mut g, -first));
    t.path = vec![[l1, 0.0], a1, [l2, 0.0], a2, [3000.0, 0.0]];
    let v = draw(&mut g, speed);
    t.speed.speed_mps = v;
    let brakes = g.random::<f64>() < 1.0 / 3.0;
    let (brake_at, decel) =
        (hover_before_s + g.random_range(10.0..=40.0), g.random_range(1.5..=3.0));
    let drawn = if brakes {
        t.speed.kind = crate::sim::truck::SpeedKind::Brake;
        t.speed.at_s = brake_at;
        t.speed.decel_mps2 = decel;
        TruckDraw {
            speed_mps: v,
            brake_at_s: brake_at,
            decel_mps2: decel,
            deck_height_m: t.deck_height_m,
        }
    } else {
        t.speed.kind = crate::sim::truck::SpeedKind::Constant;
        TruckDraw { speed_mps: v, deck_height_m: t.deck_height_m, ..TruckDraw::default() }
    };
    // The world's truck, evaluated where it will be (the vibration's draws come from the same
    // stream the world uses, so this is the deck the run flies to).
    let truck = crate::sim::Truck::new(&cfg.truck, &mut rng::stream(seed, "truck"));
    let size = nalgebra::Vector2::from(cfg.platform.board_size_m);
    let deck = truck.platform_at(0.0, size);
    let start = Start {
        course_rad: deck.heading_rad,
        velocity_mps: deck.vel_in_world_mps,
        deck,
        heading_deg,
    };
    let at_land = truck.platform_at(hover_before_s, size);
    (drawn, start_behind_and_above(cfg, &mut g, &start, &at_land, prior_offset_m))
}

/// Where a moving deck is when the run starts, and how the helicopter starts with it.
struct Start {
    deck: crate::sim::PlatformTruth,
    /// The direction "behind" is against, and the velocity the helicopter flies with.
    course_rad: f64,
    velocity_mps: Vector3<f64>,
    /// The helicopter's yaw.
    heading_deg: f64,
}

/// Starts the helicopter 8-15 m behind the deck along its course and 5-6 m above it (two draws
/// from the profile's stream `g`, in this order), flying with it; the prior is the deck's
/// position at the landing command (`at_land`), off by `prior_offset_m`.
fn start_behind_and_above(
    cfg: &mut AirsideConfig,
    g: &mut rng::SimRng,
    start: &Start,
    at_land: &crate::sim::PlatformTruth,
    prior_offset_m: Vector3<f64>,
) -> PlatformPrior {
    let (sh, ch) = start.course_rad.sin_cos();
    let behind = g.random_range(8.0..=15.0);
    let above = g.random_range(5.0..=6.0);
    let p = start.deck.pos_in_world_m;
    cfg.initial.position_m = [p.x - behind * ch, p.y - behind * sh, p.z + above];
    cfg.initial.velocity_mps = start.velocity_mps.into();
    cfg.initial.yaw_deg = start.heading_deg;
    PlatformPrior {
        pos_in_world_m: at_land.pos_in_world_m + prior_offset_m,
        heading_rad: at_land.heading_rad,
    }
}

fn draw(rng: &mut rng::SimRng, r: (f64, f64)) -> f64 {
    if r.1 > r.0 { rng.random_range(r.0..=r.1) } else { r.0 }
}

/// The landing of run `seed` under `profile`, built on the base configuration, flown by a
/// helicopter whose parameters are drawn within `model_spread` (a fraction, 0: the configured
/// one) around the configured ones.
pub fn draw_run(
    base: &AirsideConfig,
    profile: Profile,
    seed: u64,
    model_spread: f64,
) -> (LandingRun, Conditions) {
    let r = profile.ranges();
    let mut g = rng::stream(seed, "campaign-conditions");
    let mut cfg = base.clone();
    let hover_before_s = 3.0;

    let wind = draw(&mut g, r.wind);
    let wind_from = g.random_range(0.0..std::f64::consts::TAU);
    cfg.wind.mean_mps = [-wind * wind_from.sin(), -wind * wind_from.cos(), 0.0];
    cfg.wind.gust_sigma_mps = draw(&mut g, r.gust);
    cfg.wind.gust_sigma_vertical_mps = 0.3 * cfg.wind.gust_sigma_mps;

    cfg.gps.noise_horizontal_m = draw(&mut g, r.gps_noise);
    cfg.gps.noise_vertical_m = 1.5 * cfg.gps.noise_horizontal_m;
    cfg.gps.bias_sigma_horizontal_m = draw(&mut g, r.gps_bias);
    cfg.gps.bias_sigma_vertical_m = 1.3 * cfg.gps.bias_sigma_horizontal_m;
    let (mut jump, mut jump_at) = (0.0, f64::NAN);
    if g.random::<f64>() < r.jump_probability {
        jump = draw(&mut g, r.jump);
        jump_at = hover_before_s + g.random_range(0.0..40.0);
        let dir = g.random_range(0.0..std::f64::consts::TAU);
        cfg.gps.scheduled_jumps = vec![[jump_at, jump * dir.cos(), jump * dir.sin(), 0.0]];
    }
    cfg.compass.noise_deg = draw(&mut g, r.compass_noise_deg);

    let heading = g.random_range(0.0..360.0);
    cfg.platform.heading_deg = heading;
    let platform =
        Vector3::new(cfg.platform.position_m[0], cfg.platform.position_m[1], cfg.platform.height_m);

    let prior_err = draw(&mut g, r.prior);
    let prior_dir = g.random_range(0.0..std::f64::consts::TAU);
    let prior = PlatformPrior {
        pos_in_world_m: platform
            + Vector3::new(prior_err * prior_dir.cos(), prior_err * prior_dir.sin(), 0.0),
        heading_rad: heading.to_radians(),
    };
    let start = draw(&mut g, r.start);
    let start_dir = g.random_range(0.0..std::f64::consts::TAU);
    cfg.initial.position_m = [
        platform.x + start * start_dir.cos(),
        platform.y + start * start_dir.sin(),
        platform.z + g.random_range(5.0..6.0),
    ];
    cfg.initial.yaw_deg = g.random_range(-180.0..180.0);

    let brightness = draw(&mut g, r.brightness);
    cfg.camera.brightness = brightness;
    cfg.camera.noise_sigma = r.image_noise;

    let model = ModelDraw::draw(seed, model_spread);
    model.apply(&mut cfg);

    let mut prior = prior;
    let mut truck = match profile.truck_speed() {
        Some(speed) => {
            let offset = prior.pos_in_world_m - platform;
            let (drawn, p) = draw_truck(&mut cfg, seed, speed, heading, hover_before_s, offset);
            prior = p;
            drawn
        }
        None => TruckDraw { deck_height_m: cfg.platform.height_m, ..TruckDraw::default() },
    };
    let ship = match profile.sea_state() {
        Some(sea_state) => {
            let offset = prior.pos_in_world_m - platform;
            let (drawn, p) = draw_ship(&mut cfg, seed, sea_state, heading, hover_before_s, offset);
            prior = p;
            // The deck's height column: the helideck's above the waterline.
            truck.deck_height_m = cfg.ship.deck_height_m;
            drawn
        }
        None => ShipDraw::default(),
    };

    let conditions = Conditions {
        wind_mps: wind,
        wind_from_deg: wind_from.to_degrees(),
        gust_sigma_mps: cfg.wind.gust_sigma_mps,
        gps_noise_m: cfg.gps.noise_horizontal_m,
        gps_bias_sigma_m: cfg.gps.bias_sigma_horizontal_m,
        gps_jump_m: jump,
        gps_jump_at_s: jump_at,
        compass_noise_deg: cfg.compass.noise_deg,
        prior_error_m: prior_err,
        start_distance_m: start,
        brightness,
        image_noise: r.image_noise,
        model,
        truck,
        ship,
    };
    (
        LandingRun { cfg, seed, prior, hover_before_s, max_time_s: 240.0, camera_tap_every: 0 },
        conditions,
    )
}

/// The campaign's `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub runs: usize,
    pub landed: usize,
    pub aborted: usize,
    /// Held above the board after the go-arounds ran out.
    pub held: usize,
    pub crashed: usize,
    pub timed_out: usize,
    /// Error statistics over the runs that came to rest (landed or crashed).
    pub mean_error_m: f64,
    pub median_error_m: f64,
    pub p95_error_m: f64,
    pub max_error_m: f64,
    /// Runs that came to rest within 0.5 m of the centre.
    pub within_0_5m: usize,
    pub mean_touchdown_speed_mps: f64,
    pub max_touchdown_speed_mps: f64,
    pub mean_time_s: f64,
    /// Horizontal error of the estimated platform in the world frame at the end of each run.
    pub mean_platform_estimate_error_m: f64,
    pub max_platform_estimate_error_m: f64,
    /// Go-arounds flown in all, and the runs that flew at least one.
    pub go_arounds: u64,
    pub runs_with_go_around: usize,
    pub p99_error_m: f64,
}

pub fn summarise(reports: &[LandingReport]) -> Summary {
    let count = |o: Outcome| reports.iter().filter(|r| r.outcome == o).count();
    let mut errors: Vec<f64> =
        reports.iter().map(|r| r.error_m).filter(|e| e.is_finite()).collect();
    errors.sort_by(f64::total_cmp);
    let mean =
        |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    let touch: Vec<f64> =
        reports.iter().map(|r| r.touchdown_speed_mps).filter(|v| v.is_finite()).collect();
    let times: Vec<f64> =
        reports.iter().filter(|r| r.outcome == Outcome::Landed).map(|r| r.time_s).collect();
    let plat: Vec<f64> =
        reports.iter().map(|r| r.platform_estimate_error_m).filter(|v| v.is_finite()).collect();
    Summary {
        runs: reports.len(),
        landed: count(Outcome::Landed),
        aborted: count(Outcome::Aborted),
        held: count(Outcome::Held),
        crashed: count(Outcome::Crashed),
        timed_out: count(Outcome::TimedOut),
        mean_error_m: mean(&errors),
        median_error_m: percentile_of_sorted(&errors, 0.5),
        p95_error_m: percentile_of_sorted(&errors, 0.95),
        max_error_m: errors.last().copied().unwrap_or(f64::NAN),
        within_0_5m: errors.iter().filter(|e| **e <= 0.5).count(),
        mean_touchdown_speed_mps: mean(&touch),
        max_touchdown_speed_mps: touch.iter().copied().fold(f64::NAN, f64::max),
        mean_time_s: mean(&times),
        mean_platform_estimate_error_m: mean(&plat),
        max_platform_estimate_error_m: plat.iter().copied().fold(f64::NAN, f64::max),
        go_arounds: reports.iter().map(|r| u64::from(r.go_arounds)).sum(),
        runs_with_go_around: reports.iter().filter(|r| r.go_arounds > 0).count(),
        p99_error_m: percentile_of_sorted(&errors, 0.99),
    }
}

/// A landing scatter plot like the paper's Fig. 8: a cross at the platform centre, circles at
/// 0.5 m and 1.0 m, a dot per landing (green landed, red otherwise), east to the right.
pub fn scatter_png(reports: &[LandingReport], size_px: u32) -> image::RgbImage {
    let mut img = image::RgbImage::from_pixel(size_px, size_px, image::Rgb([255, 255, 255]));
    let half_m = 1.25;
    let scale = f64::from(size_px) / (2.0 * half_m);
    let c = f64::from(size_px) / 2.0;
    let to_px = |e: f64, n: f64| (c + e * scale, c - n * scale);
    let grey = image::Rgb([225, 225, 225]);
    let mut g = -1.0;
    while g <= 1.0 + 1e-9 {
        let (x, _) = to_px(g, 0.0);
        let (_, y) = to_px(0.0, g);
        for k in 0..size_px {
            put(&mut img, x, f64::from(k), grey);
            put(&mut img, f64::from(k), y, grey);
        }
        g += 0.25;
    }
    for (r, col) in [(0.5, image::Rgb([90, 90, 90])), (1.0, image::Rgb([40, 40, 40]))] {
        let n = (r * scale * 8.0) as usize;
        for k in 0..n {
            let a = k as f64 / n as f64 * std::f64::consts::TAU;
            let (x, y) = to_px(r * a.cos(), r * a.sin());
            put(&mut img, x, y, col);
            put(&mut img, x + 0.5, y, col);
        }
    }
    let black = image::Rgb([0, 0, 0]);
    for k in -12..=12 {
        let (x, y) = to_px(0.0, 0.0);
        let d = f64::from(k);
        put(&mut img, x + d, y + d, black);
        put(&mut img, x + d, y - d, black);
        put(&mut img, x + d + 1.0, y + d, black);
        put(&mut img, x + d + 1.0, y - d, black);
    }
    for r in reports {
        if !(r.offset_m[0].is_finite() && r.offset_m[1].is_finite()) || r.error_m.is_nan() {
            continue;
        }
        let col = if r.outcome == Outcome::Landed {
            image::Rgb([20, 150, 40])
        } else {
            image::Rgb([210, 30, 30])
        };
        let (x, y) =
            to_px(r.offset_m[0].clamp(-half_m, half_m), r.offset_m[1].clamp(-half_m, half_m));
        for dy in -4..=4 {
            for dx in -4..=4 {
                if dx * dx + dy * dy <= 16 {
                    put(&mut img, x + f64::from(dx), y + f64::from(dy), col);
                }
            }
        }
    }
    img
}

fn put(img: &mut image::RgbImage, x: f64, y: f64, col: image::Rgb<u8>) {
    if x >= 0.0 && y >= 0.0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, col);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_reproducible_and_within_the_profile() {
        let base = AirsideConfig::defaults().unwrap();
        for seed in 0..50 {
            let (a, ca) = draw_run(&base, Profile::Default, seed, 0.0);
            let (_, cb) = draw_run(&base, Profile::Default, seed, 0.0);
            assert_eq!(format!("{ca:?}"), format!("{cb:?}"));
            assert!((0.0..=4.0).contains(&ca.wind_mps));
            assert!(
                ca.gust_sigma_mps >= 1.0 && ca.gps_bias_sigma_m >= 1.5 && ca.gps_noise_m >= 0.5
            );
            assert!(ca.compass_noise_deg >= 2.0);
            assert!((1.0..=3.0).contains(&ca.prior_error_m));
            assert!(ca.gps_jump_m == 0.0 || (1.0..=3.0).contains(&ca.gps_jump_m));
            assert!((0.4..=1.0).contains(&a.cfg.camera.brightness));
            assert!((a.cfg.camera.noise_sigma - 8.0).abs() < 1e-12, "image noise sigma 8");
            a.cfg.validate().unwrap();
        }
        let jumps = (0..200)
            .filter(|s| draw_run(&base, Profile::Default, *s, 0.0).1.gps_jump_m > 0.0)
            .count();
        assert!((70..130).contains(&jumps), "{jumps} of 200 runs jump");
    }

    #[test]
    #[allow(clippy::float_cmp)] // exact: a still platform has speed zero
    fn truck_profiles_put_the_board_on_a_truck_the_helicopter_starts_behind_and_above() {
        let base = AirsideConfig::defaults().unwrap();
        let mut brakes = 0;
        for seed in 0..300 {
            let (run, c) = draw_run(&base, Profile::Truck, seed, 0.0);
            let (_, d) = draw_run(&base, Profile::Default, seed, 0.0);
            // The default profile's wind, GPS and lighting, drawn the same for the seed.
            assert_eq!(
                format!("{:?}", (c.wind_mps, c.gps_noise_m, c.brightness)),
                format!("{:?}", (d.wind_mps, d.gps_noise_m, d.brightness))
            );
            assert_eq!(d.truck.speed_mps, 0.0);
            let t = &run.cfg.truck;
            assert!(t.enabled && (0.0..=10.0).contains(&c.truck.speed_mps));
            assert!((1.0..=3.0).contains(&t.deck_height_m));
            if c.truck.brake_at_s.is_finite() {
                brakes += 1;
                assert_eq!(t.speed.kind, crate::sim::truck::SpeedKind::Brake);
            }
            run.cfg.validate().unwrap();
            let truck = crate::sim::Truck::new(t, &mut rng::stream(seed, "truck"));
            let size = nalgebra::Vector2::from(run.cfg.platform.board_size_m);
            let deck = truck.platform_at(0.0, size);
            let rel = Vector3::from(run.cfg.initial.position_m) - deck.pos_in_world_m;
            let along = rel.x * deck.heading_rad.cos() + rel.y * deck.heading_rad.sin();
            assert!((-15.0..=-8.0).contains(&along) && (5.0..=6.0).contains(&rel.z), "{rel}");
            let at_land = truck.platform_at(run.hover_before_s, size);
            let prior_err = (run.prior.pos_in_world_m - at_land.pos_in_world_m).xy().norm();
            assert!((prior_err - c.prior_error_m).abs() < 1e-9);
            let (fast, cf) = draw_run(&base, Profile::TruckFast, seed, 0.0);
            assert!((10.0..=15.0).contains(&cf.truck.speed_mps));
            fast.cfg.validate().unwrap();
        }
        assert!((75..125).contains(&brakes), "{brakes} of 300 runs brake");
    }

    #[test]
    fn ship_profiles_put_the_board_on_a_ship_the_helicopter_starts_astern_and_above() {
        let base = AirsideConfig::defaults().unwrap();
        let (mut slow, mut fast, mut head, mut following) = (0, 0, 0, 0);
        for seed in 0..200 {
            let (run, c) = draw_run(&base, Profile::Ship, seed, 0.0);
            let (_, d) = draw_run(&base, Profile::Default, seed, 0.0);
            // The default profile's wind, GPS and lighting, drawn the same for the seed.
            assert_eq!(
                format!("{:?}", (c.wind_mps, c.gps_noise_m, c.brightness, c.prior_error_m)),
                format!("{:?}", (d.wind_mps, d.gps_noise_m, d.brightness, d.prior_error_m))
            );
            assert_eq!(d.ship.sea_state, 0);
            let s = &run.cfg.ship;
            assert!(s.enabled && !run.cfg.truck.enabled && s.airwake.enabled && s.lock.enabled);
            assert_eq!(c.ship.sea_state, 4);
            assert!((c.ship.hs_m - 1.88).abs() < 1e-12 && (c.ship.tp_s - 8.8).abs() < 1e-12);
            assert!((0.0..=8.0).contains(&c.ship.speed_mps));
            assert!((0.0..360.0).contains(&c.ship.wave_heading_deg));
            slow += usize::from(c.ship.speed_mps < 2.0);
            fast += usize::from(c.ship.speed_mps > 6.0);
            head += usize::from((135.0..225.0).contains(&c.ship.wave_heading_deg));
            following += usize::from(!(45.0..315.0).contains(&c.ship.wave_heading_deg));
            assert_eq!(
                run.cfg.ekf.platform_motion,
                crate::fusion::ekf_config::PlatformMotion::Moving
            );
            run.cfg.validate().unwrap();
            let ship = crate::sim::Ship::new(s, &mut rng::stream(seed, "ship"));
            let size = nalgebra::Vector2::from(run.cfg.platform.board_size_m);
            let deck = ship.platform_at(0.0, size);
            let rel = Vector3::from(run.cfg.initial.position_m) - deck.pos_in_world_m;
            let h = s.heading_deg.to_radians();
            let along = rel.x * h.cos() + rel.y * h.sin();
            assert!((-15.0..=-8.0).contains(&along) && (5.0..=6.0).contains(&rel.z), "{rel}");
            let at_land = ship.platform_at(run.hover_before_s, size);
            let prior_err = (run.prior.pos_in_world_m - at_land.pos_in_world_m).xy().norm();
            assert!((prior_err - c.prior_error_m).abs() < 1e-9);
            let (rough, r) = draw_run(&base, Profile::ShipSs5, seed, 0.0);
            assert_eq!(r.ship.sea_state, 5);
            rough.cfg.validate().unwrap();
        }
        assert!(
            slow > 20 && fast > 20 && head > 25 && following > 25,
            "{slow} {fast} {head} {following}"
        );
    }

    #[test]
    fn a_model_spread_scales_the_plant_only_and_leaves_the_conditions_alone() {
        let base = AirsideConfig::defaults().unwrap();
        let (nominal, c0) = draw_run(&base, Profile::Windy, 11, 0.0);
        assert_eq!(c0.model, ModelDraw::default());
        let mut seen = [f64::INFINITY, f64::NEG_INFINITY];
        for seed in 0..200 {
            let (run, c) = draw_run(&base, Profile::Windy, seed, 0.2);
            let (plain, p) = draw_run(&base, Profile::Windy, seed, 0.0);
            // The profile's draws do not move with the spread.
            assert_eq!(format!("{:?}", c.wind_mps), format!("{:?}", p.wind_mps));
            assert_eq!(
                format!("{:?}", run.cfg.initial.position_m),
                format!("{:?}", plain.cfg.initial.position_m)
            );
            let m = c.model;
            for f in m.factors() {
                assert!((0.8..=1.2).contains(&f), "{m:?}");
                seen = [seen[0].min(f), seen[1].max(f)];
            }
            assert!((run.cfg.heli.mass_kg - base.heli.mass_kg * m.mass).abs() < 1e-12);
            assert!(
                (run.cfg.camera.latency_s - base.camera.latency_s * m.camera_latency).abs() < 1e-12
            );
            // The flight stack's own model stays the configured one.
            assert_eq!(format!("{:?}", run.cfg.ekf), format!("{:?}", plain.cfg.ekf));
            assert_eq!(format!("{:?}", run.cfg.control), format!("{:?}", plain.cfg.control));
            run.cfg.validate().unwrap();
        }
        assert!(seen[0] < 0.82 && seen[1] > 1.18, "the draws cover the range: {seen:?}");
        assert!((nominal.cfg.heli.mass_kg - base.heli.mass_kg).abs() < 1e-12);
    }
}
