//! The vehicle the platform rides on (`[truck]`): a path on the ground plane made of straight
//! stretches and arcs, a speed profile along it, a deck at a height above the road, and road
//! vibration (heave, roll and pitch). Everything is a pure function of time and of the phases
//! and frequencies drawn once from the truck's own random stream, so a run is repeatable and the
//! vehicle never reacts to the helicopter.
//!
//! Frames: world ENU, metres (the road is z = 0). The deck frame has its origin at the board's
//! centre on the deck's top, x forward along the truck's heading, y left, z up; it is the world
//! rotated by heading (about z), then pitch (about y), then roll (about x), ZYX as the body's.
//! Heading is measured from world x towards world y; a positive arc radius turns left.

use nalgebra::{Rotation3, Vector2, Vector3};
use rand::Rng;
use serde::Deserialize;

use flight::config::{ConfigError, check};

use super::surface::PlatformTruth;
use crate::rng::SimRng;

/// Sinusoids summed per vibration axis: enough for a broadband look, few enough to stay cheap.
const VIBRATION_TONES: usize = 5;

/// Speed phases are laid out this far ahead (a stop-and-go cycle repeats until then; after it
/// the last speed holds).
const PROFILE_HORIZON_S: f64 = 3600.0;

/// `[truck]`: the platform on a moving vehicle. Off by default: the platform stands still where
/// `[platform]` puts it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruckConfig {
    pub enabled: bool,
    /// Height of the deck's top (the board's top) above the road.
    pub deck_height_m: f64,
    /// The board's centre at time zero, world x/y.
    pub start_m: [f64; 2],
    /// The truck's heading at time zero.
    pub start_heading_deg: f64,
    /// The path from the start: each `[length_m, radius_m]`, radius 0 for a straight stretch,
    /// positive for a left turn, negative for a right one. Past its end the truck drives straight.
    pub path: Vec<[f64; 2]>,
    pub speed: SpeedConfig,
    pub vibration: VibrationConfig,
    pub wake: super::wake::WakeConfig,
}

/// `[truck.speed]`: the speed along the path.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedConfig {
    pub kind: SpeedKind,
    /// The speed at time zero (and the cruise speed of stop-and-go).
    pub speed_mps: f64,
    /// `accelerate`: the speed it accelerates to.
    pub to_mps: f64,
    /// `accelerate` and `brake`: when the change begins.
    pub at_s: f64,
    pub accel_mps2: f64,
    pub decel_mps2: f64,
    /// `stop_and_go`: time at cruise speed, and standing, in each cycle.
    pub go_s: f64,
    pub stop_s: f64,
}

/// The `[truck.speed] kind` key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpeedKind {
    Constant,
    Accelerate,
    Brake,
    StopAndGo,
}

/// `[truck.vibration]`: the road's excitation of the deck, RMS values.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VibrationConfig {
    pub heave_m: f64,
    pub roll_deg: f64,
    pub pitch_deg: f64,
    /// Band the tones are drawn from (a loaded truck's body modes lie near 1-3 Hz).
    pub band_hz: [f64; 2],
}

impl TruckConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "deck_height_m", self.deck_height_m, 1.0, 3.0)?;
        check::all_finite(s, "start_m", &self.start_m)?;
        check::finite(s, "start_heading_deg", self.start_heading_deg)?;
        for seg in &self.path {
            check::all_finite(s, "path", seg)?;
            check::rule(seg[0] > 0.0, s, "path", seg, "every length must be greater than zero")?;
            check::rule(
                seg[1] == 0.0 || seg[1].abs() >= 30.0,
                s,
                "path",
                seg,
                "a radius is 0 (straight) or at least 30 m in size",
            )?;
        }
        self.speed.validate(&format!("{s}.speed"))?;
        self.vibration.validate(&format!("{s}.vibration"))?;
        self.wake.validate(&format!("{s}.wake"))
    }
}

impl SpeedConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "speed_mps", self.speed_mps, 0.0, 40.0)?;
        check::in_range(s, "to_mps", self.to_mps, 0.0, 40.0)?;
        check::non_negative(s, "at_s", self.at_s)?;
        check::in_range(s, "accel_mps2", self.accel_mps2, 0.01, 10.0)?;
        check::in_range(s, "decel_mps2", self.decel_mps2, 0.01, 10.0)?;
        check::positive(s, "go_s", self.go_s)?;
        check::non_negative(s, "stop_s", self.stop_s)
    }
}

impl VibrationConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "heave_m", self.heave_m, 0.0, 0.1)?;
        check::in_range(s, "roll_deg", self.roll_deg, 0.0, 5.0)?;
        check::in_range(s, "pitch_deg", self.pitch_deg, 0.0, 5.0)?;
        check::all_positive(s, "band_hz", &self.band_hz)?;
        check::rule(
            self.band_hz[0] <= self.band_hz[1],
            s,
            "band_hz",
            self.band_hz,
            "the band's low end must not exceed its high end",
        )
    }
}

/// One stretch of constant acceleration along the path.
#[derive(Debug, Clone, Copy)]
struct Phase {
    start_s: f64,
    /// Distance along the path and speed at its start.
    dist_m: f64,
    speed_mps: f64,
    acc_mps2: f64,
}

/// One stretch of constant curvature of the path.
#[derive(Debug, Clone, Copy)]
struct Segment {
    /// Distance along the path at its start, and the pose there.
    dist_m: f64,
    xy: Vector2<f64>,
    heading_rad: f64,
    /// 1 / radius, 0 for straight.
    curvature: f64,
}

/// One sinusoid of the vibration: amplitude, angular frequency, phase.
#[derive(Debug, Clone, Copy)]
struct Tone {
    amp: f64,
    omega: f64,
    phase: f64,
}

/// Along-track kinematics at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlongTrack {
    pub dist_m: f64,
    pub speed_mps: f64,
    pub acc_mps2: f64,
}

/// The path's geometry at one distance along it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    pub xy: Vector2<f64>,
    pub heading_rad: f64,
    pub curvature: f64,
}

/// The truck: its path, speed profile and vibration, ready to evaluate at any time.
#[derive(Debug, Clone)]
pub struct Truck {
    deck_height_m: f64,
    phases: Vec<Phase>,
    segments: Vec<Segment>,
    /// Heave, roll, pitch.
    tones: [Vec<Tone>; 3],
}

impl Truck {
    /// The truck from its configuration; the vibration's tones are drawn from `rng` (the
    /// truck's own stream) here and never again.
    pub fn new(cfg: &TruckConfig, rng: &mut SimRng) -> Self {
        let start_xy = Vector2::from(cfg.start_m);
        let mut segments = Vec::with_capacity(cfg.path.len() + 1);
        let (mut dist, mut xy, mut heading) = (0.0, start_xy, cfg.start_heading_deg.to_radians());
        for &[length, radius] in &cfg.path {
            let curvature = if radius == 0.0 { 0.0 } else { 1.0 / radius };
            let seg = Segment { dist_m: dist, xy, heading_rad: heading, curvature };
            let end = seg.at(dist + length);
            segments.push(seg);
            (dist, xy, heading) = (dist + length, end.xy, end.heading_rad);
        }
        segments.push(Segment { dist_m: dist, xy, heading_rad: heading, curvature: 0.0 });

        let v = &cfg.vibration;
        let rms = [v.heave_m, v.roll_deg.to_radians(), v.pitch_deg.to_radians()];
        // A sum of n unit sinusoids of distinct frequencies has an RMS of sqrt(n / 2).
        let scale = (2.0 / VIBRATION_TONES as f64).sqrt();
        // One tone in each of n equal parts of the band, so they cover it and stay apart.
        let part = (v.band_hz[1] - v.band_hz[0]) / VIBRATION_TONES as f64;
        let tones = rms.map(|r| {
            (0..VIBRATION_TONES)
                .map(|i| {
                    let u: f64 = rng.random();
                    let f = v.band_hz[0] + (i as f64 + u) * part;
                    let phase = rng.random_range(0.0..std::f64::consts::TAU);
                    Tone { amp: r * scale, omega: std::f64::consts::TAU * f, phase }
                })
                .collect()
        });
        Self { deck_height_m: cfg.deck_height_m, phases: speed_phases(&cfg.speed), segments, tones }
    }

    /// Distance, speed and acceleration along the path at time `t_s`.
    pub fn along_track(&self, t_s: f64) -> AlongTrack {
        let i = self.phases.partition_point(|p| p.start_s <= t_s).saturating_sub(1);
        let p = self.phases[i];
        let dt = (t_s - p.start_s).max(0.0);
        AlongTrack {
            dist_m: p.dist_m + p.speed_mps * dt + 0.5 * p.acc_mps2 * dt * dt,
            speed_mps: p.speed_mps + p.acc_mps2 * dt,
            acc_mps2: p.acc_mps2,
        }
    }

    /// The path's point `dist_m` along it.
    pub fn path_at(&self, dist_m: f64) -> PathPoint {
        let i = self.segments.partition_point(|s| s.dist_m <= dist_m).saturating_sub(1);
        self.segments[i].at(dist_m)
    }

    /// Heave, roll, pitch and their first and second time derivatives at `t_s`.
    fn vibration(&self, t_s: f64) -> [[f64; 3]; 3] {
        self.tones.each_ref().map(|tones| {
            tones.iter().fold([0.0; 3], |[x, dx, ddx], t| {
                let (s, c) = (t.omega * t_s + t.phase).sin_cos();
                [x + t.amp * s, dx + t.amp * t.omega * c, ddx - t.amp * t.omega * t.omega * s]
            })
        })
    }

    /// The deck as it truly is at `t_s`, carrying a board of `size_m`.
    pub fn platform_at(&self, t_s: f64, size_m: Vector2<f64>) -> PlatformTruth {
        let a = self.along_track(t_s);
        let p = self.path_at(a.dist_m);
        let [heave, roll, pitch] = self.vibration(t_s);
        let (sh, ch) = p.heading_rad.sin_cos();
        let tangent = Vector3::new(ch, sh, 0.0);
        let left = Vector3::new(-sh, ch, 0.0);
        let heading_rate = a.speed_mps * p.curvature;
        // Small vibration angles: their rates add to the heading's rate in the truck's axes.
        let rate_in_truck = Vector3::new(roll[1], pitch[1], heading_rate);
        PlatformTruth {
            pos_in_world_m: Vector3::new(p.xy.x, p.xy.y, self.deck_height_m + heave[0]),
            heading_rad: p.heading_rad,
            size_m,
            roll_rad: roll[0],
            pitch_rad: pitch[0],
            vel_in_world_mps: tangent * a.speed_mps + Vector3::z() * heave[1],
            acc_in_world_mps2: tangent * a.acc_mps2
                + left * (a.speed_mps * heading_rate)
                + Vector3::z() * heave[2],
            rate_in_world_radps: Rotation3::from_axis_angle(&Vector3::z_axis(), p.heading_rad)
                * rate_in_truck,
        }
    }
}

impl Segment {
    fn at(&self, dist_m: f64) -> PathPoint {
        let ds = dist_m - self.dist_m;
        let k = self.curvature;
        let heading = self.heading_rad + k * ds;
        let (s0, c0) = self.heading_rad.sin_cos();
        let xy = if k == 0.0 {
            self.xy + Vector2::new(c0, s0) * ds
        } else {
            let (s1, c1) = heading.sin_cos();
            self.xy + Vector2::new(s1 - s0, c0 - c1) / k
        };
        PathPoint { xy, heading_rad: heading, curvature: k }
    }
}

/// The speed profile as stretches of constant acceleration, starting at time zero.
fn speed_phases(cfg: &SpeedConfig) -> Vec<Phase> {
    let v0 = cfg.speed_mps;
    // (duration, acceleration); the last holds for ever.
    let mut plan: Vec<(f64, f64)> = Vec::new();
    match cfg.kind {
        SpeedKind::Constant => {}
        SpeedKind::Accelerate => {
            let dv = cfg.to_mps - v0;
            let acc = if dv >= 0.0 { cfg.accel_mps2 } else { -cfg.decel_mps2 };
            plan.push((cfg.at_s, 0.0));
            plan.push((dv / acc, acc));
        }
        SpeedKind::Brake => {
            plan.push((cfg.at_s, 0.0));
            plan.push((v0 / cfg.decel_mps2, -cfg.decel_mps2));
        }
        SpeedKind::StopAndGo => {
            let cycle = cfg.go_s + v0 / cfg.decel_mps2 + cfg.stop_s + v0 / cfg.accel_mps2;
            let cycles = (PROFILE_HORIZON_S / cycle).ceil() as usize;
            for _ in 0..cycles {
                plan.push((cfg.go_s, 0.0));
                plan.push((v0 / cfg.decel_mps2, -cfg.decel_mps2));
                plan.push((cfg.stop_s, 0.0));
                plan.push((v0 / cfg.accel_mps2, cfg.accel_mps2));
            }
        }
    }
    let mut phases = Vec::with_capacity(plan.len() + 1);
    let mut p = Phase { start_s: 0.0, dist_m: 0.0, speed_mps: v0, acc_mps2: 0.0 };
    for (dur, acc) in plan {
        if dur <= 0.0 {
            continue;
        }
        p.acc_mps2 = acc;
        phases.push(p);
        p = Phase {
            start_s: p.start_s + dur,
            dist_m: p.dist_m + p.speed_mps * dur + 0.5 * acc * dur * dur,
            // Exactly zero at the end of a stop, not a rounding below it.
            speed_mps: (p.speed_mps + acc * dur).max(0.0),
            acc_mps2: 0.0,
        };
    }
    phases.push(p);
    phases
}

#[cfg(test)]
mod tests;
