//! Into OFFBOARD: the take-off from the ground ([`Fleet::take_off`], [`Fleet::relaunch`]) and
//! taking a vehicle that is already flying back where it is ([`Fleet::take_back`], after an
//! executor restart or when a lost vehicle rejoins), each confirmed by telemetry.
//!
//! Take-off is OFFBOARD from the ground (see the crate's "Flight sequence"): the stream holds
//! the vehicle's x, y at its altitude for `STREAM_BEFORE_OFFBOARD_S`, then the vehicle is
//! armed and switched to OFFBOARD, and PX4 climbs; done within `ALTITUDE_TOLERANCE_M` of the
//! altitude. A vehicle PX4 disarms on the ground before OFFBOARD engaged is armed again, up to
//! `TAKEOFF_ATTEMPTS` times. Taking back streams the vehicle's own position first too, then
//! switches; it never arms.
//!
//! A vehicle in the Hold of its offboard-loss failsafe while, or right after, the executor's
//! setpoints to it lapsed (a stall of the executor's, not a pilot's choice) is taken back
//! ([`Shared::flies_offboard`]): a climbing one then climbs on, and the landing goes on with
//! it instead of sending it RTL.

use super::carrot::Carrot;
use super::command::{self, arm_command, COMMAND_TIMEOUT_S, OFFBOARD};
use super::shared::{Shared, PHASE_SLACK_S};
use super::vehicle::Telemetry;
use super::{Fleet, FleetError};
use swarm_px4::{lock, FlightMode, LandedState};
use tokio::task::JoinSet;

/// How long setpoints stream before the switch to OFFBOARD (PX4 needs one recent setpoint; a
/// stream first also satisfies the stricter rule of PX4's docs, the stub's option).
const STREAM_BEFORE_OFFBOARD_S: f64 = 1.2;
/// Arm-and-switch attempts when PX4 disarms on the ground before OFFBOARD engaged.
const TAKEOFF_ATTEMPTS: usize = 3;
/// Lowest take-off altitude: below it PX4's land detector may never report the vehicle airborne.
const MIN_TAKEOFF_ALTITUDE_M: f64 = 1.0;
/// Take-off is done within this of the altitude.
const ALTITUDE_TOLERANCE_M: f64 = 0.5;
/// The climb's time-out: the altitude at this (deliberately slow) rate, plus slack.
const MIN_CLIMB_RATE_MPS: f64 = 0.5;

impl Fleet {
    /// Takes every vehicle off in parallel to its altitude (metres above its home; one per
    /// vehicle), each holding its x, y; see the module docs for the sequence. Returns when all
    /// hover there, or the first error once every vehicle's attempt has ended (the others
    /// then hover at their altitude: the caller decides, e.g. [`Fleet::return_all`]).
    pub async fn take_off(&self, altitudes_m: &[f64]) -> Result<(), FleetError> {
        let n = self.vehicles();
        if altitudes_m.len() != n {
            return Err(FleetError::Config(format!("{} take-off altitudes for {n} vehicles", altitudes_m.len())));
        }
        if let Some(bad) = altitudes_m.iter().find(|a| !(a.is_finite() && **a >= MIN_TAKEOFF_ALTITUDE_M)) {
            return Err(FleetError::Config(format!(
                "take-off altitude {bad} m: must be at least {MIN_TAKEOFF_ALTITUDE_M} m"
            )));
        }
        let mut all = JoinSet::new();
        for (v, &altitude) in altitudes_m.iter().enumerate() {
            let shared = self.shared.clone();
            all.spawn(async move { shared.take_off_one(v, altitude).await });
        }
        first_error(all).await
    }

    /// Takes `vehicle` back into OFFBOARD where it is if it is flying (armed, in the air, not
    /// landing): after an executor restart (`--resume`), or when a lost vehicle rejoins.
    /// Nothing is ever armed here. The setpoint is the vehicle's own position, so it holds
    /// there until the caller moves it. `Ok(false)`: on the ground, landing or lost, it is
    /// left alone.
    pub async fn take_back(&self, vehicle: usize) -> Result<bool, FleetError> {
        self.shared.check_index(vehicle)?;
        self.shared.take_back(vehicle).await
    }

    /// Launches `vehicle`, on the ground and disarmed, again to `altitude_m` as the take-off
    /// does (`--resume --relaunch`).
    pub async fn relaunch(&self, vehicle: usize, altitude_m: f64) -> Result<(), FleetError> {
        self.shared.check_index(vehicle)?;
        let t = self.shared.telemetry(vehicle);
        if t.landed_state != LandedState::OnGround || t.armed {
            return Err(FleetError::Aborted {
                vehicle,
                addr: self.shared.addr(vehicle),
                what: "relaunch",
                reason: "it is not on the ground and disarmed".into(),
            });
        }
        self.shared.take_off_one(vehicle, altitude_m.max(MIN_TAKEOFF_ALTITUDE_M)).await
    }

    /// [`Fleet::take_back`] for every vehicle, in parallel.
    pub async fn take_back_all(&self) -> Vec<Result<bool, FleetError>> {
        let mut all = JoinSet::new();
        for v in 0..self.vehicles() {
            let shared = self.shared.clone();
            all.spawn(async move { (v, shared.take_back(v).await) });
        }
        let failed = || Err(FleetError::Internal("its take-back task failed".into()));
        let mut taken: Vec<Result<bool, FleetError>> = (0..self.vehicles()).map(|_| failed()).collect();
        while let Some(joined) = all.join_next().await {
            if let Ok((v, result)) = joined {
                taken[v] = result;
            }
        }
        taken
    }
}

/// Waits for every task; the first error, if any (the others are logged).
async fn first_error(mut all: JoinSet<Result<(), FleetError>>) -> Result<(), FleetError> {
    let mut first = None;
    while let Some(joined) = all.join_next().await {
        let result = joined.unwrap_or_else(|e| Err(FleetError::Internal(format!("a vehicle's task failed: {e}"))));
        if let Err(e) = result {
            if first.is_none() {
                first = Some(e);
            } else {
                tracing::warn!("{e}");
            }
        }
    }
    first.map_or(Ok(()), Err)
}

impl Shared {
    async fn take_off_one(&self, vehicle: usize, altitude: f64) -> Result<(), FleetError> {
        let addr = self.addr(vehicle);
        let t = self.telemetry(vehicle);
        if self.is_lost(&t) {
            return Err(self.lost_error(vehicle));
        }
        let p = t.position.unwrap_or_default(); // known since connect
        let slot = &self.vehicles[vehicle];
        let target = Carrot::fixed(p.with_up(altitude));
        for attempt in 1..=TAKEOFF_ATTEMPTS {
            lock(&slot.stream).set_target(target);
            let streamed = || lock(&slot.stream).streamed_for_s(self.clock.now_s()) >= STREAM_BEFORE_OFFBOARD_S;
            if !self.wait_until(COMMAND_TIMEOUT_S, streamed).await {
                return Err(if self.is_lost(&self.telemetry(vehicle)) {
                    self.lost_error(vehicle)
                } else {
                    FleetError::Timeout {
                        vehicle,
                        addr,
                        what: "setpoint stream before OFFBOARD",
                        timeout_s: COMMAND_TIMEOUT_S,
                    }
                });
            }
            command::run(self, vehicle, arm_command(true), |t| t.armed, COMMAND_TIMEOUT_S).await?;
            command::run(self, vehicle, OFFBOARD, |t| t.mode() == Some(FlightMode::Offboard), COMMAND_TIMEOUT_S)
                .await?;
            if self.telemetry(vehicle).armed {
                break;
            }
            if attempt == TAKEOFF_ATTEMPTS {
                return Err(FleetError::Aborted {
                    vehicle,
                    addr,
                    what: "take-off",
                    reason: format!("disarmed on the ground {TAKEOFF_ATTEMPTS} times before climbing"),
                });
            }
            tracing::warn!(vehicle, %addr, "disarmed before climbing; arming again");
        }
        tracing::info!(vehicle, %addr, "OFFBOARD: climbing to {altitude} m");
        let timeout_s = altitude / MIN_CLIMB_RATE_MPS + PHASE_SLACK_S;
        let reached = |t: &Telemetry| t.position.is_some_and(|p| (p.up() - altitude).abs() <= ALTITUDE_TOLERANCE_M);
        loop {
            self.wait_vehicle(vehicle, timeout_s, |t, lost| {
                reached(t) || lost || !t.armed || t.mode() != Some(FlightMode::Offboard)
            })
            .await;
            let t = self.telemetry(vehicle);
            let out = !reached(&t) && t.armed && t.mode().is_some_and(|m| m != FlightMode::Offboard);
            // Held by a stall of the executor's (see `flies_offboard`): taken back, it climbs on.
            if !(out && self.flies_offboard(vehicle).await.is_ok()) {
                break;
            }
            lock(&slot.stream).set_target(target);
        }
        let t = self.telemetry(vehicle);
        let aborted = |reason: String| FleetError::Aborted { vehicle, addr, what: "take-off", reason };
        if reached(&t) {
            Ok(())
        } else if self.is_lost(&t) {
            Err(self.lost_error(vehicle))
        } else if !t.armed {
            Err(aborted("disarmed during the climb".into()))
        } else if let Some(mode) = t.mode().filter(|m| *m != FlightMode::Offboard) {
            Err(aborted(format!("PX4 switched to {mode} during the climb")))
        } else {
            Err(FleetError::Timeout { vehicle, addr, what: "climb to take-off altitude", timeout_s })
        }
    }

    pub(super) async fn take_back(&self, vehicle: usize) -> Result<bool, FleetError> {
        let t = self.telemetry(vehicle);
        let flying = t.armed && t.landed_state == LandedState::InAir && t.mode() != Some(FlightMode::AutoLand);
        let Some(position) = t.position.filter(|_| flying && !self.is_lost(&t)) else { return Ok(false) };
        let slot = &self.vehicles[vehicle];
        lock(&slot.stream).set_target(Carrot::fixed(position));
        let streamed = || lock(&slot.stream).streamed_for_s(self.clock.now_s()) >= STREAM_BEFORE_OFFBOARD_S;
        // Streamed first even if still in OFFBOARD: its offboard-loss failsafe may be about to
        // fire for the gap the crash left, and OFFBOARD counts only once it is past.
        if !self.wait_until(COMMAND_TIMEOUT_S, streamed).await {
            return Err(FleetError::Timeout {
                vehicle,
                addr: self.addr(vehicle),
                what: "setpoint stream before OFFBOARD",
                timeout_s: COMMAND_TIMEOUT_S,
            });
        }
        command::run(self, vehicle, OFFBOARD, |t| t.mode() == Some(FlightMode::Offboard), COMMAND_TIMEOUT_S).await?;
        tracing::info!(vehicle, addr = %self.addr(vehicle), "taken back into OFFBOARD where it is");
        Ok(true)
    }

    /// `Ok` if `vehicle` flies the executor's setpoints: in OFFBOARD, or taken back into it
    /// from the Hold (AUTO.LOITER) of its offboard-loss failsafe, where that fired because the
    /// executor's setpoints lapsed ([`super::VehicleStatus::held_after_lapse`]). Otherwise its mode:
    /// RTL, a pilot's choice, or a Hold the executor did not cause, all left to the caller.
    pub(super) async fn flies_offboard(&self, vehicle: usize) -> Result<(), FlightMode> {
        let status = self.status(vehicle, self.clock.now_s());
        if status.mode == FlightMode::Offboard {
            return Ok(());
        }
        if !status.held_after_lapse() {
            return Err(status.mode);
        }
        let addr = self.addr(vehicle);
        tracing::warn!(vehicle, %addr, "in Hold after its setpoints lapsed: taking it back into OFFBOARD");
        let mode = || self.telemetry(vehicle).mode().unwrap_or(status.mode);
        match self.take_back(vehicle).await {
            Ok(true) => Ok(()),
            Ok(false) => Err(mode()),
            Err(e) => {
                tracing::warn!(vehicle, %addr, "not taken back: {e}");
                Err(mode())
            }
        }
    }
}
