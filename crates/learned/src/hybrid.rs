//! The learned policy's sampling with search on top (`--policy onnx --samples K --with-search`):
//! a portfolio over the planning threads, the best plan of all kept.
//!
//! - With two or more threads, the first runs [`search`] from the start for the whole budget.
//! - The others run [`sample`] for [`SAMPLE_SHARE`] of the budget, then [`search`] from states
//!   along the best sampled plan: after each of [`CUTS`] of its decisions, an equal share of the
//!   time left each. The sampled plan's beginning is kept and search re-plans the rest; the
//!   sampled plan itself stays a candidate. With one thread, there is no plain search: that
//!   thread samples and then searches from the cuts.
//!
//! Search's greedy rollouts are about 75× cheaper than the policy's, so it polishes the end of
//! a plan the policy began well; measured better than sampling alone and than search alone on
//! most scenarios at 1 s (models/README.md, "Sampling with search on top").
use crate::onnx::OnnxPolicy;
use crate::sample::{replay, sample, SampleConfig};
use std::time::Instant;
use swarm_rules::search::{search, SearchConfig};
use swarm_rules::{Outcome, Sim};

/// The share of the budget spent sampling before search takes over.
pub const SAMPLE_SHARE: f64 = 0.3;
/// Where along the best sampled plan search starts, as fractions of its decisions.
pub const CUTS: [f64; 3] = [0.25, 0.5, 0.75];

/// Sampling threads (one model session each) for `threads` planning threads.
pub fn sampling_threads(threads: usize) -> usize {
    threads.saturating_sub(1).max(1)
}

/// The best plan from `start`, using `threads` threads, within `sampling.budget` (the whole
/// planning budget); `sessions` are the sampling threads' models ([`sampling_threads`] of them).
pub fn plan(
    start: &Sim<'_>,
    sessions: &mut [OnnxPolicy],
    sampling: &SampleConfig,
    threads: usize,
) -> anyhow::Result<Outcome> {
    let deadline = Instant::now() + sampling.budget;
    let searcher =
        (threads > 1).then_some(SearchConfig { budget: sampling.budget, seed: sampling.seed ^ 1, threads: 1 });
    std::thread::scope(|scope| {
        let from_start = searcher.as_ref().map(|config| scope.spawn(move || search(start, config).outcome));
        let refined = sample_then_search(start, sessions, sampling, deadline);
        let mut best = refined?;
        if let Some(handle) = from_start {
            let outcome = handle.join().expect("search thread panicked");
            if outcome.cost() < best.cost() {
                best = outcome;
            }
        }
        Ok(best)
    })
}

fn sample_then_search(
    start: &Sim<'_>,
    sessions: &mut [OnnxPolicy],
    sampling: &SampleConfig,
    deadline: Instant,
) -> anyhow::Result<Outcome> {
    let config = SampleConfig { budget: sampling.budget.mul_f64(SAMPLE_SHARE), ..sampling.clone() };
    let sampled = sample(start, sessions, &config)?;
    tracing::debug!("sampling: {} rollouts, best {:.3}", sampled.rollouts, sampled.outcome.cost());
    let mut best = sampled.outcome;
    let left = deadline.saturating_duration_since(Instant::now());
    let slice = left.div_f64(CUTS.len() as f64);
    for (i, cut) in CUTS.iter().enumerate() {
        let kept = (sampled.nodes.len() as f64 * cut) as usize;
        let (state, _) = replay(start, &sampled.nodes[..kept])?;
        let config = SearchConfig { budget: slice, seed: sampling.seed ^ (2 + i as u64), threads: sessions.len() };
        let outcome = search(&state, &config).outcome;
        tracing::debug!("search after {kept} of {} decisions: {:.3}", sampled.nodes.len(), outcome.cost());
        if outcome.cost() < best.cost() {
            best = outcome;
        }
    }
    Ok(best)
}
