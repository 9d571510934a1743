//! The fleet's background work: one receiver per socket, which takes every message into its
//! vehicle's telemetry ([`Shared::on_message`]), the executor's HEARTBEAT, and the
//! lost-vehicle watchdog; [`Tasks`] stops them, and the setpoint streams, when dropped.

use super::link::{self, Received};
use super::shared::Shared;
use super::stream;
use mavlink::dialects::common::{MavMessage, MavSeverity};
use std::sync::Arc;
use swarm_px4::lock;
use tokio::task::JoinHandle;

const HEARTBEAT_PERIOD_S: f64 = 1.0;

/// The fleet's async tasks and its setpoint streams, stopped together on drop.
pub(super) struct Tasks {
    tasks: Vec<JoinHandle<()>>,
    _streams: stream::Streams,
}

impl Drop for Tasks {
    fn drop(&mut self) {
        for task in &self.tasks {
            task.abort();
        }
    }
}

impl Tasks {
    /// Starts the receivers, the HEARTBEAT, the watchdog and the setpoint streams.
    pub(super) fn start(shared: &Arc<Shared>) -> std::io::Result<Tasks> {
        let mut tasks: Vec<JoinHandle<()>> =
            (0..shared.link.sockets()).map(|socket| tokio::spawn(receive(shared.clone(), socket))).collect();
        tasks.push(tokio::spawn(heartbeat(shared.clone())));
        tasks.push(tokio::spawn(watch_lost(shared.clone())));
        match stream::Streams::start(shared.clone()) {
            Ok(streams) => Ok(Tasks { tasks, _streams: streams }),
            Err(e) => {
                tasks.iter().for_each(JoinHandle::abort);
                Err(e)
            }
        }
    }
}

impl Shared {
    /// A message from `vehicle`'s autopilot.
    fn on_message(&self, received: Received) {
        let now = self.clock.now_s();
        self.note_received(now);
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
                    tracing::warn!(vehicle, addr = %self.addr(vehicle), "PX4: {text}");
                } else {
                    tracing::debug!(vehicle, addr = %self.addr(vehicle), "PX4: {text}");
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
        let addr = self.addr(vehicle);
        if let (Some(from), Some(to)) = (before.0, after.0) {
            if from != to {
                tracing::info!(vehicle, %addr, "mode {from} -> {to}");
            }
        }
        if before.0.is_some() && before.1 != after.1 {
            tracing::info!(vehicle, %addr, "{}", if after.1 { "armed" } else { "disarmed" });
        }
        self.notify.notify_waiters();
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
                    tracing::warn!(vehicle = v, addr = %shared.addr(v), "lost: no telemetry for {silent_s:.1} s");
                } else {
                    tracing::info!(vehicle = v, addr = %shared.addr(v), "heard again");
                }
            }
        }
        if changed {
            shared.notify.notify_waiters();
        }
    }
}
