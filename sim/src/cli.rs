//! The command line: [`SimArgs`] (a `clap::Args` block, mounted by the main binary as
//! `swarm-exec sim` and by the standalone `swarm-sitl` binary) and [`run_cli`].
//!
//! Vehicles are named by 0-based index in fault flags (system id = index + 1 on one network;
//! `--vehicles-per-network` numbers each network's from 1); all times are sim seconds (see the
//! crate docs).

use crate::config::{Fault, OffboardLossAction, Ports, SitlConfig, VehicleParams};
use crate::error::SitlError;
use std::net::IpAddr;
use std::path::PathBuf;
use std::str::FromStr;
use swarm_geo::Geodetic;
use swarm_px4::MAX_VEHICLES_PER_NETWORK;

/// `VEH@T`: vehicle index and sim time in seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleAt {
    pub vehicle: usize,
    pub at_s: f64,
}

impl FromStr for VehicleAt {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (v, t) = s.split_once('@').ok_or_else(|| format!("expected VEH@SECONDS, got {s:?}"))?;
        Ok(VehicleAt {
            vehicle: v.trim().parse().map_err(|e| format!("vehicle index {v:?}: {e}"))?,
            at_s: t.trim().parse().map_err(|e| format!("time {t:?}: {e}"))?,
        })
    }
}

/// `VEH@T+D`: vehicle index, start and duration in sim seconds.
fn parse_dropout(s: &str) -> Result<(VehicleAt, f64), String> {
    let (at, d) = s.split_once('+').ok_or_else(|| format!("expected VEH@SECONDS+SECONDS, got {s:?}"))?;
    Ok((at.parse()?, d.trim().parse().map_err(|e| format!("duration {d:?}: {e}"))?))
}

fn parse_geo(s: &str) -> Result<Geodetic, String> {
    let parts: Vec<f64> =
        s.split(',').map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}"))).collect::<Result<_, _>>()?;
    match parts[..] {
        [lat, lon, alt] => Ok(Geodetic::new(lat, lon, alt)),
        _ => Err(format!("expected LAT,LON,ALT_AMSL, got {s:?}")),
    }
}

fn parse_rate(s: &str) -> Result<(String, f64), String> {
    let (name, hz) = s.split_once('=').ok_or_else(|| format!("expected STREAM=HZ, got {s:?}"))?;
    Ok((name.trim().to_owned(), hz.trim().parse().map_err(|e| format!("rate {hz:?}: {e}"))?))
}

/// Kinematic PX4 SITL stub: N vehicles speaking MAVLink 2 over UDP.
#[derive(Debug, Clone, clap::Args)]
pub struct SimArgs {
    /// Number of vehicles (system ids 1..=N on one network; at most 254).
    #[arg(long, default_value_t = 1)]
    pub vehicles: usize,
    /// Split the vehicles over MAVLink networks of N each, in index order (network k holds
    /// vehicles k·N.., with system ids 1..=N), each on sockets of its own (at most 254).
    #[arg(long, value_name = "N")]
    pub vehicles_per_network: Option<usize>,
    /// Sim seconds per wall second; all rates and timeouts are in sim time.
    #[arg(long, default_value_t = 1.0)]
    pub speedup: f64,
    /// Address to bind and send to.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: IpAddr,
    /// One socket on this port for all vehicles of a network (network k: this + k),
    /// dispatching by target system (the default layout; 0 = an ephemeral port each, printed
    /// when ready).
    #[arg(long, default_value_t = 0, conflicts_with = "listen_base_port")]
    pub shared_port: u16,
    /// With the shared port: send to this port on --host until a client is heard
    /// (default: send nothing until then; the client speaks first, e.g. `udpout://`).
    #[arg(long, conflicts_with = "listen_base_port")]
    pub remote_port: Option<u16>,
    /// PX4 SITL's per-vehicle layout instead: vehicle i binds this + i (PX4: 14580; 0 = an
    /// ephemeral port each, printed when ready).
    #[arg(long)]
    pub listen_base_port: Option<u16>,
    /// With --listen-base-port: vehicle i sends to this + i (PX4: 14540) until a client is
    /// heard (default: send nothing until then).
    #[arg(long, requires = "listen_base_port")]
    pub remote_base_port: Option<u16>,
    /// OFFBOARD needs setpoints streaming for this long (sim s; > 2 Hz) instead of PX4's
    /// rule (one setpoint within COM_OF_LOSS_T).
    #[arg(long, default_value_t = 0.0)]
    pub offboard_stream_min_s: f64,
    /// The offboard-loss failsafe action (PX4's default without RC: return).
    #[arg(long, value_enum, default_value = "return")]
    pub offboard_loss_action: LossAction,
    /// Hold this long (sim s) before the offboard-loss action (PX4: none for offboard loss).
    #[arg(long, default_value_t = 0.0)]
    pub failsafe_hold_s: f64,
    /// Depot position LAT,LON,ALT_AMSL (degrees, degrees, metres).
    #[arg(long, value_parser = parse_geo, default_value = "47.397742,8.545594,488")]
    pub origin: Geodetic,
    /// Spacing of the spawn grid around the depot (m).
    #[arg(long, default_value_t = 3.0)]
    pub spawn_spacing_m: f64,
    /// Horizontal speed limit, MPC_XY_VEL_MAX (m/s).
    #[arg(long, default_value_t = 12.0)]
    pub max_h_speed: f64,
    /// Armed time from full to empty battery (sim s).
    #[arg(long, default_value_t = 1200.0)]
    pub battery_endurance_s: f64,
    /// Packet loss probability on every link, each direction.
    #[arg(long, default_value_t = 0.0)]
    pub loss: f64,
    /// Added latency on every link, each direction (sim ms).
    #[arg(long, default_value_t = 0.0)]
    pub latency_ms: f64,
    /// VEH@T: vehicle VEH (0-based) stops sending and receiving at sim time T (repeatable).
    #[arg(long, value_name = "VEH@T")]
    pub silent: Vec<VehicleAt>,
    /// VEH@T+D: vehicle VEH's link is silent from sim time T for D seconds, then talks again (repeatable).
    #[arg(long, value_name = "VEH@T+D", value_parser = parse_dropout)]
    pub dropout: Vec<(VehicleAt, f64)>,
    /// VEH@T: vehicle VEH's battery fails at sim time T; it lands (repeatable).
    #[arg(long, value_name = "VEH@T")]
    pub battery_fail: Vec<VehicleAt>,
    /// VEH@T: vehicle VEH switches to Return (AUTO.RTL) at sim time T, as on a ground station's
    /// RTL command (repeatable).
    #[arg(long = "return", value_name = "VEH@T")]
    pub return_at: Vec<VehicleAt>,
    /// STREAM=HZ telemetry rate (sim Hz; 0 = off), repeatable. Streams: heartbeat,
    /// global_position_int, local_position_ned, extended_sys_state, sys_status,
    /// home_position, attitude, battery_status, current_mode.
    #[arg(long, value_name = "STREAM=HZ", value_parser = parse_rate)]
    pub rate: Vec<(String, f64)>,
    /// Seed of the packet-loss RNG.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write tracks, minimum separation and final states as JSON here on exit.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Stop after this many sim seconds (default: run until Ctrl-C).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// MAVLink 2 signing with the key in FILE (64 hex characters or 32 raw bytes, mode 0600):
    /// sign everything, act only on validly signed frames and unsigned HEARTBEAT/RADIO_STATUS.
    #[arg(long, value_name = "FILE")]
    pub signing_key: Option<PathBuf>,
    /// Also stream every vehicle's telemetry to a ground station at HOST:PORT, as PX4 SITL does
    /// to 14550 (e.g. 127.0.0.1:14550 for QGroundControl); its commands are handled as PX4 would.
    #[arg(long, value_name = "HOST:PORT")]
    pub gcs: Option<std::net::SocketAddr>,
}

/// The flag that sets a [`SitlConfig`] field (as [`SitlError::Config`] names it), if one does.
fn flag_of(field: &str) -> Option<&'static str> {
    Some(match field {
        "vehicles" => "--vehicles",
        "vehicles_per_network" => "--vehicles-per-network",
        "ports.port" => "--shared-port",
        "speedup" => "--speedup",
        "ports.listen_base" => "--listen-base-port",
        "ports.remote_base" => "--remote-base-port",
        "ports.remote" => "--remote-port",
        "origin" => "--origin",
        "spawn_spacing_m" => "--spawn-spacing-m",
        "vehicle.max_h_speed_mps" => "--max-h-speed",
        "vehicle.battery_endurance_s" => "--battery-endurance-s",
        "vehicle.offboard_stream_min_s" => "--offboard-stream-min-s",
        "vehicle.failsafe_hold_s" => "--failsafe-hold-s",
        "telemetry" => "--rate",
        "fault.packet_loss" => "--loss",
        "fault.latency" => "--latency-ms",
        "fault.silent" => "--silent",
        "fault.dropout" => "--dropout",
        "fault.battery_failure" => "--battery-fail",
        "fault.return" => "--return",
        _ => return None,
    })
}

impl SimArgs {
    /// The configuration these flags describe; a value out of range is a
    /// [`SitlError::Flag`] naming its flag.
    pub fn to_config(&self) -> Result<SitlConfig, SitlError> {
        self.config().map_err(|e| match e {
            SitlError::Config { field, mut msg } => {
                if field == "vehicles"
                    && self.vehicles > MAX_VEHICLES_PER_NETWORK
                    && self.vehicles_per_network.is_none()
                {
                    msg += "; more need several networks: --vehicles-per-network N";
                }
                match flag_of(&field) {
                    Some(flag) => SitlError::Flag { flag, msg },
                    None => SitlError::Config { field, msg },
                }
            }
            other => other,
        })
    }

    fn config(&self) -> Result<SitlConfig, SitlError> {
        let mut config = SitlConfig {
            vehicles: self.vehicles,
            vehicles_per_network: self.vehicles_per_network,
            speedup: self.speedup,
            host: self.host,
            ports: match self.listen_base_port {
                Some(listen_base) => Ports::PerVehicle { listen_base, remote_base: self.remote_base_port },
                None => Ports::Shared { port: self.shared_port, remote: self.remote_port },
            },
            origin: self.origin,
            spawn_spacing_m: self.spawn_spacing_m,
            vehicle: VehicleParams {
                max_h_speed_mps: self.max_h_speed,
                battery_endurance_s: self.battery_endurance_s,
                offboard_stream_min_s: self.offboard_stream_min_s,
                offboard_loss_action: self.offboard_loss_action.into(),
                failsafe_hold_s: self.failsafe_hold_s,
                ..VehicleParams::default()
            },
            seed: self.seed,
            gcs: self.gcs,
            signing_key: match &self.signing_key {
                Some(path) => Some(
                    swarm_px4::SigningKey::from_file(path)
                        .map_err(|e| SitlError::Flag { flag: "--signing-key", msg: e.to_string() })?,
                ),
                None => None,
            },
            ..SitlConfig::default()
        };
        for (name, hz) in &self.rate {
            config.telemetry.set_by_name(name, *hz)?;
        }
        // Any value but 0 goes in, so that a negative or NaN one is refused, not ignored.
        if self.loss != 0.0 {
            config.faults.push(Fault::PacketLoss { vehicle: None, probability: self.loss });
        }
        if self.latency_ms != 0.0 {
            config.faults.push(Fault::Latency { vehicle: None, seconds: self.latency_ms / 1000.0 });
        }
        config.faults.extend(self.silent.iter().map(|s| Fault::Silent { vehicle: s.vehicle, at_s: s.at_s }));
        config.faults.extend(self.dropout.iter().map(|(s, for_s)| Fault::Dropout {
            vehicle: s.vehicle,
            at_s: s.at_s,
            for_s: *for_s,
        }));
        config
            .faults
            .extend(self.battery_fail.iter().map(|s| Fault::BatteryFailure { vehicle: s.vehicle, at_s: s.at_s }));
        config.faults.extend(self.return_at.iter().map(|s| Fault::Return { vehicle: s.vehicle, at_s: s.at_s }));
        if let Some(d) = self.duration_s {
            if !(d.is_finite() && d > 0.0) {
                return Err(SitlError::Flag { flag: "--duration-s", msg: format!("must be positive, got {d}") });
            }
        }
        config.validate()?;
        Ok(config)
    }
}

/// The offboard-loss failsafe action, as a flag value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LossAction {
    Return,
    Land,
    Hold,
}

impl From<LossAction> for OffboardLossAction {
    fn from(a: LossAction) -> Self {
        match a {
            LossAction::Return => OffboardLossAction::Return,
            LossAction::Land => OffboardLossAction::Land,
            LossAction::Hold => OffboardLossAction::Hold,
        }
    }
}

/// Runs the stub until Ctrl-C or `--duration-s`; prints one line per vehicle with the address
/// it bound (`vehicle I network N sysid S: listening HOST:PORT sending to …`, ephemeral ports
/// resolved; a network's first line is its `sysid 1` one) when ready, and a summary (and the `--record` file) at the end. A bad flag is a
/// [`SitlError::Config`] naming it, before anything is bound.
pub async fn run_cli(args: SimArgs) -> anyhow::Result<()> {
    let config = args.to_config()?;
    let handle = crate::start(config).await?;
    for e in handle.endpoints() {
        let remote = e.remote.map_or("the first client heard".to_string(), |r| r.to_string());
        println!("vehicle {} {}: listening {} sending to {remote}", e.index, e.addr, e.local);
    }
    if let Some(gcs) = handle.config().gcs {
        println!("ground station link: sending every vehicle's telemetry to {gcs} (one link per network)");
    }
    println!("swarm-sitl ready: {} vehicle(s), speedup {}", handle.endpoints().len(), handle.clock().speedup());
    let clock = handle.clock();
    match args.duration_s {
        Some(d) => tokio::select! {
            _ = clock.sleep(d) => {}
            r = tokio::signal::ctrl_c() => r?,
        },
        None => tokio::signal::ctrl_c().await?,
    }
    let record = handle.shutdown().await;
    match record.closest_approach {
        Some(c) => println!(
            "sim time {:.1} s; minimum separation {:.2} m (vehicles {} and {} at t = {:.1} s)",
            record.sim_duration_s, c.distance_m, c.vehicles[0], c.vehicles[1], c.t_s
        ),
        None => println!("sim time {:.1} s; never two vehicles airborne at once", record.sim_duration_s),
    }
    if let Some(path) = &args.record {
        record.write_json(path)?;
        println!("record written to {}", path.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        sim: SimArgs,
    }

    #[test]
    fn flags_become_config() {
        let cli = Cli::try_parse_from([
            "sim",
            "--vehicles",
            "3",
            "--speedup",
            "4",
            "--loss",
            "0.1",
            "--latency-ms",
            "50",
            "--silent",
            "1@30",
            "--battery-fail",
            "2@12.5",
            "--rate",
            "attitude=10",
            "--origin",
            "1,2,3",
        ])
        .unwrap();
        let c = cli.sim.to_config().unwrap();
        assert_eq!(c.vehicles, 3);
        assert_eq!(c.speedup, 4.0);
        assert_eq!(c.telemetry.attitude_hz, 10.0);
        assert_eq!(c.origin, Geodetic::new(1.0, 2.0, 3.0));
        assert_eq!(
            c.faults,
            vec![
                Fault::PacketLoss { vehicle: None, probability: 0.1 },
                Fault::Latency { vehicle: None, seconds: 0.05 },
                Fault::Silent { vehicle: 1, at_s: 30.0 },
                Fault::BatteryFailure { vehicle: 2, at_s: 12.5 },
            ]
        );
    }

    #[test]
    fn ports_default_to_one_ephemeral_socket_and_px4_layout_is_opt_in() {
        let c = Cli::try_parse_from(["sim"]).unwrap().sim.to_config().unwrap();
        assert_eq!(c.ports, Ports::EPHEMERAL);
        let c = Cli::try_parse_from(["sim", "--listen-base-port", "14580", "--remote-base-port", "14540"])
            .unwrap()
            .sim
            .to_config()
            .unwrap();
        assert_eq!(c.ports, Ports::PX4_SITL);
        assert!(Cli::try_parse_from(["sim", "--remote-base-port", "14540"]).is_err());
        assert!(Cli::try_parse_from(["sim", "--shared-port", "1", "--listen-base-port", "2"]).is_err());
    }

    #[test]
    fn vehicles_split_over_networks() {
        let c = Cli::try_parse_from(["sim", "--vehicles", "300", "--vehicles-per-network", "150"]).unwrap();
        let c = c.sim.to_config().unwrap();
        assert_eq!((c.vehicles, c.vehicles_per_network, c.ports), (300, Some(150), Ports::EPHEMERAL));
        assert_eq!(c.layout().unwrap().networks(), 2);
        let e = Cli::try_parse_from(["sim", "--vehicles", "300"]).unwrap().sim.to_config().unwrap_err();
        assert!(e.to_string().ends_with("more need several networks: --vehicles-per-network N"), "{e}");
    }

    #[test]
    fn bad_flags_are_errors() {
        assert!(Cli::try_parse_from(["sim", "--silent", "1"]).is_err());
        assert!(Cli::try_parse_from(["sim", "--origin", "1,2"]).is_err());
        let cli = Cli::try_parse_from(["sim", "--silent", "5@1"]).unwrap();
        assert!(cli.sim.to_config().is_err(), "vehicle 5 does not exist");
        let cli = Cli::try_parse_from(["sim", "--rate", "nope=1"]).unwrap();
        assert!(cli.sim.to_config().is_err());
        let cli = Cli::try_parse_from(["sim", "--signing-key", "/nonexistent/key"]).unwrap();
        let e = cli.sim.to_config().unwrap_err().to_string();
        assert!(e.contains("/nonexistent/key"), "{e}");
    }

    #[test]
    fn config_errors_name_the_flag() {
        for (args, flag) in [
            (&["--vehicles", "0"][..], "--vehicles"),
            (&["--vehicles", "300"], "--vehicles"),
            (&["--vehicles", "300", "--vehicles-per-network", "255"], "--vehicles-per-network"),
            (&["--vehicles", "300", "--vehicles-per-network", "0"], "--vehicles-per-network"),
            (&["--vehicles", "300", "--vehicles-per-network", "150", "--shared-port", "65535"], "--shared-port"),
            (&["--speedup", "0"], "--speedup"),
            (&["--speedup", "inf"], "--speedup"),
            (&["--vehicles", "3", "--listen-base-port", "65534"], "--listen-base-port"),
            (&["--listen-base-port", "20000", "--remote-base-port", "0"], "--remote-base-port"),
            (&["--vehicles", "3", "--listen-base-port", "20000", "--remote-base-port", "20001"], "--listen-base-port"),
            (&["--remote-port", "0"], "--remote-port"),
            (&["--origin", "95,0,0"], "--origin"),
            (&["--spawn-spacing-m=-1"], "--spawn-spacing-m"),
            (&["--max-h-speed", "0"], "--max-h-speed"),
            (&["--battery-endurance-s", "nan"], "--battery-endurance-s"),
            (&["--loss", "2"], "--loss"),
            (&["--latency-ms=-5"], "--latency-ms"),
            (&["--silent", "4@1"], "--silent"),
            (&["--battery-fail", "0@-1"], "--battery-fail"),
            (&["--rate", "nope=1"], "--rate"),
            (&["--rate", "attitude=-1"], "--rate"),
            (&["--duration-s", "0"], "--duration-s"),
        ] {
            let cli = Cli::try_parse_from(std::iter::once("sim").chain(args.iter().copied())).unwrap();
            let err = cli.sim.to_config().unwrap_err();
            assert!(matches!(&err, SitlError::Flag { flag: f, .. } if *f == flag), "{args:?}: {err}");
            assert!(err.to_string().starts_with(flag), "{err}");
        }
    }
}
