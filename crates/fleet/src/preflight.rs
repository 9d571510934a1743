//! Connecting ([`Fleet::connect`]): the link bound, the tasks started, then preflight: every
//! vehicle must send a HEARTBEAT and a position within the connect time-out (if not, the error
//! says why: a wrong key, no key, or silence), the landed state and home that have not
//! arrived yet are asked for, and CURRENT_MODE at 20 Hz: PX4 sends HEARTBEAT at 1 Hz and
//! refuses to send it faster (`MavlinkReceiver::set_message_interval`,
//! src/modules/mavlink/mavlink_receiver.cpp), so a mode change (a pilot's, a failsafe's) would
//! take up to a second to be seen; CURRENT_MODE (PX4 1.15 and later) shows it within 50 ms.

use super::command::{self, Command, REQUEST_HOME};
use super::link::{self, Identity, Link, LinkSetup};
use super::plausibility::Plausibility;
use super::shared::{Shared, Slot};
use super::tasks::Tasks;
use super::vehicle::Telemetry;
use super::{Fleet, FleetConfig, FleetError, LandedState, Missing};
use mavlink::dialects::common::{MavCmd, CURRENT_MODE_DATA, EXTENDED_SYS_STATE_DATA};
use mavlink::MessageData;
use std::sync::atomic::AtomicU64;
use std::sync::Arc;
use swarm_px4::VehicleAddr;
use swarm_px4::{lock, Clock};
use tokio::sync::{broadcast, Notify};
use tokio::task::JoinSet;

/// Deadline of the requests for missing telemetry at connect.
const TELEMETRY_REQUEST_TIMEOUT_S: f64 = 5.0;
/// EXTENDED_SYS_STATE every 0.2 s: landing is confirmed by its landed state.
const LANDED_STATE_STREAM: Command = Command {
    what: "EXTENDED_SYS_STATE stream request",
    id: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
    params: [EXTENDED_SYS_STATE_DATA::ID as f32, 200_000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
};
/// CURRENT_MODE every 50 ms: PX4 sends it then if the mode changed, at 2 Hz otherwise
/// (commander publishes vehicle_status on a change and every 500 ms).
const MODE_STREAM: Command = Command {
    what: "CURRENT_MODE stream request (without it, mode changes are seen at the 1 Hz HEARTBEAT)",
    id: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
    params: [CURRENT_MODE_DATA::ID as f32, 50_000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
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
            layout: config.layout,
            identity: Identity { system_id: security.system_id, component_id: Identity::COMPONENT_ID },
            key: security.signing_key.as_ref(),
            fixed: &security.fixed_routes,
            lost_after_s: config.lost_after_s,
            clock,
        };
        let link = Link::bind(&config.networks, setup).await?;
        if !link.signed() {
            tracing::warn!("MAVLink links are not authenticated (no signing key): anyone who can reach the vehicles or this executor can send them commands; routes are pinned at preflight");
        }
        let (acks, _) = broadcast::channel(64);
        let shared = Arc::new(Shared {
            plausibility: Plausibility::for_fleet_speed(config.security.fleet_speed_mps),
            last_received_s: AtomicU64::new(0f64.to_bits()),
            silence_ended_s: AtomicU64::new(f64::NEG_INFINITY.to_bits()),
            clock,
            vehicles: (0..config.layout.vehicles()).map(|_| Slot::default()).collect(),
            config,
            link,
            notify: Notify::new(),
            acks,
            params: broadcast::channel(64).0,
        });
        let tasks = Tasks::start(&shared)
            .map_err(|e| FleetError::Internal(format!("cannot start the setpoint streams: {e}")))?;
        // From here on, an early return drops `fleet` and so stops the tasks.
        let fleet = Fleet { shared, _tasks: Arc::new(tasks) };
        fleet.shared.wait_connected().await?;
        let mut all = JoinSet::new();
        for v in 0..fleet.vehicles() {
            let shared = fleet.shared.clone();
            all.spawn(async move { shared.complete_telemetry(v).await });
        }
        while all.join_next().await.is_some() {}
        Ok(fleet)
    }
}

impl Shared {
    pub(super) async fn wait_connected(&self) -> Result<(), FleetError> {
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
                    Some(Missing { addr: self.addr(v), what })
                })
                .collect();
            return Err(self.connect_error(missing));
        }
        for v in 0..self.vehicles.len() {
            let t = self.telemetry(v);
            let from = self.link.address(v).map_or_else(|| "?".to_string(), |a| a.to_string());
            let mode = t.mode().map_or_else(String::new, |m| m.to_string());
            tracing::info!(vehicle = v, addr = %self.addr(v), %from, %mode, "connected");
            if !t.is_px4 {
                tracing::warn!(
                    vehicle = v,
                    addr = %self.addr(v),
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
        let refused = |count: fn(&link::Refused) -> u64| -> Vec<(VehicleAddr, u64)> {
            missing
                .iter()
                .filter_map(|m| Some((m.addr, count(&self.link.refused(self.config.layout.vehicle(m.addr)?)))))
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
    /// MAVLink mode), and asks for its mode at 20 Hz ([`MODE_STREAM`]). Not fatal: a refusal
    /// is logged, and landing asks for home again.
    pub(super) async fn complete_telemetry(&self, vehicle: usize) {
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
            {
                let asked = self.clock.now_s();
                let streams = move |t: &Telemetry| t.current_mode_s.is_some_and(|s| s > asked);
                command::run(self, vehicle, MODE_STREAM, streams, TELEMETRY_REQUEST_TIMEOUT_S).await
            },
        ];
        for e in requests.into_iter().filter_map(Result::err) {
            tracing::warn!("{e}");
        }
    }
}
