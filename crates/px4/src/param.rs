//! PX4 parameters as both sides exchange them: the ones the executor reads, and how an INT32
//! value travels in the `float param_value` of PARAM_VALUE and PARAM_SET. PX4 copies the
//! integer's bytes into that field, it does not convert the number (`memcpy` in
//! src/modules/mavlink/mavlink_parameters.cpp).

use crate::FlightMode;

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

/// The offboard-loss failsafe's time-out, REAL32, s: OFFBOARD is lost once the last setpoint
/// is older (same file).
pub const COM_OF_LOSS_T: &str = "COM_OF_LOSS_T";
/// The GCS-link-loss failsafe's mode, INT32, taken after COM_DL_LOSS_T without a ground
/// station's HEARTBEAT (same file): 0 Disabled, 1 Hold, 2 Return, 3 Land, 5 Terminate,
/// 6 Disarm.
pub const NAV_DLL_ACT: &str = "NAV_DLL_ACT";

/// The mode COM_OBL_RC_ACT `value` puts a vehicle without RC in: 0–2 need manual control,
/// which such a vehicle has not, so PX4 takes NAV_RCL_ACT's mode instead, Return by default
/// (`checkModeFallback`, src/modules/commander/failsafe/failsafe.cpp); 3 Return, 4 Land,
/// 5 Hold. `None`: 6 Terminate and 7 Disarm (no mode: it falls), and values PX4 has not.
pub fn offboard_loss_mode(value: i32) -> Option<FlightMode> {
    match value {
        0..=3 => Some(FlightMode::AutoRtl),
        4 => Some(FlightMode::AutoLand),
        5 => Some(FlightMode::AutoLoiter),
        _ => None,
    }
}

/// What PX4 does with a vehicle in the air whose link to the executor is lost: after
/// COM_OF_LOSS_T without setpoints, its offboard-loss failsafe (COM_OBL_RC_ACT), and later
/// its GCS-link-loss failsafe (NAV_DLL_ACT), if the executor was its only ground station.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkLoss {
    /// The farthest either failsafe may fly it: Return (AUTO.RTL), else down where it stops
    /// (AUTO.LAND; Terminate and Disarm drop it there), else a hover there (AUTO.LOITER). A
    /// parameter not known counts as Return.
    pub mode: FlightMode,
    /// COM_OF_LOSS_T, s: until then it flies on towards the last setpoint it received.
    pub offboard_loss_s: f64,
}

impl LinkLoss {
    /// PX4's COM_OF_LOSS_T default, s, taken where the vehicle did not answer.
    pub const DEFAULT_OFFBOARD_LOSS_S: f64 = 1.0;

    /// From the values of COM_OBL_RC_ACT, NAV_DLL_ACT and COM_OF_LOSS_T (`None`: no answer).
    pub fn from_params(com_obl_rc_act: Option<i32>, nav_dll_act: Option<i32>, com_of_loss_t: Option<f64>) -> Self {
        let falls_or_returns = |value| if matches!(value, 6 | 7) { FlightMode::AutoLand } else { FlightMode::AutoRtl };
        let offboard =
            com_obl_rc_act.map_or(FlightMode::AutoRtl, |v| offboard_loss_mode(v).unwrap_or(falls_or_returns(v)));
        let link = match nav_dll_act {
            Some(0) => None,
            Some(1) => Some(FlightMode::AutoLoiter),
            Some(3 | 5 | 6) => Some(FlightMode::AutoLand),
            _ => Some(FlightMode::AutoRtl),
        };
        let mode = link.map_or(offboard, |link| farther(offboard, link));
        let offboard_loss_s =
            com_of_loss_t.filter(|t| t.is_finite() && *t >= 0.0).unwrap_or(Self::DEFAULT_OFFBOARD_LOSS_S);
        LinkLoss { mode, offboard_loss_s }
    }
}

/// Of two modes, the one that may fly a vehicle farther from where it stops: Return
/// (AUTO.RTL), then Land (AUTO.LAND), then any other (a hover there, as far as the executor
/// can tell). `a` where they are level.
pub fn farther(a: FlightMode, b: FlightMode) -> FlightMode {
    let reach = |m: FlightMode| match m {
        FlightMode::AutoRtl => 2,
        FlightMode::AutoLand => 1,
        _ => 0,
    };
    if reach(b) > reach(a) {
        b
    } else {
        a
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
    fn a_lost_link_flies_as_far_as_either_failsafe_may_fly_it() {
        let mode = |obl, dll| LinkLoss::from_params(obl, dll, None).mode;
        assert_eq!(mode(Some(COM_OBL_RC_ACT_HOLD), Some(0)), FlightMode::AutoLoiter, "Hold, no GCS-loss action");
        assert_eq!(mode(Some(COM_OBL_RC_ACT_HOLD), Some(2)), FlightMode::AutoRtl, "Hold, then Return");
        assert_eq!(mode(Some(COM_OBL_RC_ACT_HOLD), Some(3)), FlightMode::AutoLand);
        assert_eq!(mode(Some(0), Some(1)), FlightMode::AutoRtl, "Position mode without RC: Return");
        assert_eq!(mode(Some(4), Some(1)), FlightMode::AutoLand);
        assert_eq!(mode(Some(7), Some(0)), FlightMode::AutoLand, "Disarm: it falls where it is");
        assert_eq!(mode(Some(COM_OBL_RC_ACT_HOLD), None), FlightMode::AutoRtl, "not known: Return");
        assert_eq!(mode(None, Some(0)), FlightMode::AutoRtl);
        assert_eq!(LinkLoss::from_params(None, None, Some(0.5)).offboard_loss_s, 0.5);
        assert_eq!(LinkLoss::from_params(None, None, None).offboard_loss_s, 1.0);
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
