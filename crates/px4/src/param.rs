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
}
