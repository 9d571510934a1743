//! `bench`: our planners on the paper's Table II scenarios, printed beside the paper's rows.
use super::{input, CliError, CliResult, PlannerArgs};
use indicatif::{ProgressBar, ProgressStyle};
use std::process::ExitCode;
use swarm_bench::{paper_best, paper_table, run_scenario, Row, Scenario};

#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// A scenario name (e.g. n20-m50) or `all`.
    #[arg(long, default_value = "all")]
    pub scenario: String,
    #[arg(long, default_value_t = 50)]
    pub instances: usize,
    #[command(flatten)]
    pub planner: PlannerArgs,
    /// Print rows as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn bench(args: BenchArgs) -> CliResult {
    let table = paper_table();
    let scenarios: Vec<_> =
        table.scenarios.iter().filter(|s| args.scenario == "all" || s.name == args.scenario).collect();
    if scenarios.is_empty() {
        let names: Vec<&str> = table.scenarios.iter().map(|s| s.name.as_str()).collect();
        return Err(input(anyhow::anyhow!("unknown scenario {:?} (known: all, {})", args.scenario, names.join(", "))));
    }
    let options = args.planner.options()?;
    let bar = ProgressBar::new((scenarios.len() * args.instances) as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} instances  {msg}  eta {eta}").expect("valid template"),
    );
    let mut rows: Vec<Row> = Vec::new();
    for scenario in &scenarios {
        bar.set_message(scenario.name.clone());
        let row = run_scenario(scenario, args.instances, args.planner.seed, &options, || bar.inc(1));
        rows.push(row.map_err(CliError::Failed)?);
    }
    bar.finish_and_clear();
    if args.json {
        super::print(&format!("{}\n", serde_json::to_string_pretty(&rows).expect("rows serialise")))?;
        return Ok(ExitCode::SUCCESS);
    }
    super::print(&side_by_side(&scenarios, &rows))?;
    Ok(ExitCode::SUCCESS)
}

/// The paper's rows and ours, scenario by scenario.
fn side_by_side(scenarios: &[&Scenario], rows: &[Row]) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<9} {:<28} {:>7} {:>18} {:>15} {:>10} {:>8}  vs best",
        "scenario", "method", "success", "makespan", "AWT", "time", "ms/dec"
    );
    for (scenario, row) in scenarios.iter().zip(rows) {
        for (name, paper) in &scenario.results {
            let makespan = match (paper.makespan, paper.std) {
                (Some(m), Some(s)) => format!("{m:.3} ± {s:.3}"),
                _ => "-".into(),
            };
            let _ = writeln!(
                out,
                "{:<9} {:<28} {:>6.0}% {:>18} {:>15} {:>9}s",
                scenario.name,
                format!("paper {name}"),
                paper.success * 100.0,
                makespan,
                "",
                paper.time_s
            );
        }
        let vs = row
            .vs_paper_best
            .map_or("-".into(), |v| format!("{:+.1}% vs {}", v * 100.0, paper_best(scenario).map_or("", |b| b.0)));
        let _ = writeln!(
            out,
            "{:<9} {:<28} {:>6.0}% {:>18} {:>15} {:>9.4}s {:>8.3}  {vs}",
            scenario.name,
            row.method,
            row.success * 100.0,
            format!("{:.3} ± {:.3}", row.makespan, row.std),
            format!("{:.3} ± {:.3}", row.awt, row.awt_std),
            row.time_s_median,
            row.decision_ms_median,
        );
    }
    out
}
