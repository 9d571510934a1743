//! # swarm-px4: PX4's MAVLink as both sides of swarm-exec speak it
//!
//! The executor's fleet (`swarm-fleet`, `crates/fleet`) commands PX4 vehicles; the SITL stub
//! (`swarm-sitl`, `sim/`) plays them. Both speak the same protocol, and this crate is its one
//! definition, so the two cannot drift apart:
//!
//! - [`mode`]: PX4's flight modes ([`FlightMode`]) and their `custom_mode` encoding, both ways;
//!   MAV_LANDED_STATE ([`LandedState`]);
//! - [`ids`]: the autopilot's component id and the multi-vehicle numbering: the fleet's
//!   vehicle index ↔ its network and system id ([`Layout`], [`VehicleAddr`]);
//! - [`param`]: the PX4 parameters the executor reads, what they mean (a Return's altitude, what a
//!   lost link does), and how INT32 values travel;
//! - [`sitl`]: PX4 SITL's port layout and its `SIM_SPEEDUP` parameter;
//! - [`signing`]: the wire format: a MAVLink 2 frame encoded (signed with a key, or not), a
//!   datagram decoded into frames that say whether their signature verified, the key and its
//!   file, SETUP_SIGNING, and what a keyed PX4 accepts unsigned;
//! - [`udp`]: a MAVLink UDP socket, bound with buffers sized for a fleet on one socket;
//! - [`clock`]: mission time, the runtime's time × speedup ([`Clock`]), in which every time of
//!   either side is measured, at wall pace or in lockstep on a paused runtime ([`Pace`]);
//! - [`lock`]: a poison-tolerant `Mutex` lock, the one both sides use for plain data.
//!
//! Not here: what either side does with the protocol. Routing, retries and the flight
//! procedures are the fleet's; PX4's behaviour (arming, mode rules, failsafes, physics,
//! telemetry streams) is the stub's. Nothing here does I/O but the key file and binding a
//! socket, and nothing holds state but the [`Clock`]'s start.
//!
//! Where PX4's documentation and its source disagree, the source is followed; the items cite
//! the files.

pub mod clock;
pub mod ids;
pub mod mode;
pub mod param;
pub mod signing;
pub mod sitl;
pub mod udp;

pub use clock::{Clock, Pace};
pub use ids::{Layout, LayoutError, NetworkId, VehicleAddr, AUTOPILOT_COMPONENT_ID, MAX_VEHICLES_PER_NETWORK};
pub use mode::{FlightMode, LandedState};
pub use signing::{KeyError, SigningKey};

use std::sync::{Mutex, MutexGuard};

/// Locks plain data (telemetry, a socket's state, the stub's world). A panic elsewhere while
/// holding it leaves data that is still usable, so poisoning is ignored.
pub fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_poisoned_lock_still_gives_its_data() {
        let m = std::sync::Arc::new(Mutex::new(7));
        let held = m.clone();
        let _ = std::thread::spawn(move || {
            let _guard = held.lock().unwrap();
            panic!("poisons the mutex");
        })
        .join();
        assert!(m.is_poisoned());
        assert_eq!(*lock(&m), 7);
    }
}
