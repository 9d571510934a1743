//! The one dispatch over every planner: [`Planner`] names one (as `--policy` does), [`plan`]
//! and [`plan_from`] run it. It lives here because this is the one crate that sees them all:
//! greedy and search from `swarm_rules`, the learned policy from [`crate::onnx`],
//! [`crate::sample`] and [`crate::hybrid`].
use crate::{hybrid, onnx, sample};
use swarm_rules::{greedy, search};

/// A planner: how `plan`, `bench` and the executor get a schedule.
#[derive(Debug, Clone)]
pub enum Planner {
    Greedy,
    Search,
    /// The learned policy in this loaded model.
    Onnx(std::sync::Arc<onnx::Model>),
}

impl std::fmt::Display for Planner {
    /// As `--policy` names it: `greedy`, `search`, `onnx` (the built-in model) or `onnx:PATH`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Planner::Greedy => f.write_str("greedy"),
            Planner::Search => f.write_str("search"),
            Planner::Onnx(model) => match model.source() {
                onnx::Source::BuiltIn => f.write_str("onnx"),
                onnx::Source::File(path) => write!(f, "onnx:{}", path.display()),
            },
        }
    }
}

#[derive(Debug, Clone)]
pub struct PlanOptions {
    pub planner: Planner,
    pub mode: swarm_rules::Mode,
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
    pub outcome: swarm_rules::Outcome,
    pub plan_time: std::time::Duration,
    /// The greedy bias that replays this plan (all zeros for plain greedy).
    pub bias: Vec<f64>,
}

/// Plans `problem` from t = 0 with the chosen planner.
pub fn plan(problem: &swarm_rules::Problem, options: &PlanOptions) -> anyhow::Result<Plan> {
    plan_from(&swarm_rules::Sim::new(problem, options.mode), options)
}

/// Plans from any simulator state (t = 0, or a live state through `Sim::predict`); the state's
/// own mode is used. The learned policy's sessions (one per thread when sampling) are taken,
/// and greedy decoding's fitted to the mission's size ([`onnx::Shapes::Fixed`]), before the
/// clock starts.
pub fn plan_from(start: &swarm_rules::Sim<'_>, options: &PlanOptions) -> anyhow::Result<Plan> {
    let ((outcome, bias), plan_time) = match &options.planner {
        Planner::Greedy => timed(|| Ok((search::rollout(start, &mut greedy::Greedy::new()), Vec::new())))?,
        Planner::Search => timed(|| {
            let config = search::SearchConfig { budget: options.budget, seed: options.seed, threads: options.threads };
            let result = search::search(start, &config);
            Ok((result.outcome, result.bias))
        })?,
        Planner::Onnx(model) => {
            let threads = match (options.samples, options.with_search) {
                (0, _) => 1,
                (_, false) => options.threads,
                (_, true) => hybrid::sampling_threads(options.threads),
            };
            let shapes = if options.samples == 0 { onnx::Shapes::Fixed } else { onnx::Shapes::Varying };
            let mut sessions = model.sessions(threads, shapes)?;
            if shapes == onnx::Shapes::Fixed {
                sessions[0].prepare(start)?;
            }
            timed(|| Ok((learned(start, &mut sessions, options)?, Vec::new())))?
        }
    };
    Ok(Plan { outcome, plan_time, bias })
}

fn timed<T>(f: impl FnOnce() -> anyhow::Result<T>) -> anyhow::Result<(T, std::time::Duration)> {
    let started = std::time::Instant::now();
    let value = f()?;
    Ok((value, started.elapsed()))
}

/// The learned policy's plan from `start`: greedy decoding, or sampling (with search on top)
/// on one session per thread.
fn learned(
    start: &swarm_rules::Sim<'_>,
    sessions: &mut [onnx::OnnxPolicy],
    options: &PlanOptions,
) -> anyhow::Result<swarm_rules::Outcome> {
    if options.samples == 0 {
        return sessions[0].decode(start);
    }
    let config = sample::SampleConfig {
        samples: options.samples,
        budget: options.budget,
        seed: options.seed,
        batch: sample::DEFAULT_BATCH,
    };
    if options.with_search {
        return hybrid::plan(start, sessions, &config, options.threads);
    }
    let result = sample::sample(start, sessions, &config)?;
    tracing::debug!(
        "sampling: {} rollouts, {} inferences of {} observations",
        result.rollouts,
        result.inferences,
        result.decisions
    );
    Ok(result.outcome)
}
