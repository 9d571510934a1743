//! Bringing the whole fleet down, at the normal end of a mission and on every abort alike,
//! with every flight home and every descent cleared by the [`Airspace`].
//!
//! Every vehicle not yet down finishes the flight it is on, then flies home on a flight the
//! airspace clears (waiting, hovering, while none is) and hovers centred over its home
//! ([`Fleet::fly_home`]); it descends once the airspace reserves the column below it, so
//! nobody crosses a column in which another one descends. Each vehicle's flight home has its
//! own time-out: one that does not make it (or has left OFFBOARD) goes RTL, and the airspace
//! keeps the others clear of its way home in PX4's hands ([`Airspace::out_of_hands`]), as
//! it does for one out of the mission already (a pilot's, a failsafe's). One that a stall
//! of the executor's left held on the way, and taken back ([`AtHome::Held`]), is cleared a new
//! flight home from where it holds. A vehicle that goes quiet or silent in the landing has the
//! others keep clear of where PX4 may fly it, as in the mission ([`Airspace::quiet`],
//! [`Airspace::silent`]): the flights home in that way stop and are cleared again from where
//! they stopped. [`Landing::hurry`]
//! (a second interrupt) makes a vehicle still waiting for its flight home to be cleared land
//! where it is instead, through a clear column like every descent.
use super::airspace::{Airspace, Reservation, RETRY_S};
use super::run::STUCK_S;
use std::sync::{Arc, Mutex, MutexGuard};
use swarm_fleet::{AtHome, Carrot, Fleet, FleetError, FlightMode, VehicleStatus};
use swarm_geo::Enu;
use swarm_px4::param::LinkLoss;
use tokio::sync::Notify;

/// Horizontal radius of the column a relaunched vehicle needs free above its home: less than
/// the 3 m between neighbouring homes, more than the 2 m separation warning.
pub const CLEAR_RADIUS_M: f64 = 2.5;
/// How often a hovering vehicle re-checks whether it may descend, mission seconds.
const RECHECK_S: f64 = 0.1;

/// How a vehicle's flight home was cleared.
enum Home {
    Cleared(Carrot),
    /// Its home (or where it is) is not known, or it is down or lost: [`Fleet::fly_home`]
    /// flies it straight home or finds it down.
    Unknown,
    /// Nothing cleared for [`STUCK_S`], or the landing was hurried first: it lands where it is.
    Blocked,
}

#[derive(Debug)]
struct State {
    hurried: bool,
    airspace: Airspace,
}

/// One coordinated landing of a fleet; cheap to clone (clones share it).
#[derive(Clone)]
pub struct Landing {
    state: Arc<Mutex<State>>,
    changed: Arc<Notify>,
    speed_mps: f64,
    /// Per vehicle, what PX4 does with it once its link is lost.
    link_losses: Arc<[LinkLoss]>,
}

impl Landing {
    /// The landing of the vehicles of `airspace` (with their reservations so far), flying home
    /// at `speed_mps`, each flown by PX4 as `link_losses` says once its link is lost.
    pub fn new(airspace: Airspace, speed_mps: f64, link_losses: Vec<LinkLoss>) -> Landing {
        Landing {
            state: Arc::new(Mutex::new(State { hurried: false, airspace })),
            changed: Arc::new(Notify::new()),
            speed_mps,
            link_losses: link_losses.into(),
        }
    }

    /// The airspace as the landing left it (its holds are the mission's and the landing's).
    pub fn airspace(&self) -> Airspace {
        self.state().airspace.clone()
    }

    fn state(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// From now on, a vehicle still waiting for its flight home to be cleared lands where it
    /// is instead (through a clear column, as every descent).
    pub fn hurry(&self) {
        self.state().hurried = true;
        self.changed.notify_waiters();
    }

    /// Brings every vehicle of `fleet` home and down; returns each vehicle's error, if any
    /// (a vehicle that failed was sent RTL where that was still possible).
    pub async fn run(&self, fleet: &Fleet) -> Vec<(usize, FleetError)> {
        let mut all = tokio::task::JoinSet::new();
        for v in 0..fleet.vehicles() {
            let (landing, fleet) = (self.clone(), fleet.clone());
            all.spawn(async move {
                let result = landing.one(&fleet, v).await;
                landing.changed.notify_waiters();
                (v, result)
            });
        }
        let watch = tokio::spawn({
            let (landing, fleet) = (self.clone(), fleet.clone());
            async move { landing.keep_clear_of_silent(&fleet).await }
        });
        let mut failed = Vec::new();
        while let Some(joined) = all.join_next().await {
            match joined {
                Ok((_, Ok(()))) => {}
                Ok((v, Err(e))) => failed.push((v, e)),
                Err(e) => tracing::error!("landing task failed: {e}"),
            }
        }
        watch.abort();
        failed.sort_by_key(|(v, _)| *v);
        failed
    }

    /// Every [`RECHECK_S`]: a vehicle gone quiet has the others keep clear of where PX4 may fly
    /// it should its link be lost, besides its flight ([`Airspace::quiet`]), until it is heard
    /// again; one lost reserves that way ([`Airspace::silent`]). The vehicles in the way stop
    /// ([`Landing::stop_for`]).
    async fn keep_clear_of_silent(&self, fleet: &Fleet) {
        let mut lost = vec![false; fleet.vehicles()];
        loop {
            let now = fleet.clock().now_s();
            let status = fleet.status();
            for (v, s) in status.iter().enumerate() {
                let (home, loss) = (s.home.unwrap_or(s.position), self.link_losses[v]);
                let in_the_way = {
                    let air = &mut self.state().airspace;
                    if s.landed || air.reservation(v).is_none() {
                        continue;
                    }
                    if s.lost && !std::mem::replace(&mut lost[v], true) {
                        let (mode, in_the_way, _) = air.silent(v, s, loss, home, now);
                        tracing::warn!(
                            vehicle = v,
                            "silent in the landing: the others keep clear of where PX4 may fly it in {mode} ({} in the way)",
                            in_the_way.len()
                        );
                        in_the_way
                    } else if s.quiet && !s.lost && !air.has_contingency(v) {
                        let (mode, in_the_way) = air.quiet(v, s, loss, home, now);
                        tracing::warn!(
                            vehicle = v,
                            "quiet in the landing: the others keep clear of where PX4 may fly it in {mode} should its link be lost ({} in the way)",
                            in_the_way.len()
                        );
                        in_the_way
                    } else {
                        if !s.quiet && air.has_contingency(v) {
                            air.contingency(v, None, now);
                        }
                        continue;
                    }
                };
                for u in in_the_way {
                    self.stop_for(fleet, v, &status[u], now);
                }
                self.changed.notify_waiters();
            }
            fleet.clock().sleep(RECHECK_S).await;
        }
    }

    /// Vehicle `s.vehicle`, in the way of vehicle `cause`'s reservation, gets out of it where it
    /// can: on its flight home it stops where it brakes to, and if still in the way (or
    /// hovering in it) it moves sideways out of it ([`Airspace::escape`]); either way it is
    /// cleared a new flight home from there ([`AtHome::Held`]). One that cannot (descending, or
    /// no side clear) is warned about.
    fn stop_for(&self, fleet: &Fleet, cause: usize, s: &VehicleStatus, now: f64) {
        let u = s.vehicle;
        let air = &mut self.state().airspace;
        if air.reservation(u).is_some_and(|r| r.moves_after(now)) {
            let at = s.stopping_point();
            air.impose(u, Reservation::hover(at), now);
            fleet.set_target(u, Carrot::fixed(at));
            tracing::info!(vehicle = u, "stopped on its way home: in the way of vehicle {cause}");
        }
        if air.in_the_way(u, cause, now) {
            match air.escape(u, cause, now) {
                Some(flight) => {
                    fleet.set_target(u, flight);
                    tracing::info!(vehicle = u, "moving sideways out of the way of vehicle {cause}");
                }
                None => tracing::warn!(vehicle = u, "in the way of vehicle {cause}, and no side out of it is clear"),
            }
        }
    }

    async fn one(&self, fleet: &Fleet, v: usize) -> Result<(), FleetError> {
        let result = loop {
            let s = fleet.status().swap_remove(v);
            if !s.landed && !s.lost && s.mode != FlightMode::Offboard && !s.held_after_lapse() {
                // Out of the mission (a pilot's, a failsafe's): PX4 brings it down.
                self.in_px4s_hands(fleet, v);
                break fleet.return_one(v).await;
            }
            let cleared = match self.clear_home(fleet, v).await {
                Home::Cleared(flight) => Some(flight),
                Home::Unknown => None,
                Home::Blocked => {
                    tracing::warn!(
                        vehicle = v,
                        "no flight home cleared (hurried, or for {STUCK_S} s): landing where it is"
                    );
                    break self.down(fleet, v).await;
                }
            };
            match fleet.fly_home(v, cleared).await {
                Ok(AtHome::Down) => break Ok(()),
                Ok(AtHome::Hovering) => break self.down(fleet, v).await,
                Ok(AtHome::Held(at)) => {
                    // It hovers where its failsafe or a stop for another stopped it, off its
                    // flight: a new one from there (a stop's is reserved already).
                    let air = &mut self.state().airspace;
                    if air.reservation(v).map(|r| r.rest()) != Some(at) {
                        for u in air.hover(v, at, fleet.clock().now_s()) {
                            tracing::warn!(vehicle = v, "held within the separation of vehicle {u}'s reservation");
                        }
                    }
                }
                Err(e @ FleetError::Lost { .. }) => break Err(e),
                Err(e) => {
                    tracing::warn!(vehicle = v, "{e}; RTL");
                    self.in_px4s_hands(fleet, v);
                    break fleet.return_one(v).await.map_err(|_| e);
                }
            }
        };
        if fleet.status()[v].landed {
            self.state().airspace.leave(v);
        }
        result
    }

    /// `v` comes down in PX4's hands ([`Fleet::return_one`]: RTL, or Land if it lands already or
    /// has no home): its reservation becomes its way down, and a vehicle whose flight is in
    /// that way is warned about (the landing's flights are under way).
    fn in_px4s_hands(&self, fleet: &Fleet, v: usize) {
        let s = fleet.status().swap_remove(v);
        if s.landed || s.lost {
            return;
        }
        let (mode, home) = match s.home {
            Some(home) if s.mode != FlightMode::AutoLand => (FlightMode::AutoRtl, home),
            _ => (FlightMode::AutoLand, s.position),
        };
        let now = fleet.clock().now_s();
        for u in self.state().airspace.out_of_hands(v, mode, s.position, s.stop_after(0.0), home, now) {
            tracing::warn!(vehicle = u, "within the separation of vehicle {v}'s way down in {mode}");
        }
    }

    /// `v`'s flight home once the airspace clears one.
    async fn clear_home(&self, fleet: &Fleet, v: usize) -> Home {
        let since = fleet.clock().now_s();
        loop {
            let status = fleet.status().swap_remove(v);
            let Some(home) = status.home else { return Home::Unknown };
            if status.landed || status.lost {
                return Home::Unknown;
            }
            let now = fleet.clock().now_s();
            let cleared = {
                let mut state = self.state();
                let air = &mut state.airspace;
                if air.reservation(v).is_none() {
                    // Not in the airspace yet (the take-off failed): from where it is.
                    air.hover(v, status.position, now);
                }
                let from = air.reservation(v).expect("just reserved").rest();
                let duration = from.horizontal_distance(home) / self.speed_mps;
                air.clear(v, home.horizontal(), now, duration)
            };
            if let Some(flight) = cleared {
                return Home::Cleared(flight);
            }
            if now - since > STUCK_S || self.state().hurried {
                return Home::Blocked;
            }
            tracing::debug!(vehicle = v, "no clearance home yet: hovering");
            fleet.clock().sleep(RETRY_S).await;
        }
    }

    /// Lands `v` where it hovers, once it may descend.
    async fn down(&self, fleet: &Fleet, v: usize) -> Result<(), FleetError> {
        self.wait_turn(fleet, v).await;
        match fleet.land(v).await {
            Err(e @ FleetError::Lost { .. }) => Err(e),
            Err(e) => {
                tracing::warn!(vehicle = v, "landing: {e}; RTL");
                self.in_px4s_hands(fleet, v);
                fleet.return_one(v).await.map_err(|_| e)
            }
            Ok(()) => Ok(()),
        }
    }

    /// Waits until the airspace reserves the column below `v`.
    async fn wait_turn(&self, fleet: &Fleet, v: usize) {
        loop {
            let changed = self.changed.notified();
            tokio::pin!(changed);
            changed.as_mut().enable();
            if self.state().airspace.descend(v, fleet.clock().now_s()) {
                return;
            }
            tokio::select! {
                _ = &mut changed => {}
                _ = fleet.clock().sleep(RECHECK_S) => {}
            }
        }
    }
}

/// Whether none of `airborne` is within [`CLEAR_RADIUS_M`] horizontally of `at` and below
/// `top_m`: the column a relaunched vehicle climbs through.
pub fn column_is_clear(at: Enu, top_m: f64, airborne: impl IntoIterator<Item = Enu>) -> bool {
    airborne.into_iter().all(|p| p.up() >= top_m || p.horizontal_distance(at) > CLEAR_RADIUS_M)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_column_is_clear_of_what_is_above_it_or_beside_it() {
        let home = Enu::new(0.0, 0.0, 0.0);
        assert!(column_is_clear(home, 20.0, []));
        assert!(
            column_is_clear(home, 20.0, [Enu::new(0.0, 0.0, 20.0), Enu::new(3.0, 0.0, 10.0)]),
            "above, or a neighbour's home"
        );
        assert!(!column_is_clear(home, 20.0, [Enu::new(1.0, 1.0, 17.5)]), "below the top, within 2.5 m");
        assert!(!column_is_clear(home, 20.0, [Enu::new(2.4, 0.0, 5.0)]));
    }
}
