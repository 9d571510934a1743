//! The executor's watch over fleet telemetry for the whole flight (take-off, mission, abort,
//! landing), independent of the flight loop: the closest approach of two airborne vehicles
//! (a pair closer than [`SEPARATION_WARNING_M`] is logged when it happens, at most once per
//! pair every [`WARNING_INTERVAL_S`]), and when each vehicle came down (first seen on the
//! ground and disarmed after it had been armed).
//!
//! [`Watch`] is the pure state, fed snapshots; [`Monitor`] samples the fleet into it from a
//! background task that ends with the monitor.
use super::fleet::{Fleet, VehicleStatus};
use super::safety::{separations, Target, SEPARATION_WARNING_M};
use crate::alloc::Seconds;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Sampling period, mission seconds: at 5 m/s a vehicle moves 0.25 m between samples.
const SAMPLE_PERIOD_S: f64 = 0.05;
/// A pair's separation warning repeats at most this often, mission seconds.
pub const WARNING_INTERVAL_S: f64 = 5.0;

/// What the telemetry showed so far.
#[derive(Debug, Clone, Default)]
pub struct Watch {
    min_separation_m: Option<f64>,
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
        for (v, s) in status.iter().enumerate() {
            self.armed_seen[v] |= s.armed;
            if s.armed {
                self.down_at_s[v] = None;
            } else if self.armed_seen[v] && s.landed && !s.lost {
                self.down_at_s[v].get_or_insert(now_s);
            }
        }
        // Silent vehicles' positions are stale; landed ones are on the ground.
        let airborne: Vec<(usize, Target)> = status
            .iter()
            .filter(|s| !s.lost && !s.landed)
            .map(|s| (s.vehicle, Target { x: s.position.x, y: s.position.y, up: s.position.up }))
            .collect();
        let mut warnings = Vec::new();
        for (a, b, d) in separations(&airborne) {
            self.min_separation_m = Some(self.min_separation_m.map_or(d, |m| m.min(d)));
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
        self.min_separation_m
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
    use crate::exec::fleet::{Enu, FlightMode, LandedState};

    fn vehicle(v: usize, x: f64, up: f64, armed: bool) -> VehicleStatus {
        let landed = !armed && up == 0.0;
        VehicleStatus {
            vehicle: v,
            system_id: v as u8 + 1,
            position: Enu { x, y: 0.0, up },
            velocity: Enu::default(),
            armed,
            mode: FlightMode::Offboard,
            landed_state: if landed { LandedState::OnGround } else { LandedState::InAir },
            landed,
            battery_pct: None,
            last_heard_s: 0.0,
            lost: false,
            home: None,
        }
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
