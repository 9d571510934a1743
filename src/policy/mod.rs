//! Who decides where a free agent goes next.
//!
//! A [`Policy`] sees the whole simulator state (everything the paper's observation holds, in
//! structured form; [`crate::alloc::observe`] flattens it for learned policies) and returns a
//! [`Choice`]. Planners that look ahead ([`search`]) produce a policy that replays their plan.
//!
//! - [`greedy`]: the coalition-aware heuristic.
//! - [`search`]: randomised greedy rollouts with local search, under a time budget.
//! - [`routes`]: follows fixed per-agent routes (`evaluate`, `--routes`).
pub mod greedy;
pub mod routes;
pub mod search;

use crate::alloc::{AgentId, Choice, Sim};

pub trait Policy {
    /// The choice of `agent`, whose turn it is in `sim`. Must pick an open task or the depot.
    fn decide(&mut self, sim: &Sim<'_>, agent: AgentId) -> Choice;
}

/// A planner selectable by `--policy NAME`: how `plan`, `bench` and the executor get a schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Planner {
    Greedy,
    Search,
}

impl std::str::FromStr for Planner {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "greedy" => Ok(Planner::Greedy),
            "search" => Ok(Planner::Search),
            other => Err(format!("unknown policy {other:?} (expected greedy or search)")),
        }
    }
}

impl std::fmt::Display for Planner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Planner::Greedy => "greedy",
            Planner::Search => "search",
        })
    }
}

#[derive(Debug, Clone)]
pub struct PlanOptions {
    pub planner: Planner,
    pub mode: crate::alloc::Mode,
    pub budget: std::time::Duration,
    pub seed: u64,
    pub threads: usize,
}

/// A finished plan and how long planning took.
#[derive(Debug, Clone)]
pub struct Plan {
    pub outcome: crate::alloc::Outcome,
    pub plan_time: std::time::Duration,
    /// The greedy bias that replays this plan (all zeros for plain greedy).
    pub bias: Vec<f64>,
}

/// Plans `problem` from t = 0 with the chosen planner.
pub fn plan(problem: &crate::alloc::Problem, options: &PlanOptions) -> Plan {
    plan_from(&crate::alloc::Sim::new(problem, options.mode), options)
}

/// Plans from any simulator state (t = 0, or a live state through `Sim::predict`); the state's
/// own mode is used.
pub fn plan_from(start: &crate::alloc::Sim<'_>, options: &PlanOptions) -> Plan {
    let started = std::time::Instant::now();
    let (outcome, bias) = match options.planner {
        Planner::Greedy => (search::rollout(start, &mut greedy::Greedy::new()), Vec::new()),
        Planner::Search => {
            let config = search::SearchConfig { budget: options.budget, seed: options.seed, threads: options.threads };
            let result = search::search(start, &config);
            (result.outcome, result.bias)
        }
    };
    Plan { outcome, plan_time: started.elapsed(), bias }
}
