//! The flight procedures, each confirmed by telemetry: take-off (OFFBOARD from the ground),
//! the flight home and the landing over it, and the RTL failsafe (see the parent module's
//! "Flight sequence").
//!
//! Going home is two steps so that a caller can coordinate a whole fleet's landing, e.g. keep
//! descents out of occupied layers: [`Fleet::fly_home`] ends hovering, centred over home at the
//! vehicle's own transit altitude; [`Fleet::land`] descends from there. PX4 lands where the
//! vehicle is (NAV_LAND with NaN coordinates, navigator's land mode), so the centring decides
//! where it touches down.

use super::carrot::Carrot;
use super::command::REQUEST_HOME;
use super::command::{self, Command};
use super::shared::Shared;
use super::vehicle::Telemetry;
use super::{Fleet, FleetError};
use mavlink::dialects::common::{MavCmd, MavModeFlag};
use swarm_px4::mode::main_mode;
use swarm_px4::{lock, FlightMode, LandedState};
use tokio::task::JoinSet;

/// How long setpoints stream before the switch to OFFBOARD (PX4 needs one recent setpoint; a
/// stream first also satisfies the stricter rule of PX4's docs, the stub's option).
const STREAM_BEFORE_OFFBOARD_S: f64 = 1.2;
/// Deadline of one command including its retries.
pub(super) const COMMAND_TIMEOUT_S: f64 = 20.0;
/// Arm-and-switch attempts when PX4 disarms on the ground before OFFBOARD engaged.
const TAKEOFF_ATTEMPTS: usize = 3;
/// Lowest take-off altitude: below it PX4's land detector may never report the vehicle airborne.
const MIN_TAKEOFF_ALTITUDE_M: f64 = 1.0;
/// Take-off is done within this of the altitude.
const ALTITUDE_TOLERANCE_M: f64 = 0.5;
/// Over home: within this horizontal distance and slower than this, the vehicle may land.
/// Neighbouring homes are a spawn spacing (3 m) apart, and PX4 lands where the vehicle is.
pub const HOME_CENTRE_M: f64 = 0.3;
const HOME_SPEED_MPS: f64 = 0.3;
/// Timeouts of the flight phases: the distance at these (deliberately slow) rates, plus slack.
const MIN_CLIMB_RATE_MPS: f64 = 0.5;
const MIN_CRUISE_SPEED_MPS: f64 = 1.0;
const MIN_DESCENT_RATE_MPS: f64 = 0.3;
const PHASE_SLACK_S: f64 = 30.0;

/// How [`Fleet::fly_home`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AtHome {
    /// Hovering over home at its transit altitude, in OFFBOARD: ready for [`Fleet::land`].
    Hovering,
    /// Already down and disarmed, or brought down by RTL (it was not in OFFBOARD).
    Down,
}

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

    /// Flies `vehicle` home and waits until it hovers centred over home (see [`AtHome`]): on
    /// `cleared`, a flight home that departs when its current target comes to rest (it keeps
    /// that target until then); without one, straight home from where it is at its current
    /// setpoint's altitude. A vehicle outside OFFBOARD is brought down with RTL instead.
    pub async fn fly_home(&self, vehicle: usize, cleared: Option<Carrot>) -> Result<AtHome, FleetError> {
        self.shared.check_index(vehicle)?;
        self.shared.fly_home(vehicle, cleared).await
    }

    /// Lands `vehicle` where it is (after [`Fleet::fly_home`]) and waits until it is down and
    /// disarmed; RTL instead if it is no longer in OFFBOARD.
    pub async fn land(&self, vehicle: usize) -> Result<(), FleetError> {
        self.shared.check_index(vehicle)?;
        self.shared.land(vehicle).await
    }

    /// The failsafe for one vehicle: RTL (LAND where it is if RTL is refused, disarm if still
    /// on the ground), then waits until it is down and disarmed.
    pub async fn return_one(&self, vehicle: usize) -> Result<(), FleetError> {
        self.shared.check_index(vehicle)?;
        self.shared.return_one(vehicle).await
    }

    /// One vehicle's whole way home: [`Fleet::fly_home`], then [`Fleet::land`], with no regard
    /// for the others; a fleet's landing is coordinated by the caller (see the module docs).
    pub async fn land_at_home(&self, vehicle: usize) -> Result<(), FleetError> {
        if self.fly_home(vehicle, None).await? == AtHome::Hovering {
            self.land(vehicle).await?;
        }
        Ok(())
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

    /// Failsafe for Ctrl-C and fatal errors: every vehicle not landed returns (RTL, or LAND
    /// if RTL is refused) and lands; waits until all are down and disarmed or
    /// `return_timeout_s` passed. Failures are logged, since there is nobody left to tell.
    pub async fn return_all(&self) {
        let mut all = JoinSet::new();
        for v in 0..self.vehicles() {
            if lock(&self.shared.vehicles[v].telemetry).landed_and_disarmed() {
                lock(&self.shared.vehicles[v].stream).stop();
                continue;
            }
            let shared = self.shared.clone();
            all.spawn(async move { (v, shared.return_one(v).await) });
        }
        while let Some(joined) = all.join_next().await {
            match joined {
                Ok((v, Ok(()))) => {
                    tracing::info!(vehicle = v, addr = %self.shared.addr(v), "returned: landed and disarmed")
                }
                Ok((_, Err(e))) => tracing::warn!("return failed: {e}"),
                Err(e) => tracing::error!("return task failed: {e}"),
            }
        }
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

pub(super) fn arm_command(arm: bool) -> Command {
    Command {
        what: if arm { "arming" } else { "disarming" },
        id: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        params: [if arm { 1.0 } else { 0.0 }, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    }
}

pub(super) const OFFBOARD: Command = Command {
    what: "switch to OFFBOARD",
    id: MavCmd::MAV_CMD_DO_SET_MODE,
    params: [
        MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32,
        main_mode::OFFBOARD as f32,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
};
/// NaN: keep the heading, land where the vehicle is.
const LAND: Command = Command {
    what: "NAV_LAND",
    id: MavCmd::MAV_CMD_NAV_LAND,
    params: [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, f32::NAN],
};
const RTL: Command = Command { what: "RTL", id: MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, params: [0.0; 7] };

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
        self.wait_vehicle(vehicle, timeout_s, |t, lost| {
            reached(t) || lost || !t.armed || t.mode() != Some(FlightMode::Offboard)
        })
        .await;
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

    async fn take_back(&self, vehicle: usize) -> Result<bool, FleetError> {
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

    async fn fly_home(&self, vehicle: usize, cleared: Option<Carrot>) -> Result<AtHome, FleetError> {
        let addr = self.addr(vehicle);
        let slot = &self.vehicles[vehicle];
        let t = self.telemetry(vehicle);
        if t.landed_and_disarmed() {
            lock(&slot.stream).stop();
            return Ok(AtHome::Down);
        }
        if self.is_lost(&t) {
            return Err(self.lost_error(vehicle));
        }
        if let Some(mode) = t.mode().filter(|m| *m != FlightMode::Offboard) {
            tracing::warn!(vehicle, %addr, "not in OFFBOARD ({mode}): returning with RTL instead");
            return self.return_one(vehicle).await.map(|()| AtHome::Down);
        }
        let home = match t.home {
            Some(home) => home,
            None => {
                command::run(self, vehicle, REQUEST_HOME, |t| t.home.is_some(), COMMAND_TIMEOUT_S).await?;
                self.telemetry(vehicle).home.unwrap_or_default()
            }
        };
        let position = t.position.unwrap_or_default();
        let leg = match cleared {
            Some(leg) => {
                self.clock.sleep_until(leg.depart_s()).await;
                leg
            }
            None => {
                let transit_up = lock(&slot.stream).target().map_or(position.up(), |target| target.end().up());
                let from = position.with_up(transit_up);
                let home = home.with_up(transit_up);
                Carrot::leg(from, home, self.clock.now_s(), self.config.cruise_speed_mps)
            }
        };
        lock(&slot.stream).set_target(leg);
        let centred = |t: &Telemetry| {
            t.position.is_some_and(|p| p.horizontal_distance(home) <= HOME_CENTRE_M)
                && t.velocity.norm() <= HOME_SPEED_MPS
        };
        let timeout_s = leg.start().horizontal_distance(home) / MIN_CRUISE_SPEED_MPS + PHASE_SLACK_S;
        self.wait_vehicle(vehicle, timeout_s, |t, lost| centred(t) || lost || t.mode() != Some(FlightMode::Offboard))
            .await;
        let t = self.telemetry(vehicle);
        if self.is_lost(&t) {
            return Err(self.lost_error(vehicle));
        }
        if let Some(mode) = t.mode().filter(|m| *m != FlightMode::Offboard) {
            tracing::warn!(
                vehicle,
                %addr,
                "left OFFBOARD on the way home ({mode}): returning with RTL instead"
            );
            return self.return_one(vehicle).await.map(|()| AtHome::Down);
        }
        if !centred(&t) {
            return Err(FleetError::Timeout { vehicle, addr, what: "flight home", timeout_s });
        }
        Ok(AtHome::Hovering)
    }

    async fn land(&self, vehicle: usize) -> Result<(), FleetError> {
        let addr = self.addr(vehicle);
        let t = self.telemetry(vehicle);
        if t.landed_and_disarmed() {
            lock(&self.vehicles[vehicle].stream).stop();
            return Ok(());
        }
        if self.is_lost(&t) {
            return Err(self.lost_error(vehicle));
        }
        if let Some(mode) = t.mode().filter(|m| *m != FlightMode::Offboard) {
            tracing::warn!(vehicle, %addr, "not in OFFBOARD ({mode}) to land: RTL instead");
            return self.return_one(vehicle).await;
        }
        let landing = |t: &Telemetry| t.mode() == Some(FlightMode::AutoLand) || t.landed_and_disarmed();
        command::run(self, vehicle, LAND, landing, COMMAND_TIMEOUT_S).await?;
        lock(&self.vehicles[vehicle].stream).stop();
        let descent_s = t.position.map_or(0.0, |p| p.up().max(0.0)) / MIN_DESCENT_RATE_MPS + PHASE_SLACK_S;
        self.wait_down(vehicle, descent_s, "landing at home").await
    }

    /// Brings `vehicle` down: disarm if it is still on the ground, else RTL (LAND where it is
    /// if RTL is refused); then waits until it is down and disarmed.
    async fn return_one(&self, vehicle: usize) -> Result<(), FleetError> {
        let addr = self.addr(vehicle);
        let t = self.telemetry(vehicle);
        if t.landed_state == LandedState::OnGround && t.armed {
            command::run(self, vehicle, arm_command(false), |t| !t.armed, COMMAND_TIMEOUT_S).await?;
        } else {
            let returning = |t: &Telemetry| {
                matches!(t.mode(), Some(FlightMode::AutoRtl | FlightMode::AutoLand)) || t.landed_and_disarmed()
            };
            if let Err(e) = command::run(self, vehicle, RTL, returning, COMMAND_TIMEOUT_S).await {
                tracing::warn!(vehicle, %addr, "{e}; landing where it is");
                let landing = |t: &Telemetry| t.mode() == Some(FlightMode::AutoLand) || t.landed_and_disarmed();
                command::run(self, vehicle, LAND, landing, COMMAND_TIMEOUT_S).await?;
            }
        }
        lock(&self.vehicles[vehicle].stream).stop();
        self.wait_down(vehicle, self.config.return_timeout_s, "return").await
    }

    /// Waits until `vehicle` is on the ground and disarmed.
    async fn wait_down(&self, vehicle: usize, timeout_s: f64, what: &'static str) -> Result<(), FleetError> {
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
    use super::*;

    #[test]
    fn offboard_command_is_px4_custom_mode_6() {
        assert_eq!(OFFBOARD.params[..3], [1.0, 6.0, 0.0]);
    }
}
