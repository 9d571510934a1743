//! The fleet's error type: every failure names the vehicle (index and system id) it is about.

use mavlink::dialects::common::MavResult;
use std::net::SocketAddr;

/// A vehicle that did not show up within the connect timeout, and what was missing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Missing {
    pub system_id: u8,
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
        /// (system id, frames whose signature did not verify).
        vehicles: Vec<(u8, u64)>,
    },
    #[error("within {timeout_s} s (mission time) only unsigned MAVLink came from {}: with --signing-key every vehicle must sign with that key (`swarm-exec setup-signing` over a trusted link, or the key file on PX4's SD card; docs/security.md)", list_frames(vehicles))]
    Unsigned {
        timeout_s: f64,
        /// (system id, unsigned frames received).
        vehicles: Vec<(u8, u64)>,
    },
    #[error("there is no vehicle {vehicle}: the fleet has {vehicles}")]
    NoSuchVehicle { vehicle: usize, vehicles: usize },
    #[error("vehicle {vehicle} (sysid {system_id}): {what} refused with {result:?}")]
    Rejected { vehicle: usize, system_id: u8, what: &'static str, result: MavResult },
    #[error("vehicle {vehicle} (sysid {system_id}): {what} not done within {timeout_s:.0} s (mission time)")]
    Timeout { vehicle: usize, system_id: u8, what: &'static str, timeout_s: f64 },
    #[error("vehicle {vehicle} (sysid {system_id}) is lost: no telemetry for more than {after_s} s")]
    Lost { vehicle: usize, system_id: u8, after_s: f64 },
    #[error("vehicle {vehicle} (sysid {system_id}): {what} aborted: {reason}")]
    Aborted { vehicle: usize, system_id: u8, what: &'static str, reason: String },
    /// A bug: a task of the fleet panicked.
    #[error("internal error: {0}")]
    Internal(String),
}

fn list_missing(missing: &[Missing]) -> String {
    missing.iter().map(|m| format!("sysid {} (no {})", m.system_id, m.what)).collect::<Vec<_>>().join(", ")
}

fn list_frames(vehicles: &[(u8, u64)]) -> String {
    vehicles.iter().map(|(sysid, bad)| format!("sysid {sysid} ({bad} frames)")).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn connect_timeout_names_every_missing_sysid() {
        let e = FleetError::ConnectTimeout {
            timeout_s: 30.0,
            missing: vec![
                Missing { system_id: 3, what: "HEARTBEAT and GLOBAL_POSITION_INT" },
                Missing { system_id: 4, what: "GLOBAL_POSITION_INT" },
            ],
        };
        assert_eq!(
            e.to_string(),
            "within 30 s (mission time) these vehicles did not report: sysid 3 (no HEARTBEAT and GLOBAL_POSITION_INT), sysid 4 (no GLOBAL_POSITION_INT)"
        );
    }
}
