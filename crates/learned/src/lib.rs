//! swarm-learned: the learned policy, and the dispatch over every planner.
//!
//! What it owns:
//! - [`onnx`]: the paper's attention network (`models/dcmrta.onnx`, built into the binary, or
//!   any exported file) through `ort`, on tract (pure Rust, built in) or ONNX Runtime (its C
//!   library opened at run time). A [`onnx::Runtime`] is made once per process (ort takes one
//!   API table and one environment per process, and says so with an error, not a panic);
//!   [`onnx::Runtime::load`] returns a [`onnx::Model`] that its planner owns and that hands out
//!   one session per planning thread. Nothing here is process-wide state of its own.
//! - [`sample`]: many rollouts drawn from the policy's distribution, the best kept; [`hybrid`]:
//!   sampling with search on top.
//! - [`Planner`], [`plan`], [`plan_from`]: greedy, search or the learned policy, by name, from
//!   t = 0 or from any live state; the one place `plan`, `bench` and the executor's planner
//!   thread choose a planner.
//!
//! What it does not own: the rules, the observation the network reads, and the greedy and
//! search planners (`swarm-rules`; training builds on that crate alone). It is the only crate
//! that depends on `ort`, `ort-tract` and `libloading`.
pub mod hybrid;
pub mod onnx;
mod plan;
pub mod sample;

pub use plan::{plan, plan_from, Plan, PlanOptions, Planner};
