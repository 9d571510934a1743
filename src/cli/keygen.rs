//! The signing key: `swarm-exec keygen FILE` writes a new one, readable by its owner only;
//! `swarm-exec setup-signing` puts it on the vehicles over a trusted link (SETUP_SIGNING).
use super::{input, CliError, CliResult};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use swarm_fleet::{install_key, SigningSetup, VehicleAddr, DEFAULT_SYSTEM_ID};
use swarm_sitl::{KeyError, SigningKey};

#[derive(Debug, clap::Args)]
pub struct KeygenArgs {
    /// Where to write the key (64 hex characters, mode 0600); an existing file is not replaced.
    pub file: PathBuf,
}

pub fn keygen(args: KeygenArgs) -> CliResult {
    match SigningKey::generate().write_new(&args.file) {
        Ok(()) => {
            println!("signing key written to {} (mode 0600)", args.file.display());
            Ok(ExitCode::SUCCESS)
        }
        Err(e @ KeyError::Write { .. }) if args.file.exists() => Err(CliError::Input(e.into())),
        Err(e) => Err(CliError::Failed(e.into())),
    }
}

#[derive(Debug, clap::Args)]
pub struct SetupSigningArgs {
    /// The key to install (as for --signing-key).
    #[arg(long, value_name = "FILE")]
    pub signing_key: PathBuf,
    /// The trusted link's UDP endpoints, as for flying (`HOST:PORT`, `udpin://`, `udpout://`;
    /// `NET=ENDPOINT` for MAVLink network NET).
    #[arg(long = "connect", value_name = "[NET=]ENDPOINT", required = true)]
    pub connect: Vec<String>,
    /// Vehicles (system ids 1..=N on one network) that must end up signing with the key.
    #[arg(long)]
    pub vehicles: usize,
    /// Vehicles per MAVLink network, as for flying (default: split evenly over --connect's).
    #[arg(long, value_name = "N")]
    pub vehicles_per_network: Option<usize>,
    /// Our MAVLink system id (component 190).
    #[arg(long, default_value_t = DEFAULT_SYSTEM_ID)]
    pub system_id: u8,
    /// Give up on vehicles that do not sign with the key within this many seconds.
    #[arg(long, default_value_t = 30.0)]
    pub timeout_s: f64,
}

pub fn setup_signing(args: SetupSigningArgs) -> CliResult {
    let key = SigningKey::from_file(&args.signing_key).map_err(input)?;
    if args.vehicles == 0 {
        return Err(input(anyhow::anyhow!("--vehicles must be at least 1")));
    }
    if !(args.timeout_s.is_finite() && args.timeout_s > 0.0) {
        return Err(input(anyhow::anyhow!("--timeout-s must be a positive number, got {}", args.timeout_s)));
    }
    let fleet = format!("--vehicles {}", args.vehicles);
    let (networks, layout) =
        super::networks::networks(&args.connect, &fleet, args.vehicles, args.vehicles_per_network)?;
    let runtime = tokio::runtime::Runtime::new().map_err(|e| CliError::Failed(e.into()))?;
    let setup = SigningSetup {
        networks: &networks,
        layout,
        system_id: args.system_id,
        key: &key,
        timeout: Duration::from_secs_f64(args.timeout_s),
    };
    match runtime.block_on(install_key(setup)) {
        Ok(keyed) => {
            let list = |on: &[VehicleAddr]| on.iter().map(VehicleAddr::to_string).collect::<Vec<_>>().join(", ");
            println!(
                "signing key on all {} vehicles: installed on [{}], already there on [{}]",
                args.vehicles,
                list(&keyed.installed),
                list(&keyed.already)
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => Err(CliError::Failed(e.into())),
    }
}
