//! `--dry-run`: the built-in SITL stub on loopback UDP, flown by the same executor over real
//! MAVLink bytes.
use super::fleet::{Endpoint, Fleet, FleetConfig};
use super::interrupt::Interrupts;
use super::run::{execute, ExecError, ExecOptions, ExecReport};
use crate::mission::{geodesy, GeoOrigin, Mission};
use std::net::{Ipv4Addr, SocketAddr};
use swarm_sitl::{Fault, GeoPoint, SitlConfig, SitlRecord};

#[derive(Debug, Clone)]
pub struct DryRun {
    pub speedup: f64,
    /// The stub listens on `listen_base_port + i` and sends to `remote_base_port + i`, where the
    /// executor listens.
    pub listen_base_port: u16,
    pub remote_base_port: u16,
    pub faults: Vec<Fault>,
    pub seed: u64,
}

impl Default for DryRun {
    fn default() -> Self {
        DryRun { speedup: 1.0, listen_base_port: 14580, remote_base_port: 14540, faults: Vec::new(), seed: 0 }
    }
}

/// The mission's origin, or PX4 SITL's default home.
pub fn origin_of(mission: &Mission) -> GeoOrigin {
    mission.origin.unwrap_or(GeoOrigin::PX4_SITL_HOME)
}

/// Starts the stub with the mission's fleet around its depot, flies the mission, stops the stub.
/// The report's `min_separation_m` is the stub's own record (every physics step), the truth.
pub async fn dry_run(
    mission: &Mission,
    options: &ExecOptions,
    dry: &DryRun,
    shutdown: impl Into<Interrupts>,
) -> Result<(ExecReport, SitlRecord), ExecError> {
    let origin = origin_of(mission);
    let (lat, lon, alt_m) =
        geodesy::enu_to_geodetic(&origin, &nalgebra::Vector3::new(mission.depot.x, mission.depot.y, 0.0));
    let sitl = swarm_sitl::start(SitlConfig {
        vehicles: mission.fleet.size,
        speedup: dry.speedup,
        listen_base_port: dry.listen_base_port,
        remote_base_port: dry.remote_base_port,
        origin: GeoPoint { lat_deg: lat, lon_deg: lon, alt_m },
        faults: dry.faults.clone(),
        seed: dry.seed,
        ..SitlConfig::default()
    })
    .await
    .map_err(|e| ExecError::Sitl(e.to_string()))?;
    let endpoints = sitl
        .endpoints()
        .iter()
        .map(|e| Endpoint::Udp { listen: SocketAddr::from((Ipv4Addr::LOCALHOST, e.remote.port())) })
        .collect();
    let config = FleetConfig { endpoints, speedup: dry.speedup, ..FleetConfig::px4_sitl(mission.fleet.size, origin) };
    let result = async {
        let fleet = Fleet::connect(config).await?;
        execute(mission, &fleet, options, shutdown).await
    }
    .await;
    let record = sitl.shutdown().await;
    let mut report = result?;
    report.min_separation_m = record.min_separation_m();
    Ok((report, record))
}
