//! The rules of the allocation problem, and nothing else: the problem description
//! ([`problem`]), the event-driven simulator that is the single source of the dynamics ([`sim`]),
//! the fill guard against deadlocks ([`fill`]), the estimated start of a task ([`estimate`]), the
//! paper's observation features ([`observe`]) and the run report ([`report`]).
//!
//! Pure, synchronous and deterministic: training, planning, benchmarks and the executor's
//! predictions all go through here.
pub mod estimate;
pub mod fill;
pub mod observe;
pub mod problem;
pub mod report;
pub mod sim;

pub use problem::{AgentId, Choice, Metres, Problem, Seconds, TaskId, TaskSpec};
pub use sim::{Agent, AgentState, Failure, Mode, Outcome, Policy, Sim, SimError, SimEvent, TaskRecord, TaskState};
