//! The fleet's security settings ([`Security`]): the executor's own MAVLink identity, the
//! signing key, operator-fixed vehicle addresses, and the fleet speed that bounds plausible
//! telemetry. Checked with the rest of [`super::FleetConfig`].

use super::error::FleetError;
use std::net::SocketAddr;
use swarm_px4::{Layout, SigningKey};

/// The executor's default system id: not QGroundControl's 255, not MAVSDK's 245, and above
/// the ids a fleet usually takes (vehicles are 1..=N).
pub const DEFAULT_SYSTEM_ID: u8 = 200;
/// PX4's MPC_XY_VEL_MAX default (m/s): the fleet speed assumed when the mission gives none.
pub const PX4_MAX_SPEED_MPS: f64 = 12.0;

#[derive(Debug, Clone)]
pub struct Security {
    /// Our MAVLink system id, 1..=254 and not a vehicle's; the component is
    /// MAV_COMP_ID_MISSIONPLANNER (190).
    pub system_id: u8,
    /// MAVLink 2 signing: sign everything, believe only validly signed frames.
    pub signing_key: Option<SigningKey>,
    /// Addresses fixed by the operator, (vehicle index, address): such a route is never
    /// learned nor moved.
    pub fixed_routes: Vec<(usize, SocketAddr)>,
    /// The fleet's cruise speed (m/s): a position implying more than 3× this plus a margin
    /// since the last accepted one is rejected.
    pub fleet_speed_mps: f64,
}

impl Default for Security {
    fn default() -> Security {
        Security {
            system_id: DEFAULT_SYSTEM_ID,
            signing_key: None,
            fixed_routes: Vec::new(),
            fleet_speed_mps: PX4_MAX_SPEED_MPS,
        }
    }
}

impl Security {
    pub(crate) fn validate(&self, layout: Layout) -> Result<(), FleetError> {
        let bad = |msg: String| Err(FleetError::Config(msg));
        if self.system_id == 0 || self.system_id == u8::MAX {
            return bad(format!("system id must be 1..=254, got {}", self.system_id));
        }
        // One identity on every network: above every network's vehicles.
        let largest = layout.largest_system_id();
        if self.system_id <= largest {
            return bad(format!("system id {} is a vehicle's (vehicles are 1..={largest})", self.system_id));
        }
        let vehicles = layout.vehicles();
        if let Some((v, addr)) = self.fixed_routes.iter().find(|(v, _)| *v >= vehicles) {
            return bad(format!("address {addr} for vehicle {v}: the fleet has {vehicles}"));
        }
        if !(self.fleet_speed_mps.is_finite() && self.fleet_speed_mps > 0.0) {
            return bad(format!("fleet speed must be positive, got {}", self.fleet_speed_mps));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_and_speed_are_checked() {
        let one = |n| Layout::one_network(n).unwrap();
        assert!(Security::default().validate(one(10)).is_ok());
        let with = |system_id| Security { system_id, ..Security::default() };
        for (s, n) in [(0, 3), (255, 3), (3, 3), (200, 200)] {
            assert!(with(s).validate(one(n)).is_err(), "system id {s} with {n} vehicles");
        }
        assert!(with(200).validate(Layout::new(300, 150).unwrap()).is_ok(), "above both networks' ids");
        assert!(with(149).validate(Layout::new(300, 150).unwrap()).is_err(), "a vehicle's on each network");
        let slow = Security { fleet_speed_mps: f64::NAN, ..Security::default() };
        assert!(slow.validate(one(1)).is_err());
        let far = Security { fixed_routes: vec![(3, "127.0.0.1:1".parse().unwrap())], ..Security::default() };
        assert!(far.validate(one(3)).is_err());
    }
}
