//! Who decides where a free agent goes next.
//!
//! A [`Policy`] sees the whole simulator state (everything the paper's observation holds, in
//! structured form; [`crate::alloc::observe`] flattens it for learned policies) and returns a
//! [`Choice`]. Planners that look ahead ([`search`]) produce a policy that replays their plan.
//!
//! - [`greedy`]: the coalition-aware heuristic.
//! - [`search`]: randomised greedy rollouts with local search, under a time budget.
//! - [`routes`]: follows fixed per-agent routes (`evaluate`, `--routes`).
//! - [`onnx`]: the learned attention policy (`models/dcmrta.onnx`) through `ort`.
//! - [`sample`]: many rollouts drawn from the learned policy, the best kept (`--samples`).
//! - [`hybrid`]: sampling with search on top (`--samples K --with-search`).
pub mod greedy;
pub mod hybrid;
pub mod onnx;
pub mod routes;
pub mod sample;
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
    /// The learned policy in this ONNX model: `onnx` ([`onnx::DEFAULT_MODEL`]) or `onnx:PATH`.
    /// [`plan_from`] panics if the model cannot be loaded; [`onnx::shared`] loads it first with
    /// an error instead (the CLI does so while parsing `--policy`).
    Onnx(&'static std::path::Path),
}

impl std::str::FromStr for Planner {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "greedy" => Ok(Planner::Greedy),
            "search" => Ok(Planner::Search),
            "onnx" => Ok(Planner::Onnx(onnx::intern(std::path::Path::new(onnx::DEFAULT_MODEL)))),
            other => match other.strip_prefix("onnx:") {
                Some(path) if !path.is_empty() => Ok(Planner::Onnx(onnx::intern(std::path::Path::new(path)))),
                _ => Err(format!("unknown policy {other:?} (expected greedy, search, onnx or onnx:PATH)")),
            },
        }
    }
}

impl std::fmt::Display for Planner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Planner::Greedy => f.write_str("greedy"),
            Planner::Search => f.write_str("search"),
            Planner::Onnx(path) if *path == std::path::Path::new(onnx::DEFAULT_MODEL) => f.write_str("onnx"),
            Planner::Onnx(path) => write!(f, "onnx:{}", path.display()),
        }
    }
}

#[derive(Debug, Clone)]
pub struct PlanOptions {
    pub planner: Planner,
    pub mode: crate::alloc::Mode,
    pub budget: std::time::Duration,
    pub seed: u64,
    pub threads: usize,
    /// Learned policy only: sampled rollouts to try besides greedy decoding (0: greedy decoding
    /// alone), within `budget`.
    pub samples: usize,
    /// Learned policy with `samples`: search on top ([`hybrid`]).
    pub with_search: bool,
}

/// A finished plan and how long planning took.
#[derive(Debug, Clone)]
pub struct Plan {
    pub outcome: crate::alloc::Outcome,
    pub plan_time: std::time::Duration,
    /// The greedy bias that replays this plan (all zeros for plain greedy).
    pub bias: Vec<f64>,
}

/// The loaded sessions of the learned policy that `options` plans with: one per sampling thread
/// when sampling, one for greedy decoding, none for other planners. Loads them on first use.
pub fn learned_sessions(
    options: &PlanOptions,
) -> anyhow::Result<Vec<std::sync::Arc<std::sync::Mutex<onnx::OnnxPolicy>>>> {
    match options.planner {
        Planner::Onnx(path) => onnx::sessions(
            path,
            match (options.samples, options.with_search) {
                (0, _) => 1,
                (_, false) => options.threads,
                (_, true) => hybrid::sampling_threads(options.threads),
            },
        ),
        _ => Ok(Vec::new()),
    }
}

/// Plans `problem` from t = 0 with the chosen planner.
pub fn plan(problem: &crate::alloc::Problem, options: &PlanOptions) -> Plan {
    plan_from(&crate::alloc::Sim::new(problem, options.mode), options)
}

/// Plans from any simulator state (t = 0, or a live state through `Sim::predict`); the state's
/// own mode is used. The learned policy's models (one per thread when sampling) load before the
/// clock starts.
pub fn plan_from(start: &crate::alloc::Sim<'_>, options: &PlanOptions) -> Plan {
    let sessions = learned_sessions(options).unwrap_or_else(|e| panic!("{e:#}"));
    let started = std::time::Instant::now();
    let (outcome, bias) = match options.planner {
        Planner::Greedy => (search::rollout(start, &mut greedy::Greedy::new()), Vec::new()),
        Planner::Search => {
            let config = search::SearchConfig { budget: options.budget, seed: options.seed, threads: options.threads };
            let result = search::search(start, &config);
            (result.outcome, result.bias)
        }
        Planner::Onnx(_) if options.samples > 0 => {
            let config = sample::SampleConfig {
                samples: options.samples,
                budget: options.budget,
                seed: options.seed,
                batch: sample::DEFAULT_BATCH,
            };
            let outcome = if options.with_search {
                hybrid::plan(start, &sessions, &config, options.threads).unwrap_or_else(|e| panic!("{e:#}"))
            } else {
                let result = sample::sample(start, &sessions, &config).unwrap_or_else(|e| panic!("{e:#}"));
                tracing::debug!(
                    "sampling: {} rollouts, {} inferences of {} observations",
                    result.rollouts,
                    result.inferences,
                    result.decisions
                );
                result.outcome
            };
            (outcome, Vec::new())
        }
        Planner::Onnx(_) => {
            let mut policy = sessions[0].lock().expect("no thread panicked holding the policy");
            (start.clone().run(&mut *policy).expect("the learned policy picks unmasked (open) nodes only"), Vec::new())
        }
    };
    Plan { outcome, plan_time: started.elapsed(), bias }
}
