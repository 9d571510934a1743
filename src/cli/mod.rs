//! The command line: one function per subcommand, each returning its exit code.
mod bench;
mod fly;
mod keygen;
mod networks;
mod plan;
mod report;

use clap::{Parser, Subcommand, ValueEnum};
use std::path::Path;
use std::process::ExitCode;
use swarm_learned::onnx::{self, Backend};
use swarm_learned::{PlanOptions, Planner};
use swarm_mission::Mission;
use swarm_rules::Mode;

/// Errors by exit code: bad input (2) or a run that could not be done (1).
#[derive(Debug)]
pub enum CliError {
    Input(anyhow::Error),
    Failed(anyhow::Error),
}

pub type CliResult = Result<ExitCode, CliError>;

pub fn input(e: impl Into<anyhow::Error>) -> CliError {
    CliError::Input(e.into())
}

#[derive(Debug, Parser)]
#[command(
    name = "swarm-exec",
    version,
    about = "Coalition task allocation and MAVLink execution for PX4 drone swarms",
    args_conflicts_with_subcommands = true
)]
pub struct Args {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Without a subcommand: fly the mission.
    #[command(flatten)]
    pub fly: fly::FlyArgs,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Plan a mission in the simulator and print the schedule.
    Plan(plan::PlanArgs),
    /// Evaluate fixed per-agent routes (a `plan --json` report or {"routes": [...]}).
    Evaluate(plan::EvaluateArgs),
    /// Print a mission drawn from the paper's instance distribution.
    Generate(plan::GenerateArgs),
    /// Run the paper's Table II scenarios and print our rows beside the paper's.
    Bench(bench::BenchArgs),
    /// Run the kinematic PX4 SITL stub alone, for other MAVLink tools.
    Sim(swarm_sitl::SimArgs),
    /// Write the HTML page (map, Gantt chart, summary) of an existing report.
    Report(report::ReportArgs),
    /// Write a new MAVLink 2 signing key for --signing-key (mode 0600).
    Keygen(keygen::KeygenArgs),
    /// Put a signing key on the vehicles over a trusted link (SETUP_SIGNING).
    SetupSigning(keygen::SetupSigningArgs),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Independent agents: each free agent decides.
    Ia,
    /// Leader-follower: a leader decides for agents freed with it.
    Lf,
}

impl From<ModeArg> for Mode {
    fn from(m: ModeArg) -> Mode {
        match m {
            ModeArg::Ia => Mode::Independent,
            ModeArg::Lf => Mode::LeaderFollower,
        }
    }
}

/// `--policy NAME`: which planner, before any model is loaded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PolicyName {
    Greedy,
    Search,
    Onnx(onnx::Source),
}

impl std::str::FromStr for PolicyName {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "greedy" => Ok(PolicyName::Greedy),
            "search" => Ok(PolicyName::Search),
            "onnx" => Ok(PolicyName::Onnx(onnx::Source::BuiltIn)),
            other => match other.strip_prefix("onnx:") {
                Some(path) if !path.is_empty() => Ok(PolicyName::Onnx(onnx::Source::File(path.into()))),
                _ => Err(format!("unknown policy {other:?} (expected greedy, search, onnx or onnx:PATH)")),
            },
        }
    }
}

/// Planner options shared by `plan` and `bench`.
#[derive(Debug, Clone, clap::Args)]
pub struct PlannerArgs {
    /// Planner: greedy (heuristic), search (rollouts + local search under --budget-ms), or
    /// onnx[:PATH] (the learned policy: the model built into this binary, or an ONNX file).
    #[arg(long, default_value = "greedy")]
    pub policy: PolicyName,
    /// Time budget of budgeted planners, in milliseconds.
    #[arg(long, default_value_t = 1000)]
    pub budget_ms: u64,
    #[arg(long, value_enum, default_value = "ia")]
    pub mode: ModeArg,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Threads for budgeted planners (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub learned: LearnedArgs,
}

/// Options of the learned policy (`--policy onnx`), shared by `plan`, `bench` and flying.
#[derive(Debug, Clone, clap::Args)]
pub struct LearnedArgs {
    /// Sampled rollouts of the learned policy to try besides greedy decoding, the best kept (each
    /// replays the best so far up to a random decision, then samples); stops early at
    /// --budget-ms (0: greedy decoding only). Default: 0 for plan and bench, 100000 in flight.
    #[arg(long)]
    pub samples: Option<usize>,
    /// With --samples: search on top (`--with-search false` for sampling alone). One thread
    /// runs the search planner for the whole --budget-ms; the others sample for 30 % of it, then
    /// search on from the best sampled plan after 25, 50 and 75 % of its decisions; the best
    /// plan of all is kept. Default: off for plan and bench, on in flight.
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    pub with_search: Option<bool>,
    /// What runs the ONNX model: tract (built in, pure Rust), or onnxruntime[:PATH] (ONNX Runtime's
    /// libonnxruntime.so, >= 1.24, e.g. from PyPI's onnxruntime wheel; PATH defaults to
    /// $ORT_DYLIB_PATH).
    #[arg(long, default_value = "tract")]
    pub onnx_backend: Backend,
}

/// How the learned policy plans when the command line does not say: `plan` and `bench` decode
/// greedily, flights sample with search on top (the best row `bench` measures).
pub struct LearnedDefaults {
    pub samples: usize,
    pub with_search: bool,
}

impl LearnedArgs {
    /// The planner `name` names, its model loaded on `--onnx-backend` (a bad model or library is
    /// an input error, exit 2, and plan times exclude loading), and the sampling options.
    pub fn planner(&self, name: &PolicyName, defaults: LearnedDefaults) -> Result<(Planner, usize, bool), CliError> {
        let samples = self.samples.unwrap_or(defaults.samples);
        let with_search = self.with_search.unwrap_or(defaults.with_search && samples > 0);
        if with_search && samples == 0 {
            return Err(input(anyhow::anyhow!("--with-search needs --samples K with K > 0")));
        }
        let planner = match name {
            PolicyName::Greedy => Planner::Greedy,
            PolicyName::Search => Planner::Search,
            PolicyName::Onnx(source) => {
                let runtime = onnx::Runtime::new(&self.onnx_backend).map_err(input)?;
                Planner::Onnx(std::sync::Arc::new(runtime.load(source).map_err(input)?))
            }
        };
        Ok((planner, samples, with_search))
    }
}

/// Writes `text` to stdout. A reader that went away (`swarm-exec generate … | head`) is no
/// error: the output was for it alone.
pub fn print(text: &str) -> Result<(), CliError> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(CliError::Failed(anyhow::anyhow!("cannot write to stdout: {e}")))
        }
        _ => Ok(()),
    }
}

pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

impl PlannerArgs {
    pub fn options(&self) -> Result<PlanOptions, CliError> {
        let defaults = LearnedDefaults { samples: 0, with_search: false };
        let (planner, samples, with_search) = self.learned.planner(&self.policy, defaults)?;
        Ok(PlanOptions {
            planner,
            mode: self.mode.into(),
            budget: std::time::Duration::from_millis(self.budget_ms),
            seed: self.seed,
            threads: self.threads.unwrap_or_else(default_threads),
            samples,
            with_search,
        })
    }
}

pub fn load_mission(path: &Path) -> Result<Mission, CliError> {
    swarm_mission::load(path).map_err(|e| input(anyhow::Error::new(e).context(format!("mission {}", path.display()))))
}

pub fn run(args: Args) -> CliResult {
    match args.command {
        None => fly::fly(args.fly),
        Some(Command::Plan(a)) => plan::plan(a),
        Some(Command::Evaluate(a)) => plan::evaluate(a),
        Some(Command::Generate(a)) => plan::generate(a),
        Some(Command::Bench(a)) => bench::bench(a),
        Some(Command::Sim(a)) => fly::sim(a),
        Some(Command::Report(a)) => report::report(a),
        Some(Command::Keygen(a)) => keygen::keygen(a),
        Some(Command::SetupSigning(a)) => keygen::setup_signing(a),
    }
}
