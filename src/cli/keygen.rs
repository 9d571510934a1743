//! `swarm-exec keygen FILE`: a new MAVLink 2 signing key, readable by its owner only.
use super::{CliError, CliResult};
use std::path::PathBuf;
use std::process::ExitCode;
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
