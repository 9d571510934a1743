//! The executor: flies a mission with a PX4 fleet over MAVLink.
//!
//! - [`fleet`]: the MAVLink side — links, telemetry per vehicle, setpoint streams, commands.
//! - [`run`]: the allocation loop in flight, on a live simulator.
//! - [`safety`]: altitude layers, coalition slots, geofence, separation.
//! - [`journal`]: the append-only flight record that `--resume` rebuilds a mission from.
//! - [`dry_run`]: the same, against the built-in SITL stub on loopback.
pub mod dry_run;
pub mod fleet;
pub mod journal;
pub mod run;
pub mod safety;
