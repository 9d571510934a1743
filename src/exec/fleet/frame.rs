//! The mission frame at the MAVLink edge.
//!
//! Owns [`Enu`], the executor's position and velocity type, and the conversions between the
//! mission frame and the fields PX4 speaks: GLOBAL_POSITION_INT and HOME_POSITION in (degE7,
//! mm, cm/s NED), SET_POSITION_TARGET_GLOBAL_INT out (degE7).
//!
//! Horizontal: `x` east and `y` north of the mission origin, through the exact WGS-84
//! conversion of [`crate::mission::geodesy`]. Vertical: `up` is the height above the
//! vehicle's own home, PX4's `relative_alt`, and setpoints are sent in
//! MAV_FRAME_GLOBAL_RELATIVE_ALT_INT. So altitudes never depend on the barometer/GPS AMSL
//! offset of each vehicle, nor on its local NED origin. With every home on the depot's ground
//! (the usual layout) `up` is also the height above the depot.
//!
//! Velocities are PX4's NED components at the vehicle, turned into ENU; over a mission's few
//! kilometres the angle between the vehicle's north and the origin's is negligible.

use crate::mission::geodesy::{enu_to_geodetic, geodetic_to_enu};
use crate::mission::GeoOrigin;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Mission-frame position (m) or velocity (m/s): `x` east, `y` north, `up` above home.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Enu {
    pub x: f64,
    pub y: f64,
    pub up: f64,
}

impl Enu {
    pub const fn new(x: f64, y: f64, up: f64) -> Enu {
        Enu { x, y, up }
    }

    /// Euclidean length (for a velocity: the speed).
    pub fn norm(self) -> f64 {
        (self.x * self.x + self.y * self.y + self.up * self.up).sqrt()
    }

    pub fn distance(self, other: Enu) -> f64 {
        Enu::new(self.x - other.x, self.y - other.y, self.up - other.up).norm()
    }

    pub fn horizontal_distance(self, other: Enu) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }

    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.up.is_finite()
    }
}

/// Mission `(x, y)` of a MAVLink global position (degE7, mm AMSL).
pub(crate) fn horizontal_from_global(origin: &GeoOrigin, lat_e7: i32, lon_e7: i32, alt_mm: i32) -> (f64, f64) {
    let enu = geodetic_to_enu(origin, f64::from(lat_e7) * 1e-7, f64::from(lon_e7) * 1e-7, f64::from(alt_mm) * 1e-3);
    (enu.x, enu.y)
}

/// `(lat, lon)` in degE7 of the mission point `(x, y)` on the origin's ground plane; `None`
/// when not finite or off the globe's integer range.
pub(crate) fn global_from_horizontal(origin: &GeoOrigin, x: f64, y: f64) -> Option<(i32, i32)> {
    if !(x.is_finite() && y.is_finite()) {
        return None;
    }
    let (lat, lon, _) = enu_to_geodetic(origin, &Vector3::new(x, y, 0.0));
    let to_e7 = |deg: f64| {
        let v = (deg * 1e7).round();
        (v.is_finite() && v.abs() <= f64::from(i32::MAX)).then_some(v as i32)
    };
    Some((to_e7(lat)?, to_e7(lon)?))
}

/// ENU m/s from GLOBAL_POSITION_INT's NED cm/s.
pub(crate) fn velocity_from_ned_cm(vx_north: i16, vy_east: i16, vz_down: i16) -> Enu {
    Enu::new(f64::from(vy_east) * 0.01, f64::from(vx_north) * 0.01, -f64::from(vz_down) * 0.01)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HOME: GeoOrigin = GeoOrigin::PX4_SITL_HOME;

    #[test]
    fn global_round_trip_within_degree_e7_resolution() {
        for (x, y) in [(0.0, 0.0), (30.0, -12.5), (-950.0, 2300.0)] {
            let (lat, lon) = global_from_horizontal(&HOME, x, y).unwrap();
            let (bx, by) = horizontal_from_global(&HOME, lat, lon, 498_000);
            // 1e-7 degree is about 1.1 cm of latitude and 0.75 cm of longitude here.
            assert!((bx - x).abs() < 0.02 && (by - y).abs() < 0.02, "({x}, {y}) came back as ({bx}, {by})");
        }
        assert_eq!(global_from_horizontal(&HOME, 0.0, 0.0), Some((473_977_420, 85_455_940)));
    }

    #[test]
    fn non_finite_targets_have_no_global_position() {
        assert_eq!(global_from_horizontal(&HOME, f64::NAN, 0.0), None);
        assert_eq!(global_from_horizontal(&HOME, 0.0, f64::INFINITY), None);
    }

    #[test]
    fn ned_centimetres_become_enu_metres() {
        assert_eq!(velocity_from_ned_cm(100, -250, 50), Enu::new(-2.5, 1.0, -0.5));
    }

    #[test]
    fn distances() {
        let a = Enu::new(0.0, 0.0, 10.0);
        let b = Enu::new(3.0, 4.0, 22.0);
        assert_eq!(a.horizontal_distance(b), 5.0);
        assert_eq!(a.distance(b), 13.0);
        assert!(!Enu::new(f64::NAN, 0.0, 0.0).is_finite());
    }
}
