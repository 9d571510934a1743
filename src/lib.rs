//! swarm-exec: the MAVLink executor that flies coalition-aware plans on PX4 swarms, and what the
//! `swarm-exec` binary (`src/main.rs`, `src/cli/`) needs beside it.
//!
//! - [`exec`]: the flight: the allocation loop driving the live simulator from telemetry, the
//!   planner thread, the journal, the airspace and landing, safety, the dry run on the stub,
//!   the live view's server.
//! - [`view`]: the self-contained HTML report of a plan or a flight, and the live page.
//!
//! What it does not own: the rules and the greedy and search planners (`swarm-rules`), the
//! learned policy and the choice of planner (`swarm-learned`), the paper's benchmark
//! (`swarm-bench`), the mission file (`swarm-mission`), the fleet's links, telemetry, setpoint
//! streams, commands and procedures (`swarm-fleet`), PX4's protocol (`swarm-px4`), positions
//! and geodesy (`swarm-geo`), the SITL stub (`swarm-sitl`).
pub mod exec;
pub mod view;
