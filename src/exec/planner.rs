//! The planner thread: the plan before take-off and every re-plan from the live state run
//! on one dedicated OS thread, never on the async runtime, whose tasks stream setpoints and
//! read telemetry (a 100 ms search on a runtime thread would stall them).
//!
//! A re-plan needs the live state, which borrows the flight's [`Problem`]. Instead of sharing
//! it, the thread keeps its own copy of the problem and a replica of the live simulator, fed
//! the same changes: the flight loop changes its simulator only through [`LiveSim`], which
//! logs every change ([`Change`]), and each re-plan request carries the changes since the
//! last one. The simulator is deterministic, so the replica is the same state.
use super::live::{change, Change, LiveSim};
use std::sync::mpsc;
use std::sync::Arc;
use swarm_learned::{plan, plan_from, Plan, PlanOptions};
use swarm_rules::greedy::Greedy;
use swarm_rules::routes::FollowPlan;
use swarm_rules::{Mode, Outcome, Problem, Sim};
use tokio::sync::oneshot;

enum Request {
    /// The plan before take-off, from every agent at the depot.
    Plan { options: PlanOptions, reply: oneshot::Sender<anyhow::Result<Outcome>> },
    /// A plan from the live state after `changes`; with `incumbent`, the routes of the plan
    /// flown so far, which stays if the new plan is no better.
    Replan {
        changes: Vec<Change>,
        options: PlanOptions,
        incumbent: Option<Arc<Plan>>,
        reply: oneshot::Sender<anyhow::Result<Arc<Plan>>>,
    },
}

/// Handle of the planner thread; the thread ends when the handle is dropped (after the
/// request it is working on, whose answer nobody waits for any more).
pub struct PlannerThread {
    requests: mpsc::Sender<Request>,
}

#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    #[error("the planner thread stopped: {0}")]
    Stopped(&'static str),
    #[error("planning failed: {0}")]
    Failed(String),
}

impl PlannerThread {
    /// Starts the thread with its own copy of `problem` and a live replica in `mode`.
    pub fn start(problem: &Problem, mode: Mode) -> Result<PlannerThread, PlannerError> {
        let (requests, rx) = mpsc::channel::<Request>();
        let problem = problem.clone();
        std::thread::Builder::new()
            .name("planner".into())
            .spawn(move || {
                lower_priority();
                let mut replica = Sim::live(&problem, mode);
                for request in rx {
                    match request {
                        Request::Plan { options, reply } => {
                            let _ = reply.send(plan(&problem, &options).map(|p| p.outcome));
                        }
                        Request::Replan { changes, options, incumbent, reply } => {
                            // A change the flight loop could make, the replica can make too.
                            if let Some(e) = changes.into_iter().find_map(|c| change(&mut replica, c).err()) {
                                tracing::error!("planner replica: {e}");
                                return;
                            }
                            let _ = reply.send(replan(&replica.predict(), &options, incumbent));
                        }
                    }
                }
            })
            .map_err(|e| PlannerError::Failed(format!("cannot start it: {e}")))?;
        Ok(PlannerThread { requests })
    }

    /// Sends a request and waits for its answer on Tokio's blocking pool, not as a future: on
    /// a paused runtime (a dry run in lockstep) a blocking call holds the clock still, so that
    /// planning takes no mission time there, whatever the machine's speed; at wall pace the two
    /// waits are the same.
    async fn ask<T: Send + 'static>(
        &self,
        request: impl FnOnce(oneshot::Sender<anyhow::Result<T>>) -> Request,
        lost: &'static str,
    ) -> Result<T, PlannerError> {
        let (reply, answer) = oneshot::channel();
        self.requests.send(request(reply)).map_err(|_| PlannerError::Stopped("it does not take requests"))?;
        let answer = tokio::task::spawn_blocking(move || answer.blocking_recv())
            .await
            .map_err(|_| PlannerError::Stopped(lost))?
            .map_err(|_| PlannerError::Stopped(lost))?;
        answer.map_err(|e| PlannerError::Failed(format!("{e:#}")))
    }

    /// The plan before take-off.
    pub async fn plan(&self, options: &PlanOptions) -> Result<Outcome, PlannerError> {
        let options = options.clone();
        self.ask(|reply| Request::Plan { options, reply }, "no plan came back").await
    }

    /// A plan from `live`'s current state. With an `incumbent` (a plan whose routes are being
    /// followed, [`FollowPlan`]), that plan comes back unless the new one is better from here.
    pub async fn replan(
        &self,
        live: &mut LiveSim<'_>,
        options: &PlanOptions,
        incumbent: Option<Arc<Plan>>,
    ) -> Result<Arc<Plan>, PlannerError> {
        let (changes, options) = (live.take_log(), options.clone());
        self.ask(|reply| Request::Replan { changes, options, incumbent, reply }, "no re-plan came back").await
    }
}

/// A new plan from `start`, or the `incumbent` if following its routes from `start` (the greedy
/// heuristic filling in where they no longer fit) does at least as well.
fn replan(start: &Sim<'_>, options: &PlanOptions, incumbent: Option<Arc<Plan>>) -> anyhow::Result<Arc<Plan>> {
    let fresh = plan_from(start, options)?;
    if let Some(incumbent) = incumbent {
        let kept = start.clone().run(&mut FollowPlan::new(&incumbent.outcome.routes, Greedy::new()))?;
        if kept.cost() <= fresh.outcome.cost() {
            tracing::debug!("re-plan {:.1} s, the plan flown {:.1} s: kept", fresh.outcome.cost(), kept.cost());
            return Ok(incumbent);
        }
    }
    Ok(Arc::new(fresh))
}

/// Niceness of the planner thread: on a loaded machine the setpoint streams (and PX4's 1 s
/// offboard-loss time-out) come before a better plan.
const PLANNER_NICE: i32 = 10;

/// Lowers the calling thread's scheduling priority; the search's worker threads, spawned
/// from here, inherit it.
fn lower_priority() {
    if let Err(e) = swarm_fleet::set_thread_niceness(PLANNER_NICE) {
        tracing::warn!("planner thread: nice {PLANNER_NICE} refused: {e}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_learned::Planner;
    use swarm_rules::AgentId;

    /// site-a, its problem, and greedy planning options in `mode`.
    fn site_a(mode: Mode) -> (swarm_mission::Mission, Problem, PlanOptions) {
        let mission =
            swarm_mission::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("mission/site-a.json")).unwrap();
        let problem = Problem::from_mission(&mission);
        let options = PlanOptions {
            planner: Planner::Greedy,
            mode,
            budget: std::time::Duration::from_millis(10),
            seed: 0,
            threads: 1,
            samples: 0,
            with_search: false,
        };
        (mission, problem, options)
    }

    #[tokio::test]
    async fn the_replica_plans_from_the_same_state() {
        let (mission, problem, options) = site_a(Mode::LeaderFollower);
        let thread = PlannerThread::start(&problem, Mode::LeaderFollower).unwrap();
        let before = thread.plan(&options).await.unwrap();
        assert_eq!(format!("{before:?}"), format!("{:?}", plan(&problem, &options).unwrap().outcome));
        // Two rounds of decisions with arrivals, a loss and time in between, as in flight.
        let ids = mission.tasks.iter().map(|t| t.id.clone()).collect();
        let mut live = LiveSim::new(&problem, Mode::LeaderFollower, ids, None);
        let mut greedy = swarm_rules::greedy::Greedy::new();
        for (round, t) in [(0, 0.0), (1, 40.0)] {
            live.advance(t);
            while let Some(agent) = live.next_turn() {
                let choice = swarm_rules::Policy::decide(&mut greedy, &live, agent);
                live.apply(agent, choice).unwrap();
            }
            if round == 0 {
                for a in 0..6 {
                    live.arrived(AgentId(a), 20.0);
                }
                live.lose(AgentId(7), 20.0, "lost".into());
            }
        }
        let local = plan_from(&live.predict(), &options).unwrap();
        let remote = thread.replan(&mut live, &options, None).await.unwrap();
        assert!(local.outcome.tasks.iter().any(|t| t.finish.is_some()));
        assert_eq!(format!("{:?}", remote.outcome), format!("{:?}", local.outcome));
    }

    #[test]
    fn a_plan_flown_stays_unless_the_new_one_is_better() {
        let (_, problem, options) = site_a(Mode::Independent);
        let start = Sim::new(&problem, Mode::Independent);
        // The same plan as a re-plan would make: as good, so it stays (the same Arc).
        let flown = Arc::new(plan_from(&start, &options).unwrap());
        let kept = replan(&start, &options, Some(flown.clone())).unwrap();
        assert!(Arc::ptr_eq(&kept, &flown));
        // A plan that sends everyone home at once leaves every task undone: the re-plan wins.
        let mut idle = (*flown).clone();
        idle.outcome.routes = vec![Vec::new(); problem.agents];
        let idle = Arc::new(idle);
        let replaced = replan(&start, &options, Some(idle.clone())).unwrap();
        assert!(!Arc::ptr_eq(&replaced, &idle));
        assert_eq!(format!("{:?}", replaced.outcome), format!("{:?}", flown.outcome));
    }
}
