//! The event-driven coalition simulator: the one implementation of the problem's rules.
//!
//! Rules (see docs/rules.md, "The rules"):
//! 1. `n` agents start free at the depot at t = 0 and fly straight lines at the fleet speed.
//! 2. Free agents decide one after another; members of a finished task in their arrival order,
//!    at t = 0 by index. Each decision sees the ones before it.
//! 3. A decision picks an open task (not started, fewer than c_k committed) or the depot (the agent
//!    is done). With no open task an agent goes home without being asked. Committing raises g_k
//!    at once.
//! 4. A task starts when its c_k-th committed agent arrives and runs w_k; then its members are free.
//!    It needs all c_k for the whole w_k: a member lost while working interrupts it (live mode):
//!    the work so far is void, the task is open again, the others wait from that instant (rule 5
//!    applies to them afresh), and the work restarts from zero once the coalition is full again.
//! 5. With τ (`max_wait`), an agent that waited τ at a task that has not started leaves it and is
//!    free. A state where nobody can become free again is a deadlock; a run past the time-out
//!    (or past [`Problem::max_events`] events, so that no input can make it loop) fails.
//! 6. The mission ends when every task has finished and every agent is home.
//!
//! In [`Mode::LeaderFollower`] a decision also sends up to c_k − g_k − 1 of the agents freed
//! together with the leader (the next ones in decision order) to the same task.
//!
//! The simulator is stepped: [`Sim::next_decision`] advances time until some agent must decide,
//! [`Sim::apply`] records its choice. [`Sim::run`] drives that loop with a [`Policy`].
//!
//! **Live mode** ([`Sim::live`]) is the same state machine driven by the real world: arrivals
//! are reported by the executor from telemetry ([`Sim::arrived`]) instead of predicted, time moves
//! with the mission clock ([`Sim::advance`], which fires task ends and abandonments), vehicles can
//! be lost ([`Sim::lose`]). [`Sim::predict`] turns a live state into an ordinary simulation from
//! that instant, so planners and predictions start from any live mission state.
//!
//! **Events.** A live simulation records what happens as [`SimEvent`]s, in order; the live
//! methods return those produced since the last call (see [`Sim::take_events`]), so the
//! executor, its timeline and its journal consume events instead of diffing states. Offline runs
//! record nothing (the planners' hot path).
use crate::problem::{AgentId, Choice, Metres, Problem, Seconds, TaskId};
use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};

/// Who decides where a free agent goes next: the interface of every planner's policy (greedy,
/// the search's replay, routes here; the learned policy in `swarm-learned`), and what
/// [`Sim::run`] runs.
pub trait Policy {
    /// The choice of `agent`, whose turn it is in `sim`. Must pick an open task or the depot.
    fn decide(&mut self, sim: &Sim<'_>, agent: AgentId) -> Choice;
}

/// How free agents that stand together decide.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Independent agents: every free agent decides for itself.
    #[default]
    Independent,
    /// A leader decides for up to c_k − 1 of the agents freed with it.
    LeaderFollower,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AgentState {
    /// At its node, waiting for its turn to decide.
    Free,
    /// Flying to its node (a task, or the depot when it has no task); arrives at `arrive`.
    Travelling { arrive: Seconds },
    /// At its task since `since`, which has not started yet.
    Waiting { since: Seconds },
    /// Working on its task until `until`.
    Working { until: Seconds },
    /// Landed at the depot; done.
    Home,
    /// Out of the mission (its telemetry stopped); its commitment, if any, was released.
    Lost,
}

#[derive(Debug, Clone)]
pub struct Agent {
    /// Where the agent is, or where it is flying to (node index: 0 depot, k + 1 task k).
    pub node: usize,
    pub state: AgentState,
    /// The task it is committed to, if any.
    pub task: Option<TaskId>,
    /// Tasks it has worked on (or is committed to), in order.
    pub route: Vec<TaskId>,
    pub travelled: Metres,
}

/// Something that happened in a live simulation; `t` is mission time.
#[derive(Debug, Clone, PartialEq)]
pub enum SimEvent {
    /// `agent` set off for `to`: its decision, a follower sent along, or home with nothing open.
    Dispatched { agent: AgentId, to: Choice, t: Seconds },
    /// `agent` reached `task` and waits for the rest of the coalition.
    Waiting { agent: AgentId, task: TaskId, t: Seconds },
    /// The coalition is full: the work runs from `t` with `members` (in arrival order).
    Started { task: TaskId, t: Seconds, members: Vec<AgentId> },
    /// The work is done, by the members of the last `Started` of `task`; they are free.
    Finished { task: TaskId, t: Seconds },
    /// `lost` was lost while working on `task`: the work so far is void, the others wait again.
    Interrupted { task: TaskId, t: Seconds, lost: AgentId },
    /// `agent` waited τ at `task` and left it; it is free.
    Abandoned { agent: AgentId, task: TaskId, t: Seconds },
    /// `task` was fully committed and can take a commitment again (abandonment or loss).
    Reopened { task: TaskId, t: Seconds },
    /// `agent` reached the depot; it is done.
    Home { agent: AgentId, t: Seconds },
    /// `agent` is out of the mission.
    Lost { agent: AgentId, t: Seconds },
    /// `agent`, lost before, is back: free to decide.
    Rejoined { agent: AgentId, t: Seconds },
}

impl SimEvent {
    /// When it happened (mission time).
    pub fn t(&self) -> Seconds {
        match *self {
            SimEvent::Dispatched { t, .. }
            | SimEvent::Waiting { t, .. }
            | SimEvent::Started { t, .. }
            | SimEvent::Finished { t, .. }
            | SimEvent::Interrupted { t, .. }
            | SimEvent::Abandoned { t, .. }
            | SimEvent::Reopened { t, .. }
            | SimEvent::Home { t, .. }
            | SimEvent::Lost { t, .. }
            | SimEvent::Rejoined { t, .. } => t,
        }
    }
}

#[derive(Debug, Clone, Default)]
pub struct TaskState {
    /// Agents committed to the task, in commitment order (g_k = `committed.len()`).
    pub committed: Vec<AgentId>,
    /// Committed agents already at the task, in arrival order, with their arrival time.
    pub arrived: Vec<(AgentId, Seconds)>,
    /// The latest arrival time among the committed agents (planned for those en route).
    pub latest_arrival: Seconds,
    pub start: Option<Seconds>,
    pub finish: Option<Seconds>,
    /// How often a lost member interrupted the work; also voids the interrupted run's finish.
    pub interruptions: u32,
}

impl TaskState {
    pub fn committed_count(&self) -> usize {
        self.committed.len()
    }
}

/// Why a run did not succeed.
#[derive(Debug, Clone, PartialEq)]
pub enum Failure {
    /// Agents wait at tasks that can never start and nobody can become free.
    Deadlock { waiting_tasks: Vec<TaskId> },
    /// Mission time passed the time-out, or the run handled more than
    /// [`Problem::max_events`] events (`events`).
    Timeout { at: Seconds, events: usize },
    /// Every agent went home, these tasks were never finished.
    Unfinished { tasks: Vec<TaskId> },
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ids = |v: &[TaskId]| v.iter().map(|t| t.0.to_string()).collect::<Vec<_>>().join(", ");
        match self {
            Failure::Deadlock { waiting_tasks } => {
                write!(f, "deadlock: agents wait forever at task indices [{}]", ids(waiting_tasks))
            }
            // Exponent form for the absurd times a crawling speed gives.
            Failure::Timeout { at, events } if at.abs() >= 1e15 => {
                write!(f, "time-out: mission still running at t = {at:.3e} s after {events} events")
            }
            Failure::Timeout { at, events } => {
                write!(f, "time-out: mission still running at t = {at:.3} s after {events} events")
            }
            Failure::Unfinished { tasks } => {
                write!(f, "every agent went home leaving task indices [{}] unfinished", ids(tasks))
            }
        }
    }
}

/// A policy's choice the rules do not allow.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("agent {0} is not the one whose turn it is to decide")]
    NotItsTurn(usize),
    #[error("task index {0} is not open (started, finished or fully committed)")]
    NotOpen(usize),
    #[error("task index {0} does not exist")]
    NoSuchTask(usize),
}

/// Per-task outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskRecord {
    pub start: Option<Seconds>,
    pub finish: Option<Seconds>,
    /// The coalition that did it, in arrival order.
    pub members: Vec<AgentId>,
}

/// The result of a run.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub failure: Option<Failure>,
    /// Last arrival home (on failure: the time the run stopped).
    pub makespan: Seconds,
    /// Mean over agent visits of start − arrival; an abandoned visit counts τ. An interrupted
    /// task's members begin a new visit at the interruption.
    pub average_waiting_time: Seconds,
    pub total_travel_distance: Metres,
    pub routes: Vec<Vec<TaskId>>,
    pub tasks: Vec<TaskRecord>,
    pub decisions: usize,
    pub abandonments: usize,
    /// Tasks whose work a lost member interrupted (each time counts).
    pub interruptions: usize,
}

impl Outcome {
    pub fn success(&self) -> bool {
        self.failure.is_none()
    }

    /// What planners minimise: the makespan, infinite on failure.
    pub fn cost(&self) -> f64 {
        if self.success() {
            self.makespan
        } else {
            f64::INFINITY
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum EventKind {
    Arrive(AgentId),
    /// Task ends; valid only if its work was not interrupted since (`TaskState::interruptions`).
    Finish(TaskId, u32),
    /// Agent gives up waiting; valid only if it still waits since `since`.
    Abandon(AgentId, Seconds),
}

impl EventKind {
    /// At equal times arrivals come first (an arrival that completes a coalition beats an
    /// abandonment at the same instant), then finishes, then abandonments.
    fn rank(&self) -> u8 {
        match self {
            EventKind::Arrive(_) => 0,
            EventKind::Finish(..) => 1,
            EventKind::Abandon(..) => 2,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Event {
    time: Seconds,
    seq: u64,
    kind: EventKind,
}

impl Event {
    fn key(&self) -> (Seconds, u8, u64) {
        (self.time, self.kind.rank(), self.seq)
    }
}

impl PartialEq for Event {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Event {}
impl PartialOrd for Event {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Event {
    // Reversed: BinaryHeap is a max-heap and we want the earliest event.
    fn cmp(&self, other: &Self) -> Ordering {
        let (a, b) = (self.key(), other.key());
        b.0.total_cmp(&a.0).then(b.1.cmp(&a.1)).then(b.2.cmp(&a.2))
    }
}

/// A free agent waiting for its turn, with the group it was freed with (for leader-follower).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Turn {
    pub agent: AgentId,
    pub group: u64,
}

#[derive(Debug, Clone)]
pub struct Sim<'p> {
    problem: &'p Problem,
    mode: Mode,
    now: Seconds,
    agents: Vec<Agent>,
    tasks: Vec<TaskState>,
    events: BinaryHeap<Event>,
    turns: VecDeque<Turn>,
    seq: u64,
    groups: u64,
    open: usize,
    finished: usize,
    home: usize,
    makespan: Seconds,
    total_wait: Seconds,
    visits: usize,
    decisions: usize,
    abandonments: usize,
    interruptions: usize,
    /// Events handled offline, bounded by [`Problem::max_events`].
    handled: usize,
    failure: Option<Failure>,
    /// Arrivals come from outside (see the module doc).
    live: bool,
    /// Events not yet returned; recorded in live mode only.
    log: Vec<SimEvent>,
}

impl<'p> Sim<'p> {
    /// Every agent free at the depot at t = 0, deciding in index order.
    pub fn new(problem: &'p Problem, mode: Mode) -> Sim<'p> {
        let agents = (0..problem.agents)
            .map(|_| Agent { node: 0, state: AgentState::Free, task: None, route: Vec::new(), travelled: 0.0 })
            .collect();
        let turns = (0..problem.agents).map(|a| Turn { agent: AgentId(a), group: 0 }).collect();
        Sim {
            problem,
            mode,
            now: 0.0,
            agents,
            tasks: vec![TaskState::default(); problem.tasks.len()],
            events: BinaryHeap::new(),
            turns,
            seq: 0,
            groups: 1,
            open: problem.tasks.len(),
            finished: 0,
            home: 0,
            makespan: 0.0,
            total_wait: 0.0,
            visits: 0,
            decisions: 0,
            abandonments: 0,
            interruptions: 0,
            handled: 0,
            failure: None,
            live: false,
            log: Vec::new(),
        }
    }

    /// A live simulation: every agent free at the depot at mission time 0, arrivals reported
    /// by the caller.
    pub fn live(problem: &'p Problem, mode: Mode) -> Sim<'p> {
        Sim { live: true, ..Sim::new(problem, mode) }
    }

    /// The free agent whose turn it is now, in live mode (time does not move). Agents with no
    /// open task are sent home on the way, as in [`Sim::next_decision`].
    pub fn next_turn(&mut self) -> Option<AgentId> {
        while let Some(turn) = self.turns.front().copied() {
            if self.open > 0 {
                return Some(turn.agent);
            }
            self.turns.pop_front();
            self.dispatch(turn.agent, Choice::Depot);
        }
        None
    }

    /// Live mode: moves the clock towards `to`, firing the task ends and abandonments due by
    /// then one at a time. As offline, it stops at the first event that frees an agent, so that
    /// those agents decide before anything later happens: decide their turns, then call it again.
    /// Returns the events since the last call that returned events.
    pub fn advance(&mut self, to: Seconds) -> Vec<SimEvent> {
        self.fire(to, true);
        if self.failure.is_none() && self.turns.is_empty() {
            self.failure = self.stuck();
        }
        self.take_events()
    }

    /// The events recorded since the last call that returned events, in order (live mode; an
    /// offline simulation records none). [`Sim::next_turn`] may send agents home on the way:
    /// their `Dispatched` events come with the next call.
    pub fn take_events(&mut self) -> Vec<SimEvent> {
        std::mem::take(&mut self.log)
    }

    /// Records an event in live mode; `event` is not even built offline.
    #[inline]
    fn emit(&mut self, event: impl FnOnce(&Self) -> SimEvent) {
        if self.live {
            let event = event(self);
            self.log.push(event);
        }
    }

    /// Fires the events before `to` (and at `to` when `inclusive`) until one frees an agent;
    /// the clock reaches `to` once none is left due.
    fn fire(&mut self, to: Seconds, inclusive: bool) {
        while self.turns.is_empty() {
            let Some(event) = self.events.peek().copied() else { break };
            if event.time > to || (!inclusive && event.time == to) {
                break;
            }
            self.events.pop();
            self.now = self.now.max(event.time);
            self.handle(event.kind);
        }
        if self.turns.is_empty() {
            self.now = self.now.max(to);
        }
    }

    /// Live mode: the time of the next task end or abandonment, if any.
    pub fn next_event_time(&self) -> Option<Seconds> {
        self.events.peek().map(|e| e.time)
    }

    /// Live mode: `agent` reached its node at `at` (≥ the current time). As offline, the
    /// arrival comes before the task ends and abandonments due at the same instant; those fire
    /// with the next [`Sim::advance`]. Returns the events since the last call that returned events.
    pub fn arrived(&mut self, agent: AgentId, at: Seconds) -> Vec<SimEvent> {
        if matches!(self.agents[agent.0].state, AgentState::Travelling { .. }) {
            self.fire(at, false);
            self.arrive(agent);
        }
        self.take_events()
    }

    /// Live mode: a better estimate of when a travelling agent arrives.
    pub fn update_eta(&mut self, agent: AgentId, arrive: Seconds) {
        if let AgentState::Travelling { .. } = self.agents[agent.0].state {
            self.agents[agent.0].state = AgentState::Travelling { arrive };
            if let Some(k) = self.agents[agent.0].task {
                self.refresh_latest_arrival(k);
            }
        }
    }

    /// Takes `agent` out of the mission: its commitment is released (the task may reopen), and
    /// a task it was working on is interrupted (rule 4): the task leaves its route. Returns the
    /// events since the last call that returned events.
    pub fn lose(&mut self, agent: AgentId) -> Vec<SimEvent> {
        let state = self.agents[agent.0].state;
        if matches!(state, AgentState::Home | AgentState::Lost) {
            return self.take_events();
        }
        let now = self.now;
        self.emit(|_| SimEvent::Lost { agent, t: now });
        self.turns.retain(|t| t.agent != agent);
        if let Some(k) = self.agents[agent.0].task {
            if let AgentState::Working { .. } = state {
                self.interrupt(k, agent);
            } else {
                self.release(agent, k);
            }
            self.agents[agent.0].route.pop();
        }
        let a = &mut self.agents[agent.0];
        a.task = None;
        a.state = AgentState::Lost;
        self.home += 1;
        if self.turns.is_empty() {
            self.failure = self.failure.take().or_else(|| self.stuck());
        }
        self.take_events()
    }

    /// Live mode: lost `agent` is back in the mission (heard again and controllable): free
    /// where it was last (its node), or at the depot with `at_depot` (it took off again from
    /// home), deciding next. A failure that its loss alone made (the tasks left could not be
    /// done) no longer holds. Returns the events since the last call that returned events.
    pub fn rejoin(&mut self, agent: AgentId, at_depot: bool) -> Vec<SimEvent> {
        if self.agents[agent.0].state != AgentState::Lost {
            return self.take_events();
        }
        let now = self.now;
        self.emit(|_| SimEvent::Rejoined { agent, t: now });
        self.agents[agent.0].state = AgentState::Free;
        if at_depot {
            self.agents[agent.0].node = 0;
        }
        self.home -= 1;
        if matches!(self.failure, Some(Failure::Deadlock { .. } | Failure::Unfinished { .. })) {
            self.failure = None;
        }
        let group = self.groups;
        self.groups += 1;
        self.turns.push_back(Turn { agent, group });
        self.take_events()
    }

    /// `lost` dropped out of running task `k`: the work so far is void (its finish goes stale),
    /// the task reopens, and the other members wait again from now, each a new visit with a
    /// fresh abandonment timer. The restart begins when the coalition is full again.
    fn interrupt(&mut self, k: TaskId, lost: AgentId) {
        let now = self.now;
        let task = &mut self.tasks[k.0];
        task.start = None;
        task.interruptions += 1;
        self.interruptions += 1;
        self.emit(|_| SimEvent::Interrupted { task: k, t: now, lost });
        for i in 0..self.tasks[k.0].arrived.len() {
            let (member, arrived) = &mut self.tasks[k.0].arrived[i];
            *arrived = now;
            let member = *member;
            if member != lost {
                self.agents[member.0].state = AgentState::Waiting { since: now };
                if let Some(tau) = self.problem.max_wait {
                    self.push(now + tau, EventKind::Abandon(member, now));
                }
            }
        }
        self.release(lost, k);
    }

    /// An ordinary (predicting) simulation from this live state: travelling agents arrive at
    /// their estimated times (never before now).
    pub fn predict(&self) -> Sim<'p> {
        let mut sim = Sim { live: false, log: Vec::new(), ..self.clone() };
        for a in 0..sim.agents.len() {
            if let AgentState::Travelling { arrive } = sim.agents[a].state {
                sim.push(arrive.max(sim.now), EventKind::Arrive(AgentId(a)));
            }
        }
        sim
    }

    pub fn problem(&self) -> &'p Problem {
        self.problem
    }
    pub fn mode(&self) -> Mode {
        self.mode
    }
    pub fn now(&self) -> Seconds {
        self.now
    }
    pub fn agents(&self) -> &[Agent] {
        &self.agents
    }
    pub fn tasks(&self) -> &[TaskState] {
        &self.tasks
    }
    /// Free agents still to decide, in order; the first one decides next.
    pub fn turns(&self) -> &VecDeque<Turn> {
        &self.turns
    }
    /// Number of open tasks.
    pub fn open_count(&self) -> usize {
        self.open
    }
    pub fn decisions(&self) -> usize {
        self.decisions
    }

    /// Not started and fewer than c_k agents committed: a free agent may pick it.
    #[inline]
    pub fn is_open(&self, k: TaskId) -> bool {
        let t = &self.tasks[k.0];
        t.start.is_none() && t.committed.len() < self.problem.tasks[k.0].requirement
    }

    /// Advances time until an agent must decide and returns it, or `None` once the run is over
    /// (see [`Sim::outcome`]). Agents with no open task are sent home on the way.
    pub fn next_decision(&mut self) -> Option<AgentId> {
        loop {
            if self.failure.is_some() {
                return None;
            }
            if let Some(turn) = self.turns.front().copied() {
                if self.open > 0 {
                    return Some(turn.agent);
                }
                // Nothing is open: home, without a decision.
                self.turns.pop_front();
                self.dispatch(turn.agent, Choice::Depot);
                continue;
            }
            let Some(event) = self.events.pop() else {
                self.failure = self.stuck();
                return None;
            };
            if self.is_stale(&event.kind) {
                continue;
            }
            self.handled += 1;
            if event.time > self.problem.timeout || self.handled > self.problem.max_events {
                self.failure = Some(Failure::Timeout { at: event.time, events: self.handled - 1 });
                return None;
            }
            self.now = event.time;
            self.handle(event.kind);
        }
    }

    /// An abandonment is void once its agent no longer waits there (the task started); a
    /// finish once a lost member interrupted that run of the work.
    fn is_stale(&self, kind: &EventKind) -> bool {
        match *kind {
            EventKind::Arrive(_) => false,
            EventKind::Finish(k, run) => self.tasks[k.0].interruptions != run,
            EventKind::Abandon(a, since) => self.agents[a.0].state != (AgentState::Waiting { since }),
        }
    }

    /// Events still due that are not void.
    fn pending(&self) -> bool {
        self.events.iter().any(|e| !self.is_stale(&e.kind))
    }

    fn handle(&mut self, kind: EventKind) {
        if self.is_stale(&kind) {
            return;
        }
        match kind {
            EventKind::Arrive(a) => self.arrive(a),
            EventKind::Finish(k, _) => self.finish(k),
            EventKind::Abandon(a, since) => self.abandon(a, since),
        }
    }

    /// Records the choice of the agent whose turn it is (and, in leader-follower mode, sends its
    /// followers along). Returns the events since the last call that returned events (live mode).
    pub fn apply(&mut self, agent: AgentId, choice: Choice) -> Result<Vec<SimEvent>, SimError> {
        let Some(&turn) = self.turns.front() else { return Err(SimError::NotItsTurn(agent.0)) };
        if turn.agent != agent {
            return Err(SimError::NotItsTurn(agent.0));
        }
        if let Choice::Task(k) = choice {
            if k.0 >= self.tasks.len() {
                return Err(SimError::NoSuchTask(k.0));
            }
            if !self.is_open(k) {
                return Err(SimError::NotOpen(k.0));
            }
        }
        self.turns.pop_front();
        self.decisions += 1;
        self.dispatch(agent, choice);
        if let (Mode::LeaderFollower, Choice::Task(k)) = (self.mode, choice) {
            while self.is_open(k) {
                match self.turns.front() {
                    Some(next) if next.group == turn.group => {
                        let follower = next.agent;
                        self.turns.pop_front();
                        self.dispatch(follower, choice);
                    }
                    _ => break,
                }
            }
        }
        Ok(self.take_events())
    }

    /// Runs to the end with `policy` deciding every turn.
    pub fn run(mut self, policy: &mut dyn Policy) -> Result<Outcome, SimError> {
        while let Some(agent) = self.next_decision() {
            let choice = policy.decide(&self, agent);
            self.apply(agent, choice)?;
        }
        Ok(self.outcome())
    }

    /// Nothing more will happen: failed, or every agent home (or lost) with nothing pending
    /// (void abandonments and finishes do not count).
    pub fn is_over(&self) -> bool {
        self.failure.is_some() || (self.turns.is_empty() && self.home == self.agents.len() && !self.pending())
    }

    /// The result so far; final once [`Sim::next_decision`] has returned `None`.
    pub fn outcome(&self) -> Outcome {
        let failure = self.failure.clone();
        let makespan = if failure.is_some() { self.now } else { self.makespan };
        Outcome {
            failure,
            makespan,
            average_waiting_time: if self.visits == 0 { 0.0 } else { self.total_wait / self.visits as f64 },
            total_travel_distance: self.agents.iter().map(|a| a.travelled).sum(),
            routes: self.agents.iter().map(|a| a.route.clone()).collect(),
            tasks: self
                .tasks
                .iter()
                .map(|t| TaskRecord {
                    start: t.start,
                    finish: t.finish,
                    members: if t.start.is_some() { t.arrived.iter().map(|&(a, _)| a).collect() } else { Vec::new() },
                })
                .collect(),
            decisions: self.decisions,
            abandonments: self.abandonments,
            interruptions: self.interruptions,
        }
    }

    fn push(&mut self, time: Seconds, kind: EventKind) {
        self.seq += 1;
        self.events.push(Event { time, seq: self.seq, kind });
    }

    fn dispatch(&mut self, a: AgentId, choice: Choice) {
        let from = self.agents[a.0].node;
        let to = choice.node();
        let arrive = self.now + self.problem.travel(from, to);
        let agent = &mut self.agents[a.0];
        agent.travelled += self.problem.travel(from, to) * self.problem.speed;
        agent.node = to;
        agent.state = AgentState::Travelling { arrive };
        let now = self.now;
        self.emit(|_| SimEvent::Dispatched { agent: a, to: choice, t: now });
        let agent = &mut self.agents[a.0];
        if let Choice::Task(k) = choice {
            agent.task = Some(k);
            agent.route.push(k);
            let task = &mut self.tasks[k.0];
            task.committed.push(a);
            task.latest_arrival = if task.committed.len() == 1 { arrive } else { task.latest_arrival.max(arrive) };
            if task.committed.len() == self.problem.tasks[k.0].requirement {
                self.open -= 1;
            }
        }
        if !self.live {
            self.push(arrive, EventKind::Arrive(a));
        }
    }

    fn arrive(&mut self, a: AgentId) {
        let now = self.now;
        let Some(k) = self.agents[a.0].task else {
            self.agents[a.0].state = AgentState::Home;
            self.home += 1;
            self.makespan = self.makespan.max(now);
            self.emit(|_| SimEvent::Home { agent: a, t: now });
            return;
        };
        let task = &mut self.tasks[k.0];
        // Arrival order, ties by agent index.
        let at = task.arrived.iter().rposition(|&(m, t)| t < now || m < a).map_or(0, |i| i + 1);
        task.arrived.insert(at, (a, now));
        let spec = &self.problem.tasks[k.0];
        if task.arrived.len() < spec.requirement {
            self.agents[a.0].state = AgentState::Waiting { since: now };
            if let Some(tau) = self.problem.max_wait {
                self.push(now + tau, EventKind::Abandon(a, now));
            }
            self.emit(|_| SimEvent::Waiting { agent: a, task: k, t: now });
            return;
        }
        task.start = Some(now);
        let until = now + spec.duration;
        for &(member, arrived) in &task.arrived {
            self.total_wait += now - arrived;
            self.visits += 1;
            self.agents[member.0].state = AgentState::Working { until };
        }
        let run = task.interruptions;
        self.push(until, EventKind::Finish(k, run));
        self.emit(|s| SimEvent::Started {
            task: k,
            t: now,
            members: s.tasks[k.0].arrived.iter().map(|&(m, _)| m).collect(),
        });
    }

    fn finish(&mut self, k: TaskId) {
        let group = self.groups;
        self.groups += 1;
        let task = &mut self.tasks[k.0];
        task.finish = Some(self.now);
        self.finished += 1;
        let now = self.now;
        self.emit(|_| SimEvent::Finished { task: k, t: now });
        // A lost member interrupts the work (`Sim::lose`), so every member is here.
        for &(member, _) in &self.tasks[k.0].arrived {
            let agent = &mut self.agents[member.0];
            agent.state = AgentState::Free;
            agent.task = None;
            self.turns.push_back(Turn { agent: member, group });
        }
    }

    fn abandon(&mut self, a: AgentId, since: Seconds) {
        let k = self.agents[a.0].task.take().expect("a waiting agent has a task");
        let now = self.now;
        self.emit(|_| SimEvent::Abandoned { agent: a, task: k, t: now });
        self.release(a, k);
        let agent = &mut self.agents[a.0];
        agent.route.pop();
        agent.state = AgentState::Free;
        self.total_wait += self.now - since;
        self.visits += 1;
        self.abandonments += 1;
        let group = self.groups;
        self.groups += 1;
        self.turns.push_back(Turn { agent: a, group });
    }

    /// Withdraws `a`'s commitment to `k`, which has not started (or was just interrupted).
    fn release(&mut self, a: AgentId, k: TaskId) {
        let requirement = self.problem.tasks[k.0].requirement;
        let task = &mut self.tasks[k.0];
        if task.committed.len() == requirement {
            self.open += 1;
            let now = self.now;
            self.emit(|_| SimEvent::Reopened { task: k, t: now });
        }
        let task = &mut self.tasks[k.0];
        task.committed.retain(|&m| m != a);
        task.arrived.retain(|&(m, _)| m != a);
        self.refresh_latest_arrival(k);
    }

    fn refresh_latest_arrival(&mut self, k: TaskId) {
        let agents = &self.agents;
        let task = &mut self.tasks[k.0];
        let arrived = task.arrived.iter().map(|&(_, t)| t);
        let en_route = task.committed.iter().filter_map(|&m| match agents[m.0].state {
            AgentState::Travelling { arrive } => Some(arrive),
            _ => None,
        });
        task.latest_arrival = arrived.chain(en_route).fold(f64::NEG_INFINITY, f64::max);
    }

    /// Once nothing more can happen: the failure, if the run did not end cleanly.
    fn stuck(&self) -> Option<Failure> {
        let travelling = || self.agents.iter().any(|a| matches!(a.state, AgentState::Travelling { .. }));
        if !self.turns.is_empty() || self.pending() || (self.live && travelling()) {
            return None;
        }
        if self.home < self.agents.len() {
            let mut waiting: Vec<TaskId> = self.agents.iter().filter_map(|a| a.task).collect();
            waiting.sort();
            waiting.dedup();
            return Some(Failure::Deadlock { waiting_tasks: waiting });
        }
        if self.finished < self.tasks.len() {
            let tasks = (0..self.tasks.len()).map(TaskId).filter(|&k| self.tasks[k.0].finish.is_none()).collect();
            return Some(Failure::Unfinished { tasks });
        }
        None
    }
}

#[cfg(test)]
mod tests {
    //! Each rule on a small instance whose answer is worked out by hand (speed 1 m/s, so
    //! distances are seconds).
    use super::*;
    use crate::TaskSpec;
    use swarm_geo::Enu;

    fn task(x: f64, y: f64, requirement: usize, duration: f64) -> TaskSpec {
        TaskSpec { pos: Enu::ground(x, y), requirement, duration }
    }

    fn problem(agents: usize, tasks: Vec<TaskSpec>, max_wait: Option<f64>) -> Problem {
        Problem::new(Enu::ground(0.0, 0.0), tasks, agents, 1.0, max_wait)
    }

    /// Plays a fixed list of (agent, choice) turns and checks each turn goes to that agent.
    struct Script {
        turns: Vec<(usize, Choice)>,
        next: usize,
        seen: Vec<(usize, Seconds, Vec<usize>)>,
    }

    impl Script {
        fn new(turns: Vec<(usize, Choice)>) -> Script {
            Script { turns, next: 0, seen: Vec::new() }
        }
    }

    impl Policy for Script {
        fn decide(&mut self, sim: &Sim<'_>, agent: AgentId) -> Choice {
            let (expected, choice) = self.turns[self.next];
            assert_eq!(agent.0, expected, "turn {} went to the wrong agent", self.next);
            let g = sim.tasks().iter().map(|t| t.committed_count()).collect();
            self.seen.push((agent.0, sim.now(), g));
            self.next += 1;
            choice
        }
    }

    const A: Choice = Choice::Task(TaskId(0));
    const B: Choice = Choice::Task(TaskId(1));
    const C: Choice = Choice::Task(TaskId(2));

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-9, "{a} != {b}");
    }

    #[test]
    fn coalition_of_three_arriving_at_different_times() {
        // A needs 3 at (10, 0) for 5 s; B at (0, 2) and C at (0, 4) need 1 (2 s and 0 s).
        let p = problem(3, vec![task(10.0, 0.0, 3, 5.0), task(0.0, 2.0, 1, 2.0), task(0.0, 4.0, 1, 0.0)], None);
        let mut script = Script::new(vec![(0, A), (1, B), (2, C), (1, A), (2, A)]);
        let out = Sim::new(&p, Mode::Independent).run(&mut script).unwrap();
        assert!(out.success(), "{:?}", out.failure);
        // B ends at 4 (2 + 2); C starts and ends at 4. B's finish was scheduled first.
        assert_eq!(script.seen[3], (1, 4.0, vec![1, 1, 1]));
        // Agent 2 sees agent 1's commitment to A: g_A = 2.
        assert_eq!(script.seen[4], (2, 4.0, vec![2, 1, 1]));
        let a1 = 4.0 + 104f64.sqrt(); // (0, 2) → (10, 0)
        let a2 = 4.0 + 116f64.sqrt(); // (0, 4) → (10, 0)
        close(out.tasks[0].start.unwrap(), a2);
        close(out.tasks[0].finish.unwrap(), a2 + 5.0);
        assert_eq!(out.tasks[0].members, vec![AgentId(0), AgentId(1), AgentId(2)]);
        // After A everyone goes home (no task open): 10 s.
        close(out.makespan, a2 + 5.0 + 10.0);
        // Visits: A ×3 (waits a2 − 10, a2 − a1, 0), B and C (0).
        close(out.average_waiting_time, ((a2 - 10.0) + (a2 - a1)) / 5.0);
        close(out.total_travel_distance, 20.0 + (2.0 + 104f64.sqrt() + 10.0) + (4.0 + 116f64.sqrt() + 10.0));
        assert_eq!(out.routes, vec![vec![TaskId(0)], vec![TaskId(1), TaskId(0)], vec![TaskId(2), TaskId(0)]]);
        assert_eq!(out.decisions, 5);
    }

    #[test]
    fn waiting_agent_abandons_after_max_wait() {
        // A needs 2 at (5, 0); B needs 1 at (0, 10). τ = 3.
        let p = problem(2, vec![task(5.0, 0.0, 2, 1.0), task(0.0, 10.0, 1, 0.0)], Some(3.0));
        // Agent 0 waits at A from 5, leaves at 8 and goes home (13). Agent 1 finishes B at 10,
        // tries A (arrives 10 + √125), leaves τ later and goes home.
        let mut script = Script::new(vec![(0, A), (1, B), (0, Choice::Depot), (1, A), (1, Choice::Depot)]);
        let out = Sim::new(&p, Mode::Independent).run(&mut script).unwrap();
        assert_eq!(script.seen[2].1, 8.0);
        let leave = 10.0 + 125f64.sqrt() + 3.0;
        close(script.seen[4].1, leave);
        assert_eq!(out.failure, Some(Failure::Unfinished { tasks: vec![TaskId(0)] }));
        assert_eq!(out.abandonments, 2);
        // Visits: two abandoned (τ each) and B (0).
        close(out.average_waiting_time, 2.0);
        close(out.makespan, leave + 5.0);
        // An abandoned task leaves the route.
        assert_eq!(out.routes, vec![vec![], vec![TaskId(1)]]);
    }

    #[test]
    fn arrival_at_the_moment_of_abandonment_starts_the_task() {
        // Agent 0 waits at A (5, 0) from 5 with τ = 5; agent 1 reaches A via B (−2.5, 0) at
        // exactly 2.5 + 7.5 = 10: the arrival comes first, the task starts, nobody leaves.
        let p = problem(2, vec![task(5.0, 0.0, 2, 1.0), task(-2.5, 0.0, 1, 0.0)], Some(5.0));
        let mut script = Script::new(vec![(0, A), (1, B), (1, A)]);
        let out = Sim::new(&p, Mode::Independent).run(&mut script).unwrap();
        assert!(out.success());
        assert_eq!(out.abandonments, 0);
        assert_eq!(out.tasks[0].start, Some(10.0));
        close(out.makespan, 16.0);
    }

    #[test]
    fn coalitions_waiting_on_each_other_deadlock() {
        let p = problem(2, vec![task(1.0, 0.0, 2, 1.0), task(0.0, 1.0, 2, 1.0)], None);
        let mut script = Script::new(vec![(0, A), (1, B)]);
        let out = Sim::new(&p, Mode::Independent).run(&mut script).unwrap();
        assert_eq!(out.failure, Some(Failure::Deadlock { waiting_tasks: vec![TaskId(0), TaskId(1)] }));
        assert!(out.cost().is_infinite());
    }

    #[test]
    fn time_out_ends_a_run_that_cannot_finish() {
        // With τ the two agents keep leaving and retrying forever: only the time-out ends it.
        let p = problem(2, vec![task(1.0, 0.0, 2, 1.0), task(0.0, 1.0, 2, 1.0)], Some(1.0)).with_timeout(50.0);
        struct Stubborn;
        impl Policy for Stubborn {
            fn decide(&mut self, _: &Sim<'_>, agent: AgentId) -> Choice {
                Choice::Task(TaskId(agent.0))
            }
        }
        let out = Sim::new(&p, Mode::Independent).run(&mut Stubborn).unwrap();
        assert!(matches!(out.failure, Some(Failure::Timeout { at, .. }) if at > 50.0));
    }

    #[test]
    fn empty_mission_and_depot_only() {
        let p = problem(3, vec![], None);
        let out = Sim::new(&p, Mode::Independent).run(&mut Script::new(vec![])).unwrap();
        assert!(out.success());
        assert_eq!((out.makespan, out.decisions), (0.0, 0));
        // Choosing the depot at t = 0 lands at once; the task is left undone.
        let p = problem(1, vec![task(3.0, 4.0, 1, 1.0)], None);
        let out = Sim::new(&p, Mode::Independent).run(&mut Script::new(vec![(0, Choice::Depot)])).unwrap();
        assert_eq!(out.failure, Some(Failure::Unfinished { tasks: vec![TaskId(0)] }));
        assert_eq!(out.makespan, 0.0);
    }

    #[test]
    fn zero_duration_task_frees_its_agent_at_once() {
        // A at the depot with w = 0: done at t = 0, and the agent decides again at t = 0.
        let p = problem(1, vec![task(0.0, 0.0, 1, 0.0), task(3.0, 4.0, 1, 2.0)], None);
        let mut script = Script::new(vec![(0, A), (0, B)]);
        let out = Sim::new(&p, Mode::Independent).run(&mut script).unwrap();
        assert_eq!(script.seen[1].1, 0.0);
        assert_eq!((out.tasks[0].start, out.tasks[0].finish), (Some(0.0), Some(0.0)));
        close(out.makespan, 5.0 + 2.0 + 5.0);
    }

    #[test]
    fn simultaneous_arrivals_are_ordered_by_agent_index() {
        // Agent 2 commits to A (3, 0) at t = 0 before agent 1, which first does Z at the depot
        // (w = 0) and then commits at t = 0 too: both arrive at t = 3. A's coalition is in arrival
        // order with ties by index (1, 2), and after A agent 1 decides first (and takes D).
        let p = problem(3, vec![task(3.0, 0.0, 2, 1.0), task(0.0, 0.0, 1, 0.0), task(0.0, 9.0, 1, 1.0)], None);
        let z = Choice::Task(TaskId(1));
        let d = Choice::Task(TaskId(2));
        let mut script = Script::new(vec![(0, Choice::Depot), (1, z), (2, A), (1, A), (1, d)]);
        let out = Sim::new(&p, Mode::Independent).run(&mut script).unwrap();
        assert!(out.success());
        assert_eq!(out.tasks[0].members, vec![AgentId(1), AgentId(2)]);
        assert_eq!(script.next, 5);
    }

    #[test]
    fn members_decide_in_arrival_order_before_index_order() {
        // Agent 2 reaches A at 3; agent 1 goes via B (0, 1) and reaches A at 1 + √10. After A,
        // agent 2 (arrived first) decides first and takes D; agent 1 then has nothing open.
        let p = problem(
            3,
            vec![task(3.0, 0.0, 2, 1.0), task(0.0, 1.0, 1, 0.0), task(0.0, 7.0, 1, 0.0), task(0.0, 9.0, 1, 1.0)],
            None,
        );
        let d = Choice::Task(TaskId(3));
        let mut script = Script::new(vec![(0, C), (1, B), (2, A), (1, A), (2, d)]);
        let out = Sim::new(&p, Mode::Independent).run(&mut script).unwrap();
        assert!(out.success());
        assert_eq!(out.tasks[0].members, vec![AgentId(2), AgentId(1)]);
        assert_eq!(script.next, 5);
    }

    #[test]
    fn leader_follower_sends_the_next_agents_along() {
        // A needs 3: the leader (agent 0) takes agents 1 and 2 with it; agent 3 decides next.
        let p = problem(4, vec![task(1.0, 0.0, 3, 1.0), task(0.0, 1.0, 1, 1.0)], None);
        let mut script = Script::new(vec![(0, A), (3, B)]);
        let out = Sim::new(&p, Mode::LeaderFollower).run(&mut script).unwrap();
        assert!(out.success());
        assert_eq!(out.decisions, 2);
        assert_eq!(out.tasks[0].members, vec![AgentId(0), AgentId(1), AgentId(2)]);
        // When a coalition is already partly committed, fewer follow: c − g − 1.
        let p = problem(3, vec![task(1.0, 0.0, 2, 1.0), task(0.0, 1.0, 1, 1.0)], None);
        let mut script = Script::new(vec![(0, A), (2, B)]);
        let out = Sim::new(&p, Mode::LeaderFollower).run(&mut script).unwrap();
        assert_eq!(out.tasks[0].members, vec![AgentId(0), AgentId(1)]);
        assert_eq!(out.tasks[1].members, vec![AgentId(2)]);
    }

    #[test]
    fn choices_the_rules_forbid_are_errors() {
        let p = problem(2, vec![task(1.0, 0.0, 1, 1.0)], None);
        let mut sim = Sim::new(&p, Mode::Independent);
        let a = sim.next_decision().unwrap();
        assert_eq!(sim.apply(AgentId(1), A), Err(SimError::NotItsTurn(1)));
        assert_eq!(sim.apply(a, Choice::Task(TaskId(7))), Err(SimError::NoSuchTask(7)));
        sim.apply(a, A).unwrap();
        let b = sim.next_decision();
        // A is fully committed: nothing is open, so agent 1 was sent home without a turn.
        assert_eq!(b, None);
        assert!(sim.outcome().success());
    }

    #[test]
    fn a_lost_agent_releases_its_commitment() {
        // A needs 2 at (4, 0). Live: agents 0 and 1 commit; agent 1 is lost on the way, so A
        // reopens; agent 2 (back from B at (0, 3) at t = 3) takes its place.
        let p = problem(3, vec![task(4.0, 0.0, 2, 1.0), task(0.0, 3.0, 1, 0.0)], None);
        let mut sim = Sim::live(&p, Mode::Independent);
        for (agent, choice) in [(0, A), (1, A), (2, B)] {
            assert_eq!(sim.next_turn(), Some(AgentId(agent)));
            sim.apply(AgentId(agent), choice).unwrap();
        }
        assert!(!sim.is_open(TaskId(0)));
        sim.lose(AgentId(1));
        assert!(sim.is_open(TaskId(0)));
        assert_eq!(sim.agents()[1].state, AgentState::Lost);
        sim.arrived(AgentId(2), 3.0);
        sim.advance(3.0); // B (w = 0) ends
        assert_eq!(sim.next_turn(), Some(AgentId(2)));
        sim.apply(AgentId(2), A).unwrap();
        sim.arrived(AgentId(0), 4.0);
        sim.arrived(AgentId(2), 8.0); // 3 + 5
        assert_eq!(sim.tasks()[0].start, Some(8.0));
        sim.advance(9.0);
        // Both go home (nothing open) and land; then the mission is over.
        assert_eq!(sim.next_turn(), None);
        sim.arrived(AgentId(0), 13.0);
        sim.arrived(AgentId(2), 13.0);
        assert!(sim.is_over());
        let out = sim.outcome();
        assert!(out.success(), "{:?}", out.failure);
        assert_eq!(out.makespan, 13.0);
        assert_eq!(out.routes[1], vec![]);
    }

    #[test]
    fn a_lost_agent_that_rejoins_decides_again_and_staffs_the_task() {
        // A needs 2 at (4, 0); only agents 0 and 1. Agent 1 is lost on the way: A cannot be
        // staffed (deadlock). It rejoins at t = 2, decides again, takes A, and A is done.
        let p = problem(2, vec![task(4.0, 0.0, 2, 1.0)], None);
        let mut sim = Sim::live(&p, Mode::Independent);
        for agent in [0, 1] {
            assert_eq!(sim.next_turn(), Some(AgentId(agent)));
            sim.apply(AgentId(agent), A).unwrap();
        }
        sim.lose(AgentId(1));
        sim.arrived(AgentId(0), 4.0);
        sim.advance(4.0);
        assert!(sim.is_over(), "nobody can staff A: {:?}", sim.outcome().failure);
        assert_eq!(sim.rejoin(AgentId(1), false), vec![SimEvent::Rejoined { agent: AgentId(1), t: 4.0 }]);
        assert!(!sim.is_over());
        assert_eq!(sim.agents()[1].state, AgentState::Free);
        assert_eq!(sim.next_turn(), Some(AgentId(1)));
        sim.apply(AgentId(1), A).unwrap();
        sim.arrived(AgentId(1), 6.0);
        assert_eq!(sim.tasks()[0].start, Some(6.0));
        sim.advance(7.0);
        assert_eq!(sim.next_turn(), None); // home: nothing open
        sim.arrived(AgentId(0), 11.0);
        sim.arrived(AgentId(1), 11.0);
        assert!(sim.is_over());
        assert!(sim.outcome().success(), "{:?}", sim.outcome().failure);
        assert!(sim.rejoin(AgentId(0), false).is_empty(), "only a lost agent rejoins");
    }

    use SimEvent::*;

    #[test]
    fn a_member_lost_while_working_interrupts_the_task_and_a_replacement_restarts_it() {
        // A needs 2 at (4, 0) for 10 s; B at (0, 3) needs 1 for 5 s. Agents 0 and 1 start A at 4;
        // agent 1 is lost at 6: the work so far is void, agent 0 waits again from 6. Agent 2,
        // free after B at 8, flies 5 s to A: the work restarts at 13 and ends at 23, not 14.
        let p = problem(3, vec![task(4.0, 0.0, 2, 10.0), task(0.0, 3.0, 1, 5.0)], None);
        let mut sim = Sim::live(&p, Mode::Independent);
        for (agent, choice) in [(0, A), (1, A), (2, B)] {
            sim.apply(AgentId(agent), choice).unwrap();
        }
        assert_eq!(sim.arrived(AgentId(2), 3.0), vec![Started { task: TaskId(1), t: 3.0, members: vec![AgentId(2)] }]);
        assert_eq!(sim.arrived(AgentId(0), 4.0), vec![Waiting { agent: AgentId(0), task: TaskId(0), t: 4.0 }]);
        let started = sim.arrived(AgentId(1), 4.0);
        assert_eq!(started, vec![Started { task: TaskId(0), t: 4.0, members: vec![AgentId(0), AgentId(1)] }]);
        assert_eq!(sim.advance(6.0), vec![]);
        let lost = sim.lose(AgentId(1));
        assert_eq!(
            lost,
            vec![
                Lost { agent: AgentId(1), t: 6.0 },
                Interrupted { task: TaskId(0), t: 6.0, lost: AgentId(1) },
                Reopened { task: TaskId(0), t: 6.0 }
            ]
        );
        let a = &sim.tasks()[0];
        assert_eq!(
            (a.start, a.committed.clone(), a.arrived.clone()),
            (None, vec![AgentId(0)], vec![(AgentId(0), 6.0)])
        );
        assert!(sim.is_open(TaskId(0)));
        assert_eq!(sim.open_count(), 1);
        assert_eq!(sim.agents()[0].state, AgentState::Waiting { since: 6.0 });
        assert_eq!(sim.agents()[1].route, vec![], "the interrupted task leaves the lost agent's route");
        // What is predicted from here is what then happens.
        let predicted = sim.predict().run(&mut Script::new(vec![(2, A)])).unwrap();
        assert_eq!(sim.advance(8.0), vec![Finished { task: TaskId(1), t: 8.0 }]);
        assert_eq!(sim.next_turn(), Some(AgentId(2)));
        assert_eq!(sim.apply(AgentId(2), A).unwrap(), vec![Dispatched { agent: AgentId(2), to: A, t: 8.0 }]);
        assert_eq!(
            sim.arrived(AgentId(2), 13.0),
            vec![Started { task: TaskId(0), t: 13.0, members: vec![AgentId(0), AgentId(2)] }]
        );
        // The interrupted run's end (4 + 10) is void.
        assert_eq!(sim.advance(14.0), vec![]);
        assert_eq!(sim.tasks()[0].finish, None);
        assert_eq!(sim.advance(23.0), vec![Finished { task: TaskId(0), t: 23.0 }]);
        // Nothing is open: both go home (4 s) and land.
        assert_eq!(sim.next_turn(), None);
        assert_eq!(
            sim.take_events(),
            vec![
                Dispatched { agent: AgentId(0), to: Choice::Depot, t: 23.0 },
                Dispatched { agent: AgentId(2), to: Choice::Depot, t: 23.0 }
            ]
        );
        assert_eq!(sim.arrived(AgentId(0), 27.0), vec![Home { agent: AgentId(0), t: 27.0 }]);
        assert_eq!(sim.arrived(AgentId(2), 27.0), vec![Home { agent: AgentId(2), t: 27.0 }]);
        assert!(sim.is_over());
        let out = sim.outcome();
        assert!(out.success(), "{:?}", out.failure);
        assert_eq!((out.makespan, out.interruptions), (27.0, 1));
        assert_eq!((out.tasks[0].start, out.tasks[0].finish), (Some(13.0), Some(23.0)));
        assert_eq!(out.tasks[0].members, vec![AgentId(0), AgentId(2)]);
        assert_eq!(out.routes, vec![vec![TaskId(0)], vec![], vec![TaskId(1), TaskId(0)]]);
        // Visits: B (0), A's first run (0, 0), A again: agent 0 waits 6 → 13, agent 2 none.
        close(out.average_waiting_time, 7.0 / 5.0);
        assert_eq!((predicted.makespan, predicted.tasks.clone()), (out.makespan, out.tasks.clone()));
        let report = crate::report::Report::new(
            &out,
            &["a".into(), "b".into()],
            crate::report::RunInfo { policy: "script".into(), mode: "ia".into(), seed: 0, plan_time_ms: 0.0 },
        );
        assert_eq!((report.tasks[0].members.clone(), report.interruptions), (vec![0, 2], 1));
    }

    #[test]
    fn losing_the_last_member_at_work_leaves_nobody_waiting() {
        // A (2, 0) needs 1 for 10 s, B (0, 1) 1 for 0 s. Agent 1 does B and goes home (nothing is
        // open: A is staffed); agent 0 starts A at 2 and is lost at 5. A is open with nobody
        // committed, everyone is home or lost: the task is unfinished, and the void end at 12
        // keeps nothing pending.
        let p = problem(2, vec![task(2.0, 0.0, 1, 10.0), task(0.0, 1.0, 1, 0.0)], None);
        let mut sim = Sim::live(&p, Mode::Independent);
        sim.apply(AgentId(0), A).unwrap();
        sim.apply(AgentId(1), B).unwrap();
        sim.arrived(AgentId(1), 1.0);
        assert_eq!(sim.advance(1.0), vec![Finished { task: TaskId(1), t: 1.0 }]);
        assert_eq!(sim.next_turn(), None);
        sim.arrived(AgentId(0), 2.0);
        sim.arrived(AgentId(1), 2.0);
        sim.advance(5.0);
        let lost = sim.lose(AgentId(0));
        assert_eq!(
            lost[1..],
            [Interrupted { task: TaskId(0), t: 5.0, lost: AgentId(0) }, Reopened { task: TaskId(0), t: 5.0 }]
        );
        let a = &sim.tasks()[0];
        assert!(a.committed.is_empty() && a.arrived.is_empty() && a.start.is_none());
        assert!(sim.agents().iter().all(|a| !matches!(a.state, AgentState::Waiting { .. })));
        assert!(sim.is_over(), "only a void finish is left");
        let out = sim.outcome();
        assert_eq!(out.failure, Some(Failure::Unfinished { tasks: vec![TaskId(0)] }));
        assert_eq!((out.tasks[0].start, out.tasks[0].members.clone(), out.interruptions), (None, vec![], 1));
        assert_eq!(out.routes[0], vec![]);
    }

    #[test]
    fn the_others_abandon_an_interrupted_task_after_max_wait() {
        // A (4, 0) needs 2 for 10 s, τ = 3. Both start it at 4; agent 1 is lost at 6. Agent 0 waits
        // again from 6 with a fresh timer (its first one, due at 7, is void) and leaves at 9.
        let p = problem(2, vec![task(4.0, 0.0, 2, 10.0)], Some(3.0));
        let mut sim = Sim::live(&p, Mode::Independent);
        sim.apply(AgentId(0), A).unwrap();
        sim.apply(AgentId(1), A).unwrap();
        sim.arrived(AgentId(0), 4.0);
        sim.arrived(AgentId(1), 4.0);
        sim.advance(6.0);
        sim.lose(AgentId(1));
        assert_eq!(sim.advance(7.0), vec![], "the timer of the first wait is void");
        assert_eq!(sim.agents()[0].state, AgentState::Waiting { since: 6.0 });
        assert_eq!(sim.advance(9.0), vec![Abandoned { agent: AgentId(0), task: TaskId(0), t: 9.0 }]);
        assert_eq!(sim.next_turn(), Some(AgentId(0)));
        sim.apply(AgentId(0), Choice::Depot).unwrap();
        sim.arrived(AgentId(0), 13.0);
        sim.advance(13.0);
        assert!(sim.is_over());
        let out = sim.outcome();
        assert_eq!(out.failure, Some(Failure::Unfinished { tasks: vec![TaskId(0)] }));
        assert_eq!((out.abandonments, out.interruptions), (1, 1));
        // Visits: the first run (0, 0), the abandoned wait (τ).
        close(out.average_waiting_time, 1.0);
        assert_eq!(out.routes, vec![vec![], vec![]]);
    }

    #[test]
    fn the_event_bound_ends_runs_that_would_loop() {
        // τ far below every travel time, or a crawling speed under a τ: the agents abandon and
        // retry without end, and the time-out alone (far away) would take ages.
        struct Stubborn;
        impl Policy for Stubborn {
            fn decide(&mut self, _: &Sim<'_>, agent: AgentId) -> Choice {
                Choice::Task(TaskId(agent.0))
            }
        }
        let tasks = || vec![task(1.0, 0.0, 2, 1.0), task(0.0, 1.0, 2, 1.0)];
        let tiny_tau = problem(2, tasks(), Some(1e-9)).with_timeout(1e12);
        let crawl = Problem::new(Enu::ground(0.0, 0.0), tasks(), 2, 1e-300, Some(0.1));
        for p in [tiny_tau, crawl] {
            let started = std::time::Instant::now();
            let out = Sim::new(&p, Mode::Independent).run(&mut Stubborn).unwrap();
            assert!(
                matches!(out.failure, Some(Failure::Timeout { events, .. }) if events == p.max_events),
                "{:?}",
                out.failure
            );
            assert!(started.elapsed() < std::time::Duration::from_secs(5), "{:?}", started.elapsed());
        }
    }

    #[test]
    fn predict_continues_a_live_state_offline() {
        let p = problem(2, vec![task(4.0, 0.0, 2, 1.0)], None);
        let mut sim = Sim::live(&p, Mode::Independent);
        sim.apply(AgentId(0), A).unwrap();
        sim.apply(AgentId(1), A).unwrap();
        sim.advance(2.0);
        // Agent 1 is slower than planned: it will arrive at 6.
        sim.update_eta(AgentId(1), 6.0);
        let mut script = Script::new(vec![]);
        let out = sim.predict().run(&mut script).unwrap();
        assert_eq!(out.tasks[0].start, Some(6.0));
        assert_eq!(out.makespan, 11.0);
    }

    #[test]
    fn a_void_abandonment_after_the_time_out_is_no_failure() {
        // Both agents reach A at 1 and it starts; the abandonment due at 1 + τ = 21 is void and
        // must not trip the 10 s time-out of a mission that ends at 2.
        let p = problem(2, vec![task(1.0, 0.0, 2, 0.0)], Some(20.0)).with_timeout(10.0);
        let out = Sim::new(&p, Mode::Independent).run(&mut Script::new(vec![(0, A), (1, A)])).unwrap();
        assert!(out.success(), "{:?}", out.failure);
        assert_eq!(out.makespan, 2.0);
    }
}
