//! The PX4 parameters a vehicle exposes over the MAVLink parameter protocol.
//!
//! Owns the table mapping PX4 parameter names to [`VehicleParams`] fields, plus the read-only
//! `SIM_SPEEDUP` (the stub's time acceleration, as PX4 SITL exposes its simulator's settings as
//! SIM_* parameters), by which a client can tell a stub at speedup K from a real vehicle, and
//! the read-only `RTL_CONE_ANG` 0 (the stub's Return has no cone) and `NAV_DLL_ACT` 0 (it has
//! no GCS-link-loss failsafe: PX4's default, Disabled). All but the INT32s COM_OBL_RC_ACT,
//! RTL_CONE_ANG and NAV_DLL_ACT are REAL32, as in PX4; an INT32 travels as its bytes in the
//! float field ([`swarm_px4::param`]).
//!
//! Writes (PARAM_SET) take effect immediately for that vehicle. Values that
//! [`VehicleParams::validate`] would refuse, and writes to a read-only parameter, are ignored,
//! and the reply then carries the unchanged value, which is how the protocol reports a rejected
//! write. As in PX4, a write of an unknown parameter, or one whose `param_type` is not the
//! parameter's (INT32 for INT32, REAL32 for a float), sets nothing and is answered only by a
//! STATUSTEXT (src/modules/mavlink/mavlink_parameters.cpp, PARAM_SET).

use crate::config::{OffboardLossAction, VehicleParams};
use mavlink::dialects::common::{
    MavMessage, MavParamType, MavSeverity, PARAM_SET_DATA, PARAM_VALUE_DATA, STATUSTEXT_DATA,
};
use swarm_px4::param::{
    int32_from_wire, int32_to_wire, COM_OBL_RC_ACT, COM_OF_LOSS_T, NAV_DLL_ACT, RTL_CONE_ANG, RTL_RETURN_ALT,
};
use swarm_px4::sitl::SIM_SPEEDUP;

/// What a vehicle's parameters are read from.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Values<'a> {
    pub vehicle: &'a VehicleParams,
    /// Sim seconds per wall second of the whole stub.
    pub speedup: f64,
}

struct Param {
    name: &'static str,
    /// REAL32 or INT32.
    kind: MavParamType,
    get: fn(Values) -> f64,
    /// `None`: read-only.
    set: Option<fn(&mut VehicleParams, f64)>,
}

/// A REAL32 parameter backed by a [`VehicleParams`] field.
macro_rules! field {
    ($name:expr, $field:ident) => {
        Param { name: $name, kind: REAL32, get: |v| v.vehicle.$field, set: Some(|p, x| p.$field = x) }
    };
}

const REAL32: MavParamType = MavParamType::MAV_PARAM_TYPE_REAL32;
const INT32: MavParamType = MavParamType::MAV_PARAM_TYPE_INT32;

const PARAMS: &[Param] = &[
    Param { name: SIM_SPEEDUP, kind: REAL32, get: |v| v.speedup, set: None },
    // A value the stub does not model (6 Terminate, 7 Disarm, others) leaves it unchanged.
    Param {
        name: COM_OBL_RC_ACT,
        kind: INT32,
        get: |v| f64::from(v.vehicle.offboard_loss_action.com_obl_rc_act()),
        set: Some(|p, x| {
            if let Some(action) = OffboardLossAction::from_com_obl_rc_act(x as i32) {
                p.offboard_loss_action = action;
            }
        }),
    },
    field!("MIS_TAKEOFF_ALT", takeoff_alt_m),
    field!(RTL_RETURN_ALT, rtl_return_alt_m),
    Param { name: RTL_CONE_ANG, kind: INT32, get: |_| 0.0, set: None },
    Param { name: NAV_DLL_ACT, kind: INT32, get: |_| 0.0, set: None },
    field!("MPC_XY_VEL_MAX", max_h_speed_mps),
    field!("MPC_Z_VEL_MAX_UP", max_up_speed_mps),
    field!("MPC_Z_VEL_MAX_DN", max_down_speed_mps),
    field!("MPC_ACC_HOR", max_h_accel_mps2),
    field!("MPC_XY_P", xy_pos_gain),
    field!("MPC_Z_P", z_pos_gain),
    field!("MPC_XY_VEL_P_ACC", xy_vel_gain),
    field!("MPC_Z_VEL_P_ACC", z_vel_gain),
    field!("MPC_TILTMAX_AIR", max_tilt_deg),
    field!("MPC_LAND_SPEED", land_speed_mps),
    field!(COM_OF_LOSS_T, offboard_loss_timeout_s),
    field!("COM_DISARM_PRFLT", disarm_preflight_s),
    field!("COM_DISARM_LAND", disarm_land_s),
];

fn value(values: Values, index: usize) -> MavMessage {
    let param = &PARAMS[index];
    let value = (param.get)(values);
    MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value: if param.kind == INT32 { int32_to_wire(value as i32) } else { value as f32 },
        param_count: PARAMS.len() as u16,
        param_index: index as u16,
        param_id: param.name.into(),
        param_type: param.kind,
    })
}

fn index_of(name: &str) -> Option<usize> {
    PARAMS.iter().position(|p| p.name == name)
}

/// PARAM_REQUEST_LIST: every parameter.
pub(crate) fn list(values: Values) -> Vec<MavMessage> {
    (0..PARAMS.len()).map(|i| value(values, i)).collect()
}

/// PARAM_REQUEST_READ by name, or by index when `index >= 0` (as the protocol specifies).
/// Unknown parameters get no answer, as in PX4.
pub(crate) fn read(values: Values, name: &str, index: i16) -> Option<MavMessage> {
    let i = if index >= 0 { usize::try_from(index).ok().filter(|&i| i < PARAMS.len()) } else { index_of(name) };
    i.map(|i| value(values, i))
}

/// PARAM_SET: applies a valid value (its field read as the parameter's type) and answers
/// with the (possibly unchanged) value; an unknown name or a wrong type is a STATUSTEXT.
pub(crate) fn set(params: &mut VehicleParams, speedup: f64, write: &PARAM_SET_DATA) -> MavMessage {
    let name = write.param_id.to_str().unwrap_or("");
    let Some(i) = index_of(name) else { return statustext(format!("[pm] unknown param: {name}")) };
    if write.param_type != PARAMS[i].kind {
        return statustext(format!("[pm] param types mismatch param: {name}"));
    }
    let new = match PARAMS[i].kind {
        INT32 => f64::from(int32_from_wire(write.param_value)),
        _ => f64::from(write.param_value),
    };
    match PARAMS[i].set {
        Some(set) => {
            let mut candidate = params.clone();
            set(&mut candidate, new);
            match candidate.validate() {
                Ok(()) => *params = candidate,
                Err(e) => tracing::warn!(param = name, value = new, "PARAM_SET ignored: {e}"),
            }
        }
        None => tracing::warn!(param = name, "PARAM_SET ignored: read-only"),
    }
    value(Values { vehicle: params, speedup }, i)
}

/// PX4's answer to a PARAM_SET it does not apply (`send_statustext_info`).
fn statustext(text: String) -> MavMessage {
    tracing::warn!("PARAM_SET ignored: {text}");
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity: MavSeverity::MAV_SEVERITY_INFO,
        text: text.as_str().into(),
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A PARAM_SET of `name` with the wire's `value`, typed as that parameter is.
    fn write(name: &str, value: f32) -> PARAM_SET_DATA {
        let kind = PARAMS.iter().find(|p| p.name == name).map_or(REAL32, |p| p.kind);
        PARAM_SET_DATA { param_value: value, param_id: name.into(), param_type: kind, ..Default::default() }
    }

    fn param_value(reply: MavMessage) -> PARAM_VALUE_DATA {
        match reply {
            MavMessage::PARAM_VALUE(v) => v,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn set_applies_valid_values_and_keeps_invalid_ones_out() {
        let mut p = VehicleParams::default();
        assert_eq!(param_value(set(&mut p, 1.0, &write("MIS_TAKEOFF_ALT", 5.0))).param_value, 5.0);
        assert_eq!(p.takeoff_alt_m, 5.0);
        assert_eq!(param_value(set(&mut p, 1.0, &write("MIS_TAKEOFF_ALT", -1.0))).param_value, 5.0);
        assert_eq!(p.takeoff_alt_m, 5.0);
    }

    #[test]
    fn unknown_names_and_wrong_types_set_nothing_and_are_a_statustext_as_in_px4() {
        let mut p = VehicleParams::default();
        let text = |reply: MavMessage| match reply {
            MavMessage::STATUSTEXT(t) => t.text.to_str().unwrap().to_string(),
            other => panic!("{other:?}"),
        };
        assert_eq!(text(set(&mut p, 1.0, &write("NO_SUCH_PARAM", 1.0))), "[pm] unknown param: NO_SUCH_PARAM");
        let as_int = PARAM_SET_DATA { param_type: INT32, ..write("MIS_TAKEOFF_ALT", int32_to_wire(5)) };
        assert_eq!(text(set(&mut p, 1.0, &as_int)), "[pm] param types mismatch param: MIS_TAKEOFF_ALT");
        let as_real = PARAM_SET_DATA { param_type: REAL32, ..write(COM_OBL_RC_ACT, 5.0) };
        assert_eq!(text(set(&mut p, 1.0, &as_real)), "[pm] param types mismatch param: COM_OBL_RC_ACT");
        assert_eq!(p, VehicleParams::default(), "nothing set");
    }

    #[test]
    fn sim_speedup_is_read_only_and_reports_the_stub_speedup() {
        let mut p = VehicleParams::default();
        let values = Values { vehicle: &p, speedup: 10.0 };
        let Some(MavMessage::PARAM_VALUE(v)) = read(values, SIM_SPEEDUP, -1) else { panic!() };
        assert_eq!((v.param_value, v.param_id.to_str().unwrap()), (10.0, SIM_SPEEDUP));
        assert_eq!(param_value(set(&mut p, 10.0, &write(SIM_SPEEDUP, 1.0))).param_value, 10.0, "the write is refused");
    }

    #[test]
    fn com_obl_rc_act_is_an_int32_in_its_bytes_as_in_px4() {
        let mut p = VehicleParams::default();
        let int = |reply: MavMessage| {
            let v = param_value(reply);
            assert_eq!(v.param_type, MavParamType::MAV_PARAM_TYPE_INT32);
            int32_from_wire(v.param_value)
        };
        let read_int = |p: &VehicleParams, name| int(read(Values { vehicle: p, speedup: 1.0 }, name, -1).unwrap());
        assert_eq!(read_int(&p, COM_OBL_RC_ACT), 0, "PX4's default");
        assert_eq!(int(set(&mut p, 1.0, &write(COM_OBL_RC_ACT, int32_to_wire(5)))), 5);
        assert_eq!(p.offboard_loss_action, OffboardLossAction::Hold);
        assert_eq!(int(set(&mut p, 1.0, &write(COM_OBL_RC_ACT, int32_to_wire(6)))), 5, "Terminate is not modelled");
        assert_eq!(int(set(&mut p, 1.0, &write(COM_OBL_RC_ACT, int32_to_wire(4)))), 4);
        assert_eq!(p.offboard_loss_action, OffboardLossAction::Land);
        assert_eq!(read_int(&p, RTL_CONE_ANG), 0, "the stub's Return has no cone");
        assert_eq!(int(set(&mut p, 1.0, &write(RTL_CONE_ANG, int32_to_wire(45)))), 0, "read-only");
    }

    #[test]
    fn read_by_name_and_index() {
        let p = VehicleParams::default();
        let values = Values { vehicle: &p, speedup: 1.0 };
        let Some(MavMessage::PARAM_VALUE(v)) = read(values, "COM_OF_LOSS_T", -1) else { panic!() };
        assert_eq!(v.param_value, 1.0);
        assert_eq!(v.param_id.to_str().unwrap(), "COM_OF_LOSS_T");
        assert!(read(values, "", 0).is_some());
        assert!(read(values, "", 100).is_none());
        assert_eq!(list(values).len(), PARAMS.len());
    }
}
