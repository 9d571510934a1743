//! swarm-exec: coalition-aware task allocation for drone swarms, and the MAVLink executor that flies it.
//!
//! - [`alloc`]: the rules of the allocation problem: the event-driven simulator, observations, metrics.
//! - [`policy`]: who picks the next task: greedy heuristic, search.
//! - [`view`]: the self-contained HTML report of a plan or a flight.
pub mod alloc;
pub mod bench;
pub mod exec;
pub mod policy;
pub mod view;
