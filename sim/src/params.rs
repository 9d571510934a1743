//! The PX4 parameters a vehicle exposes over the MAVLink parameter protocol.
//!
//! Owns the table mapping PX4 parameter names to [`VehicleParams`] fields, plus the read-only
//! `SIM_SPEEDUP` (the stub's time acceleration, as PX4 SITL exposes its simulator's settings as
//! SIM_* parameters), by which a client can tell a stub at speedup K from a real vehicle. All
//! are REAL32, as in PX4. Writes (PARAM_SET) take effect immediately for that vehicle; values
//! that [`VehicleParams::validate`] would refuse, and writes to a read-only parameter, are
//! ignored, and the reply then carries the unchanged value, which is how the protocol reports
//! a rejected write.

use crate::config::VehicleParams;
use mavlink::dialects::common::{MavMessage, MavParamType, PARAM_VALUE_DATA};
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
    get: fn(Values) -> f64,
    /// `None`: read-only.
    set: Option<fn(&mut VehicleParams, f64)>,
}

/// A parameter backed by a [`VehicleParams`] field.
macro_rules! field {
    ($name:literal, $field:ident) => {
        Param { name: $name, get: |v| v.vehicle.$field, set: Some(|p, x| p.$field = x) }
    };
}

const PARAMS: &[Param] = &[
    Param { name: SIM_SPEEDUP, get: |v| v.speedup, set: None },
    field!("MIS_TAKEOFF_ALT", takeoff_alt_m),
    field!("RTL_RETURN_ALT", rtl_return_alt_m),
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
    field!("COM_OF_LOSS_T", offboard_loss_timeout_s),
    field!("COM_DISARM_PRFLT", disarm_preflight_s),
    field!("COM_DISARM_LAND", disarm_land_s),
];

fn value(values: Values, index: usize) -> MavMessage {
    let param = &PARAMS[index];
    MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value: (param.get)(values) as f32,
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
pub(crate) fn list(values: Values) -> Vec<MavMessage> {
    (0..PARAMS.len()).map(|i| value(values, i)).collect()
}

/// PARAM_REQUEST_READ by name, or by index when `index >= 0` (as the protocol specifies).
/// Unknown parameters get no answer, as in PX4.
pub(crate) fn read(values: Values, name: &str, index: i16) -> Option<MavMessage> {
    let i = if index >= 0 { usize::try_from(index).ok().filter(|&i| i < PARAMS.len()) } else { index_of(name) };
    i.map(|i| value(values, i))
}

/// PARAM_SET: applies a valid value and answers with the (possibly unchanged) value.
pub(crate) fn set(params: &mut VehicleParams, speedup: f64, name: &str, new_value: f32) -> Option<MavMessage> {
    let i = index_of(name)?;
    match PARAMS[i].set {
        Some(set) => {
            let mut candidate = params.clone();
            set(&mut candidate, f64::from(new_value));
            match candidate.validate() {
                Ok(()) => *params = candidate,
                Err(e) => tracing::warn!(param = name, value = new_value, "PARAM_SET ignored: {e}"),
            }
        }
        None => tracing::warn!(param = name, "PARAM_SET ignored: read-only"),
    }
    Some(value(Values { vehicle: params, speedup }, i))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_applies_valid_values_and_keeps_invalid_ones_out() {
        let mut p = VehicleParams::default();
        let Some(MavMessage::PARAM_VALUE(v)) = set(&mut p, 1.0, "MIS_TAKEOFF_ALT", 5.0) else { panic!() };
        assert_eq!(v.param_value, 5.0);
        assert_eq!(p.takeoff_alt_m, 5.0);
        let Some(MavMessage::PARAM_VALUE(v)) = set(&mut p, 1.0, "MIS_TAKEOFF_ALT", -1.0) else { panic!() };
        assert_eq!(v.param_value, 5.0);
        assert!(set(&mut p, 1.0, "NO_SUCH_PARAM", 1.0).is_none());
    }

    #[test]
    fn sim_speedup_is_read_only_and_reports_the_stub_speedup() {
        let mut p = VehicleParams::default();
        let values = Values { vehicle: &p, speedup: 10.0 };
        let Some(MavMessage::PARAM_VALUE(v)) = read(values, SIM_SPEEDUP, -1) else { panic!() };
        assert_eq!((v.param_value, v.param_id.to_str().unwrap()), (10.0, SIM_SPEEDUP));
        let Some(MavMessage::PARAM_VALUE(v)) = set(&mut p, 10.0, SIM_SPEEDUP, 1.0) else { panic!() };
        assert_eq!(v.param_value, 10.0, "the write is refused");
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
