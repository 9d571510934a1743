//! When could a task start if this agent went there now: the *estimated start time* that the
//! greedy heuristic scores tasks by, and that the learned policy's observation carries as a
//! feature (layout 3).
//!
//! For the deciding agent and an open task k it is the latest of
//! - its own arrival,
//! - the arrivals of the agents already committed to k,
//! - the arrival of the (c_k − g_k − 1)-th earliest *other* agent that can still come, where an
//!   agent can come from where and when it will next be free: now for agents free at this
//!   instant, the end of its task for a working agent, the expected end of its task for an agent
//!   flying to or waiting at a task (plus a penalty when that coalition is not complete yet).
use crate::{AgentId, AgentState, Seconds, Sim, TaskId};

/// The penalty for coming from an incomplete coalition, in crossing times (the greedy heuristic's
/// default weight).
pub const INCOMPLETE_PENALTY: f64 = 1.0;

/// The other agents that can still come, collected once per decision; buffers are reused.
#[derive(Debug, Clone, Default)]
pub struct Others {
    others: Vec<Other>,
    arrivals: Vec<Seconds>,
}

/// Another agent that can still come: when and where it is next free.
#[derive(Debug, Clone, Copy)]
struct Other {
    free_at: Seconds,
    node: usize,
    /// The task it is committed to (it cannot be counted twice for that task).
    task: Option<TaskId>,
}

impl Others {
    /// Collects the agents other than `me` that can still come; `penalty` is in crossing times.
    pub fn collect(&mut self, sim: &Sim<'_>, me: AgentId, penalty: f64) {
        let problem = sim.problem();
        let penalty = penalty * problem.scale().time;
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

    /// The r-th earliest arrival (1-based) at task `k` of the collected agents that can come to
    /// it, if there are that many (r = 0: −∞).
    pub fn rth_arrival(&mut self, sim: &Sim<'_>, k: TaskId, r: usize) -> Option<Seconds> {
        if r == 0 {
            return Some(f64::NEG_INFINITY);
        }
        let problem = sim.problem();
        self.arrivals.clear();
        for o in &self.others {
            if o.task != Some(k) {
                self.arrivals.push(o.free_at + problem.travel(o.node, k.0 + 1));
            }
        }
        if self.arrivals.len() < r {
            return None;
        }
        let (_, rth, _) = self.arrivals.select_nth_unstable_by(r - 1, f64::total_cmp);
        Some(*rth)
    }

    /// The estimated start of open task `k` if `me` (whose others are collected) went there now;
    /// `None` when too few agents can come.
    pub fn start(&mut self, sim: &Sim<'_>, me: AgentId, k: TaskId) -> Option<Seconds> {
        let own = sim.now() + sim.problem().travel(sim.agents()[me.0].node, k.0 + 1);
        let rth =
            self.rth_arrival(sim, k, sim.problem().tasks[k.0].requirement - sim.tasks()[k.0].committed_count() - 1)?;
        Some(own.max(committed_arrival(sim, k)).max(rth))
    }
}

/// The latest arrival among the agents committed to `k` (−∞ when none is).
pub fn committed_arrival(sim: &Sim<'_>, k: TaskId) -> Seconds {
    let task = &sim.tasks()[k.0];
    if task.committed_count() > 0 {
        task.latest_arrival
    } else {
        f64::NEG_INFINITY
    }
}
