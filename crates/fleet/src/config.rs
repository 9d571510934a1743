//! What a fleet connects to and how it flies ([`FleetConfig`]): the MAVLink networks and their
//! endpoints, the expected vehicles and their [`Layout`] over the networks, the mission frame's
//! origin, the speedup, rates and time-outs, and the [`Security`] settings; PX4 SITL's port
//! layout and the checks of every field.

use super::{FleetError, Security};
use std::fmt;
use std::net::{Ipv4Addr, SocketAddr};
use swarm_geo::Geodetic;
use swarm_px4::sitl::{MAX_INSTANCES, OFFBOARD_REMOTE_BASE_PORT};
use swarm_px4::{Layout, NetworkId, Pace};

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

/// As `--connect` spells it.
impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Endpoint::Udp { listen } => write!(f, "udpin://{listen}"),
            Endpoint::UdpOut { remote } => write!(f, "udpout://{remote}"),
        }
    }
}

/// Networks and endpoints that do not fit the fleet's [`Layout`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NetworkError {
    #[error("{given} network(s) given, but {vehicles} vehicles at {per_network} per network are {layout}")]
    Count { given: usize, layout: usize, vehicles: usize, per_network: usize },
    #[error("network {0} has no endpoint")]
    NoEndpoint(NetworkId),
    #[error("{endpoint} is given twice (networks {first} and {second}): one link carries one network")]
    Duplicate { endpoint: Endpoint, first: NetworkId, second: NetworkId },
}

/// Checks that `networks` (index = network) are the networks of `layout`, each with at least
/// one endpoint, and that no endpoint is given twice.
pub fn check_networks(networks: &[Vec<Endpoint>], layout: Layout) -> Result<(), NetworkError> {
    if networks.len() != layout.networks() {
        return Err(NetworkError::Count {
            given: networks.len(),
            layout: layout.networks(),
            vehicles: layout.vehicles(),
            per_network: layout.per_network(),
        });
    }
    let mut seen: Vec<(Endpoint, NetworkId)> = Vec::new();
    for (k, endpoints) in networks.iter().enumerate() {
        let network = NetworkId(k);
        if endpoints.is_empty() {
            return Err(NetworkError::NoEndpoint(network));
        }
        for &endpoint in endpoints {
            if let Some(&(_, first)) = seen.iter().find(|(e, _)| *e == endpoint) {
                return Err(NetworkError::Duplicate { endpoint, first, second: network });
            }
            seen.push((endpoint, network));
        }
    }
    Ok(())
}

#[derive(Debug, Clone)]
pub struct FleetConfig {
    /// The MAVLink networks in order (the index is the [`NetworkId`]), each one or more
    /// endpoints; a frame speaks for the vehicle with its system id on the network it came in on.
    pub networks: Vec<Vec<Endpoint>>,
    /// The expected vehicles, and which is which: vehicle index ↔ (network, system id).
    pub layout: Layout,
    /// Origin of the mission frame.
    pub origin: Geodetic,
    /// Mission time = the runtime's time × speedup.
    pub speedup: f64,
    /// Whether the runtime's time is wall time or a paused clock that the fleet shares in
    /// lockstep with whatever else runs on that runtime (a dry run's stub).
    pub pace: Pace,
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
    /// PX4 SITL's multi-vehicle layout: vehicle `i` on `0.0.0.0:14540 + i` (on its network
    /// of `layout`), real time.
    pub fn px4_sitl(layout: Layout, origin: Geodetic) -> FleetConfig {
        // At most 254 vehicles a network; the bound only keeps the port sum in range.
        let port = |i: usize| OFFBOARD_REMOTE_BASE_PORT.saturating_add(u16::try_from(i).unwrap_or(u16::MAX));
        let networks = (0..layout.networks())
            .map(|k| {
                (layout.vehicles_on(NetworkId(k)))
                    .map(|i| Endpoint::Udp { listen: SocketAddr::from((Ipv4Addr::UNSPECIFIED, port(i))) })
                    .collect()
            })
            .collect();
        FleetConfig {
            networks,
            layout,
            origin,
            speedup: 1.0,
            pace: Pace::Wall,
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
        check_networks(&self.networks, self.layout).map_err(|e| FleetError::Config(e.to_string()))?;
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
        self.security.validate(self.layout)?;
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

    fn out(port: u16) -> Endpoint {
        Endpoint::UdpOut { remote: SocketAddr::from(([127, 0, 0, 1], port)) }
    }

    #[test]
    fn px4_sitl_layout_and_validation() {
        let c = FleetConfig::px4_sitl(Layout::one_network(3).unwrap(), ORIGIN);
        assert_eq!(c.networks[0][2], Endpoint::Udp { listen: "0.0.0.0:14542".parse().unwrap() });
        c.validate().unwrap();
        let two = FleetConfig::px4_sitl(Layout::new(3, 2).unwrap(), ORIGIN);
        assert_eq!((two.networks[0].len(), two.networks[1].len()), (2, 1));
        assert_eq!(two.networks[1][0], Endpoint::Udp { listen: "0.0.0.0:14542".parse().unwrap() });
        two.validate().unwrap();
        for bad in [
            FleetConfig { networks: vec![], ..c.clone() },
            FleetConfig { networks: vec![vec![]], ..c.clone() },
            FleetConfig { networks: vec![vec![out(1)], vec![out(2)]], ..c.clone() },
            FleetConfig { speedup: 0.0, ..c.clone() },
            FleetConfig { setpoint_rate_hz: 5.0, ..c.clone() },
            FleetConfig { lost_after_s: f64::NAN, ..c.clone() },
        ] {
            assert!(matches!(bad.validate(), Err(FleetError::Config(_))), "{bad:?}");
        }
    }

    #[test]
    fn networks_must_be_the_layouts_each_with_its_own_endpoints() {
        let layout = Layout::new(4, 2).unwrap();
        assert_eq!(check_networks(&[vec![out(1)], vec![out(2), out(3)]], layout), Ok(()));
        assert_eq!(
            check_networks(&[vec![out(1)]], layout),
            Err(NetworkError::Count { given: 1, layout: 2, vehicles: 4, per_network: 2 })
        );
        assert_eq!(check_networks(&[vec![out(1)], vec![]], layout), Err(NetworkError::NoEndpoint(NetworkId(1))));
        let twice = check_networks(&[vec![out(1)], vec![out(2), out(1)]], layout).unwrap_err();
        assert_eq!(twice, NetworkError::Duplicate { endpoint: out(1), first: NetworkId(0), second: NetworkId(1) });
        assert_eq!(
            twice.to_string(),
            "udpout://127.0.0.1:1 is given twice (networks 0 and 1): one link carries one network"
        );
    }
}
