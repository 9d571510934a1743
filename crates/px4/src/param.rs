//! PX4 parameters as both sides exchange them: the ones the executor reads, and how an INT32
//! value travels in the `float param_value` of PARAM_VALUE and PARAM_SET. PX4 copies the
//! integer's bytes into that field, it does not convert the number (`memcpy` in
//! src/modules/mavlink/mavlink_parameters.cpp).

/// The offboard-loss failsafe's mode, INT32 (src/modules/commander/commander_params.yaml).
pub const COM_OBL_RC_ACT: &str = "COM_OBL_RC_ACT";
/// COM_OBL_RC_ACT's Hold mode: the vehicle waits where it is for a client to pick a mode.
pub const COM_OBL_RC_ACT_HOLD: i32 = 5;

/// What a COM_OBL_RC_ACT value means, in PX4's words (same file).
pub fn com_obl_rc_act_name(value: i32) -> &'static str {
    match value {
        0 => "Position mode",
        1 => "Altitude mode",
        2 => "Stabilized",
        3 => "Return mode",
        4 => "Land mode",
        5 => "Hold mode",
        6 => "Terminate",
        7 => "Disarm",
        _ => "not one of PX4's values",
    }
}

/// Return mode's altitude above home, REAL32, m (src/modules/navigator/rtl_params.yaml).
pub const RTL_RETURN_ALT: &str = "RTL_RETURN_ALT";
/// The half-angle of Return mode's altitude cone over home, INT32, degrees; 0: no cone.
pub const RTL_CONE_ANG: &str = "RTL_CONE_ANG";

/// The altitude a multicopter's Return flies home at, from its RTL_RETURN_ALT and whether
/// RTL_CONE_ANG gives it a cone: `RTL::computeReturnAltitude` (PX4-Autopilot
/// src/modules/navigator/rtl.cpp). PX4 fixes it when Return starts; it climbs to it where it
/// stops, flies home at it, and descends there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReturnAltitude {
    /// RTL_RETURN_ALT, m above home.
    pub above_home_m: f64,
    /// RTL_CONE_ANG > 0 (or not known): closer to home than RTL_MIN_DIST it may return lower,
    /// down to where it is.
    pub cone: bool,
}

impl ReturnAltitude {
    /// The altitudes it may return at, starting at `current_m` with its home at `home_m` (both
    /// above one ground): up to home + RTL_RETURN_ALT, never below the current altitude (PX4
    /// does not descend first); without a cone exactly the top of that range.
    pub fn range(&self, current_m: f64, home_m: f64) -> std::ops::RangeInclusive<f64> {
        let top = (home_m + self.above_home_m).max(current_m);
        (if self.cone { current_m } else { top })..=top
    }
}

/// An INT32 parameter value as the wire carries it.
pub fn int32_to_wire(value: i32) -> f32 {
    f32::from_bits(value as u32)
}

/// The INT32 parameter value the wire's field carries.
pub fn int32_from_wire(field: f32) -> i32 {
    field.to_bits() as i32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_int32_travels_as_its_bytes() {
        for v in [0, 1, 5, 7, -1, i32::MAX, i32::MIN] {
            assert_eq!(int32_from_wire(int32_to_wire(v)), v);
        }
        assert_eq!(int32_to_wire(5).to_bits(), 5, "the bytes, not 5.0");
        assert_ne!(int32_to_wire(5), 5.0);
        assert_eq!(com_obl_rc_act_name(COM_OBL_RC_ACT_HOLD), "Hold mode");
    }

    #[test]
    fn a_return_climbs_to_its_altitude_and_never_descends_first() {
        let no_cone = ReturnAltitude { above_home_m: 30.0, cone: false };
        assert_eq!(no_cone.range(15.0, 2.0), 32.0..=32.0, "home + RTL_RETURN_ALT");
        assert_eq!(no_cone.range(40.0, 2.0), 40.0..=40.0, "above it: where it is");
        let cone = ReturnAltitude { cone: true, ..no_cone };
        assert_eq!(cone.range(15.0, 2.0), 15.0..=32.0);
        assert_eq!(cone.range(40.0, 2.0), 40.0..=40.0);
    }
}
