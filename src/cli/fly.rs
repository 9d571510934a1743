//! The main job: `swarm-exec --mission FILE` flies the mission (against PX4 SITL / real vehicles
//! over UDP, or the built-in stub with `--dry-run`); and `swarm-exec sim`, the stub alone.
use super::networks;
use super::{input, load_mission, CliError, CliResult, ModeArg};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use swarm_exec::exec::airspace::SEPARATION;
use swarm_exec::exec::dry_run::{dry_run, DryRun};
use swarm_exec::exec::interrupt::Interrupts;
use swarm_exec::exec::journal;
use swarm_exec::exec::run::{execute, ExecOptions, ExecReport, JournalOptions};
use swarm_exec::exec::safety::{Layers, DEFAULT_ALTITUDE_M};
use swarm_exec::exec::serve::serve;
use swarm_fleet::{Fleet, FleetConfig, Layout, Pace, Security, PX4_SITL_MAX_VEHICLES};
use swarm_learned::PlanOptions;
use swarm_rules::routes::Routes;
use swarm_sitl::SigningKey;

#[derive(Debug, Clone, clap::Args)]
pub struct FlyArgs {
    /// The mission file to fly (version-1 JSON, or a GeoJSON FeatureCollection).
    #[arg(long)]
    pub mission: Option<PathBuf>,
    /// UDP endpoint for vehicles, repeatable: `HOST:PORT` / `udpin://HOST:PORT` to listen on,
    /// `udpout://HOST:PORT` to speak first to a vehicle's (or router's) socket; `NET=ENDPOINT`
    /// puts it on MAVLink network NET (0, 1, …; default 0), each network with system ids of its
    /// own; default: PX4 SITL's 0.0.0.0:14540+i for each vehicle i (at most 40 vehicles).
    #[arg(long = "connect", value_name = "[NET=]ENDPOINT")]
    pub connect: Vec<String>,
    /// Vehicles per MAVLink network, in index order: network k holds vehicles k·N.. with
    /// system ids 1..=N (at most 254); default: the fleet split evenly over the networks of
    /// --connect (a dry run: as few networks of at most 253 as fit).
    #[arg(long, value_name = "N")]
    pub vehicles_per_network: Option<usize>,
    /// Fly against the built-in SITL stub on loopback UDP instead of real vehicles.
    #[arg(long)]
    pub dry_run: bool,
    /// With --dry-run: the stub and the executor in lockstep on one paused clock instead of
    /// wall time: the flight takes as long as its computation, planning takes no mission time,
    /// and the same flags fly the same flight on any machine (budgeted planners excepted: they
    /// stop on wall time).
    #[arg(long, requires = "dry_run", conflicts_with_all = ["speedup", "serve", "gcs"])]
    pub lockstep: bool,
    /// Planner in flight: greedy, search, or onnx[:PATH] (the learned policy; by default with
    /// --samples and search on top, the best that `bench` measures), re-planned from the live
    /// state within --replan-ms whenever a vehicle is free.
    #[arg(long, default_value = "onnx")]
    pub policy: super::PolicyName,
    #[arg(long, value_enum, default_value = "lf")]
    pub mode: ModeArg,
    /// Budget of the plan before take-off, ms (budgeted planners).
    #[arg(long, default_value_t = 1000)]
    pub budget_ms: u64,
    #[command(flatten)]
    pub learned: super::LearnedArgs,
    /// Budget of each re-plan from the live state when a vehicle becomes free, ms.
    #[arg(long, default_value_t = 100)]
    pub replan_ms: u64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// With --dry-run: the stub's battery, armed time from full to empty (mission s); at 5 %
    /// a vehicle lands, as PX4's battery failsafe does.
    #[arg(long, value_name = "S", requires = "dry_run", default_value_t = swarm_sitl::VehicleParams::default().battery_endurance_s)]
    pub battery_endurance_s: f64,
    /// With --dry-run: the stub also streams every vehicle's telemetry to a ground station at
    /// HOST:PORT (QGroundControl listens on 127.0.0.1:14550), as PX4 SITL does, and handles its
    /// commands as PX4 would: an RTL or LAND sent from there takes that vehicle out of the mission.
    #[arg(long, value_name = "HOST:PORT", requires = "dry_run")]
    pub gcs: Option<SocketAddr>,
    /// Serve a live view of the flight at ADDR (HOST:PORT, or a PORT on loopback, e.g. 8080;
    /// port 0 picks a free one): a page with every vehicle and task, updated 4 times a second.
    /// Anyone who can reach ADDR sees the mission, so another host than loopback is warned about.
    #[arg(long, value_name = "ADDR", value_parser = parse_serve)]
    pub serve: Option<SocketAddr>,
    /// Time acceleration shared with the stub (dry runs; 1 for real vehicles).
    #[arg(long, default_value_t = 1.0)]
    pub speedup: f64,
    /// Write the JSON report here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// The flight journal (append-only JSON lines, each event fsynced) goes here; default:
    /// beside the report (`R.journal.jsonl` for `R.json`), else `swarm-exec-journal.jsonl`
    /// (a dry run writes one only with this flag: nothing could resume it).
    #[arg(long, value_name = "FILE", conflicts_with = "resume")]
    pub journal: Option<PathBuf>,
    /// After a crash of the executor: go on with the flight recorded in JOURNAL (same mission
    /// and flags), appending to it. Flying vehicles are taken back into OFFBOARD where they
    /// are; none is armed again.
    #[arg(long, value_name = "JOURNAL", conflicts_with = "dry_run")]
    pub resume: Option<PathBuf>,
    /// With --resume: launch vehicles found on the ground and disarmed again (they rejoin from
    /// their homes), instead of leaving them out of the mission.
    #[arg(long, requires = "resume")]
    pub relaunch: bool,
    /// Write the flight as a self-contained HTML page (map, planned and executed Gantt charts).
    #[arg(long)]
    pub html: Option<PathBuf>,
    /// Fly these fixed routes (the `evaluate` format, e.g. a `plan --json` report) instead of
    /// deciding in flight.
    #[arg(long)]
    pub routes: Option<PathBuf>,
    /// A vehicle is at its target within this distance, m.
    #[arg(long, default_value_t = 1.0)]
    pub arrival_radius_m: f64,
    /// ... and slower than this, m/s.
    #[arg(long, default_value_t = 0.5)]
    pub arrival_speed_mps: f64,
    /// Vertical distance between the altitude levels the fleet shares, m.
    #[arg(long, default_value_t = 2.5)]
    pub layer_spacing_m: f64,
    /// No altitude level and no setpoint above this, m above the depot's ground.
    #[arg(long, default_value_t = swarm_exec::exec::safety::DEFAULT_CEILING_M)]
    pub ceiling_m: f64,
    /// Distance between neighbouring members of a coalition at a task, m (at least the
    /// separation, 2.8 m).
    #[arg(long, default_value_t = 3.0)]
    pub slot_spacing_m: f64,
    /// Geofence: the mission's extent plus this margin, m.
    #[arg(long, default_value_t = 30.0)]
    pub fence_margin_m: f64,
    /// A vehicle silent this long (mission seconds) is lost.
    #[arg(long, default_value_t = 2.0)]
    pub lost_after_s: f64,
    /// Our MAVLink system id (1..=254, not a vehicle's); the component is 190.
    #[arg(long, default_value_t = swarm_fleet::DEFAULT_SYSTEM_ID)]
    pub system_id: u8,
    /// MAVLink 2 signing with the key in FILE (64 hex characters or 32 raw bytes, mode 0600;
    /// `swarm-exec keygen FILE` makes one); in a dry run the stub holds the same key.
    #[arg(long, value_name = "FILE")]
    pub signing_key: Option<PathBuf>,
    /// [NET:]SYSID=HOST:PORT: vehicle SYSID (of network NET, default 0) is at this address
    /// only (repeatable); others are learned from their first HEARTBEAT.
    #[arg(long, value_name = "[NET:]SYSID=HOST:PORT")]
    pub vehicle_address: Vec<String>,
}

fn positive(name: &str, v: f64) -> Result<f64, CliError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(input(anyhow::anyhow!("--{name} must be a positive number, got {v}")))
    }
}

/// Neighbours in a coalition closer than the separation would never be cleared to their slots.
fn at_least(name: &str, v: f64, min: f64) -> Result<f64, CliError> {
    match v.is_finite() && v >= min {
        true => Ok(v),
        false => Err(input(anyhow::anyhow!("--{name} must be at least {min} m (the separation), got {v}"))),
    }
}

/// `--serve`: HOST:PORT, or a bare PORT on loopback.
fn parse_serve(s: &str) -> Result<SocketAddr, String> {
    match s.parse::<u16>() {
        Ok(port) => Ok(SocketAddr::from((std::net::Ipv4Addr::LOCALHOST, port))),
        Err(_) => s.parse().map_err(|e| format!("expected HOST:PORT or a port ({e})")),
    }
}

/// Where a flight goes, decided (and every input checked) before anything binds or connects.
enum Target {
    /// With its layout (checked).
    DryRun(DryRun, Layout),
    Vehicles(FleetConfig),
}

impl Target {
    fn layout(&self) -> Layout {
        match self {
            Target::DryRun(_, layout) => *layout,
            Target::Vehicles(config) => config.layout,
        }
    }
}

/// The fleet of real vehicles (or PX4 SITL) the flags describe.
fn fleet_config(
    args: &FlyArgs,
    mission: &swarm_mission::Mission,
    speedup: f64,
    lost_after_s: f64,
    signing_key: Option<SigningKey>,
) -> Result<FleetConfig, CliError> {
    let size = mission.fleet.size;
    let fleet = format!("fleet.size {size}");
    let mut config = if args.connect.is_empty() {
        if size > PX4_SITL_MAX_VEHICLES {
            return Err(input(anyhow::anyhow!(
                "fleet.size {size} does not fit PX4 SITL's per-vehicle ports (14540+i reaches instance 0's 14580 above {PX4_SITL_MAX_VEHICLES} vehicles): use one shared port, e.g. --connect 0.0.0.0:14550 behind mavlink-router or with every PX4 instance sending to that GCS port",
            )));
        }
        let layout = networks::layout(&fleet, size, 1, args.vehicles_per_network)?;
        if layout.networks() > 1 {
            return Err(input(anyhow::anyhow!(
                "--vehicles-per-network {} splits fleet.size {size} over {} networks, but PX4 SITL's default ports are one network (instance i is sysid i + 1): give each network's endpoints with --connect NET=ENDPOINT",
                layout.per_network(),
                layout.networks()
            )));
        }
        FleetConfig::px4_sitl(layout, mission.frame_origin())
    } else {
        let (networks, layout) = networks::networks(&args.connect, &fleet, size, args.vehicles_per_network)?;
        FleetConfig { networks, ..FleetConfig::px4_sitl(layout, mission.frame_origin()) }
    };
    config.speedup = speedup;
    config.cruise_speed_mps = mission.fleet.speed_mps;
    config.lost_after_s = lost_after_s;
    config.security = Security {
        system_id: args.system_id,
        signing_key,
        fixed_routes: args
            .vehicle_address
            .iter()
            .map(|s| networks::parse_vehicle_address(s, config.layout))
            .collect::<Result<_, _>>()?,
        fleet_speed_mps: mission.fleet.speed_mps,
    };
    // Bad settings (e.g. --system-id 255) are input errors: exit 2.
    config.validate().map_err(input)?;
    Ok(config)
}

/// The learned policy's samples in flight unless `--samples` says: more than any budget
/// runs, so the budget (`--budget-ms`, `--replan-ms`) is what stops sampling.
const FLIGHT_SAMPLES: usize = 100_000;

pub fn fly(args: FlyArgs) -> CliResult {
    let Some(path) = &args.mission else {
        return Err(input(anyhow::anyhow!("nothing to do: give --mission FILE to fly, or a subcommand (see --help)")));
    };
    let mission = load_mission(path)?;
    let speedup = positive("speedup", args.speedup)?;
    let defaults = super::LearnedDefaults { samples: FLIGHT_SAMPLES, with_search: true };
    let (planner, samples, with_search) = args.learned.planner(&args.policy, defaults)?;
    let mut options = ExecOptions {
        planner: PlanOptions {
            planner,
            mode: args.mode.into(),
            budget: Duration::from_millis(args.budget_ms),
            seed: args.seed,
            threads: super::default_threads(),
            samples,
            with_search,
        },
        replan_budget: Duration::from_millis(args.replan_ms),
        arrival_radius_m: positive("arrival-radius-m", args.arrival_radius_m)?,
        arrival_speed_mps: positive("arrival-speed-mps", args.arrival_speed_mps)?,
        layers: Layers {
            base: mission.fleet.altitude_m.unwrap_or(DEFAULT_ALTITUDE_M),
            spacing: positive("layer-spacing-m", args.layer_spacing_m)?,
            ceiling: positive("ceiling-m", args.ceiling_m)?,
        },
        slot_spacing_m: at_least("slot-spacing-m", args.slot_spacing_m, SEPARATION.horizontal_m)?,
        fence_margin_m: positive("fence-margin-m", args.fence_margin_m)?,
        tick_hz: 10.0,
        routes: match &args.routes {
            None => None,
            Some(file) => {
                let text = std::fs::read_to_string(file)
                    .map_err(|e| input(anyhow::anyhow!("cannot read routes file {}: {e}", file.display())))?;
                let ids: Vec<String> = mission.tasks.iter().map(|t| t.id.clone()).collect();
                Some(Routes::parse(&text, &ids, mission.fleet.size).map_err(input)?)
            }
        },
        journal: JournalOptions::default(),
        live: None,
    };
    options.journal = match &args.resume {
        // A dry run's stub ends with it, so nothing could resume it: a journal only if asked.
        None if args.dry_run => JournalOptions { path: args.journal.clone(), ..JournalOptions::default() },
        None => JournalOptions {
            path: Some(args.journal.clone().unwrap_or_else(|| journal::default_path(args.report.as_deref()))),
            ..JournalOptions::default()
        },
        // A journal that cannot be resumed is bad input, refused before anything connects.
        Some(file) => {
            let (header, entries) = journal::read_for(file, &mission).map_err(input)?;
            header
                .resumable_by(&options.journal_header(&mission, speedup))
                .map_err(|e| input(anyhow::anyhow!("--resume {}: {e}", file.display())))?;
            JournalOptions { path: Some(file.clone()), resume: Some(entries), relaunch: args.relaunch }
        }
    };
    // A base above the ceiling is bad input, refused before anything connects.
    options.layers.check().map_err(input)?;
    let lost_after_s = positive("lost-after-s", args.lost_after_s)?;
    let signing_key = match &args.signing_key {
        Some(file) => Some(SigningKey::from_file(file).map_err(input)?),
        None => None,
    };
    let target = if args.dry_run {
        let battery_endurance_s = positive("battery-endurance-s", args.battery_endurance_s)?;
        let dry = DryRun {
            speedup,
            pace: if args.lockstep { Pace::Lockstep } else { Pace::Wall },
            signing_key,
            battery_endurance_s,
            gcs: args.gcs,
            vehicles_per_network: args.vehicles_per_network,
            ..DryRun::default()
        };
        let layout =
            dry.layout(mission.fleet.size).map_err(|e| input(anyhow::anyhow!("--vehicles-per-network: {e}")))?;
        Target::DryRun(dry, layout)
    } else {
        if mission.origin.is_none() {
            return Err(input(anyhow::anyhow!(
                "mission {} has no origin: flying real vehicles needs one (or use --dry-run)",
                path.display()
            )));
        }
        Target::Vehicles(fleet_config(&args, &mission, speedup, lost_after_s, signing_key)?)
    };
    let runtime = match args.lockstep {
        // Paused time drives one thread's runtime only (swarm_px4::clock).
        true => tokio::runtime::Builder::new_current_thread().enable_all().start_paused(true).build(),
        false => tokio::runtime::Runtime::new(),
    }
    .map_err(|e| CliError::Failed(e.into()))?;
    if let Some(addr) = args.serve {
        let (bound, feed) = runtime
            .block_on(serve(addr, mission.clone(), target.layout()))
            .map_err(|e| input(anyhow::anyhow!("--serve {addr}: cannot listen: {e}")))?;
        eprintln!("live view: http://{bound}/");
        options.live = Some(feed);
    }
    // From here on SIGINT, SIGTERM and SIGHUP abort the flight instead of killing the process.
    let interrupts = {
        let _inside = runtime.enter();
        Interrupts::unix_signals().map_err(|e| CliError::Failed(anyhow::anyhow!("cannot handle signals: {e}")))?
    };
    let report = match target {
        Target::DryRun(dry, _) => runtime.block_on(dry_run(&mission, &options, &dry, interrupts)).map(|(r, _)| r),
        Target::Vehicles(config) => {
            let fleet = runtime.block_on(Fleet::connect(config)).map_err(|e| CliError::Failed(e.into()))?;
            // Before arming: mission time runs at --speedup only on vehicles simulated that fast.
            runtime.block_on(fleet.check_speedup(speedup)).map_err(|e| input(anyhow::Error::new(e)))?;
            let not_holding = runtime.block_on(fleet.not_holding_on_offboard_loss());
            if !not_holding.vehicles.is_empty() {
                tracing::warn!("{not_holding}; set COM_OBL_RC_ACT = 5 for swarm flights");
            }
            runtime.block_on(execute(&mission, &fleet, &options, interrupts))
        }
    }
    .map_err(|e| CliError::Failed(e.into()))?;
    if let Some(file) = &args.report {
        let json = serde_json::to_string_pretty(&report).expect("reports serialise");
        std::fs::write(file, json)
            .map_err(|e| CliError::Failed(anyhow::anyhow!("cannot write report {}: {e}", file.display())))?;
    }
    if let Some(file) = &args.html {
        super::report::write_html(&mission, &report, file)?;
    }
    super::print(&summary(&report))?;
    Ok(if report.executed.success { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

fn summary(r: &ExecReport) -> String {
    let e = &r.executed;
    let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1} s"));
    let done = e.tasks.iter().filter(|t| t.finish.is_some()).count();
    let mut s =
        format!(
        "{}: {done}/{} tasks done, makespan {} (predicted {}, same decisions in the simulator {}), all landed at {}\n",
        if r.interrupted { "INTERRUPTED" } else if e.success { "mission complete" } else { "MISSION FAILED" },
        e.tasks.len(),
        opt(e.makespan),
        opt(r.predicted_makespan),
        opt(r.replayed_makespan),
        opt(r.all_landed_s),
    );
    s += &format!(
        "minimum separation {}   lost vehicles {:?}   landed early {:?}   unstaffed tasks {:?}\n",
        r.min_separation_m.map_or("-".into(), |d| format!("{d:.2} m")),
        r.lost_vehicles,
        r.landed_early,
        r.unstaffed_tasks
    );
    s += &format!(
        "largest setpoint gap {:.0} ms   separation holds {} ({:.1} s in all, longest {:.1} s)\n",
        r.max_setpoint_gap_ms, r.holds.count, r.holds.total_s, r.holds.max_s
    );
    if let Some(f) = &e.failure {
        s += &format!("failure: {f}\n");
    }
    s
}

pub fn sim(args: swarm_sitl::SimArgs) -> CliResult {
    // Bad flags (a key file others can read, say) are input errors: exit 2.
    args.to_config().map_err(input)?;
    let runtime = tokio::runtime::Runtime::new().map_err(|e| CliError::Failed(e.into()))?;
    runtime.block_on(swarm_sitl::run_cli(args)).map_err(CliError::Failed)?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serve_takes_an_address_or_a_loopback_port() {
        assert_eq!(parse_serve("8080"), Ok("127.0.0.1:8080".parse().unwrap()));
        assert_eq!(parse_serve("0.0.0.0:9000"), Ok("0.0.0.0:9000".parse().unwrap()));
        assert!(parse_serve("localhost").unwrap_err().contains("HOST:PORT or a port"));
    }
}
