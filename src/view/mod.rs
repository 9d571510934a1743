//! The self-contained HTML report (`--html FILE`, `swarm-exec report`): one file, inline SVG and
//! CSS, no network, readable offline.
//!
//! - [`input`]: the report JSON as the view reads it, checked against the mission.
//! - [`schedule`]: per-vehicle travel/wait/work intervals, from the simulator (replaying the
//!   report's routes) and, for flights, from the timeline.
//! - [`map`]: the mission-frame map (SVG).
//! - [`gantt`]: the Gantt chart (SVG).
//! - [`page`]: the page around them (maud), with the summary and the tables.
//!
//! Beside the page, [`geojson`] writes a plan as GeoJSON for GIS tools (`plan --geojson`), and
//! [`live`] is the page of a flight as it happens (`--serve`).
pub mod gantt;
pub mod geojson;
pub mod input;
pub mod live;
pub mod map;
pub mod page;
pub mod schedule;

use swarm_mission::Mission;
use swarm_rules::routes::{Routes, RoutesError};
use swarm_rules::{Problem, SimError};

#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error("report: {path}: {err}")]
    Json { path: String, err: serde_json::Error },
    #[error("report lists {report} tasks but the mission has {mission}: is it the mission's report?")]
    TaskCount { report: usize, mission: usize },
    #[error("report: {field}: {why}")]
    Field { field: String, why: String },
    #[error("report: {0}")]
    Routes(#[from] RoutesError),
    #[error("the report's routes break the rules: {0}")]
    Replay(#[from] SimError),
}

/// The HTML page for the report `json` (a `plan --json` report or a flight's `--report`) of
/// `mission`.
pub fn render(mission: &Mission, json: &str) -> Result<String, ViewError> {
    let report = input::ReportView::parse(json, mission)?;
    let ids: Vec<String> = mission.tasks.iter().map(|t| t.id.clone()).collect();
    let routes = Routes::parse(json, &ids, mission.fleet.size)?;
    let (simulated, outcome, travelled) = schedule::replay(&Problem::from_mission(mission), &routes)?;
    let executed = schedule::executed(&report, mission.fleet.size);
    let view = page::View {
        mission,
        report: &report,
        routes: routes.0.iter().map(|r| r.iter().map(|k| k.0).collect()).collect(),
        simulated,
        simulated_matches: outcome
            .tasks
            .iter()
            .zip(&report.tasks)
            .all(|(s, r)| same(s.start, r.start) && same(s.finish, r.finish)),
        travelled,
        executed,
    };
    Ok(page::page(&view))
}

fn same(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => (a - b).abs() <= 1e-6 * a.abs().max(1.0),
        (a, b) => a.is_none() && b.is_none(),
    }
}

/// The largest of 1, 2 or 5 × 10ⁿ that is at most `x` (> 0): round steps for axes and scale bars.
pub fn nice_step(x: f64) -> f64 {
    if !(x > 0.0 && x.is_finite()) {
        return 1.0;
    }
    let power = 10f64.powf(x.log10().floor());
    [5.0, 2.0, 1.0].into_iter().map(|m| m * power).find(|&s| s <= x).unwrap_or(power)
}

/// Vehicle `v` of `n`: hues spread evenly round the wheel.
pub fn vehicle_colour(v: usize, n: usize) -> String {
    format!("hsl({:.0}, 75%, 40%)", 360.0 * v as f64 / n.max(1) as f64)
}

/// Task `k`: hues a golden angle apart, so neighbours in the list differ.
pub fn task_colour(k: usize) -> String {
    format!("hsl({:.0}, 60%, 58%)", (k as f64 * 137.508) % 360.0)
}

/// "12.3 s", or a dash when there is no time.
pub fn seconds(t: Option<f64>) -> String {
    t.map_or("–".to_string(), |t| format!("{t:.1} s"))
}

#[cfg(test)]
mod tests {
    use super::nice_step;

    #[test]
    fn nice_steps_are_round_and_not_above_the_value() {
        assert_eq!(nice_step(7.3), 5.0);
        assert_eq!(nice_step(0.25), 0.2);
        assert_eq!(nice_step(100.0), 100.0);
        assert_eq!(nice_step(1999.0), 1000.0);
        assert_eq!(nice_step(0.0), 1.0);
    }
}
