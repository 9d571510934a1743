//! Coordinates: the stub's internal east-north-up frame and its geodetic anchor.
//!
//! Owns [`Enu`] (metres in the common frame centred on the depot, `up` measured from the
//! depot's ground altitude), [`GeoPoint`] (WGS84 latitude/longitude, altitude AMSL) and
//! [`LocalTangentPlane`], the conversion between the two.
//!
//! The conversion is PX4's own `MapProjection` (lib/geo): an azimuthal equidistant projection
//! on a sphere of radius 6 371 000 m, tangent at the reference point. Using PX4's formula means
//! a client that converts with PX4's maths gets exactly the positions the stub integrates;
//! against a full WGS84 geodesic it is off by well under a metre at the few-kilometre ranges a
//! swarm mission covers. Altitude is not projected: the ground is a flat plane at the
//! reference altitude, so `up` is simply `alt_amsl - reference.alt_m`.
//!
//! NED appears only at the MAVLink edge ([`Enu::from_ned`] / [`Enu::to_ned`]).

use serde::{Deserialize, Serialize};
use std::ops::{Add, Mul, Sub};

/// PX4's `CONSTANTS_RADIUS_OF_EARTH` (metres), used by its map projection.
const EARTH_RADIUS_M: f64 = 6_371_000.0;

/// A position (metres) or velocity (m/s) in the common east-north-up frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Enu {
    pub east: f64,
    pub north: f64,
    pub up: f64,
}

impl Enu {
    pub const ZERO: Enu = Enu { east: 0.0, north: 0.0, up: 0.0 };

    pub const fn new(east: f64, north: f64, up: f64) -> Self {
        Self { east, north, up }
    }

    /// Builds an ENU vector from MAVLink's north-east-down components.
    pub fn from_ned(north: f64, east: f64, down: f64) -> Self {
        Self { east, north, up: -down }
    }

    /// Returns `[north, east, down]`, the component order MAVLink local frames use.
    pub fn to_ned(self) -> [f64; 3] {
        [self.north, self.east, -self.up]
    }

    /// Euclidean length.
    pub fn norm(self) -> f64 {
        (self.east * self.east + self.north * self.north + self.up * self.up).sqrt()
    }

    /// Length of the horizontal (east, north) part.
    pub fn horizontal_norm(self) -> f64 {
        self.east.hypot(self.north)
    }

    /// The same vector with its vertical component removed.
    pub fn horizontal(self) -> Enu {
        Enu { up: 0.0, ..self }
    }

    pub fn distance(self, other: Enu) -> f64 {
        (self - other).norm()
    }

    pub fn is_finite(self) -> bool {
        self.east.is_finite() && self.north.is_finite() && self.up.is_finite()
    }
}

impl Add for Enu {
    type Output = Enu;
    fn add(self, o: Enu) -> Enu {
        Enu::new(self.east + o.east, self.north + o.north, self.up + o.up)
    }
}

impl Sub for Enu {
    type Output = Enu;
    fn sub(self, o: Enu) -> Enu {
        Enu::new(self.east - o.east, self.north - o.north, self.up - o.up)
    }
}

impl Mul<f64> for Enu {
    type Output = Enu;
    fn mul(self, k: f64) -> Enu {
        Enu::new(self.east * k, self.north * k, self.up * k)
    }
}

/// A geodetic position: WGS84 latitude/longitude in degrees, altitude in metres AMSL.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeoPoint {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

impl GeoPoint {
    pub const fn new(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Self {
        Self { lat_deg, lon_deg, alt_m }
    }

    /// PX4 SITL's default home (Zurich, Irchel park), used as the default depot.
    pub const PX4_SITL_DEFAULT: GeoPoint = GeoPoint::new(47.397742, 8.545594, 488.0);
}

/// PX4's azimuthal equidistant projection about a reference point (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalTangentPlane {
    reference: GeoPoint,
    ref_lat_rad: f64,
    ref_lon_rad: f64,
    ref_sin_lat: f64,
    ref_cos_lat: f64,
}

impl LocalTangentPlane {
    pub fn new(reference: GeoPoint) -> Self {
        let ref_lat_rad = reference.lat_deg.to_radians();
        Self {
            reference,
            ref_lat_rad,
            ref_lon_rad: reference.lon_deg.to_radians(),
            ref_sin_lat: ref_lat_rad.sin(),
            ref_cos_lat: ref_lat_rad.cos(),
        }
    }

    pub fn reference(&self) -> GeoPoint {
        self.reference
    }

    /// Geodetic point to ENU metres relative to the reference (PX4 `MapProjection::project`).
    pub fn to_enu(&self, p: GeoPoint) -> Enu {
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

    /// ENU metres relative to the reference to a geodetic point (PX4 `MapProjection::reproject`).
    pub fn to_geo(&self, e: Enu) -> GeoPoint {
        let x_rad = e.north / EARTH_RADIUS_M;
        let y_rad = e.east / EARTH_RADIUS_M;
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
        GeoPoint::new(lat.to_degrees(), lon.to_degrees(), self.reference.alt_m + e.up)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact_to_millimetres() {
        let plane = LocalTangentPlane::new(GeoPoint::PX4_SITL_DEFAULT);
        for &(e, n, u) in &[(0.0, 0.0, 0.0), (120.0, -40.0, 10.0), (-3000.0, 2500.0, 55.5)] {
            let back = plane.to_enu(plane.to_geo(Enu::new(e, n, u)));
            assert!(back.distance(Enu::new(e, n, u)) < 1e-3, "{back:?}");
        }
    }

    #[test]
    fn one_degree_of_latitude_is_about_111_km() {
        let plane = LocalTangentPlane::new(GeoPoint::new(0.0, 0.0, 0.0));
        let north = plane.to_enu(GeoPoint::new(1.0, 0.0, 0.0)).north;
        assert!((north - 111_194.9).abs() < 1.0, "{north}");
    }

    #[test]
    fn ned_conversion_swaps_axes_and_sign() {
        let v = Enu::from_ned(1.0, 2.0, 3.0);
        assert_eq!(v, Enu::new(2.0, 1.0, -3.0));
        assert_eq!(v.to_ned(), [1.0, 2.0, 3.0]);
    }
}
