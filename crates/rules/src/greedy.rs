//! The coalition-aware greedy heuristic.
//!
//! For the deciding agent, every open task k gets an *estimated start time*
//! ([`crate::estimate`]): the latest of its own arrival, the committed agents' arrivals,
//! and the arrival of the (c_k − g_k − 1)-th earliest other agent that can still come.
//!
//! The score is that start time plus small terms for the agent's own travel and wait and a
//! bonus for large tasks; the lowest score wins. Guards:
//! - *fillable*: a task is skipped if committing would leave incomplete coalitions that the
//!   agents certain to become free can no longer fill in some order (that would deadlock; the
//!   rule is [`FillGuard`]'s);
//! - *not needed*: the agent goes home when the other agents can fill every open task at once
//!   and would start its best task no later without it.
//!
//! `bias` adds a per-task offset (seconds) to the scores: the search planner perturbs it.
use crate::estimate::{committed_arrival, Others, INCOMPLETE_PENALTY};
use crate::fill::FillGuard;
use crate::Policy;
use crate::{AgentId, Choice, Seconds, Sim, TaskId};

/// Weights of the score terms (dimensionless, multiplying seconds) and the penalty for agents
/// whose coalition is not complete, as a fraction of the mission's crossing time.
#[derive(Debug, Clone, Copy)]
pub struct Weights {
    pub travel: f64,
    pub wait: f64,
    pub work: f64,
    /// Per extra agent a task still needs beyond this one, in crossing times.
    pub need: f64,
    pub incomplete_penalty: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Weights { travel: 0.2, wait: 0.3, work: 0.02, need: 0.1, incomplete_penalty: INCOMPLETE_PENALTY }
    }
}

#[derive(Debug, Clone, Default)]
pub struct Greedy {
    pub weights: Weights,
    /// Per-task score offsets in seconds (empty: none).
    pub bias: Vec<f64>,
    others: Others,
    guard: FillGuard,
}

impl Greedy {
    pub fn new() -> Greedy {
        Greedy::default()
    }

    pub fn with_bias(bias: Vec<f64>) -> Greedy {
        Greedy { bias, ..Greedy::default() }
    }
}

impl Policy for Greedy {
    fn decide(&mut self, sim: &Sim<'_>, me: AgentId) -> Choice {
        let problem = sim.problem();
        let now = sim.now();
        let here = sim.agents()[me.0].node;
        self.others.collect(sim, me, self.weights.incomplete_penalty);
        self.guard.reset(sim, me);
        let certain = self.guard.certain();
        let w = self.weights;
        let scale = problem.scale().time;
        let mut best: Option<(f64, TaskId, Seconds)> = None;
        let mut fallback: Option<(f64, TaskId)> = None;
        let mut open_deficit = 0;
        for k in (0..problem.tasks.len()).map(TaskId) {
            if !sim.is_open(k) {
                continue;
            }
            let spec = &problem.tasks[k.0];
            let task = &sim.tasks()[k.0];
            let g = task.committed_count();
            open_deficit += spec.requirement - g;
            let travel = problem.travel(here, k.0 + 1);
            let own = now + travel;
            let committed = committed_arrival(sim, k);
            let bias = self.bias.get(k.0).copied().unwrap_or(0.0);
            let score_at = |start: Seconds| {
                start + w.travel * travel + w.wait * (start - own) - w.work * spec.duration * spec.requirement as f64
                    + w.need * scale * (spec.requirement - g - 1) as f64
                    + bias
            };
            // The score grows with the start time: skip the others' arrivals when even the
            // earliest possible start cannot beat the best task so far.
            if best.is_some_and(|(s, _, _)| score_at(own.max(committed)) >= s) {
                continue;
            }
            let Some(start) = self.others.start(sim, me, k) else { continue };
            let score = score_at(start);
            if fallback.is_none_or(|(s, _)| score < s) {
                fallback = Some((score, k));
            }
            if best.is_none_or(|(s, _, _)| score < s) && self.guard.allows(sim, k) {
                best = Some((score, k, start));
            }
        }
        let Some((_, k, start)) = best else {
            return fallback.map_or(Choice::Depot, |(_, k)| Choice::Task(k));
        };
        // Not needed: the others can cover every open task at once, and this one as early.
        if open_deficit <= certain {
            let need = problem.tasks[k.0].requirement - sim.tasks()[k.0].committed_count();
            if let Some(without_me) = self.others.rth_arrival(sim, k, need) {
                if committed_arrival(sim, k).max(without_me) <= start {
                    return Choice::Depot;
                }
            }
        }
        Choice::Task(k)
    }
}
