//! The report JSON as the view reads it: the fields of a `plan`/`evaluate` report, and the
//! optional fields a flight report adds (docs/flying.md, "Output"). Read-only
//! mirrors of `swarm_rules::report::Report` and `exec::run::ExecReport`, so the view depends on the
//! file format, not on those types, and reads reports written by earlier runs.
use super::ViewError;
use crate::exec::live::TimelineEvent;
use serde::Deserialize;
use swarm_mission::Mission;

#[derive(Debug, Clone, Deserialize)]
pub struct ReportView {
    pub success: bool,
    pub failure: Option<String>,
    pub makespan: Option<f64>,
    pub average_waiting_time: f64,
    pub total_travel_distance: f64,
    pub tasks: Vec<TaskRow>,
    pub plan_time_ms: f64,
    pub policy: String,
    pub mode: String,
    /// Present in flight reports only (as every field of [`Flight`]).
    #[serde(flatten)]
    pub flight: Flight,
}

#[derive(Debug, Clone, Deserialize)]
pub struct TaskRow {
    pub id: String,
    pub start: Option<f64>,
    pub finish: Option<f64>,
    /// Vehicle indices, in arrival order.
    pub members: Vec<usize>,
}

/// What a flight report adds; all absent in a plan report.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct Flight {
    pub timeline: Option<Vec<TimelineEvent>>,
    pub predicted_makespan: Option<f64>,
    pub replayed_makespan: Option<f64>,
    pub min_separation_m: Option<f64>,
    pub closest_approach: Option<ClosestView>,
    /// Per vehicle, `[t, x, y, up]` points.
    #[serde(default)]
    pub tracks: Vec<Vec<[f64; 4]>>,
    #[serde(default)]
    pub lost_vehicles: Vec<usize>,
    #[serde(default)]
    pub landed_early: Vec<usize>,
    #[serde(default)]
    pub unstaffed_tasks: Vec<String>,
    pub all_landed_s: Option<f64>,
    #[serde(default)]
    pub interrupted: bool,
}

/// Which two vehicles came closest, when and where.
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct ClosestView {
    pub distance_m: f64,
    pub t: f64,
    pub vehicles: [usize; 2],
    pub x: f64,
    pub y: f64,
}

impl ReportView {
    /// Parses `json` and checks it against `mission`: the same tasks in the same order, vehicle
    /// indices within the fleet. Errors name the field.
    pub fn parse(json: &str, mission: &Mission) -> Result<ReportView, ViewError> {
        let de = &mut serde_json::Deserializer::from_str(json);
        let report: ReportView = serde_path_to_error::deserialize(de)
            .map_err(|e| ViewError::Json { path: e.path().to_string(), err: e.into_inner() })?;
        if report.tasks.len() != mission.tasks.len() {
            return Err(ViewError::TaskCount { report: report.tasks.len(), mission: mission.tasks.len() });
        }
        let fleet = mission.fleet.size;
        for (k, (row, task)) in report.tasks.iter().zip(&mission.tasks).enumerate() {
            if row.id != task.id {
                return Err(field(
                    format!("tasks[{k}].id"),
                    format!("{:?}, but the mission's task {k} is {:?}", row.id, task.id),
                ));
            }
            if let Some(i) = row.members.iter().position(|&v| v >= fleet) {
                return Err(not_in_fleet(format!("tasks[{k}].members[{i}]"), row.members[i], fleet));
            }
        }
        if report.flight.tracks.len() > fleet {
            return Err(field(
                "tracks".into(),
                format!("{} tracks for a fleet of {fleet}", report.flight.tracks.len()),
            ));
        }
        if let Some(c) = &report.flight.closest_approach {
            if let Some(i) = c.vehicles.iter().position(|&v| v >= fleet) {
                return Err(not_in_fleet(format!("closest_approach.vehicles[{i}]"), c.vehicles[i], fleet));
            }
        }
        for (field, list) in
            [("lost_vehicles", &report.flight.lost_vehicles), ("landed_early", &report.flight.landed_early)]
        {
            if let Some(i) = list.iter().position(|&v| v >= fleet) {
                return Err(not_in_fleet(format!("{field}[{i}]"), list[i], fleet));
            }
        }
        for (i, e) in report.flight.timeline.iter().flatten().enumerate() {
            if let Some(v) = e.vehicle.filter(|&v| v >= fleet) {
                return Err(not_in_fleet(format!("timeline[{i}].vehicle"), v, fleet));
            }
            if let Some(id) = e.task.as_ref().filter(|id| report.task_index(id).is_none()) {
                return Err(field(format!("timeline[{i}].task"), format!("{id:?} is not a task of the mission")));
            }
        }
        if let Some((i, id)) =
            report.flight.unstaffed_tasks.iter().enumerate().find(|(_, id)| report.task_index(id).is_none())
        {
            return Err(field(format!("unstaffed_tasks[{i}]"), format!("{id:?} is not a task of the mission")));
        }
        Ok(report)
    }

    pub fn is_flight(&self) -> bool {
        self.flight.timeline.is_some()
    }

    pub fn task_index(&self, id: &str) -> Option<usize> {
        self.tasks.iter().position(|t| t.id == id)
    }
}

fn field(field: String, why: String) -> ViewError {
    ViewError::Field { field, why }
}

fn not_in_fleet(name: String, vehicle: usize, fleet: usize) -> ViewError {
    field(name, format!("vehicle {vehicle} is not in the fleet of {fleet}"))
}
