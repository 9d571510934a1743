//! The flight's live simulator and its record.
//!
//! The flight loop changes the mission's state only through [`LiveSim`]: a live [`Sim`] (the
//! same rules as planning, driven by the world) that
//! - logs every change ([`Change`]) for the planner thread's replica (`super::planner`);
//! - records every input and every event it caused as journal [`Entry`]s: kept for the
//!   report's timeline ([`LiveSim::timeline`]) and, with a journal, written to it as they happen;
//! - can be rebuilt from a journal ([`LiveSim::resume`]): the simulator is deterministic, so
//!   replaying the recorded inputs in order gives the state the crashed executor had, and the
//!   replay checks that it reproduces the recorded events.
use super::journal::{Entry, JournalWriter, Record};
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, VecDeque};
use swarm_rules::{AgentId, Choice, Mode, Problem, Seconds, Sim, SimError, SimEvent, TaskId};

/// One change of the live simulator, as made by the flight loop.
#[derive(Debug, Clone, Copy)]
pub enum Change {
    Advance(Seconds),
    Arrived(AgentId, Seconds),
    Lose(AgentId),
    /// The agent, and whether it rejoins at the depot.
    Rejoin(AgentId, bool),
    NextTurn,
    Apply(AgentId, Choice),
}

/// Makes change `c` on `sim`; the events it produced.
pub(super) fn change(sim: &mut Sim<'_>, c: Change) -> Result<Vec<SimEvent>, SimError> {
    Ok(match c {
        Change::Advance(t) => sim.advance(t),
        Change::Arrived(a, t) => sim.arrived(a, t),
        Change::Lose(a) => sim.lose(a),
        Change::Rejoin(a, at_depot) => sim.rejoin(a, at_depot),
        Change::NextTurn => {
            sim.next_turn();
            Vec::new() // its events come with the next change
        }
        Change::Apply(a, choice) => sim.apply(a, choice)?,
    })
}

/// One thing that happened, in mission time: the report's view of the journal.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TimelineEvent {
    pub t: Seconds,
    pub vehicle: Option<usize>,
    pub event: String,
    pub task: Option<String>,
}

/// Why a journal cannot be resumed from.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("journal line {line}: {what}")]
    Diverged { line: usize, what: String },
    #[error("journal line {line}: unknown task {id:?}")]
    UnknownTask { line: usize, id: String },
    #[error("journal line {line}: no vehicle {vehicle} in this fleet")]
    UnknownVehicle { line: usize, vehicle: usize },
}

/// The flight's live simulator: every change logged for the planner, every input and event
/// recorded (see the module docs).
pub struct LiveSim<'p> {
    sim: Sim<'p>,
    /// Changes since the planner's replica last caught up.
    log: Vec<Change>,
    /// Everything recorded in this flight, a resumed flight's earlier part included.
    entries: Vec<Entry>,
    journal: Option<JournalWriter>,
    ids: Vec<String>,
    /// An advance not recorded yet: it is, once it fires events or another record follows.
    pending_advance: Option<Seconds>,
}

impl<'p> LiveSim<'p> {
    /// A new flight; `ids` are the tasks' ids, for the records.
    pub fn new(problem: &'p Problem, mode: Mode, ids: Vec<String>, journal: Option<JournalWriter>) -> LiveSim<'p> {
        LiveSim {
            sim: Sim::live(problem, mode),
            log: Vec::new(),
            entries: Vec::new(),
            journal,
            ids,
            pending_advance: None,
        }
    }

    /// The flight recorded in `entries` (a journal's, after its header), replayed; later
    /// records go to `journal`.
    pub fn resume(
        problem: &'p Problem,
        mode: Mode,
        ids: Vec<String>,
        entries: Vec<Entry>,
        journal: Option<JournalWriter>,
    ) -> Result<LiveSim<'p>, ReplayError> {
        let mut live = LiveSim::new(problem, mode, ids, None);
        let index: HashMap<String, TaskId> =
            live.ids.iter().enumerate().map(|(k, id)| (id.clone(), TaskId(k))).collect();
        // Events the replay caused that the journal has not shown yet: (time, record).
        let mut expected: VecDeque<(Seconds, Record)> = VecDeque::new();
        for (i, entry) in entries.into_iter().enumerate() {
            let line = i + 2; // after the header, 1-based
            let task = |id: &Option<String>| match id {
                None => Ok(None),
                Some(id) => {
                    index.get(id).copied().map(Some).ok_or_else(|| ReplayError::UnknownTask { line, id: id.clone() })
                }
            };
            let vehicle = |v: usize| match v < problem.agents {
                true => Ok(AgentId(v)),
                false => Err(ReplayError::UnknownVehicle { line, vehicle: v }),
            };
            let diverged = |what: String| ReplayError::Diverged { line, what };
            let events = match &entry.record {
                Record::Advance => live.change(Change::Advance(entry.t)),
                Record::Decision { vehicle: v, task: k } => {
                    let agent = vehicle(*v)?;
                    let choice = task(k)?.map_or(Choice::Depot, Choice::Task);
                    live.log.extend([Change::NextTurn, Change::Apply(agent, choice)]);
                    if live.sim.next_turn() != Some(agent) {
                        return Err(diverged(format!("vehicle {v} decides, but it is not its turn")));
                    }
                    live.sim.apply(agent, choice).map_err(|e| diverged(e.to_string()))?
                }
                Record::NothingOpen => {
                    live.log.push(Change::NextTurn);
                    if live.sim.next_turn().is_some() {
                        return Err(diverged("vehicles sent home, but a task is open".into()));
                    }
                    Vec::new()
                }
                Record::Arrival { vehicle: v, .. } => live.change(Change::Arrived(vehicle(*v)?, entry.t)),
                Record::Lost { vehicle: v, .. } => live.change(Change::Lose(vehicle(*v)?)),
                Record::Rejoined { vehicle: v, from_home } => live.change(Change::Rejoin(vehicle(*v)?, *from_home)),
                output if output.is_output() => {
                    if expected.pop_front().map(|(_, r)| r).as_ref() != Some(output) {
                        return Err(diverged(format!("the replay does not reproduce {output:?}")));
                    }
                    Vec::new()
                }
                _ => Vec::new(),
            };
            expected.extend(events.iter().filter_map(|e| Some((e.t(), live.output(e)?))));
            live.entries.push(entry);
        }
        live.journal = journal;
        // Events of the last inputs, which the crash kept from the journal.
        for (t, record) in expected {
            live.push(t, record);
        }
        Ok(live)
    }

    /// Records a flight record (not an input or output of the simulator).
    pub fn record(&mut self, t: Seconds, record: Record) {
        self.flush_advance();
        self.push(t, record);
    }

    pub fn advance(&mut self, to: Seconds) -> Vec<SimEvent> {
        let events = self.change(Change::Advance(to));
        if events.is_empty() {
            self.pending_advance = Some(to);
        } else {
            self.pending_advance = None;
            self.push(to, Record::Advance);
            self.outputs(&events);
        }
        events
    }

    pub fn arrived(&mut self, agent: AgentId, at: Seconds) -> Vec<SimEvent> {
        self.flush_advance();
        let task = self.sim.agents()[agent.0].task.map(|k| self.ids[k.0].clone());
        self.push(at, Record::Arrival { vehicle: agent.0, task });
        let events = self.change(Change::Arrived(agent, at));
        self.outputs(&events);
        events
    }

    /// Takes `agent` out of the mission, saying why (in the timeline).
    pub fn lose(&mut self, agent: AgentId, t: Seconds, why: String) -> Vec<SimEvent> {
        self.flush_advance();
        self.push(t, Record::Lost { vehicle: agent.0, why });
        let events = self.change(Change::Lose(agent));
        self.outputs(&events);
        events
    }

    /// Takes lost `agent` back into the mission (`from_home`: launched again from the ground).
    pub fn rejoin(&mut self, agent: AgentId, t: Seconds, from_home: bool) -> Vec<SimEvent> {
        self.flush_advance();
        self.push(t, Record::Rejoined { vehicle: agent.0, from_home });
        let events = self.change(Change::Rejoin(agent, from_home));
        self.outputs(&events);
        events
    }

    /// The free agent whose turn it is; its decision follows with [`LiveSim::apply`].
    pub fn next_turn(&mut self) -> Option<AgentId> {
        self.log.push(Change::NextTurn);
        let queued = !self.sim.turns().is_empty();
        let turn = self.sim.next_turn();
        if turn.is_none() && queued {
            self.flush_advance();
            self.push(self.sim.now(), Record::NothingOpen);
        }
        turn
    }

    pub fn apply(&mut self, agent: AgentId, choice: Choice) -> Result<Vec<SimEvent>, SimError> {
        self.flush_advance();
        let task = match choice {
            Choice::Task(k) => Some(self.ids.get(k.0).cloned().ok_or(SimError::NoSuchTask(k.0))?),
            Choice::Depot => None,
        };
        let record = Record::Decision { vehicle: agent.0, task };
        self.log.push(Change::Apply(agent, choice));
        let events = self.sim.apply(agent, choice)?;
        self.push(self.sim.now(), record);
        self.outputs(&events);
        Ok(events)
    }

    /// Everything recorded so far, in order.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// The flight's timeline, from its records.
    pub fn timeline(&self) -> Vec<TimelineEvent> {
        self.entries.iter().filter_map(timeline_event).collect()
    }

    /// Writes what is queued for the journal and closes it.
    pub fn close_journal(&mut self) {
        if let Some(journal) = self.journal.take() {
            if let Err(e) = journal.close() {
                tracing::error!("{e}");
            }
        }
    }

    /// The changes since the last call.
    pub(super) fn take_log(&mut self) -> Vec<Change> {
        std::mem::take(&mut self.log)
    }

    fn change(&mut self, c: Change) -> Vec<SimEvent> {
        self.log.push(c);
        change(&mut self.sim, c).unwrap_or_default() // only `apply` can fail, and has its own path
    }

    fn flush_advance(&mut self) {
        if let Some(t) = self.pending_advance.take() {
            self.push(t, Record::Advance);
        }
    }

    fn outputs(&mut self, events: &[SimEvent]) {
        for e in events {
            if let Some(record) = self.output(e) {
                self.push(e.t(), record);
            }
        }
    }

    /// The record of a simulator event; `Lost` and `Rejoined` are recorded as their inputs.
    fn output(&self, e: &SimEvent) -> Option<Record> {
        let id = |k: TaskId| self.ids[k.0].clone();
        Some(match e {
            SimEvent::Dispatched { agent, to, .. } => Record::Dispatched {
                vehicle: agent.0,
                task: match to {
                    Choice::Task(k) => Some(id(*k)),
                    Choice::Depot => None,
                },
            },
            SimEvent::Waiting { agent, task, .. } => Record::Waiting { vehicle: agent.0, task: id(*task) },
            SimEvent::Started { task, members, .. } => {
                Record::Start { task: id(*task), members: members.iter().map(|a| a.0).collect() }
            }
            SimEvent::Finished { task, .. } => Record::Finish { task: id(*task) },
            SimEvent::Interrupted { task, lost, .. } => Record::Interrupted { task: id(*task), vehicle: lost.0 },
            SimEvent::Abandoned { agent, task, .. } => Record::Abandoned { vehicle: agent.0, task: id(*task) },
            SimEvent::Reopened { task, .. } => Record::Reopened { task: id(*task) },
            SimEvent::Home { agent, .. } => Record::Home { vehicle: agent.0 },
            SimEvent::Lost { .. } | SimEvent::Rejoined { .. } => return None,
        })
    }

    fn push(&mut self, t: Seconds, record: Record) {
        let entry = Entry { t, record };
        if let Some(e) = timeline_event(&entry) {
            tracing::info!(
                t = format!("{:.1}", e.t),
                vehicle = e.vehicle,
                task = e.task.as_deref().unwrap_or(""),
                "{}",
                e.event
            );
        }
        if let Some(journal) = &self.journal {
            journal.record(entry.t, entry.record.clone());
        }
        self.entries.push(entry);
    }
}

/// The timeline's view of a record (`commit`, `go home`, `arrived`, `home`, `start`,
/// `finish`, `interrupted`, `abandoned`, `lost…`, `rejoined`, `relaunched`, `abort…`, `resumed`); none for
/// the rest.
fn timeline_event(entry: &Entry) -> Option<TimelineEvent> {
    let at = |vehicle: Option<usize>, event: &str, task: Option<&String>| TimelineEvent {
        t: entry.t,
        vehicle,
        event: event.into(),
        task: task.cloned(),
    };
    Some(match &entry.record {
        Record::Dispatched { vehicle, task } => {
            at(Some(*vehicle), if task.is_some() { "commit" } else { "go home" }, task.as_ref())
        }
        Record::Arrival { vehicle, task } => {
            at(Some(*vehicle), if task.is_some() { "arrived" } else { "home" }, task.as_ref())
        }
        Record::Start { task, .. } => at(None, "start", Some(task)),
        Record::Finish { task } => at(None, "finish", Some(task)),
        Record::Interrupted { task, vehicle } => at(Some(*vehicle), "interrupted", Some(task)),
        Record::Abandoned { vehicle, task } => at(Some(*vehicle), "abandoned", Some(task)),
        Record::Lost { vehicle, why } => at(Some(*vehicle), why, None),
        Record::Rejoined { vehicle, from_home } => {
            at(Some(*vehicle), if *from_home { "relaunched" } else { "rejoined" }, None)
        }
        Record::Abort { why } => at(None, &format!("abort: {why}"), None),
        Record::Resumed { .. } => at(None, "resumed", None),
        _ => return None,
    })
}

/// Reading is free; changes go through the methods above.
impl<'p> std::ops::Deref for LiveSim<'p> {
    type Target = Sim<'p>;
    fn deref(&self) -> &Sim<'p> {
        &self.sim
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_rules::greedy::Greedy;
    use swarm_rules::Policy;

    /// site-a's problem and task ids.
    fn site_a() -> (Problem, Vec<String>) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("mission/site-a.json");
        let mission = swarm_mission::load(&path).unwrap();
        (Problem::from_mission(&mission), mission.tasks.iter().map(|t| t.id.clone()).collect())
    }

    /// A new flight of `problem` through `rounds`.
    fn flown<'p>(problem: &'p Problem, ids: &[String], rounds: &[(Seconds, &[usize], Option<usize>)]) -> LiveSim<'p> {
        let mut live = LiveSim::new(problem, Mode::LeaderFollower, ids.to_vec(), None);
        fly_rounds(&mut live, rounds);
        live
    }

    /// Rounds of a flight: time moves, vehicles decide, some arrive, one is lost while working.
    fn fly_rounds(live: &mut LiveSim<'_>, rounds: &[(Seconds, &[usize], Option<usize>)]) {
        for &(t, arrivals, lost) in rounds {
            for &a in arrivals {
                live.arrived(AgentId(a), t);
            }
            if let Some(a) = lost {
                live.lose(AgentId(a), t, "lost".into());
            }
            live.advance(t);
            while let Some(agent) = live.next_turn() {
                let choice = Greedy::new().decide(live, agent);
                live.apply(agent, choice).unwrap();
            }
        }
    }

    const ROUNDS: &[(Seconds, &[usize], Option<usize>)] =
        &[(0.0, &[], None), (30.0, &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9], None), (45.0, &[], Some(2)), (200.0, &[], None)];

    #[test]
    fn a_replayed_journal_gives_the_same_state_and_the_same_future() {
        let (problem, ids) = site_a();
        let mut flown = flown(&problem, &ids, &ROUNDS[..3]);
        assert!(flown
            .entries()
            .iter()
            .any(|e| matches!(e.record, Record::Interrupted { .. } | Record::Reopened { .. })));
        let mut resumed =
            LiveSim::resume(&problem, Mode::LeaderFollower, ids.clone(), flown.entries().to_vec(), None).unwrap();
        assert_eq!(format!("{:?}", resumed.outcome()), format!("{:?}", flown.outcome()));
        assert_eq!(format!("{:?}", resumed.agents()), format!("{:?}", flown.agents()));
        fly_rounds(&mut flown, &ROUNDS[3..]);
        fly_rounds(&mut resumed, &ROUNDS[3..]);
        assert!(flown.tasks().iter().any(|t| t.finish.is_some()));
        assert_eq!(format!("{:?}", resumed.outcome()), format!("{:?}", flown.outcome()));
        assert_eq!(resumed.timeline().len(), flown.timeline().len());
    }

    #[test]
    fn a_journal_cut_short_loses_only_its_last_events() {
        let (problem, ids) = site_a();
        let flown = flown(&problem, &ids, &ROUNDS[..3]);
        // The crash kept the outputs of the last input from the disk.
        let mut entries = flown.entries().to_vec();
        while entries.last().is_some_and(|e| e.record.is_output()) {
            entries.pop();
        }
        let resumed = LiveSim::resume(&problem, Mode::LeaderFollower, ids.clone(), entries, None).unwrap();
        assert_eq!(format!("{:?}", resumed.outcome()), format!("{:?}", flown.outcome()));
        assert_eq!(resumed.entries(), flown.entries(), "the replay records the events the journal lost");
    }

    #[test]
    fn a_journal_that_does_not_replay_is_refused_naming_its_line() {
        let (problem, ids) = site_a();
        let flown = flown(&problem, &ids, &ROUNDS[..2]);
        let resume =
            |entries: Vec<Entry>| LiveSim::resume(&problem, Mode::LeaderFollower, ids.clone(), entries, None).err();
        // Another vehicle's decision.
        let mut entries = flown.entries().to_vec();
        let first = entries.iter().position(|e| matches!(e.record, Record::Decision { .. })).unwrap();
        entries[first].record = Record::Decision { vehicle: 9, task: None };
        let err = resume(entries).expect("refused").to_string();
        assert!(err.contains(&format!("line {}", first + 2)) && err.contains("not its turn"), "{err}");
        // An event the rules would not produce.
        let mut entries = flown.entries().to_vec();
        let start = entries.iter().position(|e| matches!(e.record, Record::Start { .. })).unwrap();
        entries[start].record = Record::Start { task: ids[0].clone(), members: vec![7] };
        assert!(resume(entries).expect("refused").to_string().contains("does not reproduce"));
        // A task this mission does not have.
        let mut entries = flown.entries().to_vec();
        entries[first].record = Record::Decision { vehicle: 0, task: Some("nowhere".into()) };
        assert!(matches!(resume(entries), Some(ReplayError::UnknownTask { .. })));
    }
}
