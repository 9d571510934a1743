//! The executor: flies a mission with a PX4 fleet over MAVLink (the fleet's links, telemetry,
//! setpoint streams, commands and procedures are `swarm_fleet`'s).
//!
//! - [`run`]: the allocation loop in flight, and the flight around it (take-off or resume,
//!   landing, report).
//! - [`live`]: the live simulator the loop drives, its record, and its replay from a journal.
//! - [`planner`]: the planner thread (the plan before take-off, every re-plan).
//! - [`airspace`]: every vehicle's reserved trajectory, and the clearance of each flight
//!   against them (levels, holds), so that no two vehicles meet.
//! - [`landing`]: the whole fleet home and down, every flight home and descent cleared.
//! - [`monitor`]: separation and landings from telemetry, for the whole flight.
//! - [`interrupt`]: SIGINT, SIGTERM and SIGHUP as abort requests.
//! - [`safety`]: altitude levels, coalition slots, geofence, separation.
//! - [`journal`]: the flight journal's format, writer and reader (append-only JSON lines, one
//!   fsync per entry).
//! - [`dry_run`]: the same, against the built-in SITL stub on loopback.
//! - [`serve`]: the live view's HTTP server (`--serve`), fed one frame per loop tick.
//!
//! Threads besides the async runtime: the fleet's setpoint streams (raised priority), the
//! planner (lowered), the journal writer; `swarm_fleet::set_thread_niceness` sets the first two.
pub mod airspace;
pub mod dry_run;
pub mod interrupt;
pub mod journal;
pub mod landing;
pub mod live;
pub mod monitor;
pub mod planner;
pub mod run;
pub mod safety;
pub mod serve;
