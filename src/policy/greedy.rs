//! The coalition-aware greedy heuristic.
//!
//! For the deciding agent, every open task k gets an *estimated start time*: the latest of
//! - its own arrival,
//! - the arrivals of the agents already committed to k,
//! - the arrival of the (c_k − g_k − 1)-th earliest *other* agent that can still come, where an
//!   agent can come from where and when it will next be free: now for agents free at this
//!   instant, the end of its task for a working agent, the expected end of its task for an agent
//!   flying to or waiting at a task (plus a penalty when that coalition is not complete yet).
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
use super::Policy;
use crate::alloc::fill::FillGuard;
use crate::alloc::{AgentId, AgentState, Choice, Seconds, Sim, TaskId};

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
        Weights { travel: 0.2, wait: 0.3, work: 0.02, need: 0.1, incomplete_penalty: 1.0 }
    }
}

#[derive(Debug, Clone, Default)]
pub struct Greedy {
    pub weights: Weights,
    /// Per-task score offsets in seconds (empty: none).
    pub bias: Vec<f64>,
    others: Vec<Other>,
    arrivals: Vec<Seconds>,
    guard: FillGuard,
}

/// Another agent that can still come: when and where it is next free.
#[derive(Debug, Clone, Copy)]
struct Other {
    free_at: Seconds,
    node: usize,
    /// The task it is committed to (it cannot be counted twice for that task).
    task: Option<TaskId>,
}

impl Greedy {
    pub fn new() -> Greedy {
        Greedy::default()
    }

    pub fn with_bias(bias: Vec<f64>) -> Greedy {
        Greedy { bias, ..Greedy::default() }
    }

    /// Collects the other agents that can still come.
    fn collect_others(&mut self, sim: &Sim<'_>, me: AgentId) {
        let problem = sim.problem();
        let penalty = self.weights.incomplete_penalty * problem.scale().time;
        self.others.clear();
        for (j, agent) in sim.agents().iter().enumerate() {
            if j == me.0 {
                continue;
            }
            let other = match (agent.state, agent.task) {
                (AgentState::Free, _) => Other { free_at: sim.now(), node: agent.node, task: None },
                (AgentState::Working { until }, _) => Other { free_at: until, node: agent.node, task: None },
                // Home, or flying home: it will not come.
                (_, None) => continue,
                (_, Some(k)) => {
                    let task = &sim.tasks()[k.0];
                    let spec = &problem.tasks[k.0];
                    let complete = task.committed_count() == spec.requirement;
                    let end = task.latest_arrival + spec.duration;
                    let free_at = if complete { end } else { end + penalty };
                    Other { free_at, node: agent.node, task: Some(k) }
                }
            };
            self.others.push(other);
        }
    }

    /// Arrival times at task `k` of the others that can come to it, unsorted, in `self.arrivals`.
    fn arrivals_at(&mut self, sim: &Sim<'_>, k: TaskId) {
        let problem = sim.problem();
        self.arrivals.clear();
        for o in &self.others {
            if o.task != Some(k) {
                self.arrivals.push(o.free_at + problem.travel(o.node, k.0 + 1));
            }
        }
    }

    /// The r-th earliest arrival (1-based) among `self.arrivals`, if there are that many.
    fn rth_arrival(&mut self, r: usize) -> Option<Seconds> {
        if r == 0 {
            return Some(f64::NEG_INFINITY);
        }
        if self.arrivals.len() < r {
            return None;
        }
        let (_, rth, _) = self.arrivals.select_nth_unstable_by(r - 1, f64::total_cmp);
        Some(*rth)
    }
}

impl Policy for Greedy {
    fn decide(&mut self, sim: &Sim<'_>, me: AgentId) -> Choice {
        let problem = sim.problem();
        let now = sim.now();
        let here = sim.agents()[me.0].node;
        self.collect_others(sim, me);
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
            let committed = if g > 0 { task.latest_arrival } else { f64::NEG_INFINITY };
            let bias = self.bias.get(k.0).copied().unwrap_or(0.0);
            let score_at = |start: Seconds| {
                start + w.travel * travel + w.wait * (start - own)
                    - w.work * spec.duration * spec.requirement as f64
                    + w.need * scale * (spec.requirement - g - 1) as f64
                    + bias
            };
            // The score grows with the start time: skip the others' arrivals when even the
            // earliest possible start cannot beat the best task so far.
            if best.is_some_and(|(s, _, _)| score_at(own.max(committed)) >= s) {
                continue;
            }
            self.arrivals_at(sim, k);
            let Some(rth) = self.rth_arrival(spec.requirement - g - 1) else { continue };
            let start = own.max(committed).max(rth);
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
            let g = sim.tasks()[k.0].committed_count();
            let committed = if g > 0 { sim.tasks()[k.0].latest_arrival } else { f64::NEG_INFINITY };
            self.arrivals_at(sim, k);
            let need = problem.tasks[k.0].requirement - g;
            if let Some(without_me) = self.rth_arrival(need) {
                if committed.max(without_me) <= start {
                    return Choice::Depot;
                }
            }
        }
        Choice::Task(k)
    }
}
