//! [`Geodetic`] points and the executor's [`LocalFrame`]: exact WGS-84 conversion between
//! latitude/longitude/altitude and local ENU metres, through Earth-centred Earth-fixed
//! coordinates (`map_3d`, no flat-earth approximation).

use crate::Enu;
use map_3d::Ellipsoid;
use serde::{Deserialize, Serialize};

/// WGS-84 latitude and longitude (degrees) and altitude (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Geodetic {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

impl Geodetic {
    pub const fn new(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Geodetic {
        Geodetic { lat_deg, lon_deg, alt_m }
    }

    /// PX4 SITL's default home (Zürich, Irchel park): the stub's default depot, and the dry
    /// run's origin when a mission names none.
    pub const PX4_SITL_HOME: Geodetic = Geodetic::new(47.397742, 8.545594, 488.0);
}

/// The ENU frame tangent to the WGS-84 ellipsoid at `origin`: east, north and up (along the
/// ellipsoid's normal) of the origin, in metres. Altitudes are above the ellipsoid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalFrame {
    origin: Geodetic,
}

impl LocalFrame {
    pub const fn new(origin: Geodetic) -> LocalFrame {
        LocalFrame { origin }
    }

    pub fn origin(&self) -> Geodetic {
        self.origin
    }

    /// Where `p` is in this frame.
    pub fn to_enu(&self, p: Geodetic) -> Enu {
        let o = self.origin;
        let (east, north, up) = map_3d::geodetic2enu(
            p.lat_deg.to_radians(),
            p.lon_deg.to_radians(),
            p.alt_m,
            o.lat_deg.to_radians(),
            o.lon_deg.to_radians(),
            o.alt_m,
            Ellipsoid::WGS84,
        );
        Enu::new(east, north, up)
    }

    /// The geodetic point at `e` in this frame.
    pub fn to_geodetic(&self, e: Enu) -> Geodetic {
        let o = self.origin;
        let (lat, lon, alt_m) = map_3d::enu2geodetic(
            e.east(),
            e.north(),
            e.up(),
            o.lat_deg.to_radians(),
            o.lon_deg.to_radians(),
            o.alt_m,
            Ellipsoid::WGS84,
        );
        Geodetic::new(lat.to_degrees(), lon.to_degrees(), alt_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HOME: Geodetic = Geodetic::PX4_SITL_HOME;
    const FRAME: LocalFrame = LocalFrame::new(HOME);

    fn assert_close(got: Enu, want: [f64; 3], tol_m: f64) {
        let err = got.distance(Enu::new(want[0], want[1], want[2]));
        assert!(err < tol_m, "got {got:?}, want {want:?}, off by {err} m");
    }

    // Expected values below were computed independently with mpmath at 40 digits from the
    // WGS-84 definitions (a = 6378137 m, f = 1/298.257223563, e² = f(2 − f)):
    //   N(φ) = a / √(1 − e² sin²φ)
    //   ECEF = ((N+h) cosφ cosλ, (N+h) cosφ sinλ, (N(1−e²)+h) sinφ)
    //   ENU  = R(φ0, λ0) · (ECEF − ECEF0), rows of R the east, north and up unit vectors.
    // Cross-checks by arc length, with M(φ) = a(1−e²) / (1 − e² sin²φ)^{3/2}:
    //   north: (M + h)·Δφ = 111.18712 m;  east: (N + h) cosφ · sin Δλ = 75.495508 m (exact).
    // The small up (and, going east, north) components are the Earth curving away from the
    // tangent plane.

    #[test]
    fn a_thousandth_of_a_degree_north() {
        let enu = FRAME.to_enu(Geodetic::new(HOME.lat_deg + 0.001, HOME.lon_deg, HOME.alt_m));
        assert_close(enu, [0.0, 111.187123244581, -0.000970290721587], 1e-6);
    }

    #[test]
    fn a_thousandth_of_a_degree_east() {
        let enu = FRAME.to_enu(Geodetic::new(HOME.lat_deg, HOME.lon_deg + 0.001, HOME.alt_m));
        assert_close(enu, [75.495508337663, 0.000484939818762, -0.000445960294774], 1e-6);
    }

    #[test]
    fn straight_up() {
        let enu = FRAME.to_enu(Geodetic::new(HOME.lat_deg, HOME.lon_deg, HOME.alt_m + 100.0));
        assert_close(enu, [0.0, 0.0, 100.0], 1e-6);
    }

    #[test]
    fn origin_maps_to_zero_and_back() {
        assert_close(FRAME.to_enu(HOME), [0.0; 3], 1e-9);
        let back = FRAME.to_geodetic(Enu::ZERO);
        assert!((back.lat_deg - HOME.lat_deg).abs() < 1e-12 && (back.lon_deg - HOME.lon_deg).abs() < 1e-12);
        assert!((back.alt_m - HOME.alt_m).abs() < 1e-6);
    }

    #[test]
    fn round_trip_is_below_a_millimetre() {
        let origins = [
            HOME,
            Geodetic::new(-33.8688, 151.2093, 0.0), // southern/eastern hemisphere
            Geodetic::new(0.0, -179.9, -20.0),      // equator, near the antimeridian
            Geodetic::new(89.99, 0.0, 2800.0),      // next to the pole
        ];
        let offsets = [[0.3, -0.7, 0.1], [120.0, 40.0, 15.0], [-950.0, 2300.0, -50.0], [25_000.0, -40_000.0, 3000.0]];
        for origin in origins {
            let frame = LocalFrame::new(origin);
            for [e, n, u] in offsets {
                let enu = Enu::new(e, n, u);
                let back = frame.to_enu(frame.to_geodetic(enu));
                assert!(back.distance(enu) < 1e-3, "origin {origin:?}, enu {enu:?} came back as {back:?}");
            }
        }
    }
}
