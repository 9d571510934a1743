//! The run report: what `plan --json`, `evaluate --json` and the executor write.
use crate::problem::Seconds;
use crate::sim::Outcome;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskReport {
    pub id: String,
    pub start: Option<Seconds>,
    pub finish: Option<Seconds>,
    /// The coalition, as agent indices (0-based), in arrival order: the one that finished the
    /// task (or is working on it); empty while it has not started. A vehicle lost while
    /// working is never listed: its loss interrupted the work.
    pub members: Vec<usize>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub success: bool,
    /// Why the run failed, when it did.
    pub failure: Option<String>,
    /// Last arrival home, in seconds; null on failure.
    pub makespan: Option<Seconds>,
    pub average_waiting_time: Seconds,
    pub total_travel_distance: f64,
    /// One array per agent, in agent order, of the task ids it worked on (depot excluded).
    pub routes: Vec<Vec<String>>,
    pub tasks: Vec<TaskReport>,
    /// Planning time only (no start-up, no model load).
    pub plan_time_ms: f64,
    pub policy: String,
    pub mode: String,
    pub seed: u64,
    pub decisions: usize,
    pub abandonments: usize,
    /// Times a lost vehicle interrupted a task's work (which then restarted from zero).
    #[serde(default)]
    pub interruptions: usize,
}

/// How a report was produced.
#[derive(Debug, Clone)]
pub struct RunInfo {
    pub policy: String,
    pub mode: String,
    pub seed: u64,
    pub plan_time_ms: f64,
}

impl Report {
    pub fn new(outcome: &Outcome, task_ids: &[String], info: RunInfo) -> Report {
        Report {
            success: outcome.success(),
            failure: outcome.failure.as_ref().map(|f| f.to_string()),
            makespan: outcome.success().then_some(outcome.makespan),
            average_waiting_time: outcome.average_waiting_time,
            total_travel_distance: outcome.total_travel_distance,
            routes: outcome.routes.iter().map(|r| r.iter().map(|k| task_ids[k.0].clone()).collect()).collect(),
            tasks: outcome
                .tasks
                .iter()
                .zip(task_ids)
                .map(|(t, id)| TaskReport {
                    id: id.clone(),
                    start: t.start,
                    finish: t.finish,
                    members: t.members.iter().map(|a| a.0).collect(),
                })
                .collect(),
            plan_time_ms: info.plan_time_ms,
            policy: info.policy,
            mode: info.mode,
            seed: info.seed,
            decisions: outcome.decisions,
            abandonments: outcome.abandonments,
            interruptions: outcome.interruptions,
        }
    }
}
