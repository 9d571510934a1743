//! # swarm-sitl: a kinematic multi-vehicle PX4 SITL stub
//!
//! Stands in for N PX4 SITL instances: each vehicle speaks MAVLink 2 (common dialect) over
//! real UDP, behaves like PX4's commander/navigator for arming, modes, offboard control and
//! failsafes, and flies as a point mass under PX4's multicopter position control (OFFBOARD:
//! its P loops with velocity and acceleration feed-forward; auto modes: a braking profile
//! under PX4's speed and acceleration limits, [`kinematics`]). It is
//! meant for the executor's `--dry-run`, for tests, and as `swarm-exec sim`.
//!
//! ## Network
//! Vehicle `i` (0-based) has system id `i + 1`, component 1 (MAV_COMP_ID_AUTOPILOT1), on one
//! MAVLink network; with [`SitlConfig::vehicles_per_network`] the vehicles are split over
//! several networks in index order, each with its own system ids from 1 and its own sockets
//! ([`swarm_px4::Layout`], the numbering the executor uses too), while one world steps them all
//! (separation is recorded between every pair). The sockets follow [`SitlConfig::ports`]: by
//! default ([`Ports::EPHEMERAL`]) a network's vehicles share one socket on an ephemeral port
//! (as behind mavlink-router; received messages are dispatched by `target_system`, 0 / none:
//! every vehicle of that network), silent until a client speaks to it, so any fleet size fits
//! and stubs never collide; [`Ports::PX4_SITL`] is PX4's multi-instance
//! convention (vehicle `i` binds 14580 + i and sends to 14540 + i, where a client listens with
//! `udpin://0.0.0.0:14540+i`). After it hears a valid frame a socket replies to its source,
//! as PX4 does. [`SitlHandle::endpoints`] gives the bound addresses.
//!
//! ## Time
//! The stub runs a sim clock: `sim_time = wall time since start() × speedup` (see
//! [`swarm_px4::Clock`], the executor's definition of mission time too). **Every** time in the
//! stub is sim time: physics (fixed 50 Hz steps by default), telemetry rates, the heartbeat,
//! COM_OF_LOSS_T and the OFFBOARD entry check, auto-disarm timers, injected latency and fault
//! times. Telemetry rates are per sim second, so at speedup 10 a 10 Hz stream is 100 messages
//! per wall second; a client streaming setpoints must stream at > 2 Hz of *sim* time,
//! i.e. > 2·K Hz of wall time. MAVLink timestamps (`time_boot_ms`, `time_usec`, TIMESYNC) are sim
//! time since start. Every vehicle reports the speedup as the read-only parameter
//! `SIM_SPEEDUP` ([`params`]).
//!
//! A received message is handled at the sim time its socket's receiver read it, also when the
//! world loop runs late on a busy machine: the loop then steps up to each message's time before
//! handling it. A receiver that itself runs late stamps late: on an overloaded machine that is
//! what a vehicle's offboard-loss failsafe sees.
//!
//! ## Frames
//! Internally everything is ENU metres in one frame centred on the depot ([`SitlConfig::origin`],
//! ground at `up = 0`), converted to geodetic with PX4's own map projection (`swarm_geo::MapProjection`). Vehicles
//! spawn on a grid around the depot ([`world::spawn_points`]); each vehicle's local NED origin
//! and home is its spawn point, as in PX4. NED exists only in MAVLink messages.
//!
//! ## Behaviour and fidelity
//! See [`vehicle`] for the PX4 rules modelled (arming, OFFBOARD entry and loss failsafe,
//! auto-disarm, battery failsafe), [`autopilot`] for the messages and commands handled,
//! [`telemetry`] for what is streamed, [`link`] for sockets, loss and latency.
//!
//! ## Protocol
//! PX4's MAVLink as the executor speaks it too comes from `swarm-px4`: the flight modes and
//! their `custom_mode` encoding ([`FlightMode`], [`LandedState`]), the ids, the frame encoding
//! and signing ([`signing`]), and the clock.
//!
//! ## API
//! ```no_run
//! # async fn demo() -> Result<(), swarm_sitl::SitlError> {
//! use swarm_sitl::{start, Fault, SitlConfig};
//! let handle = start(SitlConfig {
//!     vehicles: 4,
//!     speedup: 5.0,
//!     faults: vec![Fault::PacketLoss { vehicle: None, probability: 0.05 }],
//!     ..SitlConfig::default()
//! })
//! .await?;
//! for e in handle.endpoints() {
//!     println!("{} on {} -> {:?}", e.addr, e.local, e.remote);
//! }
//! handle.clock().sleep(60.0).await; // one sim minute = 12 s of wall time
//! let states = handle.snapshot();
//! let record = handle.shutdown().await;
//! println!("{:?} {:?}", states[0].mode, record.min_separation_m());
//! # Ok(()) }
//! ```
//! [`cli::SimArgs`] / [`cli::run_cli`] expose the same as a command line.

pub mod autopilot;
pub mod cli;
pub mod config;
pub mod error;
pub mod kinematics;
pub mod link;
pub mod params;
pub mod record;
pub mod telemetry;
pub mod vehicle;
pub mod world;

pub use cli::{run_cli, SimArgs};
pub use config::{Fault, OffboardLossAction, Ports, SitlConfig, TelemetryRates, VehicleParams};
pub use error::SitlError;
pub use link::VehicleEndpoint;
pub use record::{ClosestApproach, SitlRecord, Track, TrackSample};
// The protocol types in the stub's API (its config's key, its vehicles' modes).
pub use swarm_px4::{signing, FlightMode, KeyError, LandedState, SigningKey};
pub use world::VehicleState;

use std::sync::{Arc, Mutex};
use swarm_px4::{lock, Clock};
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;
use world::World;

/// A running stub. Dropping it stops the tasks too; [`SitlHandle::shutdown`] also returns
/// the record.
pub struct SitlHandle {
    world: Arc<Mutex<World>>,
    clock: Clock,
    endpoints: Vec<VehicleEndpoint>,
    config: SitlConfig,
    stop: watch::Sender<bool>,
    tasks: Vec<JoinHandle<()>>,
}

/// Validates `config`, binds every socket and spawns the tasks; returns once the vehicles are
/// on the air (sim time 0 is now). Must be called within a Tokio runtime.
pub async fn start(config: SitlConfig) -> Result<SitlHandle, SitlError> {
    config.validate()?;
    let layout = config.layout()?;
    let network = link::Network::bind(&config, layout).await?;
    let endpoints = network.endpoints().to_vec();
    let world = Arc::new(Mutex::new(World::new(&config, layout)));
    let (stop, stop_rx) = watch::channel(false);
    let (to_world, inbound) = mpsc::unbounded_channel();
    let clock = Clock::start(config.speedup);
    let (outbound, mut tasks) = network.start(&config, clock, to_world, stop_rx.clone());
    // One tick per physics step, but no faster than 1 ms of wall time; `advance_to` catches up
    // on several steps when the tick is slower than the steps.
    let ticker = clock.interval(1.0 / config.physics_rate_hz);
    tasks.push(tokio::spawn(run_world(world.clone(), clock, ticker, inbound, outbound, stop_rx)));
    Ok(SitlHandle { world, clock, endpoints, config, stop, tasks })
}

/// The world loop: physics and telemetry on every tick, replies as soon as messages arrive.
///
/// Each message is handled at its arrival time ([`World::deliver_at`]), also when the loop
/// runs late (a busy machine): a tick first hands the world what arrived before it, so that a
/// late loop catching up never runs a vehicle past setpoints it was sent in time.
async fn run_world(
    world: Arc<Mutex<World>>,
    clock: Clock,
    mut ticker: tokio::time::Interval,
    mut inbound: mpsc::UnboundedReceiver<link::Inbound>,
    mut outbound: link::Outbound,
    mut stop: watch::Receiver<bool>,
) {
    loop {
        tokio::select! {
            _ = ticker.tick() => {
                let mut world = lock(&world);
                while let Ok(m) = inbound.try_recv() {
                    deliver(&mut world, m, &mut outbound);
                }
                world.advance_to(clock.now_s(), &mut |v, msg| outbound.send(v, msg));
            }
            Some(m) = inbound.recv() => deliver(&mut lock(&world), m, &mut outbound),
            _ = stop.changed() => break,
        }
    }
}

fn deliver(world: &mut World, m: link::Inbound, outbound: &mut link::Outbound) {
    let replies = world.deliver_at(m.at_s, m.vehicle, m.header, &m.msg, &mut |v, msg| outbound.send(v, msg));
    for reply in replies {
        outbound.reply(m.link, m.vehicle, &reply);
    }
}

impl SitlHandle {
    /// Sim seconds since start (the clock, slightly ahead of the last physics step).
    pub fn sim_time(&self) -> f64 {
        self.clock.now_s()
    }

    pub fn clock(&self) -> Clock {
        self.clock
    }

    pub fn config(&self) -> &SitlConfig {
        &self.config
    }

    /// One entry per vehicle, in index order.
    pub fn endpoints(&self) -> &[VehicleEndpoint] {
        &self.endpoints
    }

    /// Every vehicle's state at the last physics step.
    pub fn snapshot(&self) -> Vec<VehicleState> {
        lock(&self.world).snapshot()
    }

    /// Smallest distance so far between two airborne vehicles (`None`: never two airborne).
    pub fn min_separation_m(&self) -> Option<f64> {
        self.closest_approach().map(|c| c.distance_m)
    }

    pub fn closest_approach(&self) -> Option<ClosestApproach> {
        lock(&self.world).recorder().closest_approach()
    }

    /// Tracks so far, sampled at [`SitlConfig::track_rate_hz`].
    pub fn tracks(&self) -> Vec<Track> {
        lock(&self.world).recorder().tracks().to_vec()
    }

    /// Stops all tasks, closes the sockets and returns the record of the run.
    pub async fn shutdown(self) -> SitlRecord {
        let _ = self.stop.send(true);
        for task in self.tasks {
            if let Err(e) = task.await {
                tracing::error!("SITL task failed: {e}");
            }
        }
        let mut w = lock(&self.world);
        // Bring the physics up to the moment of shutdown, so the record covers the whole run
        // (the loop may be up to one tick behind); the sockets are closed, nothing is sent.
        w.advance_to(self.clock.now_s(), &mut |_, _| {});
        SitlRecord {
            vehicles: self.config.vehicles,
            speedup: self.config.speedup,
            origin: self.config.origin,
            sim_duration_s: w.time_s(),
            closest_approach: w.recorder().closest_approach(),
            tracks: w.recorder().tracks().to_vec(),
            final_states: w.snapshot(),
        }
    }
}
