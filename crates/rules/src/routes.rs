//! Fixed per-agent routes: the format `evaluate` reads (the `routes` field of a report), the
//! policy that follows them through the simulator from the start ([`FollowRoutes`]), and the one
//! that follows a plan's routes from any later state ([`FollowPlan`], as flights do).
//!
//! A task with fixed routes starts when every agent whose route holds it has arrived, so the
//! routes are evaluated on a copy of the problem whose requirements are the route counts (never
//! below c_k: an understaffed task simply never starts, and the simulator reports the deadlock).
use crate::Policy;
use crate::{AgentId, Choice, Problem, Sim, TaskId};
use serde::Deserialize;
use std::collections::HashMap;

#[derive(Debug, thiserror::Error)]
pub enum RoutesError {
    #[error("routes file: {0}")]
    Syntax(String),
    #[error("routes file lists {given} routes but the fleet has {fleet} vehicles")]
    TooManyRoutes { given: usize, fleet: usize },
    #[error("routes[{agent}][{index}]: unknown task id {id:?}")]
    UnknownTask { agent: usize, index: usize, id: String },
    #[error("routes[{agent}]: task {id:?} appears twice")]
    Repeated { agent: usize, id: String },
}

#[derive(Deserialize)]
struct RoutesFile {
    routes: Vec<Vec<String>>,
}

/// Per-agent routes as task indices; agents without a route stay home.
#[derive(Debug, Clone, PartialEq)]
pub struct Routes(pub Vec<Vec<TaskId>>);

impl Routes {
    /// Reads `{"routes": [[id, ...], ...]}` (other fields, as in a report, are ignored).
    pub fn parse(text: &str, task_ids: &[String], fleet: usize) -> Result<Routes, RoutesError> {
        let file: RoutesFile = serde_json::from_str(text).map_err(|e| RoutesError::Syntax(e.to_string()))?;
        if file.routes.len() > fleet {
            return Err(RoutesError::TooManyRoutes { given: file.routes.len(), fleet });
        }
        let index: HashMap<&str, usize> = task_ids.iter().enumerate().map(|(k, id)| (id.as_str(), k)).collect();
        let mut routes = vec![Vec::new(); fleet];
        for (agent, route) in file.routes.iter().enumerate() {
            for (i, id) in route.iter().enumerate() {
                let &k = index.get(id.as_str()).ok_or_else(|| RoutesError::UnknownTask {
                    agent,
                    index: i,
                    id: id.clone(),
                })?;
                if routes[agent].contains(&TaskId(k)) {
                    return Err(RoutesError::Repeated { agent, id: id.clone() });
                }
                routes[agent].push(TaskId(k));
            }
        }
        Ok(Routes(routes))
    }

    /// The problem these routes are evaluated on: each task's requirement is the number of
    /// routes that hold it, or c_k if fewer do; no abandonment.
    pub fn problem(&self, problem: &Problem) -> Problem {
        let mut counts = vec![0; problem.tasks.len()];
        for k in self.0.iter().flatten() {
            counts[k.0] += 1;
        }
        let tasks = problem
            .tasks
            .iter()
            .zip(counts)
            .map(|(t, n)| crate::TaskSpec { requirement: t.requirement.max(n), ..t.clone() })
            .collect();
        Problem::new(problem.depot, tasks, problem.agents, problem.speed, None).with_timeout(problem.timeout)
    }

    pub fn policy(&self) -> FollowRoutes<'_> {
        FollowRoutes { routes: &self.0, next: vec![0; self.0.len()] }
    }
}

/// Sends each agent to the next task of its route, then home.
pub struct FollowRoutes<'r> {
    routes: &'r [Vec<TaskId>],
    next: Vec<usize>,
}

impl Policy for FollowRoutes<'_> {
    fn decide(&mut self, _sim: &Sim<'_>, agent: AgentId) -> Choice {
        let i = self.next[agent.0];
        self.next[agent.0] += 1;
        self.routes[agent.0].get(i).map_or(Choice::Depot, |&k| Choice::Task(k))
    }
}

/// Follows a plan's routes (each agent's whole route, as [`crate::Outcome`] has them) from
/// any state of the run the plan was made for: an agent goes to the next task of its route after
/// those in its route so far, home where its route ends. Where that task is no longer open (the
/// live state went another way), `otherwise` decides.
pub struct FollowPlan<'r, P> {
    routes: &'r [Vec<TaskId>],
    otherwise: P,
}

impl<'r, P: Policy> FollowPlan<'r, P> {
    pub fn new(routes: &'r [Vec<TaskId>], otherwise: P) -> FollowPlan<'r, P> {
        FollowPlan { routes, otherwise }
    }
}

impl<P: Policy> Policy for FollowPlan<'_, P> {
    fn decide(&mut self, sim: &Sim<'_>, agent: AgentId) -> Choice {
        let done = sim.agents()[agent.0].route.len();
        match self.routes.get(agent.0).and_then(|route| route.get(done)) {
            Some(&k) if sim.is_open(k) => Choice::Task(k),
            Some(_) => self.otherwise.decide(sim, agent),
            None => Choice::Depot,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distribution::Generator;
    use crate::greedy::Greedy;
    use crate::Mode;

    #[test]
    fn following_a_plan_from_its_start_or_midway_gives_the_plan() {
        let problem = Problem::from_mission(&Generator::PAPER.mission(10, 30, 4));
        let start = Sim::new(&problem, Mode::Independent);
        let plan = start.clone().run(&mut Greedy::new()).unwrap();
        let again = start.clone().run(&mut FollowPlan::new(&plan.routes, Greedy::new())).unwrap();
        assert_eq!((again.routes.clone(), again.makespan), (plan.routes.clone(), plan.makespan));
        // Midway: half the decisions made another way (by the plan itself), then followed.
        let mut sim = start.clone();
        for _ in 0..plan.decisions / 2 {
            let agent = sim.next_decision().unwrap();
            let choice = FollowPlan::new(&plan.routes, Greedy::new()).decide(&sim, agent);
            sim.apply(agent, choice).unwrap();
        }
        let rest = sim.run(&mut FollowPlan::new(&plan.routes, Greedy::new())).unwrap();
        assert_eq!(rest.routes, plan.routes);
        // Where the plan's next task is closed, the other policy decides.
        let other = vec![vec![TaskId(0)]; problem.agents];
        let mut busy = start.clone();
        let first = busy.next_decision().unwrap();
        let mut follow = FollowPlan::new(&other, Greedy::new());
        assert_eq!(follow.decide(&busy, first), Choice::Task(TaskId(0)));
        busy.apply(first, Choice::Task(TaskId(0))).unwrap();
        let mut checked = false;
        while let Some(a) = busy.next_decision() {
            if !busy.is_open(TaskId(0)) {
                assert_eq!(follow.decide(&busy, a), Greedy::new().decide(&busy, a));
                checked = true;
                break;
            }
            busy.apply(a, Choice::Task(TaskId(0))).unwrap();
        }
        assert!(checked, "task 0 filled up while agents were still deciding");
    }
}
