//! What PX4 SITL adds to PX4's MAVLink: its multi-instance UDP ports, and the SIM_* parameter
//! a simulated vehicle reports its time acceleration in.

/// Instance `i` sends its offboard/API link to UDP `14540 + i`, where a client listens
/// (`udp_offboard_port_remote` in `ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink`).
pub const OFFBOARD_REMOTE_BASE_PORT: u16 = 14540;
/// Instance `i` binds that link at UDP `14580 + i` (`udp_offboard_port_local`, same file).
pub const OFFBOARD_LOCAL_BASE_PORT: u16 = 14580;
/// Above this many instances, `14540 + i` reaches instance 0's own port 14580.
pub const MAX_INSTANCES: usize = (OFFBOARD_LOCAL_BASE_PORT - OFFBOARD_REMOTE_BASE_PORT) as usize;

/// The read-only parameter a simulated vehicle reports its speedup in (sim seconds per wall
/// second), as PX4 SITL exposes its simulator's settings as SIM_* parameters; a real PX4 has
/// no such parameter.
pub const SIM_SPEEDUP: &str = "SIM_SPEEDUP";
