//! The fill guard: which task choices keep every coalition fillable.
//!
//! Agents committed to a coalition that has not started wait until it is complete. If the free
//! agents commit so that incomplete coalitions need more agents than can ever become free, they
//! wait forever (the simulator's deadlock). The guard rules out such choices, conservatively:
//! it counts only the other agents *certain* to become free (free now, working, or in a complete
//! coalition), fills the incomplete coalitions smallest deficit first, and adds each filled
//! coalition's members to the pool once it is done. A choice is allowed when that succeeds.
//!
//! Both the greedy heuristic and the learned policy's observation mask use it.
use crate::problem::TaskId;
use crate::sim::{AgentState, Mode, Sim};
use crate::AgentId;

#[derive(Debug, Clone, Default)]
pub struct FillGuard {
    /// Other agents certain to become free (the deciding agent not included).
    certain: usize,
    /// Agents that go along with the deciding one (leader-follower mode).
    followers: usize,
    /// Incomplete coalitions as (deficit c − g, task), smallest deficit first.
    incomplete: Vec<(usize, TaskId)>,
    /// Verdicts for tasks nobody is committed to yet, by requirement (they depend on nothing else).
    fresh: Vec<Option<bool>>,
}

impl FillGuard {
    /// The guard for `me`'s decision (its turn) in `sim`'s current state.
    pub fn new(sim: &Sim<'_>, me: AgentId) -> FillGuard {
        let mut guard = FillGuard::default();
        guard.reset(sim, me);
        guard
    }

    /// As [`FillGuard::new`], reusing the buffers.
    pub fn reset(&mut self, sim: &Sim<'_>, me: AgentId) {
        let problem = sim.problem();
        let complete = |k: TaskId| sim.tasks()[k.0].committed_count() == problem.tasks[k.0].requirement;
        self.certain = sim
            .agents()
            .iter()
            .enumerate()
            .filter(|&(j, agent)| {
                j != me.0
                    && match (agent.state, agent.task) {
                        (AgentState::Free | AgentState::Working { .. }, _) => true,
                        // Home, lost or flying home: it will not come.
                        (_, None) => false,
                        (_, Some(k)) => complete(k),
                    }
            })
            .count();
        self.followers = match sim.mode() {
            Mode::Independent => 0,
            Mode::LeaderFollower => {
                let mut turns = sim.turns().iter();
                let group = turns.next().map(|t| t.group);
                turns.take_while(|t| Some(t.group) == group).count()
            }
        };
        self.incomplete.clear();
        for (k, task) in sim.tasks().iter().enumerate() {
            let g = task.committed_count();
            let c = problem.tasks[k].requirement;
            if g > 0 && task.start.is_none() && g < c {
                self.incomplete.push((c - g, TaskId(k)));
            }
        }
        self.incomplete.sort_unstable();
        self.fresh.clear();
    }

    /// Other agents certain to become free (the deciding agent not included).
    pub fn certain(&self) -> usize {
        self.certain
    }

    /// Whether committing the deciding agent (and its followers) to the open task `k` keeps every
    /// incomplete coalition fillable.
    pub fn allows(&mut self, sim: &Sim<'_>, k: TaskId) -> bool {
        let requirement = sim.problem().tasks[k.0].requirement;
        let g = sim.tasks()[k.0].committed_count();
        if g == 0 {
            if let Some(Some(verdict)) = self.fresh.get(requirement) {
                return *verdict;
            }
        }
        let verdict = self.check(sim, k, requirement, g);
        if g == 0 {
            if self.fresh.len() <= requirement {
                self.fresh.resize(requirement + 1, None);
            }
            self.fresh[requirement] = Some(verdict);
        }
        verdict
    }

    fn check(&self, sim: &Sim<'_>, k: TaskId, requirement: usize, g: usize) -> bool {
        let followers = self.followers.min(requirement - g - 1);
        let mut pool = self.certain.saturating_sub(followers);
        let joined = g + 1 + followers;
        // k's coalition after the choice: still incomplete (with its deficit), or complete, and
        // then its members are free again once it is done.
        let mut extra = if joined < requirement {
            Some(requirement - joined)
        } else {
            pool += joined;
            None
        };
        let problem = sim.problem();
        let members = |j: TaskId| problem.tasks[j.0].requirement;
        for &(deficit, j) in self.incomplete.iter().filter(|&&(_, j)| j != k) {
            if let Some(d) = extra.filter(|&d| d <= deficit) {
                if d > pool {
                    return false;
                }
                pool += requirement - d;
                extra = None;
            }
            if deficit > pool {
                return false;
            }
            pool += members(j) - deficit;
        }
        extra.is_none_or(|d| d <= pool)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Choice, Problem, TaskSpec};
    use swarm_geo::Enu;

    fn task(x: f64, requirement: usize) -> TaskSpec {
        TaskSpec { pos: Enu::ground(x, 0.0), requirement, duration: 1.0 }
    }

    #[test]
    fn a_second_incomplete_coalition_that_would_starve_the_first_is_ruled_out() {
        // 3 agents; tasks need 2 and 2. Agent 0 commits to task 0: task 0 needs one more.
        // Agent 1 joining task 1 would leave agent 2 alone for two coalitions of deficit 1:
        // it fills one, whose members then fill the other, so that is allowed. With 2 agents
        // it is not: agent 1 must join task 0.
        for (agents, allowed) in [(3, true), (2, false)] {
            let p = Problem::new(Enu::ground(0.0, 0.0), vec![task(5.0, 2), task(-5.0, 2)], agents, 1.0, None);
            let mut sim = Sim::new(&p, Mode::Independent);
            let a = sim.next_decision().unwrap();
            sim.apply(a, Choice::Task(TaskId(0))).unwrap();
            let b = sim.next_decision().unwrap();
            let mut guard = FillGuard::new(&sim, b);
            assert_eq!(guard.allows(&sim, TaskId(1)), allowed, "{agents} agents");
            assert!(guard.allows(&sim, TaskId(0)));
        }
    }

    #[test]
    fn a_task_needing_more_than_can_come_is_ruled_out_but_one_completed_is_not() {
        // 2 agents; task 0 needs 3 (never fillable), task 1 needs 2.
        let p = Problem::new(Enu::ground(0.0, 0.0), vec![task(5.0, 3), task(-5.0, 2)], 2, 1.0, None);
        let mut sim = Sim::new(&p, Mode::Independent);
        let a = sim.next_decision().unwrap();
        let mut guard = FillGuard::new(&sim, a);
        assert!(!guard.allows(&sim, TaskId(0)));
        assert!(guard.allows(&sim, TaskId(1)));
    }
}
