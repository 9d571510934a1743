//! The fleet's error type: every failure names the vehicle (index, network and system id) it
//! is about.

use mavlink::dialects::common::MavResult;
use std::net::SocketAddr;
use swarm_px4::VehicleAddr;

/// A vehicle that did not show up within the connect timeout, and what was missing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Missing {
    pub addr: VehicleAddr,
    /// "HEARTBEAT", "GLOBAL_POSITION_INT" or both.
    pub what: &'static str,
}

#[derive(Debug, thiserror::Error)]
pub enum FleetError {
    #[error("invalid fleet configuration: {0}")]
    Config(String),
    #[error("cannot bind UDP {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("within {timeout_s} s (mission time) {} not report: {}", if missing.len() == 1 { "this vehicle did" } else { "these vehicles did" }, list_missing(missing))]
    ConnectTimeout { timeout_s: f64, missing: Vec<Missing> },
    #[error("within {timeout_s} s (mission time) no validly signed MAVLink came from {}: their signatures did not verify (do they hold the key of --signing-key?)", list_frames(vehicles))]
    BadSignatures {
        timeout_s: f64,
        /// (vehicle, frames whose signature did not verify).
        vehicles: Vec<(VehicleAddr, u64)>,
    },
    #[error("within {timeout_s} s (mission time) only unsigned MAVLink came from {}: with --signing-key every vehicle must sign with that key (`swarm-exec setup-signing` over a trusted link, or the key file on PX4's SD card; docs/security.md)", list_frames(vehicles))]
    Unsigned {
        timeout_s: f64,
        /// (vehicle, unsigned frames received).
        vehicles: Vec<(VehicleAddr, u64)>,
    },
    #[error("there is no vehicle {vehicle}: the fleet has {vehicles}")]
    NoSuchVehicle { vehicle: usize, vehicles: usize },
    #[error("vehicle {vehicle} ({addr}): {what} refused with {result:?}")]
    Rejected { vehicle: usize, addr: VehicleAddr, what: &'static str, result: MavResult },
    #[error("vehicle {vehicle} ({addr}): {what} not done within {timeout_s:.0} s (mission time)")]
    Timeout { vehicle: usize, addr: VehicleAddr, what: &'static str, timeout_s: f64 },
    #[error("vehicle {vehicle} ({addr}) is lost: no telemetry for more than {after_s} s")]
    Lost { vehicle: usize, addr: VehicleAddr, after_s: f64 },
    #[error("vehicle {vehicle} ({addr}): {what} aborted: {reason}")]
    Aborted { vehicle: usize, addr: VehicleAddr, what: &'static str, reason: String },
    /// A bug: a task of the fleet panicked.
    #[error("internal error: {0}")]
    Internal(String),
}

fn list_missing(missing: &[Missing]) -> String {
    missing.iter().map(|m| format!("{} (no {})", m.addr, m.what)).collect::<Vec<_>>().join(", ")
}

fn list_frames(vehicles: &[(VehicleAddr, u64)]) -> String {
    vehicles.iter().map(|(addr, bad)| format!("{addr} ({bad} frames)")).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_px4::NetworkId;

    fn at(network: usize, system_id: u8) -> VehicleAddr {
        VehicleAddr { network: NetworkId(network), system_id }
    }

    #[test]
    fn connect_timeout_names_every_missing_sysid() {
        let e = FleetError::ConnectTimeout {
            timeout_s: 30.0,
            missing: vec![
                Missing { addr: at(0, 3), what: "HEARTBEAT and GLOBAL_POSITION_INT" },
                Missing { addr: at(1, 3), what: "GLOBAL_POSITION_INT" },
            ],
        };
        assert_eq!(
            e.to_string(),
            "within 30 s (mission time) these vehicles did not report: network 0 sysid 3 (no HEARTBEAT and GLOBAL_POSITION_INT), network 1 sysid 3 (no GLOBAL_POSITION_INT)"
        );
    }
}
