//! swarm-rules: the allocation problem, its rules, and the planners that need nothing but them.
//!
//! What it owns:
//! - [`problem`]: the problem as the simulator sees it (depot, tasks with a requirement and a
//!   duration, homogeneous agents at one speed), its travel times and its [`Scale`], made from a
//!   validated `swarm_mission::Mission`.
//! - [`sim`]: the event-driven simulator, the one implementation of the rules (docs/rules.md),
//!   stepped offline by planners, training and benchmarks and driven live by the executor; its
//!   live methods return the [`SimEvent`]s they produced. [`Policy`], what decides a free
//!   agent's next task, is the interface [`Sim::run`] takes and every planner implements.
//! - [`fill`]: the guard against choices that could deadlock; [`estimate`]: when a task could
//!   start if an agent went there now.
//! - [`observe`]: the learned policy's observation as flat arrays (the layout the exported
//!   network was trained on), built from the simulator's state.
//! - [`report`]: the run report that `plan --json`, `evaluate --json` and flights write.
//! - [`greedy`]: the coalition-aware heuristic; [`search`]: randomised greedy rollouts and local
//!   search under a time budget; [`routes`]: fixed per-agent routes and plans to follow.
//! - [`distribution`]: the paper's random instances, reproducible from a seed.
//!
//! What it does not own: the learned policy's network and its runtime (`swarm-learned`, so
//! that this crate, and the training bindings `models/train/simenv` built on it, need no ONNX
//! runtime), the mission file's format (`swarm-mission`), anything that flies.
//!
//! Pure, synchronous and deterministic: the same problem, mode and seed give the same plan.
pub mod distribution;
pub mod estimate;
pub mod fill;
pub mod greedy;
pub mod observe;
pub mod problem;
pub mod report;
pub mod routes;
pub mod search;
pub mod sim;

pub use problem::{AgentId, Choice, Metres, Problem, Scale, Seconds, TaskId, TaskSpec};
pub use sim::{Agent, AgentState, Failure, Mode, Outcome, Policy, Sim, SimError, SimEvent, TaskRecord, TaskState};
