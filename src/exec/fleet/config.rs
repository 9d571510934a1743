//! What a fleet connects to and how it flies ([`FleetConfig`]): the endpoints, the expected
//! vehicles, the mission frame's origin, the speedup, rates and time-outs, and the
//! [`Security`] settings; PX4 SITL's port layout and the checks of every field.

use super::{FleetError, Security};
use std::net::{Ipv4Addr, SocketAddr};
use swarm_geo::Geodetic;
use swarm_px4::sitl::{MAX_INSTANCES, OFFBOARD_REMOTE_BASE_PORT};

/// Above this many vehicles 14540 + i reaches PX4 instance 0's own port 14580.
pub const PX4_SITL_MAX_VEHICLES: usize = MAX_INSTANCES;

/// Where the fleet listens.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endpoint {
    /// A UDP socket bound to `listen`; any number of vehicles may talk to it.
    Udp { listen: SocketAddr },
    /// A UDP socket on an ephemeral port that speaks first, sending the executor's HEARTBEAT to
    /// `remote` (MAVSDK's `udpout://`): PX4 and the stub reply to whoever they hear from.
    UdpOut { remote: SocketAddr },
}

#[derive(Debug, Clone)]
pub struct FleetConfig {
    pub endpoints: Vec<Endpoint>,
    /// Expected vehicles: system ids 1..=vehicles (vehicle index + 1), at most 254.
    pub vehicles: usize,
    /// Origin of the mission frame.
    pub origin: Geodetic,
    /// Mission time = wall time × speedup.
    pub speedup: f64,
    /// Setpoints per mission second, ≥ 10.
    pub setpoint_rate_hz: f64,
    /// Speed of the flights home ([`super::Fleet::fly_home`]), m/s: the mission's fleet speed.
    pub cruise_speed_mps: f64,
    /// Telemetry silence after which a vehicle is lost.
    pub lost_after_s: f64,
    /// How long [`super::Fleet::connect`] waits for every vehicle's HEARTBEAT and position.
    pub connect_timeout_s: f64,
    /// How long a return (RTL) may take until the vehicle is down and disarmed.
    pub return_timeout_s: f64,
    /// Identity, signing, fixed routes, plausibility limits.
    pub security: Security,
}

impl FleetConfig {
    /// PX4 SITL's multi-vehicle layout: vehicle `i` on `0.0.0.0:14540 + i`, real time.
    pub fn px4_sitl(vehicles: usize, origin: Geodetic) -> FleetConfig {
        // Validation refuses more than 254 vehicles; the bound only keeps the port sum in range.
        let endpoints = (0..vehicles.min(usize::from(u16::MAX - OFFBOARD_REMOTE_BASE_PORT)))
            .map(|i| Endpoint::Udp {
                listen: SocketAddr::from((Ipv4Addr::UNSPECIFIED, OFFBOARD_REMOTE_BASE_PORT + i as u16)),
            })
            .collect();
        FleetConfig {
            endpoints,
            vehicles,
            origin,
            speedup: 1.0,
            setpoint_rate_hz: 20.0,
            // PX4's MPC_XY_CRUISE default.
            cruise_speed_mps: 5.0,
            lost_after_s: 2.0,
            connect_timeout_s: 30.0,
            return_timeout_s: 600.0,
            security: Security::default(),
        }
    }

    /// Checks every field ([`super::Fleet::connect`] does too).
    pub fn validate(&self) -> Result<(), FleetError> {
        let bad = |msg: String| Err(FleetError::Config(msg));
        if !(1..=254).contains(&self.vehicles) {
            return bad(format!("vehicles must be 1..=254 (system ids 1..=N), got {}", self.vehicles));
        }
        if self.endpoints.is_empty() {
            return bad("no endpoint to listen on".into());
        }
        if !(self.speedup.is_finite() && self.speedup > 0.0) {
            return bad(format!("speedup must be positive, got {}", self.speedup));
        }
        if !(self.setpoint_rate_hz.is_finite() && self.setpoint_rate_hz >= 10.0) {
            return bad(format!("setpoint rate must be at least 10 Hz, got {}", self.setpoint_rate_hz));
        }
        for (name, s) in [
            ("cruise_speed_mps", self.cruise_speed_mps),
            ("lost_after_s", self.lost_after_s),
            ("connect_timeout_s", self.connect_timeout_s),
            ("return_timeout_s", self.return_timeout_s),
        ] {
            if !(s.is_finite() && s > 0.0) {
                return bad(format!("{name} must be positive, got {s}"));
            }
        }
        self.security.validate(self.vehicles)?;
        let o = self.origin;
        if !(o.lat_deg.abs() <= 90.0 && o.lon_deg.abs() <= 180.0 && o.alt_m.is_finite()) {
            return bad(format!("origin {o:?} is not a valid position"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ORIGIN: Geodetic = Geodetic::PX4_SITL_HOME;

    #[test]
    fn px4_sitl_layout_and_validation() {
        let c = FleetConfig::px4_sitl(3, ORIGIN);
        assert_eq!(c.endpoints[2], Endpoint::Udp { listen: "0.0.0.0:14542".parse().unwrap() });
        c.validate().unwrap();
        for bad in [
            FleetConfig { vehicles: 0, ..c.clone() },
            FleetConfig { vehicles: 255, ..c.clone() },
            FleetConfig { endpoints: vec![], ..c.clone() },
            FleetConfig { speedup: 0.0, ..c.clone() },
            FleetConfig { setpoint_rate_hz: 5.0, ..c.clone() },
            FleetConfig { lost_after_s: f64::NAN, ..c.clone() },
        ] {
            assert!(matches!(bad.validate(), Err(FleetError::Config(_))), "{bad:?}");
        }
    }
}
