//! Policy-guided sampling: the learned policy's distribution drives many rollouts of the
//! simulator and the best complete plan is kept (`--policy onnx --samples K`).
//!
//! It is a local search: once a thread has a finished rollout, each new rollout replays the
//! choices of the thread's best one up to a random decision (uniform over its decisions, none
//! included) and samples from there on. Good beginnings are kept and the inference goes to the
//! rest; measured 0.5–4 % better than sampling every rollout from the start at the same 1 s
//! budget (models/README.md).
//!
//! Rollouts run in lockstep batches: at each step the deciding agent of every unfinished rollout
//! in the batch is observed, and the whole batch goes through the network in one inference.
//! Threads each own a model session and a share of the samples, and all stop at the budget. The
//! first rollout of thread 0 decodes greedily (argmax) and always runs to the end, so sampling is
//! never worse than greedy decoding and always returns a plan.
use crate::onnx::{best_node, node_choice, OnnxPolicy};
use anyhow::Context;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::{Duration, Instant};
use swarm_rules::observe::Observation;
use swarm_rules::{AgentId, Outcome, Sim};

#[derive(Debug, Clone)]
pub struct SampleConfig {
    /// Sampled rollouts over all threads, besides the greedy-decoded one.
    pub samples: usize,
    pub budget: Duration,
    pub seed: u64,
    /// The most rollouts per inference.
    pub batch: usize,
}

/// The most rollouts per batch: enough to amortise an inference call.
pub const DEFAULT_BATCH: usize = 16;

#[derive(Debug, Clone)]
pub struct SampleResult {
    pub outcome: Outcome,
    /// The nodes the best rollout chose, decision by decision.
    pub nodes: Vec<usize>,
    /// Rollouts that ran to the end (the greedy one included).
    pub rollouts: usize,
    /// Inferences run and observations they held.
    pub inferences: usize,
    pub decisions: usize,
}

/// Samples from `start` with one thread per session; the best outcome (lowest cost) wins.
pub fn sample(start: &Sim<'_>, sessions: &mut [OnnxPolicy], config: &SampleConfig) -> anyhow::Result<SampleResult> {
    let deadline = Instant::now() + config.budget;
    let threads = sessions.len().max(1);
    let results: Vec<anyhow::Result<ThreadResult>> = std::thread::scope(|scope| {
        let handles: Vec<_> = sessions
            .iter_mut()
            .enumerate()
            .map(|(i, policy)| {
                let share = config.samples / threads + usize::from(i < config.samples % threads);
                scope.spawn(move || sample_thread(start, policy, config, i, share, deadline))
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("sampling thread panicked")).collect()
    });
    let mut best: Option<(Outcome, Vec<usize>)> = None;
    let (mut rollouts, mut inferences, mut decisions) = (0, 0, 0);
    for result in results {
        let result = result?;
        rollouts += result.rollouts;
        inferences += result.inferences;
        decisions += result.decisions;
        if let Some((outcome, nodes)) = result.best {
            if best.as_ref().is_none_or(|b| outcome.cost() < b.0.cost()) {
                best = Some((outcome, nodes));
            }
        }
    }
    let (outcome, nodes) = best.context("sampling finished no rollout")?;
    Ok(SampleResult { outcome, nodes, rollouts, inferences, decisions })
}

struct ThreadResult {
    /// The thread's best rollout and the nodes it chose.
    best: Option<(Outcome, Vec<usize>)>,
    rollouts: usize,
    inferences: usize,
    decisions: usize,
}

fn sample_thread(
    start: &Sim<'_>,
    policy: &mut OnnxPolicy,
    config: &SampleConfig,
    thread: usize,
    share: usize,
    deadline: Instant,
) -> anyhow::Result<ThreadResult> {
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ (thread as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let mut result = ThreadResult { best: None, rollouts: 0, inferences: 0, decisions: 0 };
    let mut greedy = thread == 0;
    let mut left = share;
    // The first batch is a single sample (with the greedy rollout on thread 0); later batches are
    // sized from the time a rollout took so that a batch fits a quarter of the budget left, so
    // few unfinished rollouts are dropped at the deadline.
    let mut size = 1;
    while greedy || (left > 0 && Instant::now() < deadline) {
        let sampled = left.min(size);
        let mut prefixes: Vec<Vec<usize>> = Vec::with_capacity(sampled + 1);
        if greedy {
            prefixes.push(Vec::new());
        }
        let best_nodes: &[usize] = result.best.as_ref().map_or(&[], |(_, nodes)| nodes);
        for _ in 0..sampled {
            let keep = if best_nodes.is_empty() { 0 } else { rng.gen_range(0..best_nodes.len()) };
            prefixes.push(best_nodes[..keep].to_vec());
        }
        let began = Instant::now();
        let batch = Batch::run(start, policy, prefixes, greedy, &mut rng, deadline)?;
        let per_rollout = began.elapsed().as_secs_f64() / (sampled + usize::from(greedy)).max(1) as f64;
        let left_s = deadline.saturating_duration_since(Instant::now()).as_secs_f64();
        size = ((left_s / 4.0 / per_rollout.max(1e-9)) as usize).clamp(1, config.batch.max(1));
        result.inferences += batch.inferences;
        result.decisions += batch.decisions;
        for (outcome, nodes) in batch.outcomes {
            result.rollouts += 1;
            if result.best.as_ref().is_none_or(|b| outcome.cost() < b.0.cost()) {
                result.best = Some((outcome, nodes));
            }
        }
        left -= sampled;
        greedy = false;
    }
    Ok(result)
}

/// One lockstep batch of rollouts.
struct Batch {
    /// Finished rollouts and the nodes they chose, decision by decision.
    outcomes: Vec<(Outcome, Vec<usize>)>,
    inferences: usize,
    decisions: usize,
}

impl Batch {
    /// Runs `sampled` sampled rollouts, plus a greedy-decoded one first when `greedy`. At the
    /// deadline the sampled rollouts still running are dropped; the greedy one always finishes.
    fn run(
        start: &Sim<'_>,
        policy: &mut OnnxPolicy,
        prefixes: Vec<Vec<usize>>,
        greedy: bool,
        rng: &mut ChaCha8Rng,
        deadline: Instant,
    ) -> anyhow::Result<Batch> {
        let count = prefixes.len();
        let mut sims: Vec<Sim<'_>> = Vec::with_capacity(count);
        let mut turns: Vec<Option<AgentId>> = Vec::with_capacity(count);
        for prefix in &prefixes {
            let (sim, turn) = replay(start, prefix)?;
            sims.push(sim);
            turns.push(turn);
        }
        let mut records = prefixes;
        let mut dropped = vec![false; count];
        let mut obs = Observation::default();
        let (mut tasks, mut agents, mut mask) = (Vec::new(), Vec::new(), Vec::new());
        let (mut inferences, mut decisions) = (0, 0);
        loop {
            if Instant::now() >= deadline {
                for i in usize::from(greedy)..count {
                    dropped[i] |= turns[i].take().is_some();
                }
            }
            let active: Vec<usize> = (0..count).filter(|&i| turns[i].is_some()).collect();
            if active.is_empty() {
                break;
            }
            tasks.clear();
            agents.clear();
            mask.clear();
            for &i in &active {
                obs.build(&sims[i], turns[i].expect("active"));
                tasks.extend_from_slice(&obs.tasks);
                agents.extend_from_slice(&obs.agents);
                mask.extend_from_slice(&obs.mask);
            }
            let logits = policy.logits_batch(active.len(), &tasks, &agents, &mask)?;
            inferences += 1;
            decisions += active.len();
            let nodes = mask.len() / active.len();
            for (row, &i) in active.iter().enumerate() {
                let (l, m) = (&logits[row * nodes..(row + 1) * nodes], &mask[row * nodes..(row + 1) * nodes]);
                let node = if greedy && i == 0 { best_node(l, m) } else { sample_node(l, m, rng) };
                let agent = turns[i].expect("active");
                sims[i]
                    .apply(agent, node_choice(node))
                    .context("the learned policy picks unmasked (open) nodes only")?;
                records[i].push(node);
                turns[i] = sims[i].next_decision();
            }
        }
        let outcomes = sims
            .iter()
            .zip(records)
            .zip(&dropped)
            .filter(|(_, &d)| !d)
            .map(|((s, nodes), _)| (s.outcome(), nodes))
            .collect();
        Ok(Batch { outcomes, inferences, decisions })
    }
}

/// `start` with `nodes` chosen at its first decisions, and whose turn it is next.
pub fn replay<'p>(start: &Sim<'p>, nodes: &[usize]) -> anyhow::Result<(Sim<'p>, Option<AgentId>)> {
    let mut sim = start.clone();
    let mut turn = sim.next_decision();
    for &node in nodes {
        let agent = turn.context("replayed past the end of the rollout")?;
        sim.apply(agent, node_choice(node)).context("replaying a finished rollout's choices")?;
        turn = sim.next_decision();
    }
    Ok((sim, turn))
}

/// A node drawn from the softmax of the unmasked logits.
fn sample_node(logits: &[f32], mask: &[f32], rng: &mut impl Rng) -> usize {
    let open = |i: &usize| mask[*i] < 0.5;
    let max = (0..logits.len()).filter(open).map(|i| logits[i]).fold(f32::NEG_INFINITY, f32::max);
    let weight = |i: usize| f64::from(logits[i] - max).exp();
    let total: f64 = (0..logits.len()).filter(open).map(weight).sum();
    let mut u = rng.gen::<f64>() * total;
    let mut last = 0;
    for i in (0..logits.len()).filter(open) {
        u -= weight(i);
        last = i;
        if u <= 0.0 {
            break;
        }
    }
    last
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_rules::distribution::Generator;
    use swarm_rules::greedy::Greedy;
    use swarm_rules::Policy;
    use swarm_rules::{Choice, Mode, Problem};

    /// Greedy, writing down its choices as nodes.
    struct Recording(Greedy, Vec<usize>);

    impl Policy for Recording {
        fn decide(&mut self, sim: &Sim<'_>, agent: AgentId) -> Choice {
            let choice = self.0.decide(sim, agent);
            self.1.push(choice.node());
            choice
        }
    }

    #[test]
    fn replaying_a_rollouts_choices_reproduces_it() {
        let mission = Generator::PAPER.mission(10, 20, 3);
        let problem = Problem::from_mission(&mission);
        for mode in [Mode::Independent, Mode::LeaderFollower] {
            let start = Sim::new(&problem, mode);
            let mut recording = Recording(Greedy::new(), Vec::new());
            let outcome = start.clone().run(&mut recording).unwrap();
            let nodes = recording.1;
            assert_eq!(nodes.len(), outcome.decisions);
            let (whole, turn) = replay(&start, &nodes).unwrap();
            assert!(turn.is_none(), "the whole record leaves no decision");
            assert_eq!(whole.outcome().routes, outcome.routes);
            assert_eq!(whole.outcome().makespan, outcome.makespan);
            // Half the record, then greedy again: the same plan.
            let (half, turn) = replay(&start, &nodes[..nodes.len() / 2]).unwrap();
            assert!(turn.is_some());
            assert_eq!(half.run(&mut Greedy::new()).unwrap().makespan, outcome.makespan);
            assert!(replay(&start, &[nodes.as_slice(), &[0]].concat()).is_err(), "past the end");
        }
    }

    #[test]
    fn sampling_follows_the_softmax_over_open_nodes() {
        // ln 3 apart: node 2 should come up 3 times as often as node 0; node 1 is masked.
        let logits = [0.0, 50.0, 3f32.ln()];
        let mask = [0.0, 1.0, 0.0];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut counts = [0usize; 3];
        for _ in 0..40_000 {
            counts[sample_node(&logits, &mask, &mut rng)] += 1;
        }
        assert_eq!(counts[1], 0);
        let ratio = counts[2] as f64 / counts[0] as f64;
        assert!((ratio - 3.0).abs() < 0.15, "ratio {ratio}");
    }
}
