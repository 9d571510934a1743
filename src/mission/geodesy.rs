//! Local tangent plane geodesy: WGS-84 geodetic coordinates ⇄ the mission's local ENU frame.
//!
//! The mission works in local metres (x east, y north, z up of a [`GeoOrigin`]); this module
//! owns the conversion to and from latitude/longitude/altitude, exact (no flat-earth
//! approximation) via Earth-centred Earth-fixed (ECEF) coordinates. The mission file uses it
//! to resolve points given as lat/lon; the executor uses it to send global setpoints.
//! Angles are degrees, altitudes metres above the WGS-84 ellipsoid.
use super::GeoOrigin;
use nalgebra::{Matrix3, Vector3};

/// WGS-84 semi-major axis (m).
const A: f64 = 6_378_137.0;
/// WGS-84 flattening.
const F: f64 = 1.0 / 298.257_223_563;
/// First eccentricity squared, e² = f(2 − f).
const E2: f64 = F * (2.0 - F);

/// ENU coordinates (m) relative to `origin` of the point at `lat`, `lon` (degrees), `alt_m`.
pub fn geodetic_to_enu(origin: &GeoOrigin, lat: f64, lon: f64, alt_m: f64) -> Vector3<f64> {
    let o = geodetic_to_ecef(origin.lat, origin.lon, origin.alt_m);
    ecef_to_enu_rotation(origin) * (geodetic_to_ecef(lat, lon, alt_m) - o)
}

/// `(lat, lon, alt_m)` (degrees, degrees, m) of the point `enu` metres from `origin`.
pub fn enu_to_geodetic(origin: &GeoOrigin, enu: &Vector3<f64>) -> (f64, f64, f64) {
    let o = geodetic_to_ecef(origin.lat, origin.lon, origin.alt_m);
    // The rotation is orthonormal, so its transpose is its inverse.
    ecef_to_geodetic(&(o + ecef_to_enu_rotation(origin).transpose() * enu))
}

fn geodetic_to_ecef(lat: f64, lon: f64, alt_m: f64) -> Vector3<f64> {
    let (sin_lat, cos_lat) = lat.to_radians().sin_cos();
    let (sin_lon, cos_lon) = lon.to_radians().sin_cos();
    // Prime vertical radius of curvature.
    let n = A / (1.0 - E2 * sin_lat * sin_lat).sqrt();
    Vector3::new((n + alt_m) * cos_lat * cos_lon, (n + alt_m) * cos_lat * sin_lon, (n * (1.0 - E2) + alt_m) * sin_lat)
}

fn ecef_to_geodetic(p: &Vector3<f64>) -> (f64, f64, f64) {
    let lon = p.y.atan2(p.x);
    let r = p.x.hypot(p.y); // distance from the polar axis
                            // Fixed-point iteration on latitude. Each step shrinks the error by a factor of about e²
                            // (≈ 1/150), so six steps from the h = 0 guess reach double precision for any point
                            // near the Earth's surface. The height formula holds at every latitude, poles included.
    let height = |lat: f64| {
        let (s, c) = lat.sin_cos();
        r * c + p.z * s - A * (1.0 - E2 * s * s).sqrt()
    };
    let mut lat = p.z.atan2(r * (1.0 - E2));
    for _ in 0..6 {
        let s = lat.sin();
        let n = A / (1.0 - E2 * s * s).sqrt();
        lat = p.z.atan2(r * (1.0 - E2 * n / (n + height(lat))));
    }
    (lat.to_degrees(), lon.to_degrees(), height(lat))
}

/// Rows are the east, north and up unit vectors at `origin`, in ECEF.
fn ecef_to_enu_rotation(origin: &GeoOrigin) -> Matrix3<f64> {
    let (sin_lat, cos_lat) = origin.lat.to_radians().sin_cos();
    let (sin_lon, cos_lon) = origin.lon.to_radians().sin_cos();
    #[rustfmt::skip]
    let r = Matrix3::new(
        -sin_lon,           cos_lon,           0.0,
        -sin_lat * cos_lon, -sin_lat * sin_lon, cos_lat,
        cos_lat * cos_lon,  cos_lat * sin_lon,  sin_lat,
    );
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    const HOME: GeoOrigin = GeoOrigin::PX4_SITL_HOME;

    fn assert_close(got: Vector3<f64>, want: [f64; 3], tol_m: f64) {
        let err = (got - Vector3::from(want)).norm();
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
        let enu = geodetic_to_enu(&HOME, HOME.lat + 0.001, HOME.lon, HOME.alt_m);
        assert_close(enu, [0.0, 111.187123244581, -0.000970290721587], 1e-6);
    }

    #[test]
    fn a_thousandth_of_a_degree_east() {
        let enu = geodetic_to_enu(&HOME, HOME.lat, HOME.lon + 0.001, HOME.alt_m);
        assert_close(enu, [75.495508337663, 0.000484939818762, -0.000445960294774], 1e-6);
    }

    #[test]
    fn straight_up() {
        let enu = geodetic_to_enu(&HOME, HOME.lat, HOME.lon, HOME.alt_m + 100.0);
        assert_close(enu, [0.0, 0.0, 100.0], 1e-6);
    }

    #[test]
    fn origin_maps_to_zero_and_back() {
        assert_close(geodetic_to_enu(&HOME, HOME.lat, HOME.lon, HOME.alt_m), [0.0; 3], 1e-9);
        let (lat, lon, alt) = enu_to_geodetic(&HOME, &Vector3::zeros());
        assert!((lat - HOME.lat).abs() < 1e-12 && (lon - HOME.lon).abs() < 1e-12);
        assert!((alt - HOME.alt_m).abs() < 1e-6);
    }

    #[test]
    fn round_trip_is_below_a_millimetre() {
        let origins = [
            HOME,
            GeoOrigin { lat: -33.8688, lon: 151.2093, alt_m: 0.0 }, // southern/eastern hemisphere
            GeoOrigin { lat: 0.0, lon: -179.9, alt_m: -20.0 },      // equator, near the antimeridian
            GeoOrigin { lat: 89.99, lon: 0.0, alt_m: 2800.0 },      // next to the pole
        ];
        let offsets = [[0.3, -0.7, 0.1], [120.0, 40.0, 15.0], [-950.0, 2300.0, -50.0], [25_000.0, -40_000.0, 3000.0]];
        for origin in &origins {
            for offset in offsets {
                let enu = Vector3::from(offset);
                let (lat, lon, alt) = enu_to_geodetic(origin, &enu);
                let back = geodetic_to_enu(origin, lat, lon, alt);
                assert!((back - enu).norm() < 1e-3, "origin {origin:?}, enu {enu:?} came back as {back:?}");
            }
        }
    }
}
