//! Who is who on a PX4 fleet's MAVLink: the autopilot's component id, and the numbering that
//! ties a fleet's vehicle index to its address on the air.
//!
//! MAVLink's system id has 8 bits, so a fleet larger than one id space flies on several
//! MAVLink networks, each with its own ids (as ground stations for large shows do). A vehicle
//! is addressed by its network and its system id there ([`VehicleAddr`]); [`Layout`] is the one
//! mapping between the fleet's vehicle index (0..N, the mission's agent id) and that address,
//! used by the executor and the SITL stub alike.

use std::fmt;
use std::ops::Range;

/// MAV_COMP_ID_AUTOPILOT1: PX4's autopilot, the one component a vehicle is commanded through.
pub const AUTOPILOT_COMPONENT_ID: u8 = 1;

/// The most vehicles one network holds: system ids 1..=254 (0 is the broadcast id, and 255 is
/// by convention a ground station's).
pub const MAX_VEHICLES_PER_NETWORK: usize = 254;

/// One MAVLink network (0-based): a group of links with an id space of its own.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct NetworkId(pub usize);

impl fmt::Display for NetworkId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// Where a vehicle is on the air: its network and its system id within that network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VehicleAddr {
    pub network: NetworkId,
    pub system_id: u8,
}

impl fmt::Display for VehicleAddr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "network {} sysid {}", self.network, self.system_id)
    }
}

/// A fleet size or network size that no layout has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    #[error("a fleet needs at least one vehicle")]
    NoVehicles,
    #[error("{0} vehicles on one network: a network's system ids are 1..={MAX_VEHICLES_PER_NETWORK}")]
    NetworkTooLarge(usize),
    #[error("a network needs at least one vehicle")]
    EmptyNetwork,
}

/// How a fleet of `vehicles` is split over networks: in index order, `per_network` on each
/// (the last may hold fewer), each network's system ids counting from 1. So vehicle `i` is
/// system id `i % per_network + 1` on network `i / per_network`; with one network, PX4's
/// multi-vehicle convention, instance `i` is system id `i + 1` (PX4 SITL sets MAV_SYS_ID to
/// the instance + 1, `ROMFS/px4fmu_common/init.d-posix/rcS`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    vehicles: usize,
    per_network: usize,
}

impl Layout {
    /// `vehicles` split over networks of `per_network` each.
    pub fn new(vehicles: usize, per_network: usize) -> Result<Layout, LayoutError> {
        if vehicles == 0 {
            return Err(LayoutError::NoVehicles);
        }
        match per_network {
            0 => Err(LayoutError::EmptyNetwork),
            // A network never holds more than the fleet: the bound applies to what it holds.
            n if n.min(vehicles) > MAX_VEHICLES_PER_NETWORK => Err(LayoutError::NetworkTooLarge(n.min(vehicles))),
            n => Ok(Layout { vehicles, per_network: n.min(vehicles) }),
        }
    }

    /// Every vehicle on one network.
    pub fn one_network(vehicles: usize) -> Result<Layout, LayoutError> {
        Layout::new(vehicles, vehicles)
    }

    /// The fewest networks of at most `max_per_network` vehicles, filled as evenly as the
    /// in-order split allows (300 at most 253 each: two networks of 150).
    pub fn split(vehicles: usize, max_per_network: usize) -> Result<Layout, LayoutError> {
        if max_per_network == 0 {
            return Err(LayoutError::EmptyNetwork);
        }
        let networks = vehicles.div_ceil(max_per_network).max(1);
        Layout::new(vehicles, vehicles.div_ceil(networks))
    }

    pub fn vehicles(&self) -> usize {
        self.vehicles
    }

    /// Vehicles on every network but maybe the last.
    pub fn per_network(&self) -> usize {
        self.per_network
    }

    pub fn networks(&self) -> usize {
        self.vehicles.div_ceil(self.per_network)
    }

    /// The largest system id any network's vehicles have (an identity of our own must be above).
    pub fn largest_system_id(&self) -> u8 {
        // At most MAX_VEHICLES_PER_NETWORK by construction.
        u8::try_from(self.per_network).unwrap_or(u8::MAX)
    }

    /// The vehicle indices on `network` (empty for a network the layout does not have).
    pub fn vehicles_on(&self, network: NetworkId) -> Range<usize> {
        let start = network.0.saturating_mul(self.per_network).min(self.vehicles);
        start..(start + self.per_network).min(self.vehicles)
    }

    /// Where `vehicle` is on the air. Only meaningful for `vehicle < self.vehicles()`.
    pub fn addr(&self, vehicle: usize) -> VehicleAddr {
        debug_assert!(vehicle < self.vehicles, "vehicle {vehicle} of {}", self.vehicles);
        VehicleAddr {
            network: NetworkId(vehicle / self.per_network),
            // Below per_network ≤ 254, so the id fits.
            system_id: u8::try_from(vehicle % self.per_network + 1).unwrap_or(u8::MAX),
        }
    }

    /// The vehicle at `addr` (the inverse of [`Layout::addr`]); `None` for an id outside that
    /// network's space (0, the broadcast id, included) or a network the layout does not have.
    pub fn vehicle(&self, addr: VehicleAddr) -> Option<usize> {
        let on = self.vehicles_on(addr.network);
        let index = on.start + usize::from(addr.system_id).checked_sub(1)?;
        on.contains(&index).then_some(index)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(network: usize, system_id: u8) -> VehicleAddr {
        VehicleAddr { network: NetworkId(network), system_id }
    }

    #[test]
    fn one_network_counts_from_system_id_one() {
        let l = Layout::one_network(3).unwrap();
        assert_eq!((l.networks(), l.per_network(), l.largest_system_id()), (1, 3, 3));
        assert_eq!((l.addr(0), l.addr(2)), (at(0, 1), at(0, 3)));
        assert_eq!((l.vehicle(at(0, 1)), l.vehicle(at(0, 3))), (Some(0), Some(2)));
        assert_eq!(l.vehicle(at(0, 0)), None, "the broadcast id is nobody");
        assert_eq!(l.vehicle(at(0, 4)), None, "beyond the fleet");
        assert_eq!(l.vehicle(at(1, 1)), None, "no second network");
    }

    #[test]
    fn networks_fill_in_order_and_each_counts_from_one() {
        let l = Layout::new(300, 150).unwrap();
        assert_eq!(l.networks(), 2);
        assert_eq!((l.addr(0), l.addr(149), l.addr(150), l.addr(299)), (at(0, 1), at(0, 150), at(1, 1), at(1, 150)));
        assert_eq!((l.vehicles_on(NetworkId(0)), l.vehicles_on(NetworkId(1))), (0..150, 150..300));
        assert!(l.vehicles_on(NetworkId(2)).is_empty());
        // The last network holds the rest, and its id space ends there.
        let l = Layout::new(5, 3).unwrap();
        assert_eq!((l.networks(), l.addr(4), l.vehicle(at(1, 2)), l.vehicle(at(1, 3))), (2, at(1, 2), Some(4), None));
        for n in [1, 2, 7, 254, 255, 300, 1000] {
            for per in [1, 2, 100, 254] {
                let l = Layout::new(n, per).unwrap();
                for v in 0..n {
                    assert_eq!(l.vehicle(l.addr(v)), Some(v), "{n} by {per}: vehicle {v}");
                    assert!(l.addr(v).system_id >= 1 && usize::from(l.addr(v).system_id) <= per);
                }
            }
        }
    }

    #[test]
    fn no_network_holds_more_than_254_or_nothing() {
        assert_eq!(Layout::one_network(254).unwrap().largest_system_id(), 254);
        assert_eq!(Layout::one_network(255), Err(LayoutError::NetworkTooLarge(255)));
        assert_eq!(Layout::new(300, 255), Err(LayoutError::NetworkTooLarge(255)));
        assert_eq!(Layout::new(10, 1000).unwrap().per_network(), 10, "a network holds at most the fleet");
        assert_eq!(Layout::new(0, 1), Err(LayoutError::NoVehicles));
        assert_eq!(Layout::new(3, 0), Err(LayoutError::EmptyNetwork));
    }

    #[test]
    fn split_takes_the_fewest_even_networks() {
        let per = |n, max| Layout::split(n, max).map(|l| (l.networks(), l.per_network()));
        assert_eq!(per(300, 253), Ok((2, 150)));
        assert_eq!(per(253, 253), Ok((1, 253)));
        assert_eq!(per(254, 253), Ok((2, 127)));
        assert_eq!(per(10, 3), Ok((4, 3)));
        assert_eq!(per(10, 0), Err(LayoutError::EmptyNetwork));
    }
}
