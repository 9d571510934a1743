//! `--dry-run`: the built-in SITL stub on loopback UDP, flown by the same executor over real
//! MAVLink bytes.
//!
//! Ports: nothing fixed. The stub binds ephemeral loopback ports ([`DryRun::ports`]; by default
//! one socket for each network's vehicles) and stays silent until the executor speaks; the
//! executor talks to each bound address from an ephemeral port of its own
//! ([`Endpoint::UdpOut`]). So any fleet size fits, and dry runs and tests run side by side with
//! each other and with a real flight on PX4's ports.
//!
//! Pace: wall time × speedup ([`DryRun::speedup`]), or in lockstep on a paused runtime
//! ([`DryRun::pace`]), as the tests fly: the stub, the fleet and the flight loop then advance
//! together in mission time over the same sockets, and planning takes no mission time.
//!
//! Networks: a fleet too large for one MAVLink id space beside the executor's own id is split
//! over networks ([`DryRun::layout`]), the stub serving each on its own sockets and the
//! executor connecting to each as a network of its own.
use super::interrupt::Interrupts;
use super::run::{execute, ExecError, ExecOptions, ExecReport};
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use swarm_fleet::{Endpoint, Fleet, FleetConfig, FleetError, Layout, LayoutError, NetworkId, Pace};
use swarm_mission::Mission;
use swarm_px4::MAX_VEHICLES_PER_NETWORK;
use swarm_sitl::{Fault, Ports, SigningKey, SitlConfig, SitlRecord, VehicleParams};

/// A dry run's networks hold at most this many vehicles by default, so that the executor's own
/// system id fits above every network's (ids are 1..=254).
pub const DRY_RUN_MAX_PER_NETWORK: usize = MAX_VEHICLES_PER_NETWORK - 1;

#[derive(Debug, Clone)]
pub struct DryRun {
    pub speedup: f64,
    /// [`Pace::Lockstep`]: the stub and the executor share the calling runtime's paused clock
    /// (a current-thread runtime with Tokio's `start_paused`), so the flight is the same on
    /// any machine under any load, and takes as long as its computation.
    pub pace: Pace,
    /// The stub's socket layout on loopback: [`Ports::EPHEMERAL`] (one socket, the default) or
    /// PX4's per-vehicle layout on ephemeral ports (`PerVehicle { listen_base: 0, remote_base:
    /// None }`). Fixed ports work too, but then two dry runs collide.
    pub ports: Ports,
    pub faults: Vec<Fault>,
    pub seed: u64,
    /// MAVLink 2 signing on both sides (the stub and the executor hold the same key).
    pub signing_key: Option<SigningKey>,
    /// The stub's battery: armed time from full to empty (mission s); at its emergency level
    /// the vehicle lands, as PX4's battery failsafe does.
    pub battery_endurance_s: f64,
    /// A ground station the stub also streams every vehicle's telemetry to and takes commands
    /// from, as PX4 SITL's link to 14550 ([`SitlConfig::gcs`]).
    pub gcs: Option<std::net::SocketAddr>,
    /// Vehicles per MAVLink network (`--vehicles-per-network`); `None`: as few networks as
    /// fit, of at most [`DRY_RUN_MAX_PER_NETWORK`] each.
    pub vehicles_per_network: Option<usize>,
}

impl DryRun {
    /// How a fleet of `vehicles` is split over the stub's networks.
    pub fn layout(&self, vehicles: usize) -> Result<Layout, LayoutError> {
        match self.vehicles_per_network {
            Some(n) => Layout::new(vehicles, n),
            None => Layout::split(vehicles, DRY_RUN_MAX_PER_NETWORK),
        }
    }
}

impl Default for DryRun {
    fn default() -> Self {
        DryRun {
            speedup: 1.0,
            pace: Pace::Wall,
            ports: Ports::EPHEMERAL,
            faults: Vec::new(),
            seed: 0,
            signing_key: None,
            battery_endurance_s: VehicleParams::default().battery_endurance_s,
            gcs: None,
            vehicles_per_network: None,
        }
    }
}

/// Starts the stub with the mission's fleet around its depot, flies the mission, stops the stub.
/// The report's `min_separation_m` is the stub's own record (every physics step), the truth.
pub async fn dry_run(
    mission: &Mission,
    options: &ExecOptions,
    dry: &DryRun,
    shutdown: impl Into<Interrupts>,
) -> Result<(ExecReport, SitlRecord), ExecError> {
    let layout = dry.layout(mission.fleet.size).map_err(|e| FleetError::Config(e.to_string()))?;
    let sitl = swarm_sitl::start(SitlConfig {
        vehicles: mission.fleet.size,
        vehicles_per_network: Some(layout.per_network()),
        speedup: dry.speedup,
        host: IpAddr::V4(Ipv4Addr::LOCALHOST),
        ports: dry.ports,
        origin: mission.frame().to_geodetic(mission.depot),
        faults: dry.faults.clone(),
        seed: dry.seed,
        signing_key: dry.signing_key.clone(),
        gcs: dry.gcs,
        vehicle: VehicleParams { battery_endurance_s: dry.battery_endurance_s, ..VehicleParams::default() },
        ..SitlConfig::default()
    })
    .await
    .map_err(|e| ExecError::Sitl(e.to_string()))?;
    // Per network, one executor socket per stub socket (vehicles on a shared socket share one).
    let networks = (0..layout.networks())
        .map(|k| {
            let mut stub_sockets: Vec<SocketAddr> =
                sitl.endpoints()[layout.vehicles_on(NetworkId(k))].iter().map(|e| e.local).collect();
            stub_sockets.dedup();
            stub_sockets.into_iter().map(|remote| Endpoint::UdpOut { remote }).collect()
        })
        .collect();
    let mut config = FleetConfig {
        networks,
        speedup: dry.speedup,
        pace: dry.pace,
        cruise_speed_mps: mission.fleet.speed_mps,
        ..FleetConfig::px4_sitl(layout, mission.frame_origin())
    };
    config.security.signing_key = dry.signing_key.clone();
    // The executor's own system id stays above every network's (200 vehicles or more on one).
    if let Some(above) = layout.largest_system_id().checked_add(1) {
        config.security.system_id = config.security.system_id.max(above);
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fleet_above_one_id_space_is_split_over_networks() {
        let dry = DryRun::default();
        let of = |dry: &DryRun, n| dry.layout(n).map(|l| (l.networks(), l.per_network(), l.largest_system_id()));
        assert_eq!(of(&dry, 10), Ok((1, 10, 10)));
        assert_eq!(of(&dry, 253), Ok((1, 253, 253)), "the executor's own id, 254, stays free");
        assert_eq!(of(&dry, 300), Ok((2, 150, 150)));
        let flag = DryRun { vehicles_per_network: Some(2), ..DryRun::default() };
        assert_eq!(of(&flag, 5), Ok((3, 2, 2)));
        let too_many = DryRun { vehicles_per_network: Some(255), ..DryRun::default() };
        assert_eq!(too_many.layout(300), Err(LayoutError::NetworkTooLarge(255)));
    }
}
