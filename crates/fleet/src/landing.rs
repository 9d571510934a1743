//! Going home and landing, each confirmed by telemetry: [`Fleet::fly_home`], [`Fleet::land`],
//! and both in one, [`Fleet::land_at_home`].
//!
//! Going home is two steps so that a caller can coordinate a whole fleet's landing, e.g. keep
//! descents out of occupied layers: [`Fleet::fly_home`] ends hovering, centred over home at the
//! vehicle's own transit altitude ([`AtHome::Hovering`]); [`Fleet::land`] descends from there.
//! PX4 lands where the vehicle is (NAV_LAND with NaN coordinates, navigator's land mode), so
//! the centring ([`HOME_CENTRE_M`]) decides where it touches down. A vehicle found outside
//! OFFBOARD at either step is brought down with RTL instead (the `failsafe` module), unless it
//! is in the Hold that its offboard-loss failsafe chose because the executor's setpoints lapsed
//! (a stall of the executor's): that one is taken back into OFFBOARD where it holds, and goes on.

use super::carrot::Carrot;
use super::command::{self, COMMAND_TIMEOUT_S, LAND, REQUEST_HOME};
use super::shared::{Shared, PHASE_SLACK_S};
use super::vehicle::Telemetry;
use super::{Fleet, FleetError};
use swarm_geo::Enu;
use swarm_px4::{lock, FlightMode};

/// Over home: within this horizontal distance and slower than this, the vehicle may land.
/// Neighbouring homes are a spawn spacing (3 m) apart, and PX4 lands where the vehicle is.
pub const HOME_CENTRE_M: f64 = 0.3;
const HOME_SPEED_MPS: f64 = 0.3;
/// Time-outs of the flight home and the descent: the distance at these (deliberately slow)
/// rates, plus slack.
const MIN_CRUISE_SPEED_MPS: f64 = 1.0;
const MIN_DESCENT_RATE_MPS: f64 = 0.3;

/// How [`Fleet::fly_home`] ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AtHome {
    /// Hovering over home at its transit altitude, in OFFBOARD: ready for [`Fleet::land`].
    Hovering,
    /// Already down and disarmed, or brought down by RTL (it was not in OFFBOARD).
    Down,
    /// Stopped on the way, at this position: by the Hold of its offboard-loss failsafe (the
    /// executor's setpoints lapsed) and taken back into OFFBOARD where it holds, or by the
    /// caller, who gave it another target meanwhile ([`Fleet::set_target`]). Neither home nor
    /// down; it needs a new flight home from there.
    Held(Enu),
}

impl Fleet {
    /// Flies `vehicle` home and waits until it hovers centred over home (see [`AtHome`]): on
    /// `cleared`, a flight home that departs when its current target comes to rest (it keeps
    /// that target until then); without one, straight home from where it is at its current
    /// setpoint's altitude. A vehicle outside OFFBOARD is brought down with RTL instead; one
    /// given another target on the way stops there ([`AtHome::Held`]).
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

    /// One vehicle's whole way home: [`Fleet::fly_home`] (again from where it was held, if it
    /// was), then [`Fleet::land`], with no regard for the others; a fleet's landing is
    /// coordinated by the caller (see the module docs).
    pub async fn land_at_home(&self, vehicle: usize) -> Result<(), FleetError> {
        loop {
            match self.fly_home(vehicle, None).await? {
                AtHome::Hovering => return self.land(vehicle).await,
                AtHome::Down => return Ok(()),
                AtHome::Held(_) => {}
            }
        }
    }
}

impl Shared {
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
        if let Err(mode) = self.flies_offboard(vehicle).await {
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
                let before = lock(&slot.stream).target();
                self.clock.sleep_until(leg.depart_s()).await;
                // Given another target meanwhile: it stops there, not on this flight.
                let target = lock(&slot.stream).target();
                if let Some(target) = target.filter(|&target| Some(target) != before) {
                    return Ok(AtHome::Held(target.end()));
                }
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
        // As long as the flight itself (a level change in place can be most of it), and at
        // least its distance at the slow rate.
        let flight_s = leg.arrive_s() - leg.depart_s();
        let timeout_s = flight_s.max(leg.start().horizontal_distance(home) / MIN_CRUISE_SPEED_MPS) + PHASE_SLACK_S;
        let rerouted = || lock(&slot.stream).target() != Some(leg);
        self.wait_vehicle(vehicle, timeout_s, |t, lost| {
            centred(t) || lost || t.mode() != Some(FlightMode::Offboard) || rerouted()
        })
        .await;
        let t = self.telemetry(vehicle);
        if self.is_lost(&t) {
            return Err(self.lost_error(vehicle));
        }
        let target = lock(&slot.stream).target();
        if let Some(target) = target.filter(|&target| target != leg) {
            return Ok(AtHome::Held(target.end()));
        }
        if let Some(mode) = t.mode().filter(|m| *m != FlightMode::Offboard) {
            if self.flies_offboard(vehicle).await.is_ok() {
                return Ok(AtHome::Held(self.telemetry(vehicle).position.unwrap_or(position)));
            }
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
        if let Err(mode) = self.flies_offboard(vehicle).await {
            tracing::warn!(vehicle, %addr, "not in OFFBOARD ({mode}) to land: RTL instead");
            return self.return_one(vehicle).await;
        }
        let landing = |t: &Telemetry| t.mode() == Some(FlightMode::AutoLand) || t.landed_and_disarmed();
        command::run(self, vehicle, LAND, landing, COMMAND_TIMEOUT_S).await?;
        lock(&self.vehicles[vehicle].stream).stop();
        let descent_s = t.position.map_or(0.0, |p| p.up().max(0.0)) / MIN_DESCENT_RATE_MPS + PHASE_SLACK_S;
        self.wait_down(vehicle, descent_s, "landing at home").await
    }
}
