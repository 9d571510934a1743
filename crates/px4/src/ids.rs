//! Who is who on a PX4 fleet's MAVLink: the autopilot's component id, and the multi-vehicle
//! numbering that ties a vehicle index to its system id.

/// MAV_COMP_ID_AUTOPILOT1: PX4's autopilot, the one component a vehicle is commanded through.
pub const AUTOPILOT_COMPONENT_ID: u8 = 1;

/// PX4's multi-vehicle convention: instance `vehicle` (0-based) has system id `vehicle + 1`
/// (PX4 SITL sets MAV_SYS_ID to the instance + 1, `ROMFS/px4fmu_common/init.d-posix/rcS`).
/// Saturates at 255: both sides' configurations refuse fleets too large for the ids.
pub fn system_id(vehicle: usize) -> u8 {
    u8::try_from(vehicle + 1).unwrap_or(u8::MAX)
}

/// The vehicle index of `system_id` (the inverse of [`system_id`]); `None` for 0, the
/// broadcast id, which no vehicle has.
pub fn vehicle_index(system_id: u32) -> Option<usize> {
    usize::try_from(system_id).ok()?.checked_sub(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vehicles_count_from_system_id_one() {
        assert_eq!((system_id(0), system_id(2), system_id(254), system_id(600)), (1, 3, 255, 255));
        assert_eq!((vehicle_index(1), vehicle_index(3), vehicle_index(0)), (Some(0), Some(2), None));
    }
}
