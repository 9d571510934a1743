//! The PX4 parameters a vehicle exposes over the MAVLink parameter protocol.
//!
//! Owns the table mapping PX4 parameter names to [`VehicleParams`] fields. All are REAL32,
//! as in PX4. Writes (PARAM_SET) take effect immediately for that vehicle; values that
//! [`VehicleParams::validate`] would refuse are ignored, and the reply then carries the
//! unchanged value, which is how the protocol reports a rejected write.

use crate::config::VehicleParams;
use mavlink::dialects::common::{MavMessage, MavParamType, PARAM_VALUE_DATA};

struct Param {
    name: &'static str,
    get: fn(&VehicleParams) -> f64,
    set: fn(&mut VehicleParams, f64),
}

const PARAMS: &[Param] = &[
    Param {
        name: "MIS_TAKEOFF_ALT",
        get: |p| p.takeoff_alt_m,
        set: |p, v| p.takeoff_alt_m = v,
    },
    Param {
        name: "RTL_RETURN_ALT",
        get: |p| p.rtl_return_alt_m,
        set: |p, v| p.rtl_return_alt_m = v,
    },
    Param {
        name: "MPC_XY_VEL_MAX",
        get: |p| p.max_h_speed_mps,
        set: |p, v| p.max_h_speed_mps = v,
    },
    Param {
        name: "MPC_Z_VEL_MAX_UP",
        get: |p| p.max_up_speed_mps,
        set: |p, v| p.max_up_speed_mps = v,
    },
    Param {
        name: "MPC_Z_VEL_MAX_DN",
        get: |p| p.max_down_speed_mps,
        set: |p, v| p.max_down_speed_mps = v,
    },
    Param {
        name: "MPC_ACC_HOR",
        get: |p| p.max_h_accel_mps2,
        set: |p, v| p.max_h_accel_mps2 = v,
    },
    Param {
        name: "MPC_LAND_SPEED",
        get: |p| p.land_speed_mps,
        set: |p, v| p.land_speed_mps = v,
    },
    Param {
        name: "COM_OF_LOSS_T",
        get: |p| p.offboard_loss_timeout_s,
        set: |p, v| p.offboard_loss_timeout_s = v,
    },
    Param {
        name: "COM_DISARM_PRFLT",
        get: |p| p.disarm_preflight_s,
        set: |p, v| p.disarm_preflight_s = v,
    },
    Param {
        name: "COM_DISARM_LAND",
        get: |p| p.disarm_land_s,
        set: |p, v| p.disarm_land_s = v,
    },
];

fn value(params: &VehicleParams, index: usize) -> MavMessage {
    let param = &PARAMS[index];
    MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value: (param.get)(params) as f32,
        param_count: PARAMS.len() as u16,
        param_index: index as u16,
        param_id: param.name.into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    })
}

fn index_of(name: &str) -> Option<usize> {
    PARAMS.iter().position(|p| p.name == name)
}

/// PARAM_REQUEST_LIST: every parameter.
pub(crate) fn list(params: &VehicleParams) -> Vec<MavMessage> {
    (0..PARAMS.len()).map(|i| value(params, i)).collect()
}

/// PARAM_REQUEST_READ by name, or by index when `index >= 0` (as the protocol specifies).
/// Unknown parameters get no answer, as in PX4.
pub(crate) fn read(params: &VehicleParams, name: &str, index: i16) -> Option<MavMessage> {
    let i = if index >= 0 {
        usize::try_from(index).ok().filter(|&i| i < PARAMS.len())
    } else {
        index_of(name)
    };
    i.map(|i| value(params, i))
}

/// PARAM_SET: applies a valid value and answers with the (possibly unchanged) value.
pub(crate) fn set(params: &mut VehicleParams, name: &str, new_value: f32) -> Option<MavMessage> {
    let i = index_of(name)?;
    let mut candidate = params.clone();
    (PARAMS[i].set)(&mut candidate, f64::from(new_value));
    match candidate.validate() {
        Ok(()) => *params = candidate,
        Err(e) => tracing::warn!(param = name, value = new_value, "PARAM_SET ignored: {e}"),
    }
    Some(value(params, i))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_applies_valid_values_and_keeps_invalid_ones_out() {
        let mut p = VehicleParams::default();
        let Some(MavMessage::PARAM_VALUE(v)) = set(&mut p, "MIS_TAKEOFF_ALT", 5.0) else {
            panic!()
        };
        assert_eq!(v.param_value, 5.0);
        assert_eq!(p.takeoff_alt_m, 5.0);
        let Some(MavMessage::PARAM_VALUE(v)) = set(&mut p, "MIS_TAKEOFF_ALT", -1.0) else {
            panic!()
        };
        assert_eq!(v.param_value, 5.0);
        assert!(set(&mut p, "NO_SUCH_PARAM", 1.0).is_none());
    }

    #[test]
    fn read_by_name_and_index() {
        let p = VehicleParams::default();
        let Some(MavMessage::PARAM_VALUE(v)) = read(&p, "COM_OF_LOSS_T", -1) else {
            panic!()
        };
        assert_eq!(v.param_value, 1.0);
        assert_eq!(v.param_id.to_str().unwrap(), "COM_OF_LOSS_T");
        assert!(read(&p, "", 0).is_some());
        assert!(read(&p, "", 100).is_none());
        assert_eq!(list(&p).len(), PARAMS.len());
    }
}
