//! Telemetry: what a vehicle says about itself, as MAVLink messages, and when.
//!
//! Owns the builders that turn a [`Vehicle`] into the messages PX4 streams (HEARTBEAT,
//! GLOBAL_POSITION_INT, LOCAL_POSITION_NED, EXTENDED_SYS_STATE, SYS_STATUS, HOME_POSITION,
//! ATTITUDE, BATTERY_STATUS, CURRENT_MODE) plus AUTOPILOT_VERSION, and the `StreamScheduler`
//! that emits them at per-message intervals in sim time (changeable by
//! MAV_CMD_SET_MESSAGE_INTERVAL, except HEARTBEAT's, which PX4 refuses:
//! `MavlinkReceiver::set_message_interval`, src/modules/mavlink/mavlink_receiver.cpp).
//!
//! Conventions at this edge: NED for local frames, the vehicle's spawn point as the local
//! origin and as home (PX4's local origin is where its estimator started), `time_boot_ms` =
//! sim milliseconds since the stub started. ATTITUDE reports level flight (roll = pitch = 0):
//! a point mass has no tilt to report.

use crate::config::TelemetryRates;
use crate::vehicle::Vehicle;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use swarm_geo::MapProjection;
use swarm_px4::VehicleAddr;

/// Reported battery: a 4S LiPo of this nominal capacity (only used for mAh figures).
const BATTERY_CAPACITY_MAH: f64 = 5000.0;
const BATTERY_CELLS: f64 = 4.0;
/// PX4 BAT_LOW_THR and BAT_CRIT_THR (percent), for BATTERY_STATUS charge_state.
const BATTERY_LOW_PCT: f64 = 15.0;
const BATTERY_CRITICAL_PCT: f64 = 7.0;
/// PX4 1.15.0 release, encoded as PX4 does: major << 24 | minor << 16 | patch << 8 | 0xFF (official).
const FLIGHT_SW_VERSION: u32 = (1 << 24) | (15 << 16) | 0xFF;

/// The streams a vehicle can emit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stream {
    Heartbeat,
    GlobalPositionInt,
    LocalPositionNed,
    ExtendedSysState,
    SysStatus,
    HomePosition,
    Attitude,
    BatteryStatus,
    CurrentMode,
}

impl Stream {
    const ALL: [Stream; 9] = [
        Stream::Heartbeat,
        Stream::GlobalPositionInt,
        Stream::LocalPositionNed,
        Stream::ExtendedSysState,
        Stream::SysStatus,
        Stream::HomePosition,
        Stream::Attitude,
        Stream::BatteryStatus,
        Stream::CurrentMode,
    ];

    fn message_id(self) -> u32 {
        match self {
            Stream::Heartbeat => HEARTBEAT_DATA::ID,
            Stream::GlobalPositionInt => GLOBAL_POSITION_INT_DATA::ID,
            Stream::LocalPositionNed => LOCAL_POSITION_NED_DATA::ID,
            Stream::ExtendedSysState => EXTENDED_SYS_STATE_DATA::ID,
            Stream::SysStatus => SYS_STATUS_DATA::ID,
            Stream::HomePosition => HOME_POSITION_DATA::ID,
            Stream::Attitude => ATTITUDE_DATA::ID,
            Stream::BatteryStatus => BATTERY_STATUS_DATA::ID,
            Stream::CurrentMode => CURRENT_MODE_DATA::ID,
        }
    }

    pub fn from_message_id(id: u32) -> Option<Stream> {
        Stream::ALL.into_iter().find(|s| s.message_id() == id)
    }

    fn default_hz(self, rates: &TelemetryRates) -> f64 {
        match self {
            Stream::Heartbeat => rates.heartbeat_hz,
            Stream::GlobalPositionInt => rates.global_position_int_hz,
            Stream::LocalPositionNed => rates.local_position_ned_hz,
            Stream::ExtendedSysState => rates.extended_sys_state_hz,
            Stream::SysStatus => rates.sys_status_hz,
            Stream::HomePosition => rates.home_position_hz,
            Stream::Attitude => rates.attitude_hz,
            Stream::BatteryStatus => rates.battery_status_hz,
            Stream::CurrentMode => rates.current_mode_hz,
        }
    }

    pub fn build(self, v: &Vehicle, plane: &MapProjection) -> MavMessage {
        match self {
            Stream::Heartbeat => heartbeat(v),
            Stream::GlobalPositionInt => global_position_int(v, plane),
            Stream::LocalPositionNed => local_position_ned(v),
            Stream::ExtendedSysState => extended_sys_state(v),
            Stream::SysStatus => sys_status(v),
            Stream::HomePosition => home_position(v, plane),
            Stream::Attitude => attitude(v),
            Stream::BatteryStatus => battery_status(v),
            Stream::CurrentMode => current_mode(v),
        }
    }
}

#[derive(Debug, Clone)]
struct Slot {
    stream: Stream,
    default_interval_s: Option<f64>,
    interval_s: Option<f64>,
    next_due_s: f64,
}

/// Per-vehicle stream intervals and due times, all in sim seconds.
#[derive(Debug, Clone)]
pub(crate) struct StreamScheduler {
    slots: Vec<Slot>,
}

fn interval_of(hz: f64) -> Option<f64> {
    (hz > 0.0).then(|| 1.0 / hz)
}

impl StreamScheduler {
    /// `phase` in [0, 1) staggers the first emission within one interval so that many
    /// vehicles do not all send in the same instant.
    pub fn new(rates: &TelemetryRates, phase: f64) -> Self {
        let slots = Stream::ALL
            .into_iter()
            .map(|stream| {
                let interval = interval_of(stream.default_hz(rates));
                Slot {
                    stream,
                    default_interval_s: interval,
                    interval_s: interval,
                    next_due_s: interval.map_or(0.0, |i| i * phase),
                }
            })
            .collect();
        Self { slots }
    }

    /// Streams due at `now`; each is rescheduled one interval later (or, if the caller fell
    /// behind by more than an interval, one interval from now, to avoid a burst).
    pub fn due(&mut self, now: f64) -> Vec<Stream> {
        let mut out = Vec::new();
        for slot in &mut self.slots {
            if let Some(interval) = slot.interval_s {
                if now + 1e-9 >= slot.next_due_s {
                    out.push(slot.stream);
                    slot.next_due_s += interval;
                    if slot.next_due_s <= now {
                        slot.next_due_s = now + interval;
                    }
                }
            }
        }
        out
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL semantics: `interval_us` -1 disables, 0 restores the
    /// default, > 0 sets the interval (sim microseconds). False if the message is not one of
    /// the streams, or is HEARTBEAT (PX4 keeps it at 1 Hz).
    pub fn set_interval(&mut self, message_id: u32, interval_us: f64, now: f64) -> bool {
        let settable = |s: &&mut Slot| s.stream != Stream::Heartbeat && s.stream.message_id() == message_id;
        let Some(slot) = self.slots.iter_mut().find(settable) else {
            return false;
        };
        slot.interval_s = if interval_us < 0.0 {
            None
        } else if interval_us == 0.0 {
            slot.default_interval_s
        } else {
            Some(interval_us * 1e-6)
        };
        slot.next_due_s = now;
        true
    }
}

fn time_boot_ms(v: &Vehicle) -> u32 {
    (v.now_s() * 1000.0).round() as u32
}

/// The mode, as PX4's CURRENT_MODE stream sends it (src/modules/mavlink/streams/CURRENT_MODE.hpp):
/// the intended mode is the one the stub is in (it models no mode it cannot enter).
fn current_mode(v: &Vehicle) -> MavMessage {
    let custom_mode = v.mode().custom_mode();
    MavMessage::CURRENT_MODE(CURRENT_MODE_DATA { custom_mode, intended_custom_mode: custom_mode, ..Default::default() })
}

pub(crate) fn heartbeat(v: &Vehicle) -> MavMessage {
    let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if v.armed() {
        base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    // PX4 also flags autonomous modes this way (commander's get_mavlink_mode_state).
    if v.mode().is_autonomous() {
        base_mode |= MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
    }
    let system_status = if !v.armed() {
        MavState::MAV_STATE_STANDBY
    } else if v.in_failsafe() {
        MavState::MAV_STATE_CRITICAL
    } else {
        MavState::MAV_STATE_ACTIVE
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: v.mode().custom_mode(),
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode,
        system_status,
        mavlink_version: 3,
    })
}

/// Clamps a velocity in m/s to GLOBAL_POSITION_INT's cm/s field.
fn cm_per_s(v: f64) -> i16 {
    (v * 100.0).round().clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

pub(crate) fn global_position_int(v: &Vehicle, plane: &MapProjection) -> MavMessage {
    let geo = plane.to_geodetic(v.position());
    let [vn, ve, vd] = v.velocity().to_ned();
    MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms: time_boot_ms(v),
        lat: (geo.lat_deg * 1e7).round() as i32,
        lon: (geo.lon_deg * 1e7).round() as i32,
        alt: (geo.alt_m * 1000.0).round() as i32,
        relative_alt: ((v.position().up() - v.home().up()) * 1000.0).round() as i32,
        vx: cm_per_s(vn),
        vy: cm_per_s(ve),
        vz: cm_per_s(vd),
        hdg: ((v.heading().to_degrees() * 100.0).round() as u16) % 36000,
    })
}

pub(crate) fn local_position_ned(v: &Vehicle) -> MavMessage {
    let [x, y, z] = (v.position() - v.home()).to_ned();
    let [vx, vy, vz] = v.velocity().to_ned();
    MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
        time_boot_ms: time_boot_ms(v),
        x: x as f32,
        y: y as f32,
        z: z as f32,
        vx: vx as f32,
        vy: vy as f32,
        vz: vz as f32,
    })
}

pub(crate) fn extended_sys_state(v: &Vehicle) -> MavMessage {
    MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
        vtol_state: MavVtolState::MAV_VTOL_STATE_MC,
        landed_state: v.landed_state().into(),
    })
}

fn battery_voltage_mv(v: &Vehicle) -> u16 {
    let per_cell = if v.battery_failed() { 3.0 } else { 3.5 + 0.7 * v.battery_remaining_pct() / 100.0 };
    (per_cell * BATTERY_CELLS * 1000.0) as u16
}

/// Current draw in centiamps: hover, armed idle on the ground, avionics only.
fn battery_current_ca(v: &Vehicle) -> i16 {
    match (v.armed(), v.landed_state().is_airborne()) {
        (true, true) => 1500,
        (true, false) => 300,
        (false, _) => 50,
    }
}

pub(crate) fn sys_status(v: &Vehicle) -> MavMessage {
    use MavSysStatusSensor as S;
    let sensors = S::MAV_SYS_STATUS_SENSOR_3D_GYRO
        | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | S::MAV_SYS_STATUS_SENSOR_3D_MAG
        | S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        | S::MAV_SYS_STATUS_SENSOR_GPS
        | S::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
        | S::MAV_SYS_STATUS_SENSOR_YAW_POSITION
        | S::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        | S::MAV_SYS_STATUS_SENSOR_BATTERY
        | S::MAV_SYS_STATUS_PREARM_CHECK;
    let mut health = sensors;
    if v.battery_failed() {
        health.remove(S::MAV_SYS_STATUS_SENSOR_BATTERY | S::MAV_SYS_STATUS_PREARM_CHECK);
    }
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: sensors,
        onboard_control_sensors_enabled: sensors,
        onboard_control_sensors_health: health,
        load: 250,
        voltage_battery: battery_voltage_mv(v),
        current_battery: battery_current_ca(v),
        battery_remaining: v.battery_remaining_pct().round() as i8,
        ..Default::default()
    })
}

pub(crate) fn home_position(v: &Vehicle, plane: &MapProjection) -> MavMessage {
    let geo = plane.to_geodetic(v.home());
    MavMessage::HOME_POSITION(HOME_POSITION_DATA {
        latitude: (geo.lat_deg * 1e7).round() as i32,
        longitude: (geo.lon_deg * 1e7).round() as i32,
        altitude: (geo.alt_m * 1000.0).round() as i32,
        // Home is the local origin (both are the spawn point).
        x: 0.0,
        y: 0.0,
        z: 0.0,
        q: [1.0, 0.0, 0.0, 0.0],
        approach_x: 0.0,
        approach_y: 0.0,
        approach_z: 0.0,
        time_usec: (v.now_s() * 1e6).round() as u64,
    })
}

pub(crate) fn attitude(v: &Vehicle) -> MavMessage {
    let yaw = v.heading();
    MavMessage::ATTITUDE(ATTITUDE_DATA {
        time_boot_ms: time_boot_ms(v),
        roll: 0.0,
        pitch: 0.0,
        // MAVLink yaw is in -pi..pi.
        yaw: (if yaw > std::f64::consts::PI { yaw - std::f64::consts::TAU } else { yaw }) as f32,
        ..Default::default()
    })
}

pub(crate) fn battery_status(v: &Vehicle) -> MavMessage {
    let remaining = v.battery_remaining_pct();
    let charge_state = if v.battery_failed() {
        MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_FAILED
    } else if remaining <= v.params().battery_emergency_pct {
        MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_EMERGENCY
    } else if remaining <= BATTERY_CRITICAL_PCT {
        MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_CRITICAL
    } else if remaining <= BATTERY_LOW_PCT {
        MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_LOW
    } else {
        MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK
    };
    let mut voltages = [u16::MAX; 10]; // UINT16_MAX: cell not present
    voltages[0] = battery_voltage_mv(v);
    MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
        current_consumed: ((100.0 - remaining) / 100.0 * BATTERY_CAPACITY_MAH) as i32,
        energy_consumed: -1,
        temperature: i16::MAX, // unknown
        voltages,
        current_battery: battery_current_ca(v),
        id: 0,
        battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
        mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
        battery_remaining: remaining.round() as i8,
        time_remaining: (remaining / 100.0 * v.params().battery_endurance_s) as i32,
        charge_state,
        ..Default::default()
    })
}

/// AUTOPILOT_VERSION, announcing only what the stub implements (no FTP, no mission protocol,
/// so clients do not try them).
pub(crate) fn autopilot_version(addr: VehicleAddr) -> MavMessage {
    use MavProtocolCapability as C;
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: C::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | C::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | C::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            | C::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | C::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT,
        // "SWARM", the network and the sysid: unique per vehicle.
        uid: 0x5357_4152_4d00_0000 | (addr.network.0 as u64 & 0xff) << 8 | u64::from(addr.system_id),
        flight_sw_version: FLIGHT_SW_VERSION,
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::VehicleParams;
    use swarm_geo::{Enu, Geodetic};

    #[test]
    fn heartbeat_fields_follow_px4() {
        let mut v = Vehicle::new(VehicleParams::default(), Enu::ZERO);
        let MavMessage::HEARTBEAT(hb) = heartbeat(&v) else { unreachable!() };
        assert_eq!(hb.mavtype, MavType::MAV_TYPE_QUADROTOR);
        assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
        assert_eq!(hb.custom_mode, 4 << 16 | 3 << 24, "AUTO.LOITER");
        assert!(hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED));
        assert!(!hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
        assert_eq!(hb.system_status, MavState::MAV_STATE_STANDBY);
        v.arm(false);
        let MavMessage::HEARTBEAT(hb) = heartbeat(&v) else { unreachable!() };
        assert!(hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
        assert_eq!(hb.system_status, MavState::MAV_STATE_ACTIVE);
    }

    #[test]
    fn global_position_scaling() {
        let plane = MapProjection::new(Geodetic::PX4_SITL_HOME);
        let v = Vehicle::new(VehicleParams::default(), Enu::new(0.0, 0.0, 0.0));
        let MavMessage::GLOBAL_POSITION_INT(g) = global_position_int(&v, &plane) else { unreachable!() };
        assert_eq!(g.lat, 473977420);
        assert_eq!(g.lon, 85455940);
        assert_eq!(g.alt, 488_000);
        assert_eq!(g.relative_alt, 0);
    }

    #[test]
    fn scheduler_honours_rates_and_intervals() {
        let mut s = StreamScheduler::new(&TelemetryRates::default(), 0.0);
        let mut heartbeats = 0;
        let mut positions = 0;
        for i in 0..=500 {
            for stream in s.due(i as f64 * 0.02) {
                match stream {
                    Stream::Heartbeat => heartbeats += 1,
                    Stream::GlobalPositionInt => positions += 1,
                    _ => {}
                }
            }
        }
        assert_eq!(heartbeats, 11, "1 Hz over 10 s, both ends");
        assert_eq!(positions, 101);
        assert!(s.set_interval(EXTENDED_SYS_STATE_DATA::ID, 100_000.0, 10.0));
        let n: usize =
            (501..550).map(|i| s.due(i as f64 * 0.02).iter().filter(|&&x| x == Stream::ExtendedSysState).count()).sum();
        assert_eq!(n, 10, "10 Hz after SET_MESSAGE_INTERVAL");
        assert!(s.set_interval(EXTENDED_SYS_STATE_DATA::ID, -1.0, 11.0));
        assert!(s.due(100.0).iter().all(|&x| x != Stream::ExtendedSysState));
        assert!(!s.set_interval(AUTOPILOT_VERSION_DATA::ID, 1000.0, 0.0));
        assert!(!s.set_interval(HEARTBEAT_DATA::ID, 200_000.0, 0.0), "PX4 refuses HEARTBEAT's");
    }
}
