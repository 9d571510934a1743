//! The search planner: randomised greedy rollouts and local search, within a time budget.
//!
//! A plan is encoded as a per-task score offset (`bias`, seconds) for the [`Greedy`] heuristic:
//! the heuristic decodes it into a complete schedule by running the simulator, so every
//! candidate obeys the rules exactly and its makespan is exact. Each thread keeps its best bias
//! and repeatedly tries a mutation of it (a few tasks' offsets redrawn or nudged), keeping it
//! when the makespan is no worse; now and then it restarts from a fresh random bias. Threads
//! start from the unbiased greedy plan, so search is never worse than greedy. The result is
//! the bias of the best plan, and [`Greedy::with_bias`] replays it decision by decision.
use crate::greedy::Greedy;
use crate::{Outcome, Sim};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct SearchConfig {
    pub budget: Duration,
    pub seed: u64,
    pub threads: usize,
}

#[derive(Debug, Clone)]
pub struct SearchResult {
    pub bias: Vec<f64>,
    pub outcome: Outcome,
    /// Simulated rollouts over all threads.
    pub rollouts: u64,
}

/// Searches for the best plan from `start` (t = 0, or any live state through
/// [`Sim::predict`]); the bias of its result replays that plan through [`Greedy`].
pub fn search(start: &Sim<'_>, config: &SearchConfig) -> SearchResult {
    let deadline = Instant::now() + config.budget;
    let threads = config.threads.max(1);
    let results: Vec<SearchResult> = std::thread::scope(|scope| {
        let handles: Vec<_> =
            (0..threads).map(|i| scope.spawn(move || search_thread(start, config, i as u64, deadline))).collect();
        handles.into_iter().map(|h| h.join().expect("search thread panicked")).collect()
    });
    let rollouts = results.iter().map(|r| r.rollouts).sum();
    let best =
        results.into_iter().min_by(|a, b| a.outcome.cost().total_cmp(&b.outcome.cost())).expect("at least one thread");
    SearchResult { rollouts, ..best }
}

/// Simulates `greedy` (with its bias) to the end from `start`.
pub fn rollout(start: &Sim<'_>, greedy: &mut Greedy) -> Outcome {
    start.clone().run(greedy).expect("greedy only picks open tasks")
}

fn search_thread(start: &Sim<'_>, config: &SearchConfig, thread: u64, deadline: Instant) -> SearchResult {
    let problem = start.problem();
    let m = problem.tasks.len();
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ (thread.wrapping_mul(0x9E37_79B9_7F4A_7C15)));
    let mut greedy = Greedy::with_bias(vec![0.0; m]);
    let scale = problem.scale().time;
    let mut best_outcome = rollout(start, &mut greedy);
    let mut best_bias = greedy.bias.clone();
    let mut rollouts = 1;
    if m == 0 {
        return SearchResult { bias: best_bias, outcome: best_outcome, rollouts };
    }
    // Mutation strength, relative to the crossing time.
    let sigma = 0.15 * scale;
    while Instant::now() < deadline {
        if rng.gen_bool(0.02) {
            for b in greedy.bias.iter_mut() {
                *b = rng.gen_range(-1.0..1.0) * sigma;
            }
        } else {
            greedy.bias.copy_from_slice(&best_bias);
            let changes = 1 + rng.gen_range(0..3.min(m));
            for _ in 0..changes {
                let k = rng.gen_range(0..m);
                greedy.bias[k] += rng.gen_range(-1.0..1.0) * sigma;
            }
        }
        let outcome = rollout(start, &mut greedy);
        rollouts += 1;
        if outcome.cost() <= best_outcome.cost() {
            best_outcome = outcome;
            best_bias.copy_from_slice(&greedy.bias);
        }
    }
    SearchResult { bias: best_bias, outcome: best_outcome, rollouts }
}
