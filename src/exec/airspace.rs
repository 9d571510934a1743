//! The airspace: where every vehicle will be from now on, and the clearance of each new flight
//! against it, so that no two vehicles ever come closer than [`SEPARATION`].
//!
//! Each vehicle holds one [`Reservation`]: it hovers where it is until its flight departs,
//! flies the flight's [`Carrot`], then hovers at the flight's end until its next flight is
//! cleared (a hover with no end), or it descends through its column to the ground. A new
//! flight is cleared only if, at every moment from its departure on, it keeps the separation
//! from every other vehicle's reservation. So the reservations stay conflict-free among
//! themselves as flights come and go: a hovering vehicle is never in anyone's way, a flight
//! that would be waits (a hold) or flies at another altitude instead.
//!
//! The altitudes are the [`Layers`] under the ceiling, shared by the whole fleet. Each flight
//! keeps the simulator's travel time (horizontal distance / fleet speed) and may change level
//! on the way, by at most [`MAX_LEVEL_CHANGE_MPS`] × its duration; the candidates are tried
//! in this order:
//! 1. the levels of the flight's heading band, nearest the current altitude first: the
//!    semicircular rule of aviation with [`HEADING_BANDS`] bands, so that vehicles at one
//!    level mostly fly the same way and rarely meet head-on;
//! 2. the current altitude;
//! 3. the other levels, nearest first;
//!
//! each departing at once, then after holds of [`HOLD_STEP_S`], 2 × [`HOLD_STEP_S`] … up to
//! [`MAX_HOLD_S`]. A flight that none of them clears is asked for again later (the caller
//! decides when); the vehicle hovers meanwhile. The holds are what separation costs the
//! schedule, and [`Airspace::holds`] counts them.
//!
//! Separation is a cylinder, as in air traffic control: two vehicles are separated when they are
//! at least [`Separation::horizontal_m`] apart horizontally or [`Separation::vertical_m`]
//! vertically. The check steps along both trajectories as far as neither gap can close at
//! their top speeds (at least half of [`SAMPLE_S`]: each gap must leave room for what they
//! can close in that time), so far-apart pairs cost a few steps.
use super::fleet::{Carrot, Enu};
use super::safety::Layers;
use crate::alloc::Seconds;
use crate::mission::Point;

/// The planned separation: 2 m (the separation warning) plus what PX4's tracking of a
/// feed-forward carrot leaves (0.3 m measured at 5 m/s) with room to spare. Neighbouring homes
/// (3 m) and coalition slots (3 m chords) are further apart horizontally; neighbouring levels
/// (2.5 m by default) further vertically.
pub const SEPARATION: Separation = Separation { horizontal_m: 2.8, vertical_m: 2.4 };
/// The steepest climb or descent of a flight on its way, m/s: within PX4's MPC_Z_VEL_MAX_DN
/// (1.5 m/s), so a level change never makes a vehicle fall behind its carrot.
pub const MAX_LEVEL_CHANGE_MPS: f64 = 1.0;
/// Heading bands of the semicircular rule (four: the quadrantal rule).
pub const HEADING_BANDS: usize = 4;
/// Holds grow in these steps, s.
pub const HOLD_STEP_S: Seconds = 1.0;
/// The longest hold tried for one clearance, s.
pub const MAX_HOLD_S: Seconds = 30.0;
/// Trajectories are compared this often, s.
pub const SAMPLE_S: Seconds = 0.05;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Separation {
    pub horizontal_m: f64,
    pub vertical_m: f64,
}

/// What a vehicle will do from now on (fleet clock).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reservation {
    /// Hovers at the carrot's start until it departs, follows it, hovers at its end.
    Flight(Carrot),
    /// Descends through the column below this point (and stays in it until it is down).
    Column(Enu),
}

impl Reservation {
    /// Where it comes to rest.
    pub fn rest(&self) -> Enu {
        match self {
            Reservation::Flight(c) => c.end(),
            Reservation::Column(top) => *top,
        }
    }

    fn at(&self, t: f64) -> Enu {
        match self {
            Reservation::Flight(c) => c.at(t).position,
            Reservation::Column(top) => *top,
        }
    }

    /// From when on it stays where it is.
    fn rests_from(&self) -> f64 {
        match self {
            Reservation::Flight(c) => c.arrive_s(),
            Reservation::Column(_) => f64::NEG_INFINITY,
        }
    }

    /// Its highest (horizontal, vertical) speeds.
    fn top_speeds(&self) -> (f64, f64) {
        match self {
            Reservation::Flight(c) => {
                let (a, b) = (c.start(), c.end());
                let (h, v) = (a.horizontal_distance(b), (a.up - b.up).abs());
                let length = h.hypot(v).max(f64::MIN_POSITIVE);
                (c.top_speed() * h / length, c.top_speed() * v / length)
            }
            Reservation::Column(_) => (0.0, 0.0),
        }
    }

    /// The box it occupies, (min, max).
    fn extent(&self) -> (Enu, Enu) {
        let (a, b) = match self {
            Reservation::Flight(c) => (c.start(), c.end()),
            Reservation::Column(top) => (*top, Enu { up: 0.0, ..*top }),
        };
        (Enu::new(a.x.min(b.x), a.y.min(b.y), a.up.min(b.up)), Enu::new(a.x.max(b.x), a.y.max(b.y), a.up.max(b.up)))
    }
}

/// By how much `a` and `b` exceed the separation at time `t`, horizontally and vertically
/// (negative: closer than it in that direction). A column is everything below its top.
fn gaps(a: &Reservation, b: &Reservation, t: f64, sep: Separation) -> (f64, f64) {
    let (p, q) = (a.at(t), b.at(t));
    let vertical = match (a, b) {
        (Reservation::Column(_), Reservation::Column(_)) => f64::NEG_INFINITY,
        (Reservation::Column(_), _) => q.up - p.up,
        (_, Reservation::Column(_)) => p.up - q.up,
        _ => (p.up - q.up).abs(),
    };
    (p.horizontal_distance(q) - sep.horizontal_m, vertical - sep.vertical_m)
}

/// How long a `gap` that closes at most at `rate` stays open.
fn open_for(gap: f64, rate: f64) -> f64 {
    match (gap >= 0.0, rate > 0.0) {
        (false, _) => f64::NEG_INFINITY,
        (true, true) => gap / rate,
        (true, false) => f64::INFINITY,
    }
}

/// How much separation cost so far: holds and the flights that found no clearance.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Holds {
    /// Flights cleared after a hold.
    pub count: usize,
    /// Their holds together, s.
    pub total_s: Seconds,
    /// The longest, s.
    pub max_s: Seconds,
    /// Requests that no candidate cleared (asked for again later).
    pub refused: usize,
}

/// Vehicles home park this far below the lowest level: more than the vertical separation and
/// what the two can close between samples.
pub const PARK_BELOW_M: f64 = 5.0;
/// ... but not lower than this above home.
pub const MIN_PARK_M: f64 = 2.0;

#[derive(Debug, Clone)]
pub struct Airspace {
    levels: Vec<f64>,
    park: Option<f64>,
    separation: Separation,
    reserved: Vec<Option<Reservation>>,
    holds: Holds,
}

impl Airspace {
    /// An airspace of `vehicles` vehicles, none in it yet, flying at `layers`' levels.
    pub fn new(vehicles: usize, layers: &Layers) -> Airspace {
        let levels = (0..layers.count()).map(|k| layers.level(k)).collect();
        let park = Some(layers.base - PARK_BELOW_M).filter(|up| *up >= MIN_PARK_M);
        Airspace { levels, park, separation: SEPARATION, reserved: vec![None; vehicles], holds: Holds::default() }
    }

    /// Where vehicles that are home wait for the landing, below every level (`None`: the
    /// lowest level is too low for that).
    pub fn park(&self) -> Option<f64> {
        self.park
    }

    pub fn vehicles(&self) -> usize {
        self.reserved.len()
    }

    pub fn reservation(&self, vehicle: usize) -> Option<Reservation> {
        self.reserved[vehicle]
    }

    /// `vehicle` hovers at `at` from `now_s` on (after a take-off, a take-back, a rejoin). Unlike
    /// a cleared flight this is not checked first: the vehicle is there already. Returns the
    /// vehicles whose reservations it conflicts with, for the caller to warn about.
    pub fn hover(&mut self, vehicle: usize, at: Enu, now_s: f64) -> Vec<usize> {
        let hover = Reservation::Flight(Carrot::fixed(at));
        self.reserved[vehicle] = Some(hover);
        (0..self.reserved.len()).filter(|&u| u != vehicle && !self.clear_of(vehicle, &hover, u, now_s)).collect()
    }

    /// `vehicle` is out of the airspace (down).
    pub fn leave(&mut self, vehicle: usize) {
        self.reserved[vehicle] = None;
    }

    /// Reserves the column below `vehicle`'s resting point for its descent, if that column is
    /// clear of every other reservation from `now_s` on (or anyway, `force`: a hurried
    /// landing); whether it did.
    pub fn descend(&mut self, vehicle: usize, now_s: f64, force: bool) -> bool {
        let Some(current) = self.reserved[vehicle] else { return true };
        if current.rests_from() > now_s && !force {
            return false;
        }
        let column = Reservation::Column(current.at(now_s));
        let clear =
            force || (0..self.reserved.len()).all(|u| u == vehicle || self.clear_of(vehicle, &column, u, now_s));
        if clear {
            self.reserved[vehicle] = Some(column);
        }
        clear
    }

    /// A flight for `vehicle` from where its reservation comes to rest to `to` at a level, in
    /// `duration_s`, departing at or after `now_s` and its rest (see the module docs); reserved
    /// and returned, or `None` when nothing within [`MAX_HOLD_S`] is clear.
    pub fn clear(&mut self, vehicle: usize, to: Point, now_s: f64, duration_s: Seconds) -> Option<Carrot> {
        let (from, start) = self.resting(vehicle, now_s)?;
        let altitudes = self.candidates(from, to, duration_s);
        let flights = |depart: f64| {
            altitudes.iter().map(move |&up| Carrot::timed(from, Enu::new(to.x, to.y, up), depart, duration_s))
        };
        self.first_clear(vehicle, start, flights)
    }

    /// A climb or descent of `vehicle` where its reservation comes to rest, to `up`, at
    /// [`MAX_LEVEL_CHANGE_MPS`]; as [`Airspace::clear`].
    pub fn clear_vertical(&mut self, vehicle: usize, up: f64, now_s: f64) -> Option<Carrot> {
        let (from, start) = self.resting(vehicle, now_s)?;
        let duration = (from.up - up).abs() / MAX_LEVEL_CHANGE_MPS;
        let flights = |depart: f64| std::iter::once(Carrot::timed(from, Enu { up, ..from }, depart, duration));
        self.first_clear(vehicle, start, flights)
    }

    /// Where `vehicle`'s reservation comes to rest, and from when on (at the earliest
    /// `now_s`); `None` when it has none or descends.
    fn resting(&self, vehicle: usize, now_s: f64) -> Option<(Enu, f64)> {
        match self.reserved[vehicle]? {
            Reservation::Flight(c) => Some((c.end(), now_s.max(c.arrive_s()))),
            Reservation::Column(_) => None,
        }
    }

    /// The first of `flights(depart)` that is clear, for departures from `start` on in hold
    /// steps, reserved; counts the hold or the refusal.
    fn first_clear<I: Iterator<Item = Carrot>>(
        &mut self,
        vehicle: usize,
        start: f64,
        flights: impl Fn(f64) -> I,
    ) -> Option<Carrot> {
        let steps = (MAX_HOLD_S / HOLD_STEP_S).round() as usize;
        for step in 0..=steps {
            let hold = step as f64 * HOLD_STEP_S;
            for carrot in flights(start + hold) {
                let flight = Reservation::Flight(carrot);
                if (0..self.reserved.len()).all(|u| u == vehicle || self.clear_of(vehicle, &flight, u, start + hold)) {
                    self.reserved[vehicle] = Some(flight);
                    if std::env::var_os("AIRSPACE_DEBUG").is_some() {
                        eprintln!("CLEARED v{vehicle} {carrot:?}");
                    }
                    if hold > 0.0 {
                        self.holds.count += 1;
                        self.holds.total_s += hold;
                        self.holds.max_s = self.holds.max_s.max(hold);
                    }
                    return Some(carrot);
                }
            }
        }
        self.holds.refused += 1;
        if std::env::var_os("AIRSPACE_DEBUG").is_some() {
            for carrot in flights(start) {
                let flight = Reservation::Flight(carrot);
                let blockers: Vec<_> = (0..self.reserved.len()).filter(|&u| u != vehicle && !self.clear_of(vehicle, &flight, u, start)).map(|u| (u, self.reserved[u])).collect();
                eprintln!("REFUSED v{vehicle} {carrot:?}: {blockers:?}");
            }
        }
        None
    }

    pub fn holds(&self) -> Holds {
        self.holds
    }

    /// The altitudes a flight from `from` to `to` in `duration_s` may end at, in the order
    /// of preference of the module docs.
    fn candidates(&self, from: Enu, to: Point, duration_s: Seconds) -> Vec<f64> {
        let reach = MAX_LEVEL_CHANGE_MPS * duration_s.max(0.0) + 1e-9;
        let heading = (to.y - from.y).atan2(to.x - from.x).rem_euclid(std::f64::consts::TAU);
        let band = ((heading / std::f64::consts::TAU * HEADING_BANDS as f64) as usize).min(HEADING_BANDS - 1);
        let moves = from.horizontal_distance(Enu::new(to.x, to.y, from.up)) > 0.0;
        let mut by_distance: Vec<(usize, f64)> =
            self.levels.iter().copied().enumerate().filter(|(_, up)| (up - from.up).abs() <= reach).collect();
        by_distance.sort_by(|a, b| (a.1 - from.up).abs().total_cmp(&(b.1 - from.up).abs()));
        let in_band = |k: usize| moves && k % HEADING_BANDS == band;
        let mut order: Vec<f64> = by_distance.iter().filter(|(k, _)| in_band(*k)).map(|(_, up)| *up).collect();
        order.push(from.up);
        order.extend(by_distance.iter().filter(|(k, _)| !in_band(*k)).map(|(_, up)| *up));
        let mut seen = Vec::with_capacity(order.len());
        order.retain(|up| {
            let new = !seen.iter().any(|s: &f64| (s - up).abs() < 1e-9);
            seen.push(*up);
            new
        });
        order
    }

    /// Whether `mine` (`vehicle`'s, from `from_s` on) keeps the separation from `other`'s
    /// reservation at every moment.
    fn clear_of(&self, vehicle: usize, mine: &Reservation, other: usize, from_s: f64) -> bool {
        let Some(theirs) = self.reserved[other] else { return true };
        debug_assert_ne!(vehicle, other);
        let sep = self.separation;
        let ((a0, a1), (b0, b1)) = (mine.extent(), theirs.extent());
        let disjoint = |lo_a: f64, hi_a: f64, lo_b: f64, hi_b: f64, gap: f64| lo_a > hi_b + gap || lo_b > hi_a + gap;
        if disjoint(a0.x, a1.x, b0.x, b1.x, sep.horizontal_m)
            || disjoint(a0.y, a1.y, b0.y, b1.y, sep.horizontal_m)
            || disjoint(a0.up, a1.up, b0.up, b1.up, sep.vertical_m)
        {
            return true;
        }
        // Once both rest, nothing changes any more.
        let rest = mine.rests_from().max(theirs.rests_from()).max(from_s);
        let (h, v) = gaps(mine, &theirs, rest, sep);
        if h < 0.0 && v < 0.0 {
            return false;
        }
        // Before: from each moment, step as far as neither can close the larger gap, and at
        // least half a sample; each gap must leave room for that half sample.
        let ((mh, mv), (th, tv)) = (mine.top_speeds(), theirs.top_speeds());
        let (rate_h, rate_v) = (mh + th, mv + tv);
        let min_step = SAMPLE_S / 2.0;
        let mut t = from_s;
        while t < rest {
            let (h, v) = gaps(mine, &theirs, t, sep);
            let step = open_for(h, rate_h).max(open_for(v, rate_v));
            if step < min_step {
                return false;
            }
            t += step;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exec::safety::DEFAULT_CEILING_M;
    use proptest::prelude::*;

    fn layers() -> Layers {
        Layers { base: 15.0, spacing: 2.5, ceiling: DEFAULT_CEILING_M }
    }

    /// The least separated pair of reservations from `from` until every one rests, in units
    /// of the separation (1: exactly at it; below 1: a conflict), sampled finely.
    fn worst(air: &Airspace, from: f64) -> f64 {
        let all: Vec<Reservation> = air.reserved.iter().flatten().copied().collect();
        let until = all.iter().map(|r| r.rests_from()).fold(from, f64::max) + 1.0;
        let mut worst = f64::INFINITY;
        let mut t = from;
        while t <= until {
            for (a, ra) in all.iter().enumerate() {
                for rb in &all[a + 1..] {
                    let (p, q) = (ra.at(t), rb.at(t));
                    let h = p.horizontal_distance(q) / SEPARATION.horizontal_m;
                    let v = (p.up - q.up).abs() / SEPARATION.vertical_m;
                    worst = worst.min(h.max(v));
                }
            }
            t += 0.01;
        }
        worst
    }

    #[test]
    fn two_crossing_flights_on_one_level_are_separated_by_level_or_hold() {
        let mut air = Airspace::new(2, &layers());
        air.hover(0, Enu::new(-100.0, 0.0, 15.0), 0.0);
        air.hover(1, Enu::new(0.0, -100.0, 15.0), 0.0);
        // Both cross the origin at the same moment if flown as asked.
        let a = air.clear(0, Point { x: 100.0, y: 0.0 }, 0.0, 40.0).unwrap();
        let b = air.clear(1, Point { x: 0.0, y: 100.0 }, 0.0, 40.0).unwrap();
        assert_eq!(a.end().up, 15.0, "the first takes the lowest level of its band");
        assert!(
            b.end().up != a.end().up || b.depart_s() > 0.0,
            "the second flies another level or waits: {b:?}"
        );
        assert!(worst(&air, 0.0) >= 1.0);
    }

    #[test]
    fn a_flight_through_a_hovering_vehicle_changes_level_and_never_disturbs_it() {
        let one_level = Layers { base: 15.0, spacing: 2.5, ceiling: 15.0 };
        let mut air = Airspace::new(2, &one_level);
        air.hover(0, Enu::new(50.0, 0.0, 15.0), 0.0);
        air.hover(1, Enu::new(0.0, 0.0, 15.0), 0.0);
        // One level only: the way is blocked for as long as vehicle 0 hovers there.
        assert_eq!(air.clear(1, Point { x: 100.0, y: 0.0 }, 0.0, 20.0), None);
        assert_eq!(air.holds().refused, 1);
        assert_eq!(air.reservation(1), Some(Reservation::Flight(Carrot::fixed(Enu::new(0.0, 0.0, 15.0)))));
        // With levels above, it climbs over.
        let mut air = Airspace::new(2, &layers());
        air.hover(0, Enu::new(50.0, 0.0, 15.0), 0.0);
        air.hover(1, Enu::new(0.0, 0.0, 15.0), 0.0);
        let over = air.clear(1, Point { x: 100.0, y: 0.0 }, 0.0, 20.0).unwrap();
        assert!(over.end().up > 15.0 && over.depart_s() == 0.0, "{over:?}");
        assert!(worst(&air, 0.0) >= 1.0);
    }

    #[test]
    fn a_flight_ends_clear_of_where_others_rest_or_is_not_cleared() {
        let one_level = Layers { base: 15.0, spacing: 2.5, ceiling: 15.0 };
        let mut air = Airspace::new(2, &one_level);
        air.hover(0, Enu::new(10.0, 0.0, 15.0), 0.0);
        air.hover(1, Enu::new(-50.0, 0.0, 15.0), 0.0);
        // Its end is 2 m from where 0 hovers for good.
        assert_eq!(air.clear(1, Point { x: 10.0, y: 2.0 }, 0.0, 20.0), None);
        assert!(air.clear(1, Point { x: 10.0, y: 3.0 }, 0.0, 20.0).is_some());
    }

    #[test]
    fn a_column_is_reserved_only_when_nobody_will_cross_it() {
        let mut air = Airspace::new(2, &layers());
        air.hover(0, Enu::new(0.0, 0.0, 30.0), 0.0);
        air.hover(1, Enu::new(-50.0, 0.0, 15.0), 0.0);
        let crossing = air.clear(1, Point { x: 50.0, y: 0.0 }, 0.0, 20.0).unwrap();
        assert!(crossing.end().up < 28.0, "it passes below vehicle 0: {crossing:?}");
        assert!(!air.descend(0, 0.0, false), "vehicle 1 passes under it");
        assert!(air.descend(0, 20.0, false), "once it has passed");
        // Nobody is cleared through the column now: it cannot climb over it in 20 s.
        air.hover(1, Enu::new(-50.0, 0.0, 15.0), 30.0);
        assert_eq!(air.clear(1, Point { x: 50.0, y: 0.0 }, 30.0, 20.0), None);
        air.leave(0);
        assert!(air.clear(1, Point { x: 50.0, y: 0.0 }, 30.0, 20.0).is_some(), "once it is down");
    }

    #[test]
    fn level_changes_stay_within_the_climb_rate() {
        let mut air = Airspace::new(1, &layers());
        air.hover(0, Enu::new(0.0, 0.0, 15.0), 0.0);
        for (i, duration) in [0.5, 1.0, 4.0, 30.0].into_iter().enumerate() {
            let to = Point { x: 0.0, y: 10.0 * (i + 1) as f64 };
            let c = air.clear(0, to, 100.0 * i as f64, duration).unwrap();
            assert!((c.end().up - c.start().up).abs() <= MAX_LEVEL_CHANGE_MPS * duration + 1e-9, "{c:?}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        /// Whatever flights are asked for, in whatever order, from homes on the stub's 3 m
        /// grid, the reservations never come within the separation of each other.
        #[test]
        fn cleared_reservations_never_conflict(
            n in 2usize..9,
            goals in prop::collection::vec((-30.0..30.0_f64, -30.0..30.0_f64, 0usize..9, 0.0..15.0_f64), 1..25),
        ) {
            let few = Layers { base: 15.0, spacing: 2.5, ceiling: 22.5 };
            let mut air = Airspace::new(n, &few);
            for v in 0..n {
                air.hover(v, Enu::new(3.0 * (v % 3) as f64, 3.0 * (v / 3) as f64, 15.0), 0.0);
            }
            let mut now = 0.0;
            for (x, y, v, dt) in goals {
                let v = v % n;
                now += dt;
                let from = air.reservation(v).unwrap().at(now);
                let duration = from.horizontal_distance(Enu::new(x, y, 0.0)) / 5.0;
                air.clear(v, Point { x, y }, now, duration);
                prop_assert!(worst(&air, now) >= 1.0 - 1e-9);
            }
        }
    }
}
