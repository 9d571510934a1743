//! The executor's watch over fleet telemetry for the whole flight (take-off, mission, abort,
//! landing), independent of the flight loop: the closest approach of two airborne vehicles,
//! which and where (a pair closer than [`SEPARATION_WARNING_M`] is logged when it happens, at
//! most once per pair every [`WARNING_INTERVAL_S`]), when each vehicle came down (first seen on
//! the ground and disarmed after it had been armed), and each vehicle's track (a point when it
//! has moved [`TRACK_STEP_M`] since the last one, at most one per [`TRACK_PERIOD_S`], and at
//! least one per [`TRACK_QUIET_S`]).
//!
//! [`Watch`] is the pure state, fed snapshots; [`Monitor`] samples the fleet into it from a
//! background task that ends with the monitor.
use super::safety::{separations, SEPARATION_WARNING_M};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use swarm_fleet::{Fleet, VehicleStatus};
use swarm_geo::Enu;
use swarm_rules::Seconds;

/// Sampling period, mission seconds: at 5 m/s a vehicle moves 0.25 m between samples.
const SAMPLE_PERIOD_S: f64 = 0.05;
/// A pair's separation warning repeats at most this often, mission seconds.
pub const WARNING_INTERVAL_S: f64 = 5.0;
/// A track point every this many metres of movement...
pub const TRACK_STEP_M: f64 = 2.0;
/// ... at most once per this many mission seconds...
pub const TRACK_PERIOD_S: f64 = 1.0;
/// ... and at least once per this many, moving or not.
pub const TRACK_QUIET_S: f64 = 30.0;

/// The closest two airborne vehicles came, seen in telemetry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    pub distance_m: f64,
    /// Clock time.
    pub at_s: Seconds,
    /// Vehicle indices, lower first.
    pub vehicles: [usize; 2],
    /// Midway between them.
    pub position: Enu,
}

/// One point of a track: clock time and position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    pub at_s: Seconds,
    pub position: Enu,
}

/// What the telemetry showed so far.
#[derive(Debug, Clone, Default)]
pub struct Watch {
    closest: Option<Closest>,
    tracks: Vec<Vec<TrackPoint>>,
    armed_seen: Vec<bool>,
    /// Per vehicle, the clock time it came down (None while it has not, or flies again).
    down_at_s: Vec<Option<Seconds>>,
    /// Per close pair, when it was last warned about.
    warned_at_s: HashMap<(usize, usize), Seconds>,
}

impl Watch {
    /// Takes in one snapshot of every vehicle at clock time `now_s`; returns the pairs to warn
    /// about now (vehicles and distance).
    pub fn observe(&mut self, now_s: Seconds, status: &[VehicleStatus]) -> Vec<(usize, usize, f64)> {
        self.armed_seen.resize(status.len(), false);
        self.down_at_s.resize(status.len(), None);
        self.tracks.resize(status.len(), Vec::new());
        for s in status.iter().filter(|s| !s.lost && s.armed) {
            let here = s.position;
            let track = &mut self.tracks[s.vehicle];
            let due = track.last().is_none_or(|last| {
                let moved = here.distance(last.position);
                let since = now_s - last.at_s;
                (moved >= TRACK_STEP_M && since >= TRACK_PERIOD_S) || since >= TRACK_QUIET_S
            });
            if due {
                track.push(TrackPoint { at_s: now_s, position: here });
            }
        }
        for (v, s) in status.iter().enumerate() {
            self.armed_seen[v] |= s.armed;
            if s.armed {
                self.down_at_s[v] = None;
            } else if self.armed_seen[v] && s.landed && !s.lost {
                self.down_at_s[v].get_or_insert(now_s);
            }
        }
        // Silent vehicles' positions are stale; landed ones are on the ground.
        let airborne: Vec<(usize, Enu)> =
            status.iter().filter(|s| !s.lost && !s.landed).map(|s| (s.vehicle, s.position)).collect();
        let mut warnings = Vec::new();
        let at = |v: usize| airborne.iter().find(|(u, _)| *u == v).map(|(_, p)| *p);
        for (a, b, d) in separations(&airborne) {
            if self.closest.is_none_or(|c| d < c.distance_m) {
                if let (Some(p), Some(q)) = (at(a), at(b)) {
                    let position = (p + q) / 2.0;
                    self.closest =
                        Some(Closest { distance_m: d, at_s: now_s, vehicles: [a.min(b), a.max(b)], position });
                }
            }
            if d < SEPARATION_WARNING_M {
                let last = self.warned_at_s.get(&(a, b));
                if last.is_none_or(|t| now_s - t >= WARNING_INTERVAL_S) {
                    self.warned_at_s.insert((a, b), now_s);
                    warnings.push((a, b, d));
                }
            }
        }
        warnings
    }

    /// Counts every vehicle as having flown (a resumed flight: its journal says they took off),
    /// so that one found on the ground and disarmed counts as down.
    pub fn flown(&mut self, vehicles: usize) {
        self.armed_seen = vec![true; vehicles];
    }

    /// Closest approach of two airborne vehicles so far.
    pub fn min_separation_m(&self) -> Option<f64> {
        self.closest.map(|c| c.distance_m)
    }

    /// Which two vehicles came closest, when and where.
    pub fn closest(&self) -> Option<Closest> {
        self.closest
    }

    /// Vehicle `v`'s track so far.
    pub fn track(&self, v: usize) -> &[TrackPoint] {
        self.tracks.get(v).map_or(&[], Vec::as_slice)
    }

    /// Clock time at which vehicle `v` came down, if it has flown and is down now.
    pub fn down_at_s(&self, v: usize) -> Option<Seconds> {
        self.down_at_s.get(v).copied().flatten()
    }
}

/// [`Watch`] fed from a fleet every [`SAMPLE_PERIOD_S`] until dropped.
pub struct Monitor {
    watch: Arc<Mutex<Watch>>,
    task: tokio::task::JoinHandle<()>,
}

impl Monitor {
    pub fn start(fleet: &Fleet) -> Monitor {
        let watch = Arc::new(Mutex::new(Watch::default()));
        let (fleet, shared) = (fleet.clone(), watch.clone());
        let task = tokio::spawn(async move {
            let clock = fleet.clock();
            loop {
                let now = clock.now_s();
                let status = fleet.status();
                let warnings = shared.lock().unwrap_or_else(|e| e.into_inner()).observe(now, &status);
                for (a, b, d) in warnings {
                    tracing::warn!("separation: vehicles {a} and {b} are {d:.2} m apart");
                }
                clock.sleep(SAMPLE_PERIOD_S).await;
            }
        });
        Monitor { watch, task }
    }

    /// See [`Watch::flown`].
    pub fn flown(&self, vehicles: usize) {
        self.watch.lock().unwrap_or_else(|e| e.into_inner()).flown(vehicles);
    }

    /// The state now, with a last sample of `fleet` (a landing confirmed a moment ago is in).
    pub fn watch(&self, fleet: &Fleet) -> Watch {
        let mut watch = self.watch.lock().unwrap_or_else(|e| e.into_inner());
        watch.observe(fleet.clock().now_s(), &fleet.status());
        watch.clone()
    }
}

impl Drop for Monitor {
    fn drop(&mut self) {
        self.task.abort();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_fleet::{FlightMode, LandedState};
    use swarm_geo::Enu;

    fn vehicle(v: usize, x: f64, up: f64, armed: bool) -> VehicleStatus {
        let landed = !armed && up == 0.0;
        VehicleStatus {
            vehicle: v,
            network: Default::default(),
            system_id: v as u8 + 1,
            position: Enu::new(x, 0.0, up),
            velocity: Enu::default(),
            armed,
            mode: FlightMode::Offboard,
            landed_state: if landed { LandedState::OnGround } else { LandedState::InAir },
            landed,
            battery_pct: None,
            last_heard_s: 0.0,
            quiet: false,
            lost: false,
            starved: false,
            home: None,
        }
    }

    #[test]
    fn the_closest_pair_and_the_tracks_are_kept() {
        let mut w = Watch::default();
        w.observe(0.0, &[vehicle(0, 0.0, 10.0, true), vehicle(1, 8.0, 10.0, true), vehicle(2, 30.0, 10.0, true)]);
        w.observe(1.0, &[vehicle(0, 1.0, 10.0, true), vehicle(1, 4.0, 10.0, true), vehicle(2, 30.0, 10.0, true)]);
        w.observe(2.0, &[vehicle(0, 5.0, 10.0, true), vehicle(1, 4.0, 15.0, true), vehicle(2, 30.0, 10.0, true)]);
        let c = w.closest().unwrap();
        assert_eq!((c.distance_m, c.at_s, c.vehicles), (3.0, 1.0, [0, 1]));
        assert_eq!((c.position.east(), c.position.up()), (2.5, 10.0), "midway");
        // Vehicle 0 moved 1 m (no point), then 4 m; vehicle 2 stood still (only its first point).
        let xs = |w: &Watch, v: usize| w.track(v).iter().map(|p| (p.at_s, p.position.east())).collect::<Vec<_>>();
        assert_eq!(xs(&w, 0), [(0.0, 0.0), (2.0, 5.0)]);
        assert_eq!(xs(&w, 2), [(0.0, 30.0)]);
        w.observe(
            TRACK_QUIET_S,
            &[vehicle(0, 5.0, 10.0, true), vehicle(1, 4.0, 15.0, true), vehicle(2, 30.0, 10.0, true)],
        );
        assert_eq!(xs(&w, 2), [(0.0, 30.0), (TRACK_QUIET_S, 30.0)], "a point per quiet period");
    }

    #[test]
    fn tracks_separation_warns_per_pair_and_notes_landings() {
        let mut w = Watch::default();
        // On the ground, never armed: no separation (not airborne), not "down".
        assert!(w.observe(0.0, &[vehicle(0, 0.0, 0.0, false), vehicle(1, 1.0, 0.0, false)]).is_empty());
        assert_eq!((w.min_separation_m(), w.down_at_s(0)), (None, None));
        let close = [vehicle(0, 0.0, 10.0, true), vehicle(1, 1.5, 10.0, true)];
        assert_eq!(w.observe(1.0, &close), vec![(0, 1, 1.5)]);
        assert!(w.observe(2.0, &close).is_empty(), "rate-limited");
        assert_eq!(w.observe(1.0 + WARNING_INTERVAL_S, &close).len(), 1);
        assert_eq!(w.min_separation_m(), Some(1.5));
        w.observe(20.0, &[vehicle(0, 0.0, 0.0, false), vehicle(1, 1.5, 12.0, true)]);
        w.observe(21.0, &[vehicle(0, 0.0, 0.0, false), vehicle(1, 1.5, 0.0, false)]);
        assert_eq!((w.down_at_s(0), w.down_at_s(1)), (Some(20.0), Some(21.0)), "the first sample down counts");
        assert_eq!(w.min_separation_m(), Some(1.5));
    }
}
