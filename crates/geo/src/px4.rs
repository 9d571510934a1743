//! [`MapProjection`]: PX4's own conversion between geodetic and local coordinates.
//!
//! PX4's `MapProjection` (src/lib/geo/geo.cpp): an azimuthal equidistant projection on a
//! sphere of radius 6 371 000 m, tangent at the reference point. The stub uses it because it
//! stands for PX4: a client that converts with PX4's maths gets exactly the positions the stub
//! integrates. Its metres are not the WGS-84 [`crate::LocalFrame`]'s: the sphere is smaller than
//! the ellipsoid's east-west curvature, so at PX4 SITL's home (47.4° N) a point 500 m east in
//! one is 1.5 m off in the other (0.3 %; north-south 0.01 %). Both sides exchange latitude and
//! longitude, which are exact, so setpoints and telemetry agree. Altitude is not projected: the
//! ground is a plane at the reference altitude, so `up` is `alt_m - reference.alt_m`.

use crate::{Enu, Geodetic};

/// PX4's `CONSTANTS_RADIUS_OF_EARTH` (metres).
const EARTH_RADIUS_M: f64 = 6_371_000.0;

/// PX4's projection about a reference point (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapProjection {
    reference: Geodetic,
    ref_lat_rad: f64,
    ref_lon_rad: f64,
    ref_sin_lat: f64,
    ref_cos_lat: f64,
}

impl MapProjection {
    pub fn new(reference: Geodetic) -> MapProjection {
        let ref_lat_rad = reference.lat_deg.to_radians();
        MapProjection {
            reference,
            ref_lat_rad,
            ref_lon_rad: reference.lon_deg.to_radians(),
            ref_sin_lat: ref_lat_rad.sin(),
            ref_cos_lat: ref_lat_rad.cos(),
        }
    }

    pub fn origin(&self) -> Geodetic {
        self.reference
    }

    /// Where `p` is, relative to the reference (PX4 `MapProjection::project`).
    pub fn to_enu(&self, p: Geodetic) -> Enu {
        let lat = p.lat_deg.to_radians();
        let lon = p.lon_deg.to_radians();
        let (sin_lat, cos_lat) = lat.sin_cos();
        let cos_d_lon = (lon - self.ref_lon_rad).cos();
        let arg = (self.ref_sin_lat * sin_lat + self.ref_cos_lat * cos_lat * cos_d_lon).clamp(-1.0, 1.0);
        let c = arg.acos();
        let k = if c.abs() > f64::EPSILON { c / c.sin() } else { 1.0 };
        let north = k * (self.ref_cos_lat * sin_lat - self.ref_sin_lat * cos_lat * cos_d_lon) * EARTH_RADIUS_M;
        let east = k * cos_lat * (lon - self.ref_lon_rad).sin() * EARTH_RADIUS_M;
        Enu::new(east, north, p.alt_m - self.reference.alt_m)
    }

    /// The geodetic point at `e` from the reference (PX4 `MapProjection::reproject`).
    pub fn to_geodetic(&self, e: Enu) -> Geodetic {
        let x_rad = e.north() / EARTH_RADIUS_M;
        let y_rad = e.east() / EARTH_RADIUS_M;
        let c = x_rad.hypot(y_rad);
        let (lat, lon) = if c > f64::EPSILON {
            let (sin_c, cos_c) = c.sin_cos();
            let lat = (cos_c * self.ref_sin_lat + x_rad * sin_c * self.ref_cos_lat / c).asin();
            let lon = self.ref_lon_rad
                + (y_rad * sin_c).atan2(c * self.ref_cos_lat * cos_c - x_rad * self.ref_sin_lat * sin_c);
            (lat, lon)
        } else {
            (self.ref_lat_rad, self.ref_lon_rad)
        };
        Geodetic::new(lat.to_degrees(), lon.to_degrees(), self.reference.alt_m + e.up())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LocalFrame;

    #[test]
    fn round_trip_is_exact_to_millimetres() {
        let plane = MapProjection::new(Geodetic::PX4_SITL_HOME);
        for (e, n, u) in [(0.0, 0.0, 0.0), (120.0, -40.0, 10.0), (-3000.0, 2500.0, 55.5)] {
            let back = plane.to_enu(plane.to_geodetic(Enu::new(e, n, u)));
            assert!(back.distance(Enu::new(e, n, u)) < 1e-3, "{back:?}");
        }
    }

    #[test]
    fn one_degree_of_latitude_is_about_111_km() {
        let plane = MapProjection::new(Geodetic::new(0.0, 0.0, 0.0));
        let north = plane.to_enu(Geodetic::new(1.0, 0.0, 0.0)).north();
        assert!((north - 111_194.9).abs() < 1.0, "{north}");
    }

    #[test]
    fn a_third_of_a_percent_from_wgs84_at_47_degrees_north() {
        let (plane, frame) = (MapProjection::new(Geodetic::PX4_SITL_HOME), LocalFrame::new(Geodetic::PX4_SITL_HOME));
        for (e, n) in [(500.0, 0.0), (0.0, -800.0), (-1500.0, 1500.0)] {
            let p = plane.to_geodetic(Enu::ground(e, n));
            let off = frame.to_enu(p).horizontal_distance(Enu::ground(e, n)) / Enu::ground(e, n).horizontal_norm();
            assert!(off < 0.0033, "({e}, {n}) is {:.3} % off", off * 100.0);
        }
    }
}
