//! Configuration of a stub run: network layout, vehicle parameters, telemetry rates, faults.
//!
//! Owns [`SitlConfig`] and its parts, their defaults (PX4's where PX4 has one; each field says
//! which PX4 parameter it stands for) and [`SitlConfig::validate`]. Every duration and rate in
//! here is in **sim** time (see the crate docs on time acceleration).

use crate::error::SitlError;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use swarm_geo::Geodetic;
use swarm_px4::{sitl, FlightMode, Layout, LayoutError};

/// Everything [`crate::start`] needs. `SitlConfig::default()` is one vehicle on one ephemeral
/// port that waits for a client ([`Ports::EPHEMERAL`]), at PX4 SITL's default home, in real time.
#[derive(Debug, Clone, PartialEq)]
pub struct SitlConfig {
    /// Number of vehicles (0-based indices, as fault entries name them).
    pub vehicles: usize,
    /// Vehicles per MAVLink network, in index order ([`swarm_px4::Layout`]): network `k` is
    /// served on sockets of its own, its system ids counting from 1. `None`: one network.
    pub vehicles_per_network: Option<usize>,
    /// Sim seconds per wall second (`K`); 1.0 is real time.
    pub speedup: f64,
    /// Address the stub binds and, initially, sends to.
    pub host: IpAddr,
    /// The sockets' layout and ports.
    pub ports: Ports,
    /// Depot: the geodetic anchor of the common ENU frame; vehicles spawn around it on the ground.
    pub origin: Geodetic,
    /// Grid spacing of the spawn points (metres); no two vehicles start closer than this.
    pub spawn_spacing_m: f64,
    /// Per-vehicle flight parameters (same for all vehicles).
    pub vehicle: VehicleParams,
    /// Telemetry stream rates (Hz of sim time).
    pub telemetry: TelemetryRates,
    /// Physics integration rate (steps per sim second).
    pub physics_rate_hz: f64,
    /// Track sampling rate for [`crate::SitlHandle::tracks`] (samples per sim second).
    /// The minimum separation is evaluated at every physics step regardless.
    pub track_rate_hz: f64,
    /// Injected faults.
    pub faults: Vec<Fault>,
    /// Seed of the packet-loss random number generators.
    pub seed: u64,
    /// MAVLink 2 signing (see [`crate::link`]): sign everything sent, act only on validly
    /// signed frames (and unsigned HEARTBEAT / RADIO_STATUS), as PX4 with a key does.
    pub signing_key: Option<swarm_px4::SigningKey>,
    /// A ground station's address, as PX4 SITL's GCS link (each instance also streams to UDP
    /// 14550): every vehicle's telemetry goes there too, from a socket of its own, and what
    /// arrives from it is handled as from any client (its replies go back to it). Off: `None`.
    pub gcs: Option<SocketAddr>,
}

impl Default for SitlConfig {
    fn default() -> Self {
        Self {
            vehicles: 1,
            vehicles_per_network: None,
            speedup: 1.0,
            host: IpAddr::V4(Ipv4Addr::LOCALHOST),
            ports: Ports::EPHEMERAL,
            origin: Geodetic::PX4_SITL_HOME,
            spawn_spacing_m: 3.0,
            vehicle: VehicleParams::default(),
            telemetry: TelemetryRates::default(),
            physics_rate_hz: 50.0,
            track_rate_hz: 5.0,
            faults: Vec::new(),
            seed: 0,
            signing_key: None,
            gcs: None,
        }
    }
}

impl SitlConfig {
    /// Which vehicle is which (network, system id).
    pub fn layout(&self) -> Result<Layout, SitlError> {
        match self.vehicles_per_network {
            None => Layout::one_network(self.vehicles).map_err(|e| config_error("vehicles", e.to_string())),
            Some(n) => Layout::new(self.vehicles, n).map_err(|e| match e {
                LayoutError::NoVehicles => config_error("vehicles", e.to_string()),
                _ => config_error("vehicles_per_network", e.to_string()),
            }),
        }
    }

    /// Checks ranges that would otherwise make the stub misbehave (port overflow, a network
    /// beyond the system ids, non-positive rates, probabilities outside [0, 1], faults naming
    /// missing vehicles).
    pub fn validate(&self) -> Result<(), SitlError> {
        let bad = |field: &str, msg: String| Err(config_error(field, msg));
        let layout = self.layout()?;
        if !(self.speedup.is_finite() && self.speedup > 0.0) {
            return bad("speedup", format!("must be a positive number, got {}", self.speedup));
        }
        self.ports.validate(self.vehicles, layout.networks())?;
        if !(self.spawn_spacing_m.is_finite() && self.spawn_spacing_m > 0.0) {
            return bad("spawn_spacing_m", format!("must be positive, got {}", self.spawn_spacing_m));
        }
        for (name, hz) in [("physics_rate_hz", self.physics_rate_hz), ("track_rate_hz", self.track_rate_hz)] {
            if !(hz.is_finite() && hz > 0.0) {
                return bad(name, format!("must be positive, got {hz}"));
            }
        }
        let o = self.origin;
        if !(o.lat_deg.abs() < 90.0 && o.lon_deg.abs() <= 180.0 && o.alt_m.is_finite()) {
            return bad("origin", format!("{o:?} is not a valid position"));
        }
        self.vehicle.validate()?;
        self.telemetry.validate()?;
        for fault in &self.faults {
            fault.validate(self.vehicles)?;
        }
        Ok(())
    }
}

/// Where the vehicles' sockets are. A socket first sends to its remote (if it has one); once it
/// hears a valid frame it replies to that frame's sender instead, as PX4 does. Without a remote
/// it stays silent until a client speaks first (a MAVSDK/pymavlink `udpout://` connection, or
/// the executor's `--connect udpout://…`), so nothing is ever sent to a port nobody chose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ports {
    /// PX4 SITL's multi-instance layout: vehicle `i` binds `listen_base + i` and sends to
    /// `remote_base + i` (PX4: 14580 + i and 14540 + i). `listen_base` 0: every vehicle binds
    /// an ephemeral port of its own.
    PerVehicle { listen_base: u16, remote_base: Option<u16> },
    /// One socket per network for all its vehicles (as behind mavlink-router), network `k`
    /// bound to `port + k` (`port` 0: an ephemeral port each), sending to `remote`; inbound
    /// messages are dispatched by target system.
    Shared { port: u16, remote: Option<u16> },
}

impl Ports {
    /// PX4 SITL's own ports: 14580 + i, sending to 14540 + i (at most
    /// [`swarm_px4::sitl::MAX_INSTANCES`] vehicles before the ranges overlap).
    pub const PX4_SITL: Ports = Ports::PerVehicle {
        listen_base: sitl::OFFBOARD_LOCAL_BASE_PORT,
        remote_base: Some(sitl::OFFBOARD_REMOTE_BASE_PORT),
    };
    /// One ephemeral port for any fleet size, silent until a client speaks: never collides.
    pub const EPHEMERAL: Ports = Ports::Shared { port: 0, remote: None };

    fn validate(&self, vehicles: usize, networks: usize) -> Result<(), SitlError> {
        let range = |field: &str, base: u16, count: usize, what: &str| {
            if usize::from(base) + count - 1 > usize::from(u16::MAX) {
                Err(config_error(field, format!("base port {base} + {count} {what} is not a valid port range")))
            } else {
                Ok(())
            }
        };
        match *self {
            Ports::PerVehicle { listen_base, remote_base } => {
                if listen_base != 0 {
                    range("ports.listen_base", listen_base, vehicles, "vehicles")?;
                }
                // Vehicle i would send to vehicle j's own socket (PX4's 14580/14540: above 40).
                let n = vehicles as u32;
                if let Some(r) = remote_base.filter(|_| listen_base != 0) {
                    let (l, r) = (u32::from(listen_base), u32::from(r));
                    if l < r + n && r < l + n {
                        return Err(config_error(
                            "ports.listen_base",
                            format!(
                                "{l} and the remote base port {r} overlap for {vehicles} vehicles: use one shared port"
                            ),
                        ));
                    }
                }
                match remote_base {
                    Some(0) => Err(config_error("ports.remote_base", "must be non-zero".into())),
                    Some(base) => range("ports.remote_base", base, vehicles, "vehicles"),
                    None => Ok(()),
                }
            }
            Ports::Shared { port, remote } => {
                if port != 0 {
                    range("ports.port", port, networks, "networks")?;
                }
                match remote {
                    Some(0) => Err(config_error("ports.remote", "must be non-zero".into())),
                    _ => Ok(()),
                }
            }
        }
    }
}

fn config_error(field: &str, msg: String) -> SitlError {
    SitlError::Config { field: field.to_owned(), msg }
}

/// Flight parameters of every vehicle, named after the PX4 parameters they stand for.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleParams {
    /// MPC_XY_VEL_MAX (PX4 default 12 m/s).
    pub max_h_speed_mps: f64,
    /// MPC_Z_VEL_MAX_UP.
    pub max_up_speed_mps: f64,
    /// MPC_Z_VEL_MAX_DN.
    pub max_down_speed_mps: f64,
    /// MPC_ACC_HOR: the auto modes' horizontal acceleration.
    pub max_h_accel_mps2: f64,
    /// MPC_ACC_UP_MAX / MPC_ACC_DOWN_MAX (one value for both directions); in OFFBOARD it stands
    /// for the thrust limits.
    pub max_v_accel_mps2: f64,
    /// MPC_XY_P: OFFBOARD's horizontal position gain, (m/s)/m.
    pub xy_pos_gain: f64,
    /// MPC_Z_P: OFFBOARD's vertical position gain, (m/s)/m.
    pub z_pos_gain: f64,
    /// MPC_XY_VEL_P_ACC: OFFBOARD's horizontal velocity gain, (m/s²)/(m/s).
    pub xy_vel_gain: f64,
    /// MPC_Z_VEL_P_ACC: OFFBOARD's vertical velocity gain, (m/s²)/(m/s).
    pub z_vel_gain: f64,
    /// MPC_TILTMAX_AIR (degrees): bounds OFFBOARD's horizontal acceleration to g·tan(tilt).
    pub max_tilt_deg: f64,
    /// MPC_LAND_SPEED: descent rate of AUTO.LAND and the last RTL phase.
    pub land_speed_mps: f64,
    /// MPC_YAWRAUTO_MAX (deg/s): how fast the heading follows a yaw setpoint.
    pub max_yaw_rate_dps: f64,
    /// MIS_TAKEOFF_ALT: takeoff altitude above home when MAV_CMD_NAV_TAKEOFF gives NaN.
    pub takeoff_alt_m: f64,
    /// RTL_RETURN_ALT (above home; PX4 default 60 m). RTL climbs to this or stays at the
    /// current altitude if that is higher.
    pub rtl_return_alt_m: f64,
    /// COM_OF_LOSS_T (PX4 default 1 s): OFFBOARD is available while the last setpoint is younger
    /// than this; in OFFBOARD, an older one triggers the offboard-loss failsafe.
    pub offboard_loss_timeout_s: f64,
    /// What the offboard-loss failsafe does (see [`OffboardLossAction`] for PX4's default).
    pub offboard_loss_action: OffboardLossAction,
    /// Hold (AUTO.LOITER) this long before the failsafe action, as PX4's COM_FAIL_ACT_T delays
    /// other failsafes. 0 (default): PX4 does not delay the offboard-loss fallback (it is a mode
    /// fallback with `UserTakeoverAllowed::Always`, which never starts the COM_FAIL_ACT_T hold:
    /// `checkModeFallback` in src/modules/commander/failsafe/failsafe.cpp, `checkFailsafe` in
    /// framework.cpp).
    pub failsafe_hold_s: f64,
    /// 0 (default): PX4's rule, OFFBOARD is accepted once one setpoint arrived within
    /// COM_OF_LOSS_T. Above 0: the stricter rule of PX4's docs, setpoints streaming (every gap
    /// < 0.5 s, i.e. > 2 Hz) for at least this long (`swarm-exec sim --offboard-stream-min-s`).
    pub offboard_stream_min_s: f64,
    /// COM_DISARM_PRFLT: armed on the ground without taking off this long → disarm.
    pub disarm_preflight_s: f64,
    /// COM_DISARM_LAND: landed after a flight this long → disarm.
    pub disarm_land_s: f64,
    /// Armed time that drains the battery from 100 % to 0 %.
    pub battery_endurance_s: f64,
    /// BAT_EMERGEN_THR (percent): at or below it the vehicle lands (as does a failed battery).
    pub battery_emergency_pct: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            max_h_speed_mps: 12.0,
            max_up_speed_mps: 3.0,
            max_down_speed_mps: 1.5,
            max_h_accel_mps2: 3.0,
            max_v_accel_mps2: 3.0,
            xy_pos_gain: 0.95,
            z_pos_gain: 1.0,
            xy_vel_gain: 1.8,
            z_vel_gain: 4.0,
            max_tilt_deg: 45.0,
            land_speed_mps: 0.7,
            max_yaw_rate_dps: 45.0,
            takeoff_alt_m: 2.5,
            rtl_return_alt_m: 30.0,
            offboard_loss_timeout_s: 1.0,
            offboard_loss_action: OffboardLossAction::Return,
            failsafe_hold_s: 0.0,
            offboard_stream_min_s: 0.0,
            disarm_preflight_s: 10.0,
            disarm_land_s: 2.0,
            battery_endurance_s: 1200.0,
            battery_emergency_pct: 5.0,
        }
    }
}

impl VehicleParams {
    pub fn validate(&self) -> Result<(), SitlError> {
        let positive = [
            ("max_h_speed_mps", self.max_h_speed_mps),
            ("max_up_speed_mps", self.max_up_speed_mps),
            ("max_down_speed_mps", self.max_down_speed_mps),
            ("max_h_accel_mps2", self.max_h_accel_mps2),
            ("max_v_accel_mps2", self.max_v_accel_mps2),
            ("xy_pos_gain", self.xy_pos_gain),
            ("z_pos_gain", self.z_pos_gain),
            ("xy_vel_gain", self.xy_vel_gain),
            ("z_vel_gain", self.z_vel_gain),
            ("land_speed_mps", self.land_speed_mps),
            ("max_yaw_rate_dps", self.max_yaw_rate_dps),
            ("takeoff_alt_m", self.takeoff_alt_m),
            ("offboard_loss_timeout_s", self.offboard_loss_timeout_s),
            ("battery_endurance_s", self.battery_endurance_s),
        ];
        let non_negative = [
            ("rtl_return_alt_m", self.rtl_return_alt_m),
            ("offboard_stream_min_s", self.offboard_stream_min_s),
            ("disarm_preflight_s", self.disarm_preflight_s),
            ("disarm_land_s", self.disarm_land_s),
            ("battery_emergency_pct", self.battery_emergency_pct),
            ("failsafe_hold_s", self.failsafe_hold_s),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(config_error(&format!("vehicle.{name}"), format!("must be positive, got {v}")));
            }
        }
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(config_error(&format!("vehicle.{name}"), format!("must be >= 0, got {v}")));
            }
        }
        if !(self.max_tilt_deg > 0.0 && self.max_tilt_deg < 90.0) {
            return Err(config_error(
                "vehicle.max_tilt_deg",
                format!("must be between 0 and 90, got {}", self.max_tilt_deg),
            ));
        }
        Ok(())
    }
}

/// The offboard-loss failsafe action. PX4's default chain, from its source: COM_OBL_RC_ACT = 0
/// (Position mode, `fromOffboardLossActParam`); Position mode needs manual control, which a
/// vehicle flown over MAVLink without RC does not have, so `checkModeFallback` replaces the
/// action with NAV_RCL_ACT's (`manualControlLossFallbackAction`, failsafe.h), default 2: Return
/// (src/modules/commander/commander_params.yaml; src/modules/commander/failsafe/failsafe.cpp).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OffboardLossAction {
    /// AUTO.RTL (PX4's default without RC).
    Return,
    /// AUTO.LAND where the vehicle is (COM_OBL_RC_ACT = 4).
    Land,
    /// AUTO.LOITER until a client picks another mode (COM_OBL_RC_ACT = 5).
    Hold,
}

impl OffboardLossAction {
    /// The COM_OBL_RC_ACT a vehicle with this action reports: Return as 0, PX4's default
    /// (Position mode, which falls back to Return without RC); Land 4; Hold 5.
    pub(crate) fn com_obl_rc_act(self) -> i32 {
        match self {
            OffboardLossAction::Return => 0,
            OffboardLossAction::Land => 4,
            OffboardLossAction::Hold => 5,
        }
    }

    /// The action of COM_OBL_RC_ACT `value` on a vehicle without RC
    /// ([`swarm_px4::param::offboard_loss_mode`]); `None` for the ones the stub does not model
    /// (6 Terminate, 7 Disarm) and for values PX4 does not have.
    pub(crate) fn from_com_obl_rc_act(value: i32) -> Option<OffboardLossAction> {
        match swarm_px4::param::offboard_loss_mode(value)? {
            FlightMode::AutoRtl => Some(OffboardLossAction::Return),
            FlightMode::AutoLand => Some(OffboardLossAction::Land),
            FlightMode::AutoLoiter => Some(OffboardLossAction::Hold),
            _ => None,
        }
    }

    pub(crate) fn mode(self) -> FlightMode {
        match self {
            OffboardLossAction::Return => FlightMode::AutoRtl,
            OffboardLossAction::Land => FlightMode::AutoLand,
            OffboardLossAction::Hold => FlightMode::AutoLoiter,
        }
    }
}

/// Default rates of the telemetry streams, in messages per **sim** second; 0 turns a stream
/// off. A client can change them per vehicle with MAV_CMD_SET_MESSAGE_INTERVAL.
/// Streams are emitted at physics steps, so a rate above `physics_rate_hz` is capped there.
#[derive(Debug, Clone, PartialEq)]
pub struct TelemetryRates {
    pub heartbeat_hz: f64,
    pub global_position_int_hz: f64,
    pub local_position_ned_hz: f64,
    pub extended_sys_state_hz: f64,
    pub sys_status_hz: f64,
    pub home_position_hz: f64,
    pub attitude_hz: f64,
    pub battery_status_hz: f64,
    /// CURRENT_MODE: PX4 1.15 streams it at 0.5 Hz (`configure_stream_local("CURRENT_MODE",
    /// 0.5f)`, src/modules/mavlink/mavlink_main.cpp); a client asks for more to see a mode
    /// change sooner than the HEARTBEAT shows it.
    pub current_mode_hz: f64,
}

impl Default for TelemetryRates {
    fn default() -> Self {
        Self {
            heartbeat_hz: 1.0,
            global_position_int_hz: 10.0,
            local_position_ned_hz: 10.0,
            extended_sys_state_hz: 5.0,
            sys_status_hz: 1.0,
            home_position_hz: 0.5,
            attitude_hz: 10.0,
            battery_status_hz: 1.0,
            current_mode_hz: 0.5,
        }
    }
}

impl TelemetryRates {
    pub(crate) fn validate(&self) -> Result<(), SitlError> {
        for hz in [
            self.heartbeat_hz,
            self.global_position_int_hz,
            self.local_position_ned_hz,
            self.extended_sys_state_hz,
            self.sys_status_hz,
            self.home_position_hz,
            self.attitude_hz,
            self.battery_status_hz,
            self.current_mode_hz,
        ] {
            if !(hz.is_finite() && hz >= 0.0) {
                return Err(config_error("telemetry", format!("rates must be >= 0, got {hz}")));
            }
        }
        Ok(())
    }

    /// Sets a rate by its CLI name (`heartbeat`, `global_position_int`, `local_position_ned`,
    /// `extended_sys_state`, `sys_status`, `home_position`, `attitude`, `battery_status`,
    /// `current_mode`).
    pub fn set_by_name(&mut self, name: &str, hz: f64) -> Result<(), SitlError> {
        let slot = match name {
            "heartbeat" => &mut self.heartbeat_hz,
            "global_position_int" => &mut self.global_position_int_hz,
            "local_position_ned" => &mut self.local_position_ned_hz,
            "extended_sys_state" => &mut self.extended_sys_state_hz,
            "sys_status" => &mut self.sys_status_hz,
            "home_position" => &mut self.home_position_hz,
            "attitude" => &mut self.attitude_hz,
            "battery_status" => &mut self.battery_status_hz,
            "current_mode" => &mut self.current_mode_hz,
            other => return Err(config_error("telemetry", format!("unknown stream {other:?}"))),
        };
        *slot = hz;
        Ok(())
    }
}

/// A fault to inject. Vehicles are named by index (0-based, across networks; on one network the
/// system id is index + 1); times are sim seconds since the stub started.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// Each MAVLink packet on the link is dropped with this probability, independently in
    /// both directions, from a RNG seeded by [`SitlConfig::seed`]. `None` = every vehicle.
    PacketLoss { vehicle: Option<usize>, probability: f64 },
    /// Every packet on the link is delayed by this many sim seconds, in both directions.
    Latency { vehicle: Option<usize>, seconds: f64 },
    /// From `at_s` on the vehicle neither sends nor receives anything (it keeps flying and
    /// reacts as PX4 would to losing its offboard stream).
    Silent { vehicle: usize, at_s: f64 },
    /// From `at_s` for `for_s` the vehicle neither sends nor receives anything, then its link
    /// works again (a radio dropout).
    Dropout { vehicle: usize, at_s: f64, for_s: f64 },
    /// At `at_s` the battery reports 0 % / failed and the vehicle lands (PX4's
    /// COM_LOW_BAT_ACT "Land"); arming is refused from then on.
    BatteryFailure { vehicle: usize, at_s: f64 },
    /// At `at_s` the vehicle switches to Return (AUTO.RTL) as a ground station's or a pilot's
    /// RTL command, or a failsafe set to Return, would switch it: it climbs, flies home and
    /// lands on its own.
    Return { vehicle: usize, at_s: f64 },
}

impl Fault {
    /// The fault's kind, as [`SitlError::Config`] names it: `fault.packet_loss`, …
    pub fn field(&self) -> &'static str {
        match self {
            Fault::PacketLoss { .. } => "fault.packet_loss",
            Fault::Latency { .. } => "fault.latency",
            Fault::Silent { .. } => "fault.silent",
            Fault::Dropout { .. } => "fault.dropout",
            Fault::BatteryFailure { .. } => "fault.battery_failure",
            Fault::Return { .. } => "fault.return",
        }
    }

    fn validate(&self, vehicles: usize) -> Result<(), SitlError> {
        let check_vehicle = |v: usize| {
            if v < vehicles {
                Ok(())
            } else {
                Err(config_error(self.field(), format!("{self:?} names vehicle {v}, but there are only {vehicles}")))
            }
        };
        let check_time = |t: f64, what: &str| {
            if t.is_finite() && t >= 0.0 {
                Ok(())
            } else {
                Err(config_error(self.field(), format!("{self:?}: {what} must be >= 0")))
            }
        };
        match *self {
            Fault::PacketLoss { vehicle, probability } => {
                if let Some(v) = vehicle {
                    check_vehicle(v)?;
                }
                if !(0.0..=1.0).contains(&probability) {
                    return Err(config_error(self.field(), format!("probability {probability} is not in [0, 1]")));
                }
                Ok(())
            }
            Fault::Latency { vehicle, seconds } => {
                if let Some(v) = vehicle {
                    check_vehicle(v)?;
                }
                check_time(seconds, "latency")
            }
            Fault::Silent { vehicle, at_s }
            | Fault::BatteryFailure { vehicle, at_s }
            | Fault::Return { vehicle, at_s } => {
                check_vehicle(vehicle)?;
                check_time(at_s, "at_s")
            }
            Fault::Dropout { vehicle, at_s, for_s } => {
                check_vehicle(vehicle)?;
                check_time(at_s, "at_s")?;
                check_time(for_s, "for_s")
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_config_is_valid() {
        SitlConfig::default().validate().unwrap();
    }

    fn message(c: SitlConfig) -> String {
        c.validate().unwrap_err().to_string()
    }

    #[test]
    fn rejects_port_overflow_and_bad_faults() {
        let c = SitlConfig { vehicles: 10, ..Default::default() };
        assert!(c.validate().is_ok(), "an ephemeral shared port needs no range");
        let c = SitlConfig {
            vehicles: 10,
            ports: Ports::PerVehicle { listen_base: 65530, remote_base: None },
            ..Default::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("ports.listen_base"));
        let px4 = |vehicles| SitlConfig { vehicles, ports: Ports::PX4_SITL, ..Default::default() };
        assert!(px4(40).validate().is_ok());
        assert!(px4(41).validate().unwrap_err().to_string().contains("shared port"));
        let c = SitlConfig { faults: vec![Fault::Silent { vehicle: 3, at_s: 1.0 }], ..Default::default() };
        assert!(c.validate().is_err());
        let c =
            SitlConfig { faults: vec![Fault::PacketLoss { vehicle: None, probability: 1.5 }], ..Default::default() };
        assert!(c.validate().is_err());
        let c = SitlConfig { vehicles: 255, ..Default::default() };
        assert!(message(c).contains("vehicles: 255 vehicles on one network"));
    }

    #[test]
    fn networks_hold_at_most_254_and_shared_ports_count_up_per_network() {
        let c = |per, port| SitlConfig {
            vehicles: 300,
            vehicles_per_network: Some(per),
            ports: Ports::Shared { port, remote: None },
            ..Default::default()
        };
        assert_eq!(c(150, 0).layout().unwrap().networks(), 2);
        c(150, 0).validate().unwrap();
        c(150, 65534).validate().unwrap();
        assert!(message(c(150, 65535)).contains("ports.port: base port 65535 + 2 networks"));
        assert!(message(c(255, 0)).contains("vehicles_per_network: 255 vehicles on one network"));
        assert!(message(c(0, 0)).contains("vehicles_per_network: "));
    }

    /// The config names its fields; `swarm-exec sim` maps them to its flags (`cli::flag_of`).
    #[test]
    fn errors_name_the_field() {
        let c = SitlConfig { vehicles: 0, ..Default::default() };
        assert!(message(c).contains("vehicles: "));
        let c = SitlConfig { speedup: -1.0, ..Default::default() };
        assert!(message(c).contains("speedup: "));
        let c =
            SitlConfig { faults: vec![Fault::PacketLoss { vehicle: None, probability: 2.0 }], ..Default::default() };
        assert!(message(c).contains("fault.packet_loss: "));
        let c = SitlConfig { faults: vec![Fault::BatteryFailure { vehicle: 0, at_s: -1.0 }], ..Default::default() };
        assert!(message(c).contains("fault.battery_failure: "));
    }
}
