//! Where the simulated world is on the Earth (`[geo]`), and the conversions between the world
//! frame and what MAVLink speaks.
//!
//! Frames: the world is ENU metres (x east, y north, z up) with z = 0 the ground; MAVLink's local
//! frame is NED metres (x north, y east, z down) with the same origin; geodetic positions are
//! WGS-84 latitude and longitude in degrees with altitude above mean sea level in metres.
//!
//! Geodetic positions use the tangent plane at the origin (east and north scaled by the
//! WGS-84 meridian and prime-vertical radii of curvature at the origin's latitude): within the
//! ±10 km a command may reach, it is off by less than a centimetre per kilometre from the
//! ellipsoid, far under the GPS's noise.

use nalgebra::Vector3;
use serde::Deserialize;

use flight::config::{ConfigError, check};

/// WGS-84 semi-major axis and first eccentricity squared.
const WGS84_A_M: f64 = 6_378_137.0;
const WGS84_E2: f64 = 6.694_379_990_14e-3;

/// `[geo]`: the geodetic position of the world's origin.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeoConfig {
    /// Latitude of the origin, degrees north (−90, 90 exclusive: the tangent plane needs a
    /// defined east).
    pub origin_lat_deg: f64,
    /// Longitude of the origin, degrees east, [−180, 180].
    pub origin_lon_deg: f64,
    /// Altitude of the ground (world z = 0) above mean sea level, metres.
    pub origin_alt_m: f64,
}

impl GeoConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "origin_lat_deg", self.origin_lat_deg, -89.0, 89.0)?;
        check::in_range(s, "origin_lon_deg", self.origin_lon_deg, -180.0, 180.0)?;
        check::in_range(s, "origin_alt_m", self.origin_alt_m, -500.0, 9000.0)
    }

    /// Metres per radian of latitude and of longitude at the origin.
    fn radii_m(&self) -> (f64, f64) {
        let (s, c) = self.origin_lat_deg.to_radians().sin_cos();
        let w = 1.0 - WGS84_E2 * s * s;
        let meridian = WGS84_A_M * (1.0 - WGS84_E2) / (w * w.sqrt());
        let normal = WGS84_A_M / w.sqrt();
        (meridian, normal * c)
    }

    /// A world point as latitude, longitude (degrees) and altitude above mean sea level.
    pub fn to_geodetic(&self, p: &Vector3<f64>) -> Geodetic {
        let (m_lat, m_lon) = self.radii_m();
        Geodetic {
            lat_deg: self.origin_lat_deg + (p.y / m_lat).to_degrees(),
            lon_deg: self.origin_lon_deg + (p.x / m_lon).to_degrees(),
            alt_m: self.origin_alt_m + p.z,
        }
    }

    /// The world point at a latitude and longitude (degrees), at world height `z_m`.
    pub fn to_world(&self, lat_deg: f64, lon_deg: f64, z_m: f64) -> Vector3<f64> {
        let (m_lat, m_lon) = self.radii_m();
        // The shorter way round across the antimeridian.
        let dlon = (lon_deg - self.origin_lon_deg + 540.0).rem_euclid(360.0) - 180.0;
        Vector3::new(
            dlon.to_radians() * m_lon,
            (lat_deg - self.origin_lat_deg).to_radians() * m_lat,
            z_m,
        )
    }
}

/// A geodetic position: WGS-84 degrees, altitude above mean sea level in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geodetic {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

/// A world (ENU) vector in MAVLink's local NED frame.
pub fn enu_to_ned(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// A NED vector in the world (ENU) frame (the same swap: it is its own inverse).
pub fn ned_to_enu(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// A world yaw (counter-clockwise from east, radians) as a NED heading (clockwise from north),
/// in (−π, π].
pub fn yaw_enu_to_ned(yaw_rad: f64) -> f64 {
    wrap_pi(std::f64::consts::FRAC_PI_2 - yaw_rad)
}

/// A NED heading as a world yaw (the same reflection: its own inverse).
pub fn yaw_ned_to_enu(heading_rad: f64) -> f64 {
    wrap_pi(std::f64::consts::FRAC_PI_2 - heading_rad)
}

/// The world's Euler angles `[roll, pitch, yaw]` (ZYX, body FLU; pitch positive nose down) as
/// MAVLink's (ZYX, body FRD in NED; pitch positive nose up).
pub fn euler_enu_to_ned(e: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(e.x, -e.y, yaw_enu_to_ned(e.z))
}

/// The Euler rates likewise (the yaw rate changes sign with the yaw).
pub fn euler_rate_enu_to_ned(r: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(r.x, -r.y, -r.z)
}

/// An angle in (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    use std::f64::consts::PI;
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI { w + 2.0 * PI } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn geo() -> GeoConfig {
        GeoConfig { origin_lat_deg: 47.397742, origin_lon_deg: 8.545594, origin_alt_m: 488.0 }
    }

    #[test]
    fn enu_to_ned_swaps_north_and_east_and_flips_up() {
        let ned = enu_to_ned(&Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(ned, Vector3::new(2.0, 1.0, -3.0));
        assert_eq!(ned_to_enu(&ned), Vector3::new(1.0, 2.0, 3.0));
    }

    #[test]
    fn yaw_east_is_heading_90_and_north_is_0() {
        assert!((yaw_enu_to_ned(0.0) - FRAC_PI_2).abs() < 1e-12);
        assert!(yaw_enu_to_ned(FRAC_PI_2).abs() < 1e-12);
        // West: ENU π, NED −π/2 (270°).
        assert!((yaw_enu_to_ned(PI) + FRAC_PI_2).abs() < 1e-12);
        for y in [-3.0, -1.0, 0.3, 2.9] {
            assert!((wrap_pi(yaw_ned_to_enu(yaw_enu_to_ned(y))) - wrap_pi(y)).abs() < 1e-12);
        }
    }

    #[test]
    fn nose_down_pitch_is_negative_in_ned() {
        let e = euler_enu_to_ned(&Vector3::new(0.1, 0.2, 0.0));
        assert!((e.x - 0.1).abs() < 1e-12 && (e.y + 0.2).abs() < 1e-12);
        assert!((e.z - FRAC_PI_2).abs() < 1e-12);
        assert_eq!(
            euler_rate_enu_to_ned(&Vector3::new(0.1, 0.2, 0.3)),
            Vector3::new(0.1, -0.2, -0.3)
        );
    }

    #[test]
    fn the_origin_is_the_configured_point_and_round_trips() {
        let g = geo();
        let o = g.to_geodetic(&Vector3::zeros());
        assert!((o.lat_deg - g.origin_lat_deg).abs() < 1e-12);
        assert!((o.lon_deg - g.origin_lon_deg).abs() < 1e-12);
        assert!((o.alt_m - 488.0).abs() < 1e-12);
        let p = Vector3::new(1234.5, -987.6, 12.0);
        let q = g.to_geodetic(&p);
        let back = g.to_world(q.lat_deg, q.lon_deg, q.alt_m - g.origin_alt_m);
        assert!((back - p).norm() < 1e-6, "{back}");
    }

    /// 100 m north is about 100 / 111 200 of a degree of latitude here; 100 m east is that over
    /// cos(latitude) (within the ellipsoid's few tenths of a percent).
    #[test]
    fn a_hundred_metres_is_the_expected_fraction_of_a_degree() {
        let g = geo();
        let n = g.to_geodetic(&Vector3::new(0.0, 100.0, 0.0));
        let e = g.to_geodetic(&Vector3::new(100.0, 0.0, 0.0));
        let dlat = n.lat_deg - g.origin_lat_deg;
        let dlon = e.lon_deg - g.origin_lon_deg;
        assert!((dlat * 111_200.0 / 100.0 - 1.0).abs() < 0.003, "{dlat}");
        let cos = g.origin_lat_deg.to_radians().cos();
        assert!((dlon * 111_320.0 * cos / 100.0 - 1.0).abs() < 0.004, "{dlon}");
        assert!((n.lon_deg - g.origin_lon_deg).abs() < 1e-12);
    }

    #[test]
    fn the_antimeridian_is_crossed_the_short_way() {
        let g = GeoConfig { origin_lat_deg: 0.0, origin_lon_deg: 179.9999, origin_alt_m: 0.0 };
        let p = g.to_world(0.0, -179.9999, 0.0);
        assert!(p.x > 0.0 && p.x < 30.0, "{p}");
    }

    #[test]
    fn bad_origins_are_refused() {
        let mut g = geo();
        g.origin_lat_deg = f64::NAN;
        assert!(g.validate("geo").is_err());
        let mut g = geo();
        g.origin_lat_deg = 90.0;
        assert!(g.validate("geo").unwrap_err().to_string().contains("geo.origin_lat_deg"));
        let mut g = geo();
        g.origin_lon_deg = 181.0;
        assert!(g.validate("geo").is_err());
        assert!(geo().validate("geo").is_ok());
    }
}
