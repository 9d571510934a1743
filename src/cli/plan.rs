//! `plan`, `evaluate` and `generate`.
use super::{input, load_mission, CliError, CliResult, PlannerArgs};
use std::path::PathBuf;
use std::process::ExitCode;
use swarm_learned::plan as plan_mission;
use swarm_mission::Mission;
use swarm_rules::distribution::Generator;
use swarm_rules::report::{Report, RunInfo};
use swarm_rules::routes::Routes;
use swarm_rules::{Mode, Problem, Sim};

#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// The mission file (version-1 JSON, or a GeoJSON FeatureCollection).
    #[arg(long)]
    pub mission: PathBuf,
    #[command(flatten)]
    pub planner: PlannerArgs,
    /// End runs still going at this mission time as failures (default: 2 × the serial bound).
    #[arg(long)]
    pub timeout_s: Option<f64>,
    /// Print the JSON report instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Also write the plan as a self-contained HTML page (map, Gantt chart) here.
    #[arg(long)]
    pub html: Option<PathBuf>,
    /// Also write the plan as GeoJSON here (depot, tasks with their coalitions and times, one
    /// route per vehicle) for QGIS or geojson.io; it reads back as the mission.
    #[arg(long)]
    pub geojson: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct EvaluateArgs {
    #[arg(long)]
    pub mission: PathBuf,
    /// Routes: {"routes": [[task id, ...], ...]}, one array per agent (a plan report works).
    #[arg(long)]
    pub routes: PathBuf,
    /// End runs still going at this mission time as failures (default: 2 × the serial bound).
    #[arg(long)]
    pub timeout_s: Option<f64>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    #[arg(long)]
    pub agents: usize,
    #[arg(long)]
    pub tasks: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

pub fn plan(args: PlanArgs) -> CliResult {
    let mission = load_mission(&args.mission)?;
    let problem = problem(&mission, args.timeout_s)?;
    let options = args.planner.options()?;
    let result = plan_mission(&problem, &options).map_err(CliError::Failed)?;
    let info = RunInfo {
        policy: options.planner.to_string(),
        mode: mode_name(options.mode).into(),
        seed: options.seed,
        plan_time_ms: result.plan_time.as_secs_f64() * 1e3,
    };
    let ids: Vec<String> = mission.tasks.iter().map(|t| t.id.clone()).collect();
    let report = Report::new(&result.outcome, &ids, info);
    if let Some(path) = &args.html {
        super::report::write_html(&mission, &report, path)?;
    }
    if let Some(path) = &args.geojson {
        std::fs::write(path, swarm_exec::view::geojson::plan(&mission, &report))
            .map_err(|e| CliError::Failed(anyhow::anyhow!("cannot write --geojson {}: {e}", path.display())))?;
        eprintln!("wrote {}", path.display());
    }
    emit(&report, mission.name.as_deref(), problem.agents, args.json)
}

pub fn evaluate(args: EvaluateArgs) -> CliResult {
    let mission = load_mission(&args.mission)?;
    let text = std::fs::read_to_string(&args.routes)
        .map_err(|e| input(anyhow::anyhow!("cannot read routes file {}: {e}", args.routes.display())))?;
    let ids: Vec<String> = mission.tasks.iter().map(|t| t.id.clone()).collect();
    let routes = Routes::parse(&text, &ids, mission.fleet.size).map_err(input)?;
    let started = std::time::Instant::now();
    let problem = routes.problem(&problem(&mission, args.timeout_s)?);
    let outcome =
        Sim::new(&problem, Mode::Independent).run(&mut routes.policy()).map_err(|e| CliError::Failed(e.into()))?;
    let info = RunInfo {
        policy: "routes".into(),
        mode: "ia".into(),
        seed: 0,
        plan_time_ms: started.elapsed().as_secs_f64() * 1e3,
    };
    let report = Report::new(&outcome, &ids, info);
    emit(&report, mission.name.as_deref(), problem.agents, args.json)
}

pub fn generate(args: GenerateArgs) -> CliResult {
    if args.agents == 0 {
        return Err(input(anyhow::anyhow!("--agents must be at least 1")));
    }
    let mission = Generator::PAPER.mission(args.agents, args.tasks, args.seed);
    super::print(&format!("{}\n", mission.to_json_pretty()))?;
    Ok(ExitCode::SUCCESS)
}

/// The mission's problem, with the `--timeout-s` override.
fn problem(mission: &Mission, timeout_s: Option<f64>) -> Result<Problem, CliError> {
    let problem = Problem::from_mission(mission);
    match timeout_s {
        None => Ok(problem),
        Some(t) if t.is_finite() && t > 0.0 => Ok(problem.with_timeout(t)),
        Some(t) => Err(input(anyhow::anyhow!("--timeout-s must be a positive number of seconds, got {t}"))),
    }
}

pub fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Independent => "ia",
        Mode::LeaderFollower => "lf",
    }
}

/// Prints the report (JSON or a summary with a task table); exit 1 when the run failed.
fn emit(report: &Report, name: Option<&str>, agents: usize, json: bool) -> CliResult {
    if json {
        super::print(&format!("{}\n", serde_json::to_string_pretty(report).expect("reports serialise")))?;
    } else {
        super::print(&summary(report, name, agents))?;
    }
    Ok(if report.success { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

fn summary(r: &Report, name: Option<&str>, agents: usize) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "mission {}: {agents} agents, {} tasks, policy {} ({})",
        name.unwrap_or("(unnamed)"),
        r.tasks.len(),
        r.policy,
        r.mode
    );
    match (&r.failure, r.makespan) {
        (None, Some(m)) => {
            let _ = writeln!(s, "success   makespan {m:.3} s");
        }
        (failure, _) => {
            let _ = writeln!(s, "FAILED    {}", failure.as_deref().unwrap_or("unknown"));
        }
    }
    let _ = writeln!(
        s,
        "average wait {:.3} s   travel {:.3} m   decisions {}   abandonments {}   plan time {:.2} ms",
        r.average_waiting_time, r.total_travel_distance, r.decisions, r.abandonments, r.plan_time_ms
    );
    let width = r.tasks.iter().map(|t| t.id.len()).max().unwrap_or(4).max(4);
    let _ = writeln!(s, "\n{:<width$}  {:>10}  {:>10}  members", "task", "start", "finish");
    let time = |t: Option<f64>| t.map_or("-".to_string(), |t| format!("{t:.3}"));
    for t in &r.tasks {
        let members: Vec<String> = t.members.iter().map(|m| m.to_string()).collect();
        let _ = writeln!(s, "{:<width$}  {:>10}  {:>10}  {}", t.id, time(t.start), time(t.finish), members.join(","));
    }
    s
}
