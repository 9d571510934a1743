//! swarm-exec: coalition-aware task allocation for drone swarms, and the MAVLink executor that flies it.
//!
//! - [`policy`]: the learned policy and the dispatch over every planner.
//! - [`view`]: the self-contained HTML report of a plan or a flight.
pub mod bench;
pub mod exec;
pub mod policy;
pub mod view;
