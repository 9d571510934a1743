//! Configuration of a stub run: network layout, vehicle parameters, telemetry rates, faults.
//!
//! Owns [`SitlConfig`] and its parts, their defaults (PX4's where PX4 has one; each field says
//! which PX4 parameter it stands for) and [`SitlConfig::validate`]. Every duration and rate in
//! here is in **sim** time (see the crate docs on time acceleration).

use crate::error::SitlError;
use crate::geo::GeoPoint;
use std::net::{IpAddr, Ipv4Addr};

/// Everything [`crate::start`] needs. `SitlConfig::default()` is one vehicle on PX4's
/// default ports at PX4 SITL's default home, in real time.
#[derive(Debug, Clone, PartialEq)]
pub struct SitlConfig {
    /// Number of vehicles; vehicle `i` has MAVLink system id `i + 1`.
    pub vehicles: usize,
    /// Sim seconds per wall second (`K`); 1.0 is real time.
    pub speedup: f64,
    /// Address the stub binds and, initially, sends to.
    pub host: IpAddr,
    /// Vehicle `i` binds `host:listen_base_port + i` (PX4: 14580 + instance).
    pub listen_base_port: u16,
    /// Vehicle `i` sends to `host:remote_base_port + i` (PX4: 14540 + instance) until it
    /// hears from someone; then it replies to the last sender, as PX4 does.
    pub remote_base_port: u16,
    /// When set, all vehicles share one socket bound to this port (as behind mavlink-router)
    /// and send to `host:remote_base_port`; inbound messages are dispatched by target system.
    pub shared_port: Option<u16>,
    /// Depot: the geodetic anchor of the common ENU frame; vehicles spawn around it on the ground.
    pub origin: GeoPoint,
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
    pub signing_key: Option<crate::signing::SigningKey>,
}

impl Default for SitlConfig {
    fn default() -> Self {
        Self {
            vehicles: 1,
            speedup: 1.0,
            host: IpAddr::V4(Ipv4Addr::LOCALHOST),
            listen_base_port: 14580,
            remote_base_port: 14540,
            shared_port: None,
            origin: GeoPoint::PX4_SITL_DEFAULT,
            spawn_spacing_m: 3.0,
            vehicle: VehicleParams::default(),
            telemetry: TelemetryRates::default(),
            physics_rate_hz: 50.0,
            track_rate_hz: 5.0,
            faults: Vec::new(),
            seed: 0,
            signing_key: None,
        }
    }
}

impl SitlConfig {
    /// Checks ranges that would otherwise make the stub misbehave (port overflow, sysid > 255,
    /// non-positive rates, probabilities outside [0, 1], faults naming missing vehicles).
    pub fn validate(&self) -> Result<(), SitlError> {
        let bad = |msg: String| Err(SitlError::Config(msg));
        if self.vehicles == 0 || self.vehicles > 255 {
            return bad(format!(
                "vehicles must be 1..=255 (MAVLink system ids), got {}",
                self.vehicles
            ));
        }
        if !(self.speedup.is_finite() && self.speedup > 0.0) {
            return bad(format!(
                "speedup must be a positive number, got {}",
                self.speedup
            ));
        }
        if self.shared_port.is_none() {
            for (name, base) in [
                ("listen", self.listen_base_port),
                ("remote", self.remote_base_port),
            ] {
                if usize::from(base) + self.vehicles - 1 > usize::from(u16::MAX) || base == 0 {
                    return bad(format!(
                        "{name} base port {base} + {} vehicles is not a valid port range",
                        self.vehicles
                    ));
                }
            }
        } else if self.shared_port == Some(0) || self.remote_base_port == 0 {
            return bad("shared and remote ports must be non-zero".into());
        }
        if !(self.spawn_spacing_m.is_finite() && self.spawn_spacing_m > 0.0) {
            return bad(format!(
                "spawn spacing must be positive, got {}",
                self.spawn_spacing_m
            ));
        }
        for (name, hz) in [
            ("physics", self.physics_rate_hz),
            ("track", self.track_rate_hz),
        ] {
            if !(hz.is_finite() && hz > 0.0) {
                return bad(format!("{name} rate must be positive, got {hz}"));
            }
        }
        let o = self.origin;
        if !(o.lat_deg.abs() < 90.0 && o.lon_deg.abs() <= 180.0 && o.alt_m.is_finite()) {
            return bad(format!("origin {o:?} is not a valid position"));
        }
        self.vehicle.validate()?;
        self.telemetry.validate()?;
        for fault in &self.faults {
            fault.validate(self.vehicles)?;
        }
        Ok(())
    }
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
    /// MPC_ACC_HOR.
    pub max_h_accel_mps2: f64,
    /// MPC_ACC_UP_MAX / MPC_ACC_DOWN_MAX (one value for both directions).
    pub max_v_accel_mps2: f64,
    /// MPC_LAND_SPEED: descent rate of AUTO.LAND and the last RTL phase.
    pub land_speed_mps: f64,
    /// MPC_YAWRAUTO_MAX (deg/s): how fast the heading follows a yaw setpoint.
    pub max_yaw_rate_dps: f64,
    /// MIS_TAKEOFF_ALT: takeoff altitude above home when MAV_CMD_NAV_TAKEOFF gives NaN.
    pub takeoff_alt_m: f64,
    /// RTL_RETURN_ALT (above home; PX4 default 60 m). RTL climbs to this or stays at the
    /// current altitude if that is higher.
    pub rtl_return_alt_m: f64,
    /// COM_OF_LOSS_T: offboard setpoints older than this in OFFBOARD trigger the failsafe.
    pub offboard_loss_timeout_s: f64,
    /// After the offboard failsafe switched to AUTO.LOITER, land after holding this long
    /// (PX4's COM_FAIL_ACT_T hold-then-act). `None` keeps holding.
    pub offboard_loss_land_after_s: Option<f64>,
    /// Switching to OFFBOARD needs setpoints streaming (every gap < 0.5 s, i.e. > 2 Hz) for at
    /// least this long. Stricter than PX4, which only needs one recent setpoint; this matches
    /// PX4's documented requirement and catches executors that switch before streaming.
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
            max_h_speed_mps: 10.0,
            max_up_speed_mps: 3.0,
            max_down_speed_mps: 1.5,
            max_h_accel_mps2: 3.0,
            max_v_accel_mps2: 3.0,
            land_speed_mps: 0.7,
            max_yaw_rate_dps: 45.0,
            takeoff_alt_m: 2.5,
            rtl_return_alt_m: 30.0,
            offboard_loss_timeout_s: 1.0,
            offboard_loss_land_after_s: Some(5.0),
            offboard_stream_min_s: 1.0,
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
            (
                "offboard_loss_land_after_s",
                self.offboard_loss_land_after_s.unwrap_or(0.0),
            ),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(SitlError::Config(format!(
                    "{name} must be positive, got {v}"
                )));
            }
        }
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SitlError::Config(format!("{name} must be >= 0, got {v}")));
            }
        }
        Ok(())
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
        ] {
            if !(hz.is_finite() && hz >= 0.0) {
                return Err(SitlError::Config(format!(
                    "telemetry rates must be >= 0, got {hz}"
                )));
            }
        }
        Ok(())
    }

    /// Sets a rate by its CLI name (`heartbeat`, `global_position_int`, `local_position_ned`,
    /// `extended_sys_state`, `sys_status`, `home_position`, `attitude`, `battery_status`).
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
            other => {
                return Err(SitlError::Config(format!(
                    "unknown telemetry stream {other:?}"
                )))
            }
        };
        *slot = hz;
        Ok(())
    }
}

/// A fault to inject. Vehicles are named by index (0-based; system id = index + 1);
/// times are sim seconds since the stub started.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// Each MAVLink packet on the link is dropped with this probability, independently in
    /// both directions, from a RNG seeded by [`SitlConfig::seed`]. `None` = every vehicle.
    PacketLoss {
        vehicle: Option<usize>,
        probability: f64,
    },
    /// Every packet on the link is delayed by this many sim seconds, in both directions.
    Latency {
        vehicle: Option<usize>,
        seconds: f64,
    },
    /// From `at_s` on the vehicle neither sends nor receives anything (it keeps flying and
    /// reacts as PX4 would to losing its offboard stream).
    Silent { vehicle: usize, at_s: f64 },
    /// At `at_s` the battery reports 0 % / failed and the vehicle lands (PX4's
    /// COM_LOW_BAT_ACT "Land"); arming is refused from then on.
    BatteryFailure { vehicle: usize, at_s: f64 },
}

impl Fault {
    fn validate(&self, vehicles: usize) -> Result<(), SitlError> {
        let check_vehicle = |v: usize| {
            if v < vehicles {
                Ok(())
            } else {
                Err(SitlError::Config(format!(
                    "fault {self:?} names vehicle {v}, but there are only {vehicles}"
                )))
            }
        };
        let check_time = |t: f64, what: &str| {
            if t.is_finite() && t >= 0.0 {
                Ok(())
            } else {
                Err(SitlError::Config(format!(
                    "fault {self:?}: {what} must be >= 0"
                )))
            }
        };
        match *self {
            Fault::PacketLoss {
                vehicle,
                probability,
            } => {
                if let Some(v) = vehicle {
                    check_vehicle(v)?;
                }
                if !(0.0..=1.0).contains(&probability) {
                    return Err(SitlError::Config(format!(
                        "packet loss probability {probability} is not in [0, 1]"
                    )));
                }
                Ok(())
            }
            Fault::Latency { vehicle, seconds } => {
                if let Some(v) = vehicle {
                    check_vehicle(v)?;
                }
                check_time(seconds, "latency")
            }
            Fault::Silent { vehicle, at_s } | Fault::BatteryFailure { vehicle, at_s } => {
                check_vehicle(vehicle)?;
                check_time(at_s, "at_s")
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

    #[test]
    fn rejects_port_overflow_and_bad_faults() {
        let c = SitlConfig {
            vehicles: 10,
            listen_base_port: 65530,
            ..Default::default()
        };
        assert!(c.validate().is_err());
        let c = SitlConfig {
            faults: vec![Fault::Silent {
                vehicle: 3,
                at_s: 1.0,
            }],
            ..Default::default()
        };
        assert!(c.validate().is_err());
        let c = SitlConfig {
            faults: vec![Fault::PacketLoss {
                vehicle: None,
                probability: 1.5,
            }],
            ..Default::default()
        };
        assert!(c.validate().is_err());
        let c = SitlConfig {
            vehicles: 256,
            ..Default::default()
        };
        assert!(c.validate().is_err());
    }
}
