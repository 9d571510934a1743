//! The paper's observation (Section IV-B) of one agent, as flat `f32` arrays for learned policies.
//!
//! Layout version [`FEATURE_VERSION`]; with m tasks and n agents, relative to the ego agent a:
//! - `tasks`: (m + 1) rows of [`TASK_FEATURES`], row-major, the depot first:
//!   depot `(dx, dy, 0, 0, 0, 0)`, task k `(dx, dy, c_k, w_k, c_k − g_k, s_k)`, where s_k is the
//!   estimated start of open task k if a went there now, minus now ([`crate::estimate`],
//!   the greedy heuristic's estimate), capped at [`START_CAP`] and [`START_CAP`] when too few
//!   agents can still come; 0 for a closed task;
//! - `agents`: n rows of [`AGENT_FEATURES`], in agent order: `(dx, dy, b, d, e, n)` where b is the
//!   time left to reach its node (0 when there), d the time it has waited at its task so far, e the
//!   time left on the task it works on, n = 1 if it has chosen where to go (0 while free);
//! - `mask`: m + 1 entries, 1 where the node cannot be chosen now (the task is finished, started
//!   or fully committed) or where choosing it could deadlock ([`FillGuard`], unless that rules
//!   out every open task); the depot is always 0. The paper masks finished tasks only; the
//!   simulator accepts open tasks only, and the guard is what keeps the greedy heuristic free
//!   of deadlocks, so the learned policy gets it too (layout 2; layout 1 had no guard).
//!
//! Positions are the node an agent is at or flying to (as the paper does), relative to the ego
//! agent's node. Normalisation: lengths divided by the mission's extent L (the larger side of
//! the bounding box of depot and tasks), times by the time to cross it, L / v. Counts (c, c − g)
//! stay as they are. A paper instance (unit square, v = 0.2) and a 500 m site at 5 m/s look alike.
//!
//! s_k is not in the paper (layout 3; layout 2 had the paper's five task features): it hands the
//! network the quantity the greedy heuristic ranks tasks by, which attention over positions and
//! times alone has to rebuild.
use crate::estimate::{Others, INCOMPLETE_PENALTY};
use crate::fill::FillGuard;
use crate::problem::{Seconds, TaskId};
use crate::sim::{AgentState, Sim};
use crate::AgentId;

pub const FEATURE_VERSION: u32 = 3;
pub const TASK_FEATURES: usize = 6;
/// The largest estimated-start feature, in crossing times; also the value for a task that too few
/// agents can reach.
pub const START_CAP: f32 = 4.0;
pub const AGENT_FEATURES: usize = 6;

/// One agent's observation; buffers are reused between calls.
#[derive(Debug, Clone, Default)]
pub struct Observation {
    pub tasks: Vec<f32>,
    pub agents: Vec<f32>,
    pub mask: Vec<f32>,
    guard: FillGuard,
    others: Others,
}

impl Observation {
    /// Fills `self` with `ego`'s observation of `sim`.
    pub fn build(&mut self, sim: &Sim<'_>, ego: AgentId) {
        let problem = sim.problem();
        let scale = problem.scale();
        let now = sim.now();
        let origin = problem.node_pos(sim.agents()[ego.0].node);
        let rel = |node: usize| {
            let p = problem.node_pos(node);
            (((p.east() - origin.east()) / scale.length) as f32, ((p.north() - origin.north()) / scale.length) as f32)
        };
        let t = |s: Seconds| (s / scale.time) as f32;

        self.tasks.clear();
        self.mask.clear();
        let (dx, dy) = rel(0);
        self.tasks.extend_from_slice(&[dx, dy, 0.0, 0.0, 0.0, 0.0]);
        self.mask.push(0.0);
        self.guard.reset(sim, ego);
        self.others.collect(sim, ego, INCOMPLETE_PENALTY);
        let mut allowed = 0;
        for (k, spec) in problem.tasks.iter().enumerate() {
            let (dx, dy) = rel(k + 1);
            let g = sim.tasks()[k].committed_count();
            let c = spec.requirement as f32;
            let open = sim.is_open(TaskId(k));
            let start = match open.then(|| self.others.start(sim, ego, TaskId(k))) {
                None => 0.0,
                Some(None) => START_CAP,
                Some(Some(start)) => t(start - now).min(START_CAP),
            };
            self.tasks.extend_from_slice(&[dx, dy, c, t(spec.duration), c - g as f32, start]);
            let ok = open && self.guard.allows(sim, TaskId(k));
            allowed += ok as usize;
            self.mask.push(if ok { 0.0 } else { 1.0 });
        }
        if allowed == 0 {
            // The guard rules out every open task, so it cannot help here: all open tasks stay.
            for (k, m) in self.mask.iter_mut().enumerate().skip(1) {
                if sim.is_open(TaskId(k - 1)) {
                    *m = 0.0;
                }
            }
        }

        self.agents.clear();
        for agent in sim.agents() {
            let (dx, dy) = rel(agent.node);
            let (b, d, e, chosen) = match agent.state {
                AgentState::Free => (0.0, 0.0, 0.0, 0.0),
                AgentState::Travelling { arrive } => (t(arrive - now), 0.0, 0.0, 1.0),
                AgentState::Waiting { since } => (0.0, t(now - since), 0.0, 1.0),
                AgentState::Working { until } => (0.0, 0.0, t(until - now), 1.0),
                AgentState::Home | AgentState::Lost => (0.0, 0.0, 0.0, 1.0),
            };
            self.agents.extend_from_slice(&[dx, dy, b, d, e, chosen]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Choice, Mode, Problem, Scale, TaskSpec};
    use swarm_geo::Enu;

    #[test]
    fn features_follow_the_documented_layout_and_scales() {
        // Depot (0, 0), tasks at (4, 0) [c 2, w 8] and (0, 2) [c 1, w 0]; extent 4 m, speed 2:
        // lengths / 4, times / 2.
        let tasks = vec![
            TaskSpec { pos: Enu::ground(4.0, 0.0), requirement: 2, duration: 8.0 },
            TaskSpec { pos: Enu::ground(0.0, 2.0), requirement: 1, duration: 0.0 },
        ];
        let p = Problem::new(Enu::ground(0.0, 0.0), tasks, 2, 2.0, None);
        assert_eq!(p.scale(), Scale { length: 4.0, time: 2.0 });
        let mut sim = Sim::new(&p, Mode::Independent);
        let a = sim.next_decision().unwrap();
        sim.apply(a, Choice::Task(TaskId(1))).unwrap(); // agent 0 flies to (0, 2): 1 s
        let b = sim.next_decision().unwrap();
        let mut obs = Observation::default();
        obs.build(&sim, b);
        // Task 0 needs one more agent than agent 1: agent 0, free at (0, 2) at 1 s (its task
        // takes 0 s), then √20 m = √5 s to (4, 0); estimated start (1 + √5) s. Task 1 is closed.
        let s0 = ((1.0 + 5f64.sqrt()) / 2.0) as f32;
        #[rustfmt::skip]
        let expected_tasks = vec![
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            1.0, 0.0, 2.0, 4.0, 2.0, s0,
            0.0, 0.5, 1.0, 0.0, 0.0, 0.0,
        ];
        assert_eq!(obs.tasks, expected_tasks);
        // Agent 0 is (seen from agent 1 at the depot) at its destination, 1 s = 0.5 away; agent 1 free.
        assert_eq!(obs.agents, vec![0.0, 0.5, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(obs.mask, vec![0.0, 0.0, 1.0]);
    }

    #[test]
    fn the_mask_rules_out_deadlocking_tasks_unless_that_rules_out_all() {
        let task = |x: f64, requirement| TaskSpec { pos: Enu::ground(x, 0.0), requirement, duration: 1.0 };
        // 2 agents: task 0 needs 3 (committing there can only deadlock), task 1 needs 2.
        let p = Problem::new(Enu::ground(0.0, 0.0), vec![task(4.0, 3), task(-4.0, 2)], 2, 1.0, None);
        let mut sim = Sim::new(&p, Mode::Independent);
        let a = sim.next_decision().unwrap();
        let mut obs = Observation::default();
        obs.build(&sim, a);
        assert_eq!(obs.mask, vec![0.0, 1.0, 0.0]);
        // Too few agents can come to task 0: its estimated start is the cap; task 1 starts when
        // both have flown its 4 s (times / 8 s: extent 8 m, speed 1).
        assert_eq!(obs.tasks[TASK_FEATURES + 5], START_CAP);
        assert_eq!(obs.tasks[2 * TASK_FEATURES + 5], 4.0 / 8.0);
        // With task 0 alone the guard would rule out everything: the open task stays selectable.
        let p = Problem::new(Enu::ground(0.0, 0.0), vec![task(4.0, 3)], 2, 1.0, None);
        let mut sim = Sim::new(&p, Mode::Independent);
        let a = sim.next_decision().unwrap();
        obs.build(&sim, a);
        assert_eq!(obs.mask, vec![0.0, 0.0]);
    }
}
