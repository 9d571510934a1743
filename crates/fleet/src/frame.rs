//! The mission frame at the MAVLink edge: conversions between `swarm_geo::Enu` in the mission
//! frame and the fields PX4 speaks, GLOBAL_POSITION_INT and HOME_POSITION in (degE7, mm, cm/s
//! NED), SET_POSITION_TARGET_GLOBAL_INT out (degE7).
//!
//! Horizontal: east and north of the mission origin, through the exact WGS-84 conversion of
//! `swarm_geo::LocalFrame`. Vertical: the fleet's `up` is the height above the vehicle's own
//! home, PX4's `relative_alt`, and setpoints are sent in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT. So
//! altitudes never depend on the barometer/GPS AMSL offset of each vehicle, nor on its local
//! NED origin. With every home on the depot's ground (the usual layout) `up` is also the
//! height above the depot.
//!
//! Velocities are PX4's NED components at the vehicle, turned into ENU; over a mission's few
//! kilometres the angle between the vehicle's north and the origin's is negligible.

use swarm_geo::{Enu, Geodetic, LocalFrame};

/// Where a MAVLink global position (degE7, mm AMSL) is on the mission frame's ground.
pub(crate) fn horizontal_from_global(origin: &Geodetic, lat_e7: i32, lon_e7: i32, alt_mm: i32) -> Enu {
    let p = Geodetic::new(f64::from(lat_e7) * 1e-7, f64::from(lon_e7) * 1e-7, f64::from(alt_mm) * 1e-3);
    LocalFrame::new(*origin).to_enu(p).horizontal()
}

/// `(lat, lon)` in degE7 of the mission point `p` on the origin's ground plane (its height is
/// not used); `None` when not finite or off the globe's integer range.
pub(crate) fn global_from_horizontal(origin: &Geodetic, p: Enu) -> Option<(i32, i32)> {
    let p = p.horizontal();
    if !p.is_finite() {
        return None;
    }
    let g = LocalFrame::new(*origin).to_geodetic(p);
    let to_e7 = |deg: f64| {
        let v = (deg * 1e7).round();
        (v.is_finite() && v.abs() <= f64::from(i32::MAX)).then_some(v as i32)
    };
    Some((to_e7(g.lat_deg)?, to_e7(g.lon_deg)?))
}

/// ENU m/s from GLOBAL_POSITION_INT's NED cm/s.
pub(crate) fn velocity_from_ned_cm(vx_north: i16, vy_east: i16, vz_down: i16) -> Enu {
    Enu::from_ned(f64::from(vx_north) * 0.01, f64::from(vy_east) * 0.01, f64::from(vz_down) * 0.01)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HOME: Geodetic = Geodetic::PX4_SITL_HOME;

    #[test]
    fn global_round_trip_within_degree_e7_resolution() {
        for (x, y) in [(0.0, 0.0), (30.0, -12.5), (-950.0, 2300.0)] {
            let (lat, lon) = global_from_horizontal(&HOME, Enu::ground(x, y)).unwrap();
            let back = horizontal_from_global(&HOME, lat, lon, 498_000);
            // 1e-7 degree is about 1.1 cm of latitude and 0.75 cm of longitude here.
            assert!(
                (back.east() - x).abs() < 0.02 && (back.north() - y).abs() < 0.02,
                "({x}, {y}) came back as {back:?}"
            );
        }
        assert_eq!(global_from_horizontal(&HOME, Enu::ZERO), Some((473_977_420, 85_455_940)));
    }

    #[test]
    fn non_finite_targets_have_no_global_position() {
        assert_eq!(global_from_horizontal(&HOME, Enu::ground(f64::NAN, 0.0)), None);
        assert_eq!(global_from_horizontal(&HOME, Enu::ground(0.0, f64::INFINITY)), None);
    }

    #[test]
    fn ned_centimetres_become_enu_metres() {
        assert_eq!(velocity_from_ned_cm(100, -250, 50), Enu::new(-2.5, 1.0, -0.5));
    }
}
