//! # swarm-fleet: the executor's PX4 fleet over MAVLink
//!
//! Flies N PX4 vehicles in OFFBOARD over UDP, on one MAVLink network or several
//! ([`FleetConfig::networks`]): vehicle `i` of the fleet (the mission's agent `i`) is the system
//! id [`Layout::addr`] gives it on its network, and a frame speaks for the vehicle with its
//! system id on the network it came in on.
//!
//! [`Fleet`] is the whole interface: [`Fleet::connect`], [`Fleet::take_off`],
//! [`Fleet::set_target`], telemetry ([`Fleet::status`], [`Fleet::changed`], [`Fleet::lost`]),
//! [`Fleet::fly_home`] and [`Fleet::land`] (or both, [`Fleet::land_at_home`]), the failsafes
//! [`Fleet::return_one`] and [`Fleet::return_all`], and [`Fleet::stats`]. Positions
//! are `swarm_geo::Enu` in the mission frame; every time, timeout and rate is in mission seconds
//! ([`Clock`]: the runtime's time × speedup, shared with the SITL stub's definition). Beside it:
//! [`install_key`] (`swarm-exec setup-signing`), [`check_networks`], and
//! [`set_thread_niceness`], which the setpoint streams' thread and the executor's planner
//! thread use.
//!
//! Not here: what to fly (the mission, the allocation, the airspace that clears every flight
//! and the coordination of a fleet's landing are `swarm-exec`'s); PX4's protocol itself
//! (flight modes and their `custom_mode`, ids, frame encoding and signing, the clock), which is
//! `swarm_px4`'s, the one definition the SITL stub (`swarm-sitl`) uses too.
//!
//! Modules, one concern each:
//! - `link`: UDP sockets (each on one network), encoding and decoding with our identity and
//!   key, routing by (network, system id);
//! - `ingress`: which frames are believed (pinned routes, signatures; pure);
//! - `plausibility`: which positions and homes are believed (pure);
//! - `security`: the identity, key and limits of [`Security`];
//! - `vehicle`: telemetry per system id (pure);
//! - `frame`: the mission frame ↔ MAVLink positions (pure);
//! - `stream`: the setpoint streams, on a thread of their own (in lockstep, a task);
//! - `command`: COMMAND_LONG with ACK, retry and confirmation in telemetry, and the commands
//!   the procedures send;
//! - `preflight`: [`Fleet::connect`] and the checks before anything flies;
//! - `takeoff`: the take-off, the relaunch, and taking a flying vehicle back into OFFBOARD;
//! - `landing`: the flight home and the landing over it;
//! - `failsafe`: RTL (or LAND, or a disarm) for one vehicle or all, until they are down;
//! - `carrot`: the moving target a vehicle follows;
//! - `param`: parameter reads (what PX4 does on offboard and link loss, where its Return flies)
//!   and the SIM_SPEEDUP check;
//! - `setup_signing`: putting the key on the vehicles;
//! - `config`: what the fleet connects to, and the checks of it;
//! - `shared`: the state the handle, the tasks and the procedures share, and the waits on it;
//! - `tasks`: the receivers, the HEARTBEAT and the watchdog;
//! - `error`: [`FleetError`], each naming its vehicle, and [`Missing`];
//! - `fuzz` (tests only): the receive path against hostile input.
//!
//! Tasks (stopped when the last clone of the [`Fleet`] is dropped): one receiver per socket,
//! the executor's HEARTBEAT at 1 Hz (MAV_TYPE_GCS, [`Security::system_id`], component 190:
//! routers and PX4 only send to peers they have heard), a lost-vehicle watchdog, and the
//! setpoint streams of every vehicle on their own OS thread, so that nothing else the process
//! does (the flight loop, a dry run's stub, telemetry) can delay them.
//!
//! ## Lockstep
//! With [`FleetConfig::pace`] [`Pace::Lockstep`], on a current-thread runtime with paused time
//! (Tokio's `start_paused`), the setpoint streams are a task beside the others, so the fleet
//! and a stub on the same runtime advance together in mission time, over the same UDP
//! sockets: nothing depends on how loaded the machine is, and a flight takes as long as its
//! computation. The tests fly that way (`tests/fleet.rs`); real vehicles fly at wall pace.
//!
//! ## Flight sequence, and the PX4 behaviour it relies on
//! - **Take-off is OFFBOARD from the ground**, not NAV_TAKEOFF then OFFBOARD: the stream starts
//!   holding the vehicle's x, y at its altitude; after more than 1 s of it the vehicle is armed
//!   and switched to OFFBOARD, and PX4's position controller climbs to the setpoint with its
//!   own take-off ramp. One mode transition instead of three (AUTO.TAKEOFF → AUTO.LOITER →
//!   OFFBOARD, each of which can be refused or lost), and the altitude goes through the same
//!   global-relative setpoint path as every later target. PX4 accepts OFFBOARD only with a live
//!   stream, so the stream comes first; arming comes right before the switch, so the time armed
//!   on the ground stays far below COM_DISARM_PRFLT (if PX4 disarms anyway, take-off re-arms).
//! - **Commands are confirmed by telemetry**: arming by the HEARTBEAT's armed flag, a mode by
//!   its `custom_mode`, not by COMMAND_ACK alone (see `command`).
//! - **Landing** flies to home (x, y at the transit altitude) in OFFBOARD, hovers centred within
//!   0.3 m (PX4 lands where it is), then sends NAV_LAND.
//!   The stream goes on until the HEARTBEAT shows AUTO.LAND (stopping earlier would trip the
//!   offboard-loss failsafe); done when EXTENDED_SYS_STATE says ON_GROUND and the vehicle is
//!   disarmed (PX4 disarms by itself, COM_DISARM_LAND). A vehicle found outside OFFBOARD is
//!   brought home with RTL instead.
//! - **Quiet**: no telemetry for [`QUIET_AFTER_S`] (0.5 s; grown in a stall, as below): still
//!   the executor's, but its offboard-loss failsafe may take it next, so the executor keeps the
//!   others clear of where PX4 would fly it until it is heard again ([`VehicleStatus::quiet`]).
//! - **Lost**: no telemetry for `lost_after_s`. Its setpoints stop, so PX4's offboard-loss
//!   failsafe (hold, then land or RTL) takes a vehicle the executor can no longer watch. When
//!   nothing at all was received for that long, the executor itself may have stalled (its
//!   messages wait in the socket), so the time-out then grows by [`STALL_FLOOR_WALL_S`] of wall
//!   time, and stays grown for that long once messages come again (the first of the backlog
//!   comes before the others): one silent vehicle among talking ones is lost at once, a stall
//!   loses nobody.
//! - **Held after a lapse**: a vehicle that drops into Hold (AUTO.LOITER, COM_OBL_RC_ACT = 5)
//!   while, or right after, the executor's setpoints to it lapsed ([`VehicleStatus::starved`])
//!   was put there by its offboard-loss failsafe, so by the executor, not by a pilot: the
//!   landing takes it back into OFFBOARD where it holds instead of sending it RTL, and the
//!   executor's flight loop does the same mid-mission. Any other mode outside OFFBOARD is left
//!   to PX4 and the pilot.
//! - **return_all**: NAV_RETURN_TO_LAUNCH to every vehicle not landed (NAV_LAND if RTL is
//!   refused, disarm if still on the ground), then waits until they are down and disarmed.

mod carrot;
mod command;
mod config;
mod error;
mod failsafe;
mod frame;
#[cfg(test)]
mod fuzz;
mod ingress;
mod landing;
mod link;
mod param;
mod plausibility;
mod preflight;
mod security;
mod setup_signing;
mod shared;
mod stream;
mod takeoff;
mod tasks;
mod vehicle;

pub use carrot::{Carrot, Motion};
pub use config::{check_networks, Endpoint, FleetConfig, NetworkError, PX4_SITL_MAX_VEHICLES};
pub use error::{FleetError, Missing};
pub use landing::{AtHome, HOME_CENTRE_M};
pub use param::{some_of, NotHolding, SpeedupError, SpeedupMismatch};
pub use security::{Security, DEFAULT_SYSTEM_ID};
pub use setup_signing::{install_key, Failed, Keyed, SetupError, SigningSetup};
pub use shared::{QUIET_AFTER_S, STALL_FLOOR_WALL_S};
pub use stream::{STARVED_GAP_S, STARVED_RECENT_S, STARVED_RECENT_WALL_S};
pub use swarm_px4::{Clock, FlightMode, LandedState, Layout, LayoutError, NetworkId, Pace, VehicleAddr};
pub use vehicle::{StoppingPoint, VehicleStatus};

use shared::Shared;
use std::sync::Arc;
use swarm_px4::lock;
use tasks::Tasks;

/// Sets the calling thread's niceness (Linux: per thread; threads it spawns inherit it).
/// Raising priority (below 0) needs CAP_SYS_NICE or root; callers log a refusal and go on.
pub fn set_thread_niceness(nice: i32) -> std::io::Result<()> {
    // SAFETY: setpriority() has no memory effects; `who` 0 is the calling thread on Linux.
    match unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, nice) } {
        0 => Ok(()),
        _ => Err(std::io::Error::last_os_error()),
    }
}

/// Link statistics of one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkStats {
    pub vehicle: usize,
    pub network: NetworkId,
    pub system_id: u8,
    /// Messages sent to it (commands and setpoints; the HEARTBEAT goes per address).
    pub sent: u64,
    pub received: u64,
    /// Setpoints per mission second over the last second (0 when not streaming).
    pub setpoint_rate_hz: f64,
    /// Largest interval between two consecutive setpoints so far, mission seconds.
    pub max_setpoint_gap_s: f64,
    /// Frames claiming this vehicle that were not from it (another address; with signing, a
    /// missing, bad or replayed signature): dropped.
    pub spoofed: u64,
    /// Positions and homes rejected as implausible jumps.
    pub implausible: u64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct FleetStats {
    pub vehicles: Vec<LinkStats>,
    /// Frames from systems or components outside the fleet, and malformed data.
    pub ignored_frames: u64,
}

/// A connected fleet. Cheap to clone (all clones drive the same vehicles); the tasks stop
/// when the last clone is dropped.
#[derive(Clone)]
pub struct Fleet {
    shared: Arc<Shared>,
    _tasks: Arc<Tasks>,
}

impl Fleet {
    pub fn clock(&self) -> Clock {
        self.shared.clock
    }

    pub fn vehicles(&self) -> usize {
        self.shared.vehicles.len()
    }

    /// From the next setpoint on, `vehicle` follows `target`. Non-blocking. Ignored (and
    /// logged) for an unknown vehicle, a non-finite target, or a vehicle not flying (take-off
    /// starts the stream; a landed vehicle stays down).
    pub fn set_target(&self, vehicle: usize, target: Carrot) {
        let Some(slot) = self.shared.vehicles.get(vehicle) else {
            tracing::warn!(vehicle, "set_target: no such vehicle");
            return;
        };
        if !target.is_finite() {
            tracing::warn!(vehicle, ?target, "set_target: target is not finite; ignored");
            return;
        }
        let flying = {
            let t = lock(&slot.telemetry);
            t.armed || t.landed_state.is_airborne()
        };
        if !flying {
            tracing::debug!(vehicle, addr = %self.shared.addr(vehicle), "set_target: vehicle is not flying; ignored");
            return;
        }
        lock(&slot.stream).set_target(target);
    }

    /// A snapshot of every vehicle, in index order.
    pub fn status(&self) -> Vec<VehicleStatus> {
        let now = self.shared.clock.now_s();
        (0..self.vehicles()).map(|v| self.shared.status(v, now)).collect()
    }

    /// Resolves on the next received message or lost/found transition after the call.
    pub async fn changed(&self) {
        self.shared.notify.notified().await;
    }

    /// Vehicles silent for more than `lost_after_s`.
    pub fn lost(&self) -> Vec<usize> {
        let s = &self.shared;
        let now = s.clock.now_s();
        (0..s.vehicles.len()).filter(|&v| lock(&s.vehicles[v].telemetry).is_lost(now, s.lost_after_s(now))).collect()
    }

    pub fn stats(&self) -> FleetStats {
        let s = &self.shared;
        let now = s.clock.now_s();
        let vehicles = (0..s.vehicles.len())
            .map(|v| {
                let (sent, received) = s.link.counts(v);
                let (setpoint_rate_hz, max_setpoint_gap_s) = {
                    let stream = lock(&s.vehicles[v].stream);
                    (stream.rate_hz(now), stream.max_gap_s())
                };
                let addr = s.addr(v);
                LinkStats {
                    vehicle: v,
                    network: addr.network,
                    system_id: addr.system_id,
                    sent,
                    received,
                    setpoint_rate_hz,
                    max_setpoint_gap_s,
                    spoofed: s.link.refused(v).spoofed,
                    implausible: lock(&s.vehicles[v].telemetry).implausible,
                }
            })
            .collect();
        FleetStats { vehicles, ignored_frames: s.link.ignored() }
    }
}
