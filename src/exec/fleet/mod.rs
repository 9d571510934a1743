//! The executor's MAVLink side: flies N PX4 vehicles in OFFBOARD over UDP.
//!
//! [`Fleet`] is the whole interface: [`Fleet::connect`], [`Fleet::take_off`],
//! [`Fleet::set_target`], telemetry ([`Fleet::status`], [`Fleet::changed`], [`Fleet::lost`]),
//! [`Fleet::fly_home`] and [`Fleet::land`] (or both, [`Fleet::land_at_home`]), the failsafes
//! [`Fleet::return_one`] and [`Fleet::return_all`], and [`Fleet::stats`]. Positions
//! are in the mission frame ([`Enu`]); every time, timeout and rate is in mission seconds
//! ([`Clock`]: wall time × speedup, shared with the SITL stub's definition).
//!
//! PX4's protocol itself (flight modes and their `custom_mode`, ids, frame encoding and
//! signing, the clock) is `swarm_px4`'s, the one definition the SITL stub uses too.
//!
//! Modules, one concern each:
//! - `link`: UDP sockets, encoding and decoding with our identity and key, routing by system id;
//! - `ingress`: which frames are believed (pinned routes, signatures; pure);
//! - `plausibility`: which positions and homes are believed (pure);
//! - `security`: the identity, key and limits of [`Security`];
//! - `vehicle`: telemetry per system id (pure);
//! - `frame`: the mission frame ↔ MAVLink positions (pure);
//! - `stream`: the setpoint streams, on a thread of their own;
//! - `command`: COMMAND_LONG with ACK, retry and confirmation in telemetry;
//! - `procedure`: take-off, the flight home, landing and RTL;
//! - `carrot`: the moving target a vehicle follows;
//! - `param`: parameter reads and the SIM_SPEEDUP check;
//! - `setup_signing`: putting the key on the vehicles;
//! - `config`: what the fleet connects to, and the checks of it;
//! - `error`.
//!
//! Tasks (stopped when the last clone of the [`Fleet`] is dropped): one receiver per socket,
//! the executor's HEARTBEAT at 1 Hz (MAV_TYPE_GCS, [`Security::system_id`], component 190:
//! routers and PX4 only send to peers they have heard), a lost-vehicle watchdog, and the
//! setpoint streams of every vehicle on their own OS thread, so that nothing else the process
//! does (the flight loop, a dry run's stub, telemetry) can delay them.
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
//! - **Lost**: no telemetry for `lost_after_s`. Its setpoints stop, so PX4's offboard-loss
//!   failsafe (hold, then land or RTL) takes a vehicle the executor can no longer watch. When
//!   nothing at all was received for that long, the executor itself may have stalled (its
//!   messages wait in the socket), so the time-out then grows by [`STALL_FLOOR_WALL_S`] of wall
//!   time: one silent vehicle among talking ones is lost at once, a stall loses nobody.
//! - **return_all**: NAV_RETURN_TO_LAUNCH to every vehicle not landed (NAV_LAND if RTL is
//!   refused, disarm if still on the ground), then waits until they are down and disarmed.

mod carrot;
mod command;
mod config;
mod error;
mod frame;
#[cfg(test)]
mod fuzz;
mod ingress;
mod link;
mod param;
mod plausibility;
mod procedure;
mod security;
mod setup_signing;
mod stream;
mod vehicle;

pub use carrot::{Carrot, Motion};
pub use config::{Endpoint, FleetConfig, PX4_SITL_MAX_VEHICLES};
pub use error::{FleetError, Missing};
pub use frame::Enu;
pub use param::{SpeedupError, SpeedupMismatch};
pub use procedure::{AtHome, HOME_CENTRE_M};
pub use security::{Security, DEFAULT_SYSTEM_ID};
pub use setup_signing::{install_key, Failed, Keyed, SetupError, SigningSetup};
pub use swarm_px4::{Clock, FlightMode, LandedState};
pub use vehicle::VehicleStatus;

use command::Command;
use link::{Identity, Link, LinkSetup, Received};
use mavlink::dialects::common::*;
use mavlink::MessageData;
use plausibility::Plausibility;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use stream::StreamState;
use swarm_px4::{lock, system_id};
use tokio::sync::{broadcast, Notify};
use tokio::task::{JoinHandle, JoinSet};
use vehicle::Telemetry;

/// Deadline of the requests for missing telemetry at connect.
const TELEMETRY_REQUEST_TIMEOUT_S: f64 = 5.0;
const HEARTBEAT_PERIOD_S: f64 = 1.0;
/// Link statistics of one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkStats {
    pub vehicle: usize,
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

/// The fleet's async tasks and its setpoint thread, stopped together on drop.
struct Tasks {
    tasks: Vec<JoinHandle<()>>,
    _streams: stream::StreamThread,
}

impl Drop for Tasks {
    fn drop(&mut self) {
        for task in &self.tasks {
            task.abort();
        }
    }
}

/// State shared by the [`Fleet`] handle and its tasks.
pub(crate) struct Shared {
    pub config: FleetConfig,
    pub clock: Clock,
    pub link: Link,
    pub vehicles: Vec<Slot>,
    /// Woken on every received message and on every lost/found transition.
    pub notify: Notify,
    /// Every COMMAND_ACK addressed to the executor, with its vehicle index.
    pub acks: broadcast::Sender<(usize, COMMAND_ACK_DATA)>,
    pub params: param::ParamValues,
    pub plausibility: Plausibility,
    /// Mission time of the last message from any vehicle (f64 bits).
    pub last_received_s: AtomicU64,
}

/// With the whole fleet silent at once, a vehicle is lost only after this much more wall time
/// (the executor's own stall, not theirs, is the likelier cause).
pub const STALL_FLOOR_WALL_S: f64 = 2.0;

#[derive(Default)]
pub(crate) struct Slot {
    pub telemetry: Mutex<Telemetry>,
    pub stream: Mutex<StreamState>,
    /// One command in flight per vehicle.
    pub command_lock: tokio::sync::Mutex<()>,
}

/// EXTENDED_SYS_STATE every 0.2 s: landing is confirmed by its landed state.
const LANDED_STATE_STREAM: Command = Command {
    what: "EXTENDED_SYS_STATE stream request",
    id: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
    params: [EXTENDED_SYS_STATE_DATA::ID as f32, 200_000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
};
const REQUEST_HOME: Command = Command {
    what: "request of HOME_POSITION",
    id: MavCmd::MAV_CMD_REQUEST_MESSAGE,
    params: [HOME_POSITION_DATA::ID as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
};

impl Fleet {
    /// Binds the endpoints, starts the tasks, and waits until every expected system id has sent
    /// a HEARTBEAT and a GLOBAL_POSITION_INT (PX4 sends positions only with a valid global
    /// estimate, which global setpoints need). Then asks for what has not arrived yet of
    /// EXTENDED_SYS_STATE and HOME_POSITION (not fatal). Mission time 0 is the call.
    pub async fn connect(config: FleetConfig) -> Result<Fleet, FleetError> {
        config.validate()?;
        let clock = Clock::start(config.speedup);
        let security = &config.security;
        let setup = LinkSetup {
            vehicles: config.vehicles,
            identity: Identity { system_id: security.system_id, component_id: Identity::COMPONENT_ID },
            key: security.signing_key.as_ref(),
            fixed: &security.fixed_routes,
            lost_after_s: config.lost_after_s,
            clock,
        };
        let link = Link::bind(&config.endpoints, setup).await?;
        if !link.signed() {
            tracing::warn!("MAVLink links are not authenticated (no signing key): anyone who can reach the vehicles or this executor can send them commands; routes are pinned at preflight");
        }
        let (acks, _) = broadcast::channel(64);
        let shared = Arc::new(Shared {
            plausibility: Plausibility::for_fleet_speed(config.security.fleet_speed_mps),
            last_received_s: AtomicU64::new(0f64.to_bits()),
            clock,
            vehicles: (0..config.vehicles).map(|_| Slot::default()).collect(),
            config,
            link,
            notify: Notify::new(),
            acks,
            params: broadcast::channel(64).0,
        });
        let mut tasks: Vec<JoinHandle<()>> =
            (0..shared.link.sockets()).map(|socket| tokio::spawn(receive(shared.clone(), socket))).collect();
        tasks.push(tokio::spawn(heartbeat(shared.clone())));
        tasks.push(tokio::spawn(watch_lost(shared.clone())));
        let streams = match stream::StreamThread::start(shared.clone()) {
            Ok(streams) => streams,
            Err(e) => {
                tasks.iter().for_each(JoinHandle::abort);
                return Err(FleetError::Internal(format!("cannot start the setpoint thread: {e}")));
            }
        };
        // From here on, an early return drops `fleet` and so stops the tasks.
        let fleet = Fleet { shared, _tasks: Arc::new(Tasks { tasks, _streams: streams }) };
        fleet.shared.wait_connected().await?;
        let mut all = JoinSet::new();
        for v in 0..fleet.vehicles() {
            let shared = fleet.shared.clone();
            all.spawn(async move { shared.complete_telemetry(v).await });
        }
        while all.join_next().await.is_some() {}
        Ok(fleet)
    }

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
            tracing::debug!(vehicle, system_id = system_id(vehicle), "set_target: vehicle is not flying; ignored");
            return;
        }
        lock(&slot.stream).set_target(target);
    }

    /// A snapshot of every vehicle, in index order.
    pub fn status(&self) -> Vec<VehicleStatus> {
        let s = &self.shared;
        let now = s.clock.now_s();
        s.vehicles
            .iter()
            .enumerate()
            .map(|(v, slot)| lock(&slot.telemetry).status(v, now, s.lost_after_s(now)))
            .collect()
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
                LinkStats {
                    vehicle: v,
                    system_id: system_id(v),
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

impl Shared {
    fn telemetry(&self, vehicle: usize) -> Telemetry {
        lock(&self.vehicles[vehicle].telemetry).clone()
    }

    fn is_lost(&self, t: &Telemetry) -> bool {
        let now = self.clock.now_s();
        t.is_lost(now, self.lost_after_s(now))
    }

    /// The silence after which a vehicle is lost at `now` (see the module docs).
    pub(crate) fn lost_after_s(&self, now: f64) -> f64 {
        let after_s = self.config.lost_after_s;
        let last = f64::from_bits(self.last_received_s.load(Ordering::Relaxed));
        match now - last > after_s {
            true => after_s + STALL_FLOOR_WALL_S * self.clock.speedup(),
            false => after_s,
        }
    }

    fn check_index(&self, vehicle: usize) -> Result<(), FleetError> {
        if vehicle < self.vehicles.len() {
            Ok(())
        } else {
            Err(FleetError::NoSuchVehicle { vehicle, vehicles: self.vehicles.len() })
        }
    }

    fn lost_error(&self, vehicle: usize) -> FleetError {
        FleetError::Lost { vehicle, system_id: system_id(vehicle), after_s: self.config.lost_after_s }
    }

    /// Waits up to `timeout_s` for `f` to hold, re-checking on every change; false on timeout.
    pub(crate) async fn wait_until(&self, timeout_s: f64, f: impl Fn() -> bool) -> bool {
        let until = self.clock.now_s() + timeout_s;
        loop {
            let notified = self.notify.notified();
            tokio::pin!(notified);
            // Registered before the check, so a change in between still wakes us.
            notified.as_mut().enable();
            if f() {
                return true;
            }
            let left = until - self.clock.now_s();
            if left <= 0.0 {
                return false;
            }
            tokio::select! {
                _ = &mut notified => {}
                _ = self.clock.sleep(left) => {}
            }
        }
    }

    /// [`Shared::wait_until`] on one vehicle's telemetry and lost flag.
    async fn wait_vehicle(&self, vehicle: usize, timeout_s: f64, f: impl Fn(&Telemetry, bool) -> bool) -> bool {
        self.wait_until(timeout_s, || {
            let t = lock(&self.vehicles[vehicle].telemetry);
            f(&t, self.is_lost(&t))
        })
        .await
    }

    /// A message from `vehicle`'s autopilot.
    fn on_message(&self, received: Received) {
        let now = self.clock.now_s();
        self.last_received_s.store(now.to_bits(), Ordering::Relaxed);
        let Received { vehicle, msg, alive_only } = received;
        if alive_only {
            lock(&self.vehicles[vehicle].telemetry).last_heard_s = Some(now);
            self.notify.notify_waiters();
            return;
        }
        let us = self.link.identity();
        match &msg {
            // Ours only: QGC or MAVSDK on the same vehicle get their own ACKs.
            MavMessage::COMMAND_ACK(ack)
                if ack.target_system == us.system_id && ack.target_component == us.component_id =>
            {
                // No receiver (no command waiting) is fine.
                let _ = self.acks.send((vehicle, ack.clone()));
            }
            MavMessage::PARAM_VALUE(p) => {
                let _ = self.params.send((vehicle, p.clone()));
            }
            MavMessage::STATUSTEXT(s) => {
                let text = s.text.to_str().unwrap_or("(not UTF-8)");
                use MavSeverity::*;
                if matches!(
                    s.severity,
                    MAV_SEVERITY_EMERGENCY
                        | MAV_SEVERITY_ALERT
                        | MAV_SEVERITY_CRITICAL
                        | MAV_SEVERITY_ERROR
                        | MAV_SEVERITY_WARNING
                ) {
                    tracing::warn!(vehicle, system_id = system_id(vehicle), "PX4: {text}");
                } else {
                    tracing::debug!(vehicle, system_id = system_id(vehicle), "PX4: {text}");
                }
            }
            _ => {}
        }
        let (before, after) = {
            let mut t = lock(&self.vehicles[vehicle].telemetry);
            let before = (t.mode(), t.armed);
            t.apply(&msg, now, &self.config.origin, &self.plausibility);
            (before, (t.mode(), t.armed))
        };
        let sysid = system_id(vehicle);
        if let (Some(from), Some(to)) = (before.0, after.0) {
            if from != to {
                tracing::info!(vehicle, system_id = sysid, "mode {from} -> {to}");
            }
        }
        if before.0.is_some() && before.1 != after.1 {
            tracing::info!(vehicle, system_id = sysid, "{}", if after.1 { "armed" } else { "disarmed" });
        }
        self.notify.notify_waiters();
    }

    async fn wait_connected(&self) -> Result<(), FleetError> {
        let ready = |t: &Telemetry| t.has_heartbeat() && t.position.is_some();
        let all_ready = || self.vehicles.iter().all(|slot| ready(&lock(&slot.telemetry)));
        if !self.wait_until(self.config.connect_timeout_s, all_ready).await {
            let missing = self
                .vehicles
                .iter()
                .enumerate()
                .filter_map(|(v, slot)| {
                    let t = lock(&slot.telemetry);
                    let what = match (t.has_heartbeat(), t.position.is_some()) {
                        (true, true) => return None,
                        (false, false) => "HEARTBEAT and GLOBAL_POSITION_INT",
                        (false, true) => "HEARTBEAT",
                        (true, false) => "GLOBAL_POSITION_INT",
                    };
                    Some(Missing { system_id: system_id(v), what })
                })
                .collect();
            return Err(self.connect_error(missing));
        }
        for v in 0..self.vehicles.len() {
            let t = self.telemetry(v);
            let addr = self.link.address(v).map_or_else(|| "?".to_string(), |a| a.to_string());
            let mode = t.mode().map_or_else(String::new, |m| m.to_string());
            tracing::info!(vehicle = v, system_id = system_id(v), %addr, %mode, "connected");
            if !t.is_px4 {
                tracing::warn!(
                    vehicle = v,
                    system_id = system_id(v),
                    "autopilot is not PX4: flight modes are decoded as PX4's"
                );
            }
        }
        Ok(())
    }

    /// Why preflight failed: vehicles whose frames were refused for bad signatures (the wrong
    /// key), else ones that sent only unsigned frames to a signed link (no key), else the ones
    /// that did not report.
    fn connect_error(&self, missing: Vec<Missing>) -> FleetError {
        let timeout_s = self.config.connect_timeout_s;
        let refused = |count: fn(&link::Refused) -> u64| -> Vec<(u8, u64)> {
            missing
                .iter()
                .map(|m| (m.system_id, count(&self.link.refused(usize::from(m.system_id) - 1))))
                .filter(|&(_, n)| n > 0)
                .collect()
        };
        let (unverified, unsigned) = (refused(|r| r.bad_signatures), refused(|r| r.unsigned));
        if !unverified.is_empty() {
            FleetError::BadSignatures { timeout_s, vehicles: unverified }
        } else if !unsigned.is_empty() {
            FleetError::Unsigned { timeout_s, vehicles: unsigned }
        } else {
            FleetError::ConnectTimeout { timeout_s, missing }
        }
    }

    /// Makes sure the landed state and home of `vehicle` are known, asking for them if they
    /// have not arrived yet (PX4 streams both, at low rates and depending on the link's
    /// MAVLink mode). Not fatal: a refusal is logged, and landing asks for home again.
    async fn complete_telemetry(&self, vehicle: usize) {
        let requests = [
            command::run(
                self,
                vehicle,
                LANDED_STATE_STREAM,
                |t| t.landed_state != LandedState::Undefined,
                TELEMETRY_REQUEST_TIMEOUT_S,
            )
            .await,
            command::run(self, vehicle, REQUEST_HOME, |t| t.home.is_some(), TELEMETRY_REQUEST_TIMEOUT_S).await,
        ];
        for e in requests.into_iter().filter_map(Result::err) {
            tracing::warn!("{e}");
        }
    }
}

/// Receiver task of one socket.
async fn receive(shared: Arc<Shared>, socket: usize) {
    let mut buf = vec![0u8; 65_536];
    loop {
        for received in shared.link.recv(socket, &mut buf).await {
            shared.on_message(received);
        }
    }
}

/// The executor's own HEARTBEAT, to every address heard from.
async fn heartbeat(shared: Arc<Shared>) {
    let msg = link::gcs_heartbeat();
    let mut ticker = shared.clock.interval(HEARTBEAT_PERIOD_S);
    loop {
        ticker.tick().await;
        shared.link.send_to_all(&msg);
    }
}

/// Logs lost/found transitions and wakes waiters on them (silence produces no message).
async fn watch_lost(shared: Arc<Shared>) {
    let after_s = shared.config.lost_after_s;
    let mut was_lost = vec![false; shared.vehicles.len()];
    let mut ticker = shared.clock.interval(after_s / 10.0);
    loop {
        ticker.tick().await;
        let now = shared.clock.now_s();
        let lost_after_s = shared.lost_after_s(now);
        let mut changed = false;
        for (v, slot) in shared.vehicles.iter().enumerate() {
            let (lost, silent_s) = {
                let t = lock(&slot.telemetry);
                (t.is_lost(now, lost_after_s), t.last_heard_s.map_or(0.0, |h| now - h))
            };
            if lost != was_lost[v] {
                was_lost[v] = lost;
                changed = true;
                if lost {
                    tracing::warn!(vehicle = v, system_id = system_id(v), "lost: no telemetry for {silent_s:.1} s");
                } else {
                    tracing::info!(vehicle = v, system_id = system_id(v), "heard again");
                }
            }
        }
        if changed {
            shared.notify.notify_waiters();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::GeoOrigin;

    const ORIGIN: GeoOrigin = GeoOrigin::PX4_SITL_HOME;

    #[test]
    fn px4_sitl_layout_and_validation() {
        let c = FleetConfig::px4_sitl(3, ORIGIN);
        assert_eq!(c.endpoints[2], Endpoint::Udp { listen: "0.0.0.0:14542".parse().unwrap() });
        c.validate().unwrap();
        for bad in [
            FleetConfig { vehicles: 0, ..c.clone() },
            FleetConfig { vehicles: 255, ..c.clone() },
            FleetConfig { endpoints: vec![], ..c.clone() },
            FleetConfig { speedup: 0.0, ..c.clone() },
            FleetConfig { setpoint_rate_hz: 5.0, ..c.clone() },
            FleetConfig { lost_after_s: f64::NAN, ..c.clone() },
        ] {
            assert!(matches!(bad.validate(), Err(FleetError::Config(_))), "{bad:?}");
        }
    }

    #[test]
    fn offboard_command_is_px4_custom_mode_6() {
        assert_eq!(procedure::OFFBOARD.params[..3], [1.0, 6.0, 0.0]);
        assert_eq!(REQUEST_HOME.params[0], 242.0);
    }
}
