//! The state the [`Fleet`](super::Fleet) handle, its tasks and its procedures share
//! ([`Shared`]): the configuration, the clock, the link, each vehicle's [`Slot`] (telemetry,
//! setpoint stream, command lock), the channels of COMMAND_ACK and PARAM_VALUE, and the
//! notification of every change; and the waits on it (a condition until a time-out, re-checked
//! on every change), and when a vehicle counts as quiet or lost.

use super::link::Link;
use super::param;
use super::plausibility::Plausibility;
use super::stream::{StreamState, STARVED_RECENT_S, STARVED_RECENT_WALL_S};
use super::vehicle::{Telemetry, VehicleStatus};
use super::{FleetConfig, FleetError};
use mavlink::dialects::common::COMMAND_ACK_DATA;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use swarm_px4::{lock, Clock, VehicleAddr};
use tokio::sync::{broadcast, Notify};

/// State shared by the [`super::Fleet`] handle and its tasks.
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
    /// Mission time at which messages came again after the whole fleet was silent for longer
    /// than `lost_after_s` (f64 bits).
    pub silence_ended_s: AtomicU64,
}

/// Slack of every flight phase's time-out (the climb, the flight home, the descent), beyond
/// its distance at a deliberately slow rate.
pub(crate) const PHASE_SLACK_S: f64 = 30.0;

/// With the whole fleet silent at once, and for as long after messages come again (the
/// others' wait in the socket behind the first), a vehicle is lost only after this much more
/// wall time: the executor's own stall, not theirs, is the likelier cause.
pub const STALL_FLOOR_WALL_S: f64 = 2.0;

/// The silence after which a vehicle is quiet (mission s, at most `lost_after_s`, and grown as
/// that is): half of PX4's default COM_OF_LOSS_T (1 s, src/modules/commander/commander_params.yaml),
/// so that the executor knows before PX4's offboard-loss failsafe may take the vehicle.
pub const QUIET_AFTER_S: f64 = 0.5;

/// The silence after which a vehicle is lost at `now`: `after_s`, grown by `floor_s` while
/// nothing at all has been received for `after_s` and for `floor_s` after messages came again
/// (at `silence_ended`).
fn lost_after(after_s: f64, floor_s: f64, now: f64, last_received: f64, silence_ended: f64) -> f64 {
    match now - last_received > after_s || now - silence_ended < floor_s {
        true => after_s + floor_s,
        false => after_s,
    }
}

#[derive(Default)]
pub(crate) struct Slot {
    pub telemetry: Mutex<Telemetry>,
    pub stream: Mutex<StreamState>,
    /// One command in flight per vehicle.
    pub command_lock: tokio::sync::Mutex<()>,
}

impl Shared {
    pub(super) fn telemetry(&self, vehicle: usize) -> Telemetry {
        lock(&self.vehicles[vehicle].telemetry).clone()
    }

    pub(super) fn is_lost(&self, t: &Telemetry) -> bool {
        let now = self.clock.now_s();
        t.is_lost(now, self.lost_after_s(now))
    }

    /// The silence after which a vehicle is lost at `now` (see the module docs).
    pub(crate) fn lost_after_s(&self, now: f64) -> f64 {
        self.silent_after_s(self.config.lost_after_s, now)
    }

    /// ... and quiet ([`QUIET_AFTER_S`]).
    fn quiet_after_s(&self, now: f64) -> f64 {
        self.silent_after_s(QUIET_AFTER_S.min(self.config.lost_after_s), now)
    }

    /// `after_s`, grown at `now` while the whole fleet is silent (see the module docs).
    fn silent_after_s(&self, after_s: f64, now: f64) -> f64 {
        let last = f64::from_bits(self.last_received_s.load(Ordering::Relaxed));
        let ended = f64::from_bits(self.silence_ended_s.load(Ordering::Relaxed));
        let floor_s = STALL_FLOOR_WALL_S * self.clock.speedup();
        lost_after(after_s, floor_s, now, last, ended)
    }

    /// `vehicle`'s snapshot at `now`.
    pub(crate) fn status(&self, vehicle: usize, now: f64) -> VehicleStatus {
        let starved = self.starved(vehicle, now);
        lock(&self.vehicles[vehicle].telemetry).status(
            vehicle,
            self.addr(vehicle),
            now,
            (self.quiet_after_s(now), self.lost_after_s(now)),
            starved,
        )
    }

    /// Whether `vehicle`'s setpoints lapsed at `now` or a moment before ([`StreamState::starved`]),
    /// a moment being [`STARVED_RECENT_S`] or [`STARVED_RECENT_WALL_S`] of wall time.
    pub(crate) fn starved(&self, vehicle: usize, now: f64) -> bool {
        let recent_s = STARVED_RECENT_S.max(STARVED_RECENT_WALL_S * self.clock.speedup());
        lock(&self.vehicles[vehicle].stream).starved(now, recent_s)
    }

    /// Notes a message received at `now` (see [`Shared::lost_after_s`]).
    pub(crate) fn note_received(&self, now: f64) {
        let last = f64::from_bits(self.last_received_s.swap(now.to_bits(), Ordering::Relaxed));
        if now - last > self.config.lost_after_s {
            self.silence_ended_s.store(now.to_bits(), Ordering::Relaxed);
        }
    }

    pub(super) fn check_index(&self, vehicle: usize) -> Result<(), FleetError> {
        if vehicle < self.vehicles.len() {
            Ok(())
        } else {
            Err(FleetError::NoSuchVehicle { vehicle, vehicles: self.vehicles.len() })
        }
    }

    /// Where `vehicle` is on the air.
    pub(crate) fn addr(&self, vehicle: usize) -> VehicleAddr {
        self.config.layout.addr(vehicle)
    }

    pub(super) fn lost_error(&self, vehicle: usize) -> FleetError {
        FleetError::Lost { vehicle, addr: self.addr(vehicle), after_s: self.config.lost_after_s }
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
    pub(super) async fn wait_vehicle(
        &self,
        vehicle: usize,
        timeout_s: f64,
        f: impl Fn(&Telemetry, bool) -> bool,
    ) -> bool {
        self.wait_until(timeout_s, || {
            let t = lock(&self.vehicles[vehicle].telemetry);
            f(&t, self.is_lost(&t))
        })
        .await
    }

    /// Waits until `vehicle` is on the ground and disarmed.
    pub(super) async fn wait_down(&self, vehicle: usize, timeout_s: f64, what: &'static str) -> Result<(), FleetError> {
        self.wait_vehicle(vehicle, timeout_s, |t, lost| t.landed_and_disarmed() || lost).await;
        let t = self.telemetry(vehicle);
        if t.landed_and_disarmed() {
            Ok(())
        } else if self.is_lost(&t) {
            Err(self.lost_error(vehicle))
        } else {
            Err(FleetError::Timeout { vehicle, addr: self.addr(vehicle), what, timeout_s })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::lost_after;

    #[test]
    fn a_fleet_wide_silence_grows_the_time_out_until_a_floor_after_it_ended() {
        let (after, floor) = (2.0, 20.0);
        assert_eq!(lost_after(after, floor, 100.0, 99.9, f64::NEG_INFINITY), 2.0, "the fleet talks");
        assert_eq!(lost_after(after, floor, 100.0, 97.0, f64::NEG_INFINITY), 22.0, "nothing heard for 3 s");
        // Messages came again at 100 s after 15 s of silence: the others' are still in the socket.
        assert_eq!(lost_after(after, floor, 100.1, 100.05, 100.0), 22.0);
        assert_eq!(lost_after(after, floor, 119.9, 119.8, 100.0), 22.0);
        assert_eq!(lost_after(after, floor, 120.0, 119.9, 100.0), 2.0, "the floor is over");
    }
}
