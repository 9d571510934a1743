//! swarm-exec: coalition-aware task allocation for drone swarms, and the MAVLink executor that flies it.
//!
//! - [`mission`]: the mission file (format, validation; positions and geodesy are `swarm_geo`'s).
//! - [`alloc`]: the rules of the allocation problem: the event-driven simulator, observations, metrics.
//! - [`policy`]: who picks the next task: greedy heuristic, search.
//! - [`view`]: the self-contained HTML report of a plan or a flight.
pub mod alloc;
pub mod bench;
pub mod exec;
pub mod mission;
pub mod policy;
pub mod view;
