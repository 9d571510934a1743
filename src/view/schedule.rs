//! Per-vehicle schedules as intervals of travel, waiting and work: the one the simulator gives
//! for a report's routes ([`replay`]), and the one a flight's timeline records ([`executed`]).
//!
//! The replay drives [`Sim`] with [`Routes`]' policy and reads each leg off the simulator's
//! state (an agent's arrival time as it sets out, the tasks' starts and finishes), so the rules
//! stay in `swarm_rules::sim` alone.
use super::input::ReportView;
use swarm_rules::routes::Routes;
use swarm_rules::Policy;
use swarm_rules::{AgentState, Mode, Outcome, Problem, Seconds, Sim, SimError};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activity {
    Travel,
    Wait,
    Work,
}

impl Activity {
    pub fn name(self) -> &'static str {
        match self {
            Activity::Travel => "travel",
            Activity::Wait => "wait",
            Activity::Work => "work",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    pub activity: Activity,
    /// The task flown to, waited at or worked on; `None` for the flight home.
    pub task: Option<usize>,
    pub from: Seconds,
    pub to: Seconds,
}

#[derive(Debug, Clone, Default)]
pub struct Schedule {
    /// One list per vehicle, in time order.
    pub vehicles: Vec<Vec<Interval>>,
    pub makespan: Option<Seconds>,
    /// Per vehicle: the mission time it was lost, if it was.
    pub lost: Vec<Option<Seconds>>,
}

impl Schedule {
    /// The latest time any interval or the makespan reaches.
    pub fn end(&self) -> Seconds {
        let last = self.vehicles.iter().flatten().map(|i| i.to).fold(0.0, f64::max);
        self.makespan.map_or(last, |m| m.max(last))
    }
}

/// The simulator's schedule for `routes` on `problem`, with the outcome (per-vehicle distances
/// included) of that run.
pub fn replay(problem: &Problem, routes: &Routes) -> Result<(Schedule, Outcome, Vec<f64>), SimError> {
    let fixed = routes.problem(problem);
    let mut sim = Sim::new(&fixed, Mode::Independent);
    let mut policy = routes.policy();
    // Per agent: the (node, arrival) of each leg, seen while the agent travels.
    let mut legs: Vec<Vec<(usize, Seconds)>> = vec![Vec::new(); fixed.agents];
    loop {
        let turn = sim.next_decision();
        observe(&sim, &mut legs);
        let Some(agent) = turn else { break };
        let choice = policy.decide(&sim, agent);
        sim.apply(agent, choice)?;
        observe(&sim, &mut legs);
    }
    let tasks = sim.tasks();
    let end = sim.now();
    let mut vehicles = Vec::with_capacity(fixed.agents);
    for (a, agent) in sim.agents().iter().enumerate() {
        // A flight home that began and ended between two decisions was never seen travelling:
        // it left when the agent was freed (the finish of its last task).
        if agent.state == AgentState::Home && legs[a].last().is_none_or(|&(node, _)| node != 0) {
            let (node, free) =
                legs[a].last().map_or((0, 0.0), |&(node, _)| (node, tasks[node - 1].finish.unwrap_or(end)));
            legs[a].push((0, free + fixed.travel(node, 0)));
        }
        let mut intervals = Vec::new();
        let mut at = 0;
        for &(node, arrive) in &legs[a] {
            let depart = arrive - fixed.travel(at, node);
            let task = node.checked_sub(1);
            intervals.push(Interval { activity: Activity::Travel, task, from: depart, to: arrive });
            if let Some(k) = task {
                let start = tasks[k].start.unwrap_or(end);
                intervals.push(Interval { activity: Activity::Wait, task, from: arrive, to: start });
                if let (Some(start), Some(finish)) = (tasks[k].start, tasks[k].finish) {
                    intervals.push(Interval { activity: Activity::Work, task, from: start, to: finish });
                }
            }
            at = node;
        }
        intervals.retain(|i| i.to > i.from);
        vehicles.push(intervals);
    }
    let outcome = sim.outcome();
    let travelled = sim.agents().iter().map(|a| a.travelled).collect();
    let schedule =
        Schedule { vehicles, makespan: outcome.success().then_some(outcome.makespan), lost: vec![None; fixed.agents] };
    Ok((schedule, outcome, travelled))
}

fn observe(sim: &Sim<'_>, legs: &mut [Vec<(usize, Seconds)>]) {
    for (a, agent) in sim.agents().iter().enumerate() {
        if let AgentState::Travelling { arrive } = agent.state {
            if legs[a].last() != Some(&(agent.node, arrive)) {
                legs[a].push((agent.node, arrive));
            }
        }
    }
}

/// Where a vehicle is in the flight's timeline.
#[derive(Clone, Copy)]
enum Place {
    Ground,
    Flying { task: Option<usize>, since: Seconds },
    At { task: usize, since: Seconds },
}

/// The executed schedule of a flight report, from its timeline (`commit`/`go home` set out,
/// `arrived`/`home` arrive, `lost…` ends a vehicle's schedule) and the tasks' recorded start and
/// finish: a vehicle waits at its task from its arrival to the start, or until it sets out
/// again (it gave up waiting), and works from the start to the finish. `None` for a plan report.
pub fn executed(report: &ReportView, fleet: usize) -> Option<Schedule> {
    let timeline = report.flight.timeline.as_ref()?;
    let mut place = vec![Place::Ground; fleet];
    let mut vehicles = vec![Vec::new(); fleet];
    let mut lost = vec![None; fleet];
    let end = timeline.iter().map(|e| e.t).fold(report.makespan.unwrap_or(0.0), f64::max);
    for e in timeline {
        let Some(v) = e.vehicle else { continue };
        let task = e.task.as_deref().and_then(|id| report.task_index(id));
        match e.event.as_str() {
            "commit" | "go home" => {
                close(report, v, place[v], e.t, &mut vehicles[v]);
                place[v] = Place::Flying { task: task.filter(|_| e.event == "commit"), since: e.t };
            }
            "arrived" | "home" => {
                if let Place::Flying { task, since } = place[v] {
                    vehicles[v].push(Interval { activity: Activity::Travel, task, from: since, to: e.t });
                    place[v] = match task {
                        Some(task) => Place::At { task, since: e.t },
                        None => Place::Ground,
                    };
                }
            }
            lost_event if lost_event.starts_with("lost") => {
                close(report, v, place[v], e.t, &mut vehicles[v]);
                place[v] = Place::Ground;
                lost[v] = Some(e.t);
            }
            _ => {}
        }
    }
    for (v, p) in place.into_iter().enumerate() {
        close(report, v, p, end, &mut vehicles[v]);
        vehicles[v].retain(|i| i.to > i.from);
    }
    Some(Schedule { vehicles, makespan: report.makespan, lost })
}

/// Ends what vehicle `v` was doing in `place` at time `t`.
fn close(report: &ReportView, v: usize, place: Place, t: Seconds, out: &mut Vec<Interval>) {
    match place {
        Place::Ground => {}
        Place::Flying { task, since } => out.push(Interval { activity: Activity::Travel, task, from: since, to: t }),
        Place::At { task, since } => {
            let row = &report.tasks[task];
            let member = row.members.contains(&v);
            match (row.start, row.finish) {
                (Some(start), finish) if member && start <= t => {
                    out.push(Interval { activity: Activity::Wait, task: Some(task), from: since, to: start });
                    out.push(Interval {
                        activity: Activity::Work,
                        task: Some(task),
                        from: start,
                        to: finish.unwrap_or(t).min(t),
                    });
                }
                _ => out.push(Interval { activity: Activity::Wait, task: Some(task), from: since, to: t }),
            }
        }
    }
}
