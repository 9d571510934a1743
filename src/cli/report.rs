//! `report` (an HTML page for an existing report) and the `--html FILE` of `plan` and flying.
use super::{input, load_mission, CliError, CliResult};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;
use swarm_mission::Mission;

#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// A `plan --json` report or a flight's `--report` file.
    pub report: PathBuf,
    /// The mission the report is of.
    #[arg(long)]
    pub mission: PathBuf,
    /// Write the self-contained HTML page here.
    #[arg(long)]
    pub html: PathBuf,
}

pub fn report(args: ReportArgs) -> CliResult {
    let mission = load_mission(&args.mission)?;
    let json = std::fs::read_to_string(&args.report)
        .map_err(|e| input(anyhow::anyhow!("cannot read report {}: {e}", args.report.display())))?;
    let started = Instant::now();
    let page = swarm_exec::view::render(&mission, &json)
        .map_err(|e| input(anyhow::Error::new(e).context(format!("report {}", args.report.display()))))?;
    write(&args.html, &page, started)?;
    Ok(ExitCode::SUCCESS)
}

/// `--html FILE`: the page for `report`, just made from `mission`.
pub fn write_html(mission: &Mission, report: &impl Serialize, path: &Path) -> Result<(), CliError> {
    let started = Instant::now();
    let json = serde_json::to_string(report).expect("reports serialise");
    // The report was made from this mission, so a mismatch is a bug, not bad input.
    let page = swarm_exec::view::render(mission, &json).map_err(|e| CliError::Failed(e.into()))?;
    write(path, &page, started)
}

/// Writes the page and says on stderr how large it is and how long it took since `started`.
fn write(path: &Path, page: &str, started: Instant) -> Result<(), CliError> {
    std::fs::write(path, page)
        .map_err(|e| CliError::Failed(anyhow::anyhow!("cannot write --html {}: {e}", path.display())))?;
    eprintln!(
        "wrote {} ({} kB in {:.1} ms)",
        path.display(),
        page.len().div_ceil(1000),
        started.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}
