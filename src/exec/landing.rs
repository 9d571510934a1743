//! Bringing the whole fleet down, at the normal end of a mission and on every abort alike,
//! with every flight home and every descent cleared by the [`Airspace`].
//!
//! Every vehicle not yet down finishes the flight it is on, then flies home on a flight the
//! airspace clears (waiting, hovering, while none is) and hovers centred over its home
//! ([`Fleet::fly_home`]); it descends once the airspace reserves the column below it, so
//! nobody crosses a column in which another one descends. Each vehicle's flight home has its
//! own time-out: one that does not make it goes RTL. One that a stall of the executor's left
//! held on the way, and taken back ([`AtHome::Held`]), is cleared a new flight home from where
//! it holds. [`Landing::hurry`] (a second interrupt) makes a vehicle still waiting for its
//! flight home to be cleared land where it is instead, through a clear column like every
//! descent.
//!
//! As in the mission, the others keep clear of a vehicle in PX4's hands: one out of the
//! mission already, one the landing sends RTL, one that leaves OFFBOARD on its way down (a
//! pilot's, a failsafe's) reserve where PX4 flies it ([`Airspace::out_of_hands`]), and one
//! that goes quiet or silent where PX4 may fly it ([`Airspace::quiet`],
//! [`Airspace::silent`]). The flights home in that way stop, a vehicle still in it moves
//! aside ([`Airspace::make_way`]), and each is cleared a new flight home from there.
use super::airspace::{Airspace, Mover, RETRY_S};
use super::run::STUCK_S;
use super::safety::Geofence;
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
    hands: Vec<Hands>,
}

/// In whose hands a vehicle of the landing is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Hands {
    /// The landing's (in OFFBOARD, or held by a stall of the executor's, to be taken back).
    Landing,
    /// PX4's or a pilot's, not by the landing's doing: the airspace keeps clear of where it
    /// flies in this mode.
    Px4s(FlightMode),
    /// PX4's, handed over by the landing (its descent, its RTL): its mode changes from then on
    /// are the landing's doing.
    HandedOver,
}

/// One coordinated landing of a fleet; cheap to clone (clones share it).
#[derive(Clone)]
pub struct Landing {
    state: Arc<Mutex<State>>,
    changed: Arc<Notify>,
    fence: Geofence,
    speed_mps: f64,
    /// Per vehicle, what PX4 does with it once its link is lost.
    link_losses: Arc<[LinkLoss]>,
}

impl Landing {
    /// The landing of the vehicles of `airspace` (with their reservations so far), flying home
    /// at `speed_mps` inside `fence`, each flown by PX4 as `link_losses` says once its link is
    /// lost.
    pub fn new(airspace: Airspace, fence: Geofence, speed_mps: f64, link_losses: Vec<LinkLoss>) -> Landing {
        Landing {
            state: Arc::new(Mutex::new(State {
                hurried: false,
                hands: vec![Hands::Landing; airspace.vehicles()],
                airspace,
            })),
            changed: Arc::new(Notify::new()),
            fence,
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
    /// again; one lost reserves that way ([`Airspace::silent`]); one that left OFFBOARD not by
    /// the landing's doing (a pilot's, a failsafe's) reserves where PX4 flies it in its mode
    /// ([`Airspace::out_of_hands`]). The vehicles in the way get out of it
    /// ([`Landing::make_way`]).
    async fn keep_clear_of_silent(&self, fleet: &Fleet) {
        let mut lost = vec![false; fleet.vehicles()];
        loop {
            let now = fleet.clock().now_s();
            let status = fleet.status();
            for (v, s) in status.iter().enumerate() {
                let (home, loss) = (s.home.unwrap_or(s.position), self.link_losses[v]);
                let state = &mut *self.state();
                let air = &mut state.airspace;
                if s.landed || air.reservation(v).is_none() {
                    continue;
                }
                let in_the_way = if s.lost && !std::mem::replace(&mut lost[v], true) {
                    let (mode, in_the_way, _) = air.silent(v, s, loss, home, now);
                    tracing::warn!(
                        vehicle = v,
                        "silent in the landing: the others keep clear of where PX4 may fly it in {mode} ({} in the way)",
                        in_the_way.len()
                    );
                    in_the_way
                } else if s.lost {
                    continue;
                } else if s.quiet && !air.has_contingency(v) {
                    let (mode, in_the_way) = air.quiet(v, s, loss, home, now);
                    tracing::warn!(
                        vehicle = v,
                        "quiet in the landing: the others keep clear of where PX4 may fly it in {mode} should its link be lost ({} in the way)",
                        in_the_way.len()
                    );
                    in_the_way
                } else if s.mode != FlightMode::Offboard
                    && !s.held_after_lapse()
                    && ![Hands::HandedOver, Hands::Px4s(s.mode)].contains(&state.hands[v])
                {
                    state.hands[v] = Hands::Px4s(s.mode);
                    let in_the_way = air.out_of_hands(v, s.mode, s.position, s.stop_after(0.0), home, now);
                    tracing::warn!(
                        vehicle = v,
                        "out of the landing in {}: the others keep clear of where it flies ({} in the way)",
                        s.mode,
                        in_the_way.len()
                    );
                    in_the_way
                } else {
                    if !s.quiet && air.has_contingency(v) {
                        air.contingency(v, None, now);
                    }
                    continue;
                };
                self.make_way(fleet, state, &status, v, in_the_way, now);
                self.changed.notify_waiters();
            }
            fleet.clock().sleep(RECHECK_S).await;
        }
    }

    /// Gets `in_the_way` (of vehicle `cause`'s claims) out of it ([`Airspace::make_way`]): the
    /// landing flies a vehicle in OFFBOARD (or held by a stall of its own, to be taken back),
    /// and one on its flight home, which moves until its reservation rests, stops;
    /// [`Fleet::fly_home`] then ends [`AtHome::Held`], to be cleared a new one from there.
    fn make_way(
        &self,
        fleet: &Fleet,
        state: &mut State,
        status: &[VehicleStatus],
        cause: usize,
        in_the_way: Vec<usize>,
        now: f64,
    ) {
        let air = &mut state.airspace;
        let moving: Vec<bool> =
            (0..status.len()).map(|u| air.reservation(u).is_some_and(|r| r.moves_after(now))).collect();
        let mover = |u: usize| {
            let s = &status[u];
            let flown = !s.landed && !s.lost && (s.mode == FlightMode::Offboard || s.held_after_lapse());
            flown.then(|| Mover { position: s.position, stopping_point: s.stopping_point(), on_a_flight: moving[u] })
        };
        for (u, flight) in air.make_way(cause, in_the_way, &self.fence, mover, now) {
            fleet.set_target(u, flight);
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
    /// has no home), the landing's doing: its reservation becomes its way down, and the
    /// vehicles in that way get out of it ([`Landing::make_way`]).
    fn in_px4s_hands(&self, fleet: &Fleet, v: usize) {
        let status = fleet.status();
        let s = &status[v];
        let state = &mut *self.state();
        state.hands[v] = Hands::HandedOver;
        if s.landed || s.lost {
            return;
        }
        let (mode, home) = match s.home {
            Some(home) if s.mode != FlightMode::AutoLand => (FlightMode::AutoRtl, home),
            _ => (FlightMode::AutoLand, s.position),
        };
        let now = fleet.clock().now_s();
        let in_the_way = state.airspace.out_of_hands(v, mode, s.position, s.stop_after(0.0), home, now);
        if !in_the_way.is_empty() {
            tracing::warn!(
                vehicle = v,
                "in {mode}: the others keep clear of its way down ({} in the way)",
                in_the_way.len()
            );
        }
        self.make_way(fleet, state, &status, v, in_the_way, now);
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
        self.state().hands[v] = Hands::HandedOver;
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
