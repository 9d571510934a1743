//! Bringing the whole fleet down, at the normal end of a mission and on every abort alike,
//! without a descent through a layer that another vehicle still uses.
//!
//! Every vehicle not yet down flies home at its own transit layer and hovers centred over
//! its home ([`Fleet::fly_home`]); the descents start once no vehicle is on its way home any
//! more, so nobody crosses a column in which another one descends. Each vehicle's flight home
//! has its own time-out: one that does not make it (or has left OFFBOARD) goes RTL and no
//! longer holds the others. [`Landing::hurry`] (a second interrupt) lets a hovering vehicle
//! descend at once when no airborne vehicle that is not landing itself is within
//! [`CLEAR_RADIUS_M`] horizontally below it.
use super::fleet::{AtHome, Enu, Fleet, FleetError};
use std::sync::{Arc, Mutex, MutexGuard};
use tokio::sync::Notify;

/// Horizontal radius of the column a descending vehicle needs free below it (hurried): less
/// than the 3 m between neighbouring homes, more than the 2 m separation warning.
pub const CLEAR_RADIUS_M: f64 = 2.5;
/// How often a hovering vehicle re-checks whether it may descend, mission seconds.
const RECHECK_S: f64 = 0.1;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// On its way home.
    Flying,
    /// Hovering over home, waiting to descend.
    Hovering,
    /// Descending, down, or out of the coordination (RTL, lost).
    Done,
}

#[derive(Debug)]
struct State {
    phase: Vec<Phase>,
    hurried: bool,
}

/// One coordinated landing of a fleet; cheap to clone (clones share it).
#[derive(Clone)]
pub struct Landing {
    state: Arc<Mutex<State>>,
    changed: Arc<Notify>,
}

impl Landing {
    pub fn new(vehicles: usize) -> Landing {
        Landing {
            state: Arc::new(Mutex::new(State { phase: vec![Phase::Flying; vehicles], hurried: false })),
            changed: Arc::new(Notify::new()),
        }
    }

    fn state(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// From now on, a hovering vehicle descends as soon as its column is clear.
    pub fn hurry(&self) {
        self.state().hurried = true;
        self.changed.notify_waiters();
    }

    fn set(&self, vehicle: usize, phase: Phase) {
        self.state().phase[vehicle] = phase;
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
                landing.set(v, Phase::Done);
                (v, result)
            });
        }
        let mut failed = Vec::new();
        while let Some(joined) = all.join_next().await {
            match joined {
                Ok((_, Ok(()))) => {}
                Ok((v, Err(e))) => failed.push((v, e)),
                Err(e) => tracing::error!("landing task failed: {e}"),
            }
        }
        failed.sort_by_key(|(v, _)| *v);
        failed
    }

    async fn one(&self, fleet: &Fleet, v: usize) -> Result<(), FleetError> {
        match fleet.fly_home(v).await {
            Ok(AtHome::Down) => return Ok(()),
            Ok(AtHome::Hovering) => self.set(v, Phase::Hovering),
            Err(e @ FleetError::Lost { .. }) => return Err(e),
            Err(e) => {
                tracing::warn!(vehicle = v, "{e}; RTL");
                self.set(v, Phase::Done);
                return fleet.return_one(v).await.map_err(|_| e);
            }
        }
        self.wait_turn(fleet, v).await;
        self.set(v, Phase::Done);
        match fleet.land(v).await {
            Err(e @ FleetError::Lost { .. }) => Err(e),
            Err(e) => {
                tracing::warn!(vehicle = v, "landing: {e}; RTL");
                fleet.return_one(v).await.map_err(|_| e)
            }
            Ok(()) => Ok(()),
        }
    }

    /// Waits until `v` may descend.
    async fn wait_turn(&self, fleet: &Fleet, v: usize) {
        loop {
            let changed = self.changed.notified();
            tokio::pin!(changed);
            changed.as_mut().enable();
            let (phase, hurried) = {
                let s = self.state();
                (s.phase.clone(), s.hurried)
            };
            let nobody_flying = phase.iter().enumerate().all(|(u, p)| u == v || *p != Phase::Flying);
            if nobody_flying || (hurried && column_clear(fleet, v, &phase)) {
                return;
            }
            tokio::select! {
                _ = &mut changed => {}
                _ = fleet.clock().sleep(RECHECK_S) => {}
            }
        }
    }
}

/// No airborne vehicle that is not descending itself is within [`CLEAR_RADIUS_M`]
/// horizontally of `v` and below it.
fn column_clear(fleet: &Fleet, v: usize, phase: &[Phase]) -> bool {
    let status = fleet.status();
    let me = status[v].position;
    let others = status.iter().filter(|s| s.vehicle != v && phase[s.vehicle] != Phase::Done && !s.lost && !s.landed);
    column_is_clear(me, me.up, others.map(|s| s.position))
}

/// Whether none of `airborne` is within [`CLEAR_RADIUS_M`] horizontally of `at` and below
/// `top_m`: the column a vehicle descends through, or climbs through (a relaunch).
pub fn column_is_clear(at: Enu, top_m: f64, airborne: impl IntoIterator<Item = Enu>) -> bool {
    airborne.into_iter().all(|p| p.up >= top_m || (p.x - at.x).hypot(p.y - at.y) > CLEAR_RADIUS_M)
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
