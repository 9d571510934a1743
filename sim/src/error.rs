//! The crate's error type.

use std::net::SocketAddr;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SitlError {
    /// A [`crate::SitlConfig`] value out of range; `field` names it as the config spells it
    /// (`vehicles`, `vehicle.max_h_speed_mps`, `fault.silent`, …).
    #[error("invalid SITL configuration: {field}: {msg}")]
    Config { field: String, msg: String },
    /// A command-line flag's value out of range (what `Config` becomes in `SimArgs::to_config`).
    #[error("{flag}: {msg}")]
    Flag { flag: &'static str, msg: String },
    #[error("cannot bind UDP socket {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write record {}: {source}", path.display())]
    Record {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}
