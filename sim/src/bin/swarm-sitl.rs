//! Standalone `swarm-sitl` binary: the same stub as `swarm-exec sim`, for the conformance
//! tests and for running without the executor. Logging via `RUST_LOG` (default `warn`).

use clap::Parser;
use swarm_sitl::SimArgs;

#[derive(Parser)]
#[command(name = "swarm-sitl", version, about = "Kinematic multi-vehicle PX4 SITL stub (MAVLink 2 over UDP)")]
struct Cli {
    #[command(flatten)]
    sim: SimArgs,
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let args = Cli::parse().sim;
    // Bad flags are bad input: exit 2 (as clap does), naming the flag.
    if let Err(e) = args.to_config() {
        eprintln!("error: {e}");
        std::process::exit(2);
    }
    swarm_sitl::run_cli(args).await
}
