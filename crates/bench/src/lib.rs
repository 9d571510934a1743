//! swarm-bench: the paper's benchmark, and our planners' rows beside it.
//!
//! What it owns: the paper's Table II, its scenarios (fleet and task counts) and its published
//! rows (`paper-table2.json`, copied from the paper, embedded); [`run_scenario`], which plans
//! each instance of a scenario with one planner and sums it up as a [`Row`] (mean and spread of
//! the makespan and the waiting time, plan times, each instance's makespan for paired
//! comparisons); the labels that name a row's method; the paper's best row per scenario.
//!
//! What it does not own: the instances (drawn from the paper's distribution,
//! `swarm_rules::distribution`, so training and the tests see the same ones), the planners
//! (`swarm-learned`'s dispatch) and the printing (`swarm-exec bench`).
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use swarm_learned::{plan, PlanOptions, Planner};
use swarm_rules::distribution::{instance_seed, Generator};
use swarm_rules::{Mode, Problem};

const PAPER_TABLE: &str = include_str!("paper-table2.json");

#[derive(Debug, Clone, Deserialize)]
pub struct PaperTable {
    pub scenarios: Vec<Scenario>,
}

#[derive(Debug, Clone, Deserialize)]
pub struct Scenario {
    pub name: String,
    pub agents: usize,
    pub tasks: usize,
    pub trained: bool,
    pub results: BTreeMap<String, PaperRow>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
pub struct PaperRow {
    pub success: f64,
    pub makespan: Option<f64>,
    pub std: Option<f64>,
    pub time_s: f64,
}

pub fn paper_table() -> PaperTable {
    serde_json::from_str(PAPER_TABLE).expect("the embedded paper table is valid JSON")
}

/// Mean and (population) standard deviation.
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

pub fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// One of our rows: a planner on a scenario's instances.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub scenario: String,
    pub method: String,
    pub instances: usize,
    pub success: f64,
    /// Over successful instances.
    pub makespan: f64,
    pub std: f64,
    pub awt: f64,
    pub awt_std: f64,
    pub time_s_mean: f64,
    pub time_s_median: f64,
    /// Plan time divided by the plan's decisions (median over instances), ms: the latency of
    /// one decision for greedy planners (greedy, onnx); budgeted planners spend their budget.
    pub decision_ms_median: f64,
    /// Makespan relative to the paper's best row on the same scenario (negative = better).
    pub vs_paper_best: Option<f64>,
    /// Each instance's makespan in instance order, `None` where it failed: rows on the same
    /// scenario and seed hold the same instances, so they compare pair by pair
    /// (`benches/paired.py`).
    pub makespans: Vec<Option<f64>>,
}

/// Our method label, e.g. `search 1000ms (lf)`.
pub fn method_label(options: &PlanOptions) -> String {
    let mode = match options.mode {
        Mode::Independent => "ia",
        Mode::LeaderFollower => "lf",
    };
    match &options.planner {
        Planner::Greedy => format!("greedy ({mode})"),
        Planner::Search => format!("search {}ms ({mode})", options.budget.as_millis()),
        Planner::Onnx(model) => {
            let backend = match model.backend() {
                swarm_learned::onnx::Backend::Tract => "",
                swarm_learned::onnx::Backend::OnnxRuntime(_) => "/ort",
            };
            let sampling = match (options.samples, options.with_search) {
                (0, _) => String::new(),
                (k, false) => format!(" s{k} {}ms", options.budget.as_millis()),
                (k, true) => format!(" s{k}+search {}ms", options.budget.as_millis()),
            };
            format!("{}{backend}{sampling} ({mode})", options.planner)
        }
    }
}

/// The paper's best (lowest makespan with full success) row on a scenario.
pub fn paper_best(scenario: &Scenario) -> Option<(&str, f64)> {
    scenario
        .results
        .iter()
        .filter(|(_, r)| r.success >= 1.0)
        .filter_map(|(name, r)| r.makespan.map(|m| (name.as_str(), m)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// Runs `options` on `instances` instances of `scenario`; `tick` is called after each one.
pub fn run_scenario(
    scenario: &Scenario,
    instances: usize,
    seed: u64,
    options: &PlanOptions,
    mut tick: impl FnMut(),
) -> anyhow::Result<Row> {
    let mut per_instance = Vec::with_capacity(instances);
    let mut awts = Vec::new();
    let mut times = Vec::new();
    let mut per_decision = Vec::new();
    for i in 0..instances {
        let mission = Generator::PAPER.mission(
            scenario.agents,
            scenario.tasks,
            instance_seed(seed, scenario.agents, scenario.tasks, i),
        );
        let problem = Problem::from_mission(&mission);
        let result = plan(&problem, options)?;
        times.push(result.plan_time.as_secs_f64());
        per_decision.push(result.plan_time.as_secs_f64() * 1e3 / result.outcome.decisions.max(1) as f64);
        if let Some(failure) = &result.outcome.failure {
            tracing::warn!(scenario = %scenario.name, instance = i, "{failure}");
            per_instance.push(None);
        } else {
            per_instance.push(Some(result.outcome.makespan));
            awts.push(result.outcome.average_waiting_time);
        }
        tick();
    }
    let makespans: Vec<f64> = per_instance.iter().flatten().copied().collect();
    let (makespan, std) = mean_std(&makespans);
    let (awt, awt_std) = mean_std(&awts);
    Ok(Row {
        scenario: scenario.name.clone(),
        method: method_label(options),
        instances,
        success: makespans.len() as f64 / instances.max(1) as f64,
        makespan,
        std,
        awt,
        awt_std,
        time_s_mean: times.iter().sum::<f64>() / times.len().max(1) as f64,
        time_s_median: median(&times),
        decision_ms_median: median(&per_decision),
        vs_paper_best: paper_best(scenario).map(|(_, best)| makespan / best - 1.0),
        makespans: per_instance,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_table_has_table_two_with_a_best_row_per_scenario() {
        let table = paper_table();
        let names: Vec<&str> = table.scenarios.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            ["n10-m20", "n10-m50", "n20-m50", "n10-m100", "n20-m100", "n30-m100", "n40-m100", "n40-m200"]
        );
        for scenario in &table.scenarios {
            assert_eq!(scenario.name, format!("n{}-m{}", scenario.agents, scenario.tasks));
            assert!(paper_best(scenario).is_some(), "{}", scenario.name);
        }
    }
}
