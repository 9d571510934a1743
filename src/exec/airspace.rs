//! The airspace: where every vehicle will be from now on, and the clearance of each new flight
//! against it, so that no two vehicles ever come closer than [`SEPARATION`].
//!
//! Each vehicle holds one [`Reservation`]: it hovers where it is until its flight departs,
//! flies the flight's [`Carrot`], then hovers at the flight's end until its next flight is
//! cleared (a hover with no end), or it descends through its column to the ground. A new
//! flight is cleared only if, at every moment from its departure on, it keeps the separation
//! from every other vehicle's reservation. So the reservations stay conflict-free among
//! themselves as flights come and go: a hovering vehicle is never in anyone's way, a flight
//! that would be waits (a hold) or flies at another altitude instead. A vehicle gone quiet
//! (unheard for a moment) may also be wherever PX4 may fly it without its link, its
//! contingency ([`Airspace::contingency`]), and flights keep clear of that too until it is
//! heard again.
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
//! each departing at once, then after the holds of [`HOLDS_S`], up to [`MAX_HOLD_S`]; while
//! it holds, a vehicle may also climb or descend in place to a level and fly the leg there. A
//! flight that none of them clears is asked for again [`RETRY_S`] later; the vehicle hovers
//! meanwhile. The holds are what separation costs the
//! schedule, and [`Airspace::holds`] counts them.
//!
//! Separation is a cylinder, as in air traffic control: two vehicles are separated when they are
//! at least [`Separation::horizontal_m`] apart horizontally or [`Separation::vertical_m`]
//! vertically. The check steps along both trajectories as far as neither gap can close at
//! their top speeds (at least half of [`SAMPLE_S`]: each gap must leave room for what they
//! can close in that time), so far-apart pairs cost a few steps.
use super::safety::{Geofence, Layers};
use std::ops::RangeInclusive;
use swarm_fleet::{Carrot, FlightMode, Motion, StoppingPoint, VehicleStatus};
use swarm_geo::Enu;
use swarm_px4::param::{farther, LinkLoss, ReturnAltitude};
use swarm_rules::Seconds;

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
/// The holds tried for one clearance, s: fine at first, coarser later.
pub const HOLDS_S: [Seconds; 12] = [0.0, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 11.0, 15.0, 20.0, 25.0, 30.0];
/// The longest of them.
pub const MAX_HOLD_S: Seconds = HOLDS_S[HOLDS_S.len() - 1];
/// How far beyond the horizontal separation a vehicle in a returning one's way moves out of
/// it ([`Airspace::escape`]), m: what the returning one's tracking may add.
pub const ESCAPE_MARGIN_M: f64 = 0.5;
/// ... and how fast, m/s: out of the way within about a second.
pub const ESCAPE_SPEED_MPS: f64 = 3.0;
/// A flight refused is asked for again this much later, s.
pub const RETRY_S: Seconds = 1.0;
/// Trajectories are compared this often, s.
pub const SAMPLE_S: Seconds = 0.05;
/// The slowest a vehicle in PX4's Return or Land is taken to fly, m/s, to bound when one that
/// went silent is down ([`Reservation::down_within_s`]), from PX4's defaults
/// (src/modules/mc_pos_control/multicopter_*_params.yaml): 80 % of MPC_XY_CRUISE 5 (Return's
/// speed), two thirds of MPC_Z_V_AUTO_UP 3, and MPC_LAND_SPEED 0.7 for the whole descent
/// (PX4 descends faster above MPC_LAND_ALT1). A vehicle set slower is still on its way then.
pub const SLOWEST_RETURN_MPS: f64 = 4.0;
pub const SLOWEST_CLIMB_MPS: f64 = 2.0;
pub const SLOWEST_DESCENT_MPS: f64 = 0.7;
/// ... and what it may take on top: the turns between the phases, a landing's last metres.
pub const DOWN_SLACK_S: Seconds = 30.0;
/// What a Return's climb where it stopped may take beyond [`SLOWEST_CLIMB_MPS`]: the turn
/// into it. Climbed, it is on its way home ([`Reservation::returning`]).
pub const CLIMB_SLACK_S: Seconds = 10.0;

/// Whether PX4's Return (`rtl`, `None`: not known) takes a vehicle home above every level of
/// `layers`: from any of them it climbs first, where it stops, to more than the vertical
/// separation above the top one, and flies home there; only vehicles above it, in its climb,
/// can be in its way. Otherwise a Return from among the levels may fly home through them, and
/// the vehicles in its way have to get out of it ([`Airspace::escape`]).
pub fn climbs_clear(rtl: Option<ReturnAltitude>, layers: &Layers) -> bool {
    // Altitudes are above each vehicle's home (the fleet's frame).
    rtl.is_some_and(|r| *r.range(layers.top(), 0.0).start() >= layers.top() + SEPARATION.vertical_m)
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Separation {
    pub horizontal_m: f64,
    pub vertical_m: f64,
}

/// What a vehicle will do from now on (fleet clock).
// Copied and compared in the clearance's inner loop: boxing the flights would allocate there.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reservation {
    /// Hovers at the start of `now` until it departs, follows it, then `next` if any (which
    /// departs once `now` rests), and hovers where the last one ends.
    Flight { now: Carrot, next: Option<Carrot> },
    /// Anywhere in these sheets, at any time, until another reservation replaces it, then at
    /// rest where the last one ends: descending through a column ([`Reservation::column`]),
    /// braking to a stop ([`Reservation::braking`]), or out of the executor's hands on PX4's
    /// own way home ([`Reservation::returning`]).
    Anywhere(Sheets),
}

impl Reservation {
    pub fn hover(at: Enu) -> Reservation {
        Reservation::Flight { now: Carrot::fixed(at), next: None }
    }

    /// Descends through the column below `top` (and stays in it until it is down).
    pub fn column(top: Enu) -> Reservation {
        Reservation::Anywhere(Sheets::one(Sheet::column(top)))
    }

    /// Seen at `from`, braking to a stop at `stop` ([`swarm_fleet::VehicleStatus::stopping_point`]):
    /// anywhere on the way between, since it slows down along it from a speed that no flight's
    /// carrot has. Asked about ([`Airspace::conflicts`]), not reserved: once it stops, it
    /// hovers there, and flights depart from there.
    pub fn braking(from: Enu, stop: Enu) -> Reservation {
        let (lo, hi) = (from.up().min(stop.up()), from.up().max(stop.up()));
        Reservation::Anywhere(Sheets::one(Sheet { a: from, b: stop, lo, hi, until: f64::INFINITY }))
    }

    /// A vehicle in PX4's Return mode (RTL), seen at `from` and braking to a stop at `stop`,
    /// its home at `home`, returning at an altitude in `way` ([`ReturnAltitude::range`]). PX4
    /// climbs where it stopped to its return altitude, flies straight home at it, descends
    /// there and lands (`RTL::computeReturnAltitude` and the direct return's phases,
    /// PX4-Autopilot src/modules/navigator/rtl.cpp and rtl_direct.cpp). Its way to the stop
    /// and the climb there are its own until it has climbed at [`SLOWEST_CLIMB_MPS`], plus
    /// [`CLIMB_SLACK_S`]; the way home and the column over home for good.
    pub fn returning(from: Enu, stop: StoppingPoint, home: Enu, way: RangeInclusive<f64>) -> Reservation {
        let (lo, hi) = (from.up().min(stop.at.up()), way.end().max(from.up()).max(stop.at.up()));
        let climbed_s = stop.by_s + (hi - stop.at.up()) / SLOWEST_CLIMB_MPS + CLIMB_SLACK_S;
        Reservation::Anywhere(Sheets {
            all: [
                Sheet { a: from, b: stop.at, lo, hi, until: climbed_s },
                Sheet { a: stop.at, b: home, lo: *way.start(), hi: *way.end(), until: f64::INFINITY },
                Sheet::column(home.with_up(hi)),
            ],
            len: 3,
        })
    }

    /// Where a vehicle out of the executor's hands, seen at `from` and braking to `stop`, will
    /// fly in `mode`: home by PX4's Return at an altitude in `way` ([`Reservation::returning`]),
    /// down where it stops in Land, hovering there otherwise (Hold, or a pilot's mode: the
    /// pilot keeps it clear from there).
    fn out_of_hands(
        mode: FlightMode,
        from: Enu,
        stop: StoppingPoint,
        home: Enu,
        way: RangeInclusive<f64>,
    ) -> Reservation {
        match mode {
            FlightMode::AutoRtl => Reservation::returning(from, stop, home, way),
            FlightMode::AutoLand => Reservation::column(stop.at),
            _ => Reservation::hover(stop.at),
        }
    }

    /// How long a vehicle flying its sheets takes at most to be down, flying them at
    /// [`SLOWEST_RETURN_MPS`], climbing their first at [`SLOWEST_CLIMB_MPS`] and descending from
    /// the highest at [`SLOWEST_DESCENT_MPS`], plus [`DOWN_SLACK_S`]; `None` for a flight (it
    /// hovers where it ends).
    pub fn down_within_s(&self) -> Option<Seconds> {
        let Reservation::Anywhere(sheets) = self else { return None };
        let along: f64 = sheets.iter().map(|s| s.a.horizontal_distance(s.b)).sum();
        let top = sheets.iter().map(|s| s.hi).fold(f64::NEG_INFINITY, f64::max);
        let first = sheets.iter().next().expect("one sheet at least");
        // A column reaches down to the ground: nothing to climb.
        let climb = if first.lo.is_finite() { first.hi - first.lo } else { 0.0 };
        Some(along / SLOWEST_RETURN_MPS + climb / SLOWEST_CLIMB_MPS + top.max(0.0) / SLOWEST_DESCENT_MPS + DOWN_SLACK_S)
    }

    /// Whether it still moves after `t` (on a flight; a vehicle anywhere in sheets does not
    /// move where the executor can say).
    pub fn moves_after(&self, t: f64) -> bool {
        self.rests_from() > t
    }

    /// Its flights, in order.
    fn flights(&self) -> impl Iterator<Item = &Carrot> {
        let (now, next) = match self {
            Reservation::Flight { now, next } => (Some(now), next.as_ref()),
            Reservation::Anywhere(_) => (None, None),
        };
        now.into_iter().chain(next)
    }

    /// Where it may be at `t`, while its flights put it at `at`: a point, or its sheets then.
    fn sheets(&self, at: Enu, t: f64) -> Sheets {
        match self {
            Reservation::Flight { .. } => Sheets::one(Sheet::point(at)),
            Reservation::Anywhere(sheets) => sheets.at(t),
        }
    }

    /// Its last flight (`None`: anywhere in its sheets).
    fn last(&self) -> Option<&Carrot> {
        self.flights().last()
    }

    /// Where it comes to rest (returning: over its home).
    pub fn rest(&self) -> Enu {
        match self {
            Reservation::Flight { .. } => self.last().expect("a flight").end(),
            Reservation::Anywhere(sheets) => sheets.iter().last().expect("one sheet at least").b,
        }
    }

    fn at(&self, t: f64) -> Enu {
        self.motion(t).position
    }

    fn motion(&self, t: f64) -> Motion {
        match self {
            Reservation::Flight { next: Some(next), .. } if t >= next.depart_s() => next.at(t),
            Reservation::Flight { now, .. } => now.at(t),
            Reservation::Anywhere(_) => {
                Motion { position: self.rest(), velocity: Enu::default(), acceleration: Enu::default() }
            }
        }
    }

    /// From when on it stays where it is.
    fn rests_from(&self) -> f64 {
        self.last().map_or(f64::NEG_INFINITY, |c| c.arrive_s())
    }

    /// Its highest (horizontal, vertical) speeds and accelerations.
    fn limits(&self) -> ((f64, f64), (f64, f64)) {
        let max = |(a, b): (f64, f64), (c, d): (f64, f64)| (a.max(c), b.max(d));
        self.flights().fold(((0.0, 0.0), (0.0, 0.0)), |(speeds, accels), c| {
            (max(speeds, c.top_speeds()), max(accels, c.top_accelerations()))
        })
    }

    /// The box it occupies.
    fn extent(&self) -> Box3 {
        let points: Vec<Enu> = match self {
            Reservation::Flight { .. } => self.flights().flat_map(|c| c.points()).collect(),
            Reservation::Anywhere(sheets) => {
                return sheets.iter().map(Sheet::extent).reduce(Box3::union).expect("one sheet at least");
            }
        };
        points.iter().fold(Box3 { lo: points[0], hi: points[0] }, |b, &p| b.union(Box3 { lo: p, hi: p }))
    }
}

/// Where PX4 may fly a vehicle (`s`: as last heard) once its link is lost (`loss`): in OFFBOARD
/// on along its last setpoint until its offboard-loss failsafe fires, in another mode not;
/// then braking, and on in the farther of its mode and its link-loss failsafes' ([`farther`]).
/// Returns that mode and where it stops.
fn without_link(s: &VehicleStatus, loss: LinkLoss) -> (FlightMode, StoppingPoint) {
    let coast_s = if s.mode == FlightMode::Offboard { loss.offboard_loss_s } else { 0.0 };
    (farther(s.mode, loss.mode), s.stop_after(coast_s))
}

/// Everything above a horizontal segment from `a` to `b` (their heights aside) between the
/// heights `lo` and `hi`, until the fleet time `until`: a point (one point, its height), a
/// column (down to the ground) or where a returning vehicle may be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sheet {
    a: Enu,
    b: Enu,
    lo: f64,
    hi: f64,
    until: f64,
}

impl Sheet {
    fn point(p: Enu) -> Sheet {
        Sheet { a: p, b: p, lo: p.up(), hi: p.up(), until: f64::INFINITY }
    }

    fn column(top: Enu) -> Sheet {
        Sheet { a: top, b: top, lo: f64::NEG_INFINITY, hi: top.up(), until: f64::INFINITY }
    }

    /// By how much the two exceed the separation, horizontally and vertically (negative:
    /// closer than it in that direction).
    fn gaps(&self, o: &Sheet, sep: Separation) -> (f64, f64) {
        let vertical = (o.lo - self.hi).max(self.lo - o.hi).max(0.0);
        (segment_distance(self.a, self.b, o.a, o.b) - sep.horizontal_m, vertical - sep.vertical_m)
    }

    fn extent(&self) -> Box3 {
        Box3 { lo: self.a.inf(self.b).with_up(self.lo), hi: self.a.sup(self.b).with_up(self.hi) }
    }

    /// The point of its segment horizontally nearest `p`.
    fn nearest(&self, p: Enu) -> Enu {
        let (dx, dy) = (self.b.east() - self.a.east(), self.b.north() - self.a.north());
        let along = ((p.east() - self.a.east()) * dx + (p.north() - self.a.north()) * dy) / (dx * dx + dy * dy);
        let t = if along.is_finite() { along.clamp(0.0, 1.0) } else { 0.0 };
        Enu::new(self.a.east() + t * dx, self.a.north() + t * dy, 0.0)
    }
}

/// A reservation's sheets at one moment (one, or a returning vehicle's three).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sheets {
    all: [Sheet; 3],
    len: usize,
}

impl Sheets {
    fn one(sheet: Sheet) -> Sheets {
        Sheets { all: [sheet; 3], len: 1 }
    }

    fn iter(&self) -> std::slice::Iter<'_, Sheet> {
        self.all[..self.len].iter()
    }

    /// Those that are there at `t` (none once all have lapsed).
    fn at(&self, t: f64) -> Sheets {
        let mut there = *self;
        there.len = 0;
        for s in self.iter().filter(|s| t < s.until) {
            there.all[there.len] = *s;
            there.len += 1;
        }
        there
    }
}

/// The horizontal distance between the segments a–b and c–d (either may be a point).
fn segment_distance(a: Enu, b: Enu, c: Enu, d: Enu) -> f64 {
    match (a == b, c == d) {
        (true, true) => a.horizontal_distance(c),
        (true, false) => point_to_segment(a, c, d),
        (false, true) => point_to_segment(c, a, b),
        (false, false) => {
            let side = |o: Enu, p: Enu, q: Enu| {
                (p.east() - o.east()) * (q.north() - o.north()) - (p.north() - o.north()) * (q.east() - o.east()) > 0.0
            };
            // Each one's ends on both sides of the other: they cross. (Touching is distance 0 below.)
            if side(c, d, a) != side(c, d, b) && side(a, b, c) != side(a, b, d) {
                return 0.0;
            }
            point_to_segment(a, c, d)
                .min(point_to_segment(b, c, d))
                .min(point_to_segment(c, a, b))
                .min(point_to_segment(d, a, b))
        }
    }
}

/// The horizontal distance from `p` to the segment a–b (not a point).
fn point_to_segment(p: Enu, a: Enu, b: Enu) -> f64 {
    p.horizontal_distance(Sheet { a, b, lo: 0.0, hi: 0.0, until: f64::INFINITY }.nearest(p))
}

/// An axis-aligned box.
#[derive(Debug, Clone, Copy)]
struct Box3 {
    lo: Enu,
    hi: Enu,
}

impl Box3 {
    fn union(self, o: Box3) -> Box3 {
        Box3 { lo: self.lo.inf(o.lo), hi: self.hi.sup(o.hi) }
    }

    /// Whether the two come within `sep` of each other.
    fn within(self, o: Box3, sep: Separation) -> bool {
        let meet = |lo_a: f64, hi_a: f64, lo_b: f64, hi_b: f64, gap: f64| lo_a <= hi_b + gap && lo_b <= hi_a + gap;
        meet(self.lo.east(), self.hi.east(), o.lo.east(), o.hi.east(), sep.horizontal_m)
            && meet(self.lo.north(), self.hi.north(), o.lo.north(), o.hi.north(), sep.horizontal_m)
            && meet(self.lo.up(), self.hi.up(), o.lo.up(), o.hi.up(), sep.vertical_m)
    }
}

/// The gaps (as [`Sheet::gaps`]) at `t` between each sheet of `a` with its flights at `p` and
/// each of `b` at `q`.
fn gaps_between(
    a: &Reservation,
    p: Enu,
    b: &Reservation,
    q: Enu,
    t: f64,
    sep: Separation,
) -> impl Iterator<Item = (f64, f64)> {
    let (mine, theirs) = (a.sheets(p, t), b.sheets(q, t));
    (0..mine.len).flat_map(move |i| (0..theirs.len).map(move |j| mine.all[i].gaps(&theirs.all[j], sep)))
}

/// How long a `gap` stays open that closes now at `speed` at most, at most `top` ever, and whose
/// closing speed grows by `accel` at most.
fn open_for(gap: f64, speed: f64, accel: f64, top: f64) -> f64 {
    if gap < 0.0 {
        return f64::NEG_INFINITY;
    }
    let by_top = if top > 0.0 { gap / top } else { f64::INFINITY };
    let by_accel = match (accel > 0.0, speed > 0.0) {
        (true, _) => (-speed + (speed * speed + 2.0 * accel * gap).sqrt()) / accel,
        (false, true) => gap / speed,
        (false, false) => f64::INFINITY,
    };
    by_top.max(by_accel)
}

/// How much separation cost so far: holds, the flights that found no clearance, and the
/// vehicles that had to get out of someone's way.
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
    /// Vehicles found in the way of one out of the executor's hands ([`Airspace::out_of_hands`]:
    /// each then stops or moves out of it), once per reservation made.
    pub in_the_way: usize,
}

/// Vehicles home park this far below the lowest level: more than the vertical separation and
/// what the two can close between samples.
pub const PARK_BELOW_M: f64 = 5.0;
/// ... but not lower than this above home.
pub const MIN_PARK_M: f64 = 2.0;

/// A vehicle in another's way as the one flying it (the flight loop, the landing) sees it, for
/// [`Airspace::make_way`].
#[derive(Debug, Clone, Copy)]
pub struct Mover {
    pub position: Enu,
    /// Where it comes to rest if it brakes now ([`VehicleStatus::stopping_point`]).
    pub stopping_point: Enu,
    /// On a flight it may stop (not hovering: at its task, waiting, parked, over its home).
    pub on_a_flight: bool,
}

#[derive(Debug, Clone)]
pub struct Airspace {
    levels: Vec<f64>,
    park: Option<f64>,
    ceiling: f64,
    /// Each vehicle's Return, as its parameters say (`None`: not known).
    returns: Vec<Option<ReturnAltitude>>,
    separation: Separation,
    reserved: Vec<Option<Reservation>>,
    /// Where each vehicle may be besides its reservation ([`Airspace::contingency`]).
    contingencies: Vec<Option<Reservation>>,
    holds: Holds,
}

impl Airspace {
    /// An airspace of `vehicles` vehicles, none in it yet, flying at `layers`' levels.
    pub fn new(vehicles: usize, layers: &Layers) -> Airspace {
        let levels = (0..layers.count()).map(|k| layers.level(k)).collect();
        let park = Some(layers.base - PARK_BELOW_M).filter(|up| *up >= MIN_PARK_M);
        Airspace {
            levels,
            park,
            ceiling: layers.ceiling,
            returns: vec![None; vehicles],
            separation: SEPARATION,
            reserved: vec![None; vehicles],
            contingencies: vec![None; vehicles],
            holds: Holds::default(),
        }
    }

    /// The same, knowing at what altitude PX4's Return flies each vehicle home (in vehicle
    /// order; `None`: not known, so anywhere up to the ceiling).
    pub fn with_returns(self, returns: Vec<Option<ReturnAltitude>>) -> Airspace {
        assert_eq!(returns.len(), self.reserved.len(), "one per vehicle");
        Airspace { returns, ..self }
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

    /// `vehicle` hovers at `at` from `now_s` on (after a take-off, a take-back, a rejoin), as
    /// [`Airspace::impose`].
    pub fn hover(&mut self, vehicle: usize, at: Enu, now_s: f64) -> Vec<usize> {
        self.impose(vehicle, Reservation::hover(at), now_s)
    }

    /// `vehicle` does what `reservation` says from `now_s` on, cleared or not: it is there
    /// already, or out of the executor's hands ([`Reservation::returning`]). Returns the
    /// vehicles whose reservations it conflicts with, for the caller to stop or warn about.
    pub fn impose(&mut self, vehicle: usize, reservation: Reservation, now_s: f64) -> Vec<usize> {
        self.reserve(vehicle, Some(reservation));
        self.conflicts(vehicle, &reservation, now_s)
    }

    /// The vehicles whose reservations `vehicle`'s would conflict with from `now_s` on
    /// (reserving nothing): those in the way of a braking ([`Reservation::braking`]), say.
    pub fn conflicts(&self, vehicle: usize, reservation: &Reservation, now_s: f64) -> Vec<usize> {
        (0..self.reserved.len()).filter(|&u| u != vehicle && !self.clear_of(vehicle, reservation, u, now_s)).collect()
    }

    /// Where `vehicle` flies out of the executor's hands in `mode`, seen at `from` and
    /// braking to `stop` ([`swarm_fleet::VehicleStatus::stop_after`]), its home at `home`:
    /// where PX4 or its pilot flies it ([`Reservation::out_of_hands`]; a Return at the altitude
    /// its parameters give, else anywhere between where it is and the ceiling).
    pub fn px4s_way(&self, vehicle: usize, mode: FlightMode, from: Enu, stop: StoppingPoint, home: Enu) -> Reservation {
        let way = match self.returns[vehicle] {
            Some(rtl) => rtl.range(from.up(), home.up()),
            None => from.up()..=self.ceiling.max(from.up()),
        };
        Reservation::out_of_hands(mode, from, stop, home, way)
    }

    /// `vehicle` is out of the executor's hands in `mode` (airborne, not in OFFBOARD, or
    /// silent), as [`Airspace::px4s_way`]: it reserves that way from `now_s` on and returns
    /// the vehicles in it, as [`Airspace::impose`].
    pub fn out_of_hands(
        &mut self,
        vehicle: usize,
        mode: FlightMode,
        from: Enu,
        stop: StoppingPoint,
        home: Enu,
        now_s: f64,
    ) -> Vec<usize> {
        let way = self.px4s_way(vehicle, mode, from, stop, home);
        let in_the_way = self.impose(vehicle, way, now_s);
        self.holds.in_the_way += in_the_way.len();
        in_the_way
    }

    /// `vehicle` went quiet in the air (`s`: as last heard; [`VehicleStatus::quiet`]): its
    /// contingency becomes where PX4 may fly it should its link be lost ([`without_link`]), as
    /// [`Airspace::contingency`]. Returns that mode and the vehicles in the way.
    pub fn quiet(
        &mut self,
        vehicle: usize,
        s: &VehicleStatus,
        loss: LinkLoss,
        home: Enu,
        now_s: f64,
    ) -> (FlightMode, Vec<usize>) {
        let (mode, stop) = without_link(s, loss);
        let way = self.px4s_way(vehicle, mode, s.position, stop, home);
        (mode, self.contingency(vehicle, Some(way), now_s))
    }

    /// `vehicle` went silent in the air (`s`: as last heard): where it is is not known, only
    /// where PX4 may fly it ([`without_link`]). It reserves all of that
    /// ([`Airspace::out_of_hands`], its contingency given up) until another reservation
    /// replaces it or, in Return or Land, until it must be down
    /// ([`Reservation::down_within_s`], [`Airspace::lapse_at`]). Returns that mode, the
    /// vehicles in the way, and in how long it lapses if it does.
    pub fn silent(
        &mut self,
        vehicle: usize,
        s: &VehicleStatus,
        loss: LinkLoss,
        home: Enu,
        now_s: f64,
    ) -> (FlightMode, Vec<usize>, Option<Seconds>) {
        let (mode, stop) = without_link(s, loss);
        self.contingencies[vehicle] = None;
        let in_the_way = self.out_of_hands(vehicle, mode, s.position, stop, home, now_s);
        let down_within_s = self.reserved[vehicle].and_then(|r| r.down_within_s());
        if let Some(d) = down_within_s {
            self.lapse_at(vehicle, now_s + d);
        }
        (mode, in_the_way, down_within_s)
    }

    /// Where `vehicle` may be besides its reservation, from `now_s` on: `Some(way)` for a
    /// vehicle gone quiet ([`swarm_fleet::VehicleStatus::quiet`]), where PX4 may fly it should
    /// its link be lost ([`Airspace::px4s_way`]), until it is heard again or lost (`None`). Its
    /// reservation stays as it is (it may still be flying it); flights are cleared clear of
    /// both. Returns the vehicles in the way of `way`, as [`Airspace::out_of_hands`].
    pub fn contingency(&mut self, vehicle: usize, way: Option<Reservation>, now_s: f64) -> Vec<usize> {
        self.contingencies[vehicle] = way;
        let Some(way) = way else { return Vec::new() };
        let in_the_way = self.conflicts(vehicle, &way, now_s);
        self.holds.in_the_way += in_the_way.len();
        in_the_way
    }

    /// Whether `vehicle` has a contingency ([`Airspace::contingency`]).
    pub fn has_contingency(&self, vehicle: usize) -> bool {
        self.contingencies[vehicle].is_some()
    }

    /// Whether `vehicle`'s reservation comes within the separation of `other`'s from `now_s` on.
    pub fn in_the_way(&self, vehicle: usize, other: usize, now_s: f64) -> bool {
        self.reserved[vehicle].is_some_and(|mine| !self.clear_of(vehicle, &mine, other, now_s))
    }

    /// A short flight that takes `vehicle` sideways out of `cause`'s reservation (a returning
    /// vehicle's way, imposed on it), [`ESCAPE_MARGIN_M`] beyond the horizontal separation,
    /// at [`ESCAPE_SPEED_MPS`], departing at `now_s`; reserved and returned if it keeps the
    /// separation from everyone else and ends clear of `cause` (on the way out it is inside by
    /// definition), beside every sheet of `cause`'s if a side is. `None`: no side is clear, or
    /// it is not in the way.
    pub fn escape(&mut self, vehicle: usize, cause: usize, now_s: f64) -> Option<Carrot> {
        let (from, start) = self.resting(vehicle, now_s)?;
        let sep = self.separation;
        let theirs: Vec<Sheet> = (self.claims(cause))
            .flat_map(|r| {
                let sheets = r.sheets(r.rest(), now_s);
                sheets.all.into_iter().take(sheets.len)
            })
            .collect();
        // The sheet it is in, nearest horizontally: the way out is straight away from it.
        let here = Sheet::point(from);
        let (_, sheet) = (theirs.iter())
            .map(|s| (here.gaps(s, sep), *s))
            .filter(|((h, v), _)| *h < 0.0 && *v < 0.0)
            .min_by(|((a, _), _), ((b, _), _)| a.total_cmp(b))?;
        let nearest = sheet.nearest(from);
        let away = Enu::new(from.east() - nearest.east(), from.north() - nearest.north(), 0.0);
        let (dx, dy) = (sheet.b.east() - sheet.a.east(), sheet.b.north() - sheet.a.north());
        let sideways = |sign: f64| {
            // On the segment itself: either side of it.
            let dir = if away.horizontal_norm() > 1e-6 {
                away * (sign / away.horizontal_norm())
            } else if dx.hypot(dy) > 1e-6 {
                Enu::new(-dy, dx, 0.0) * (sign / dx.hypot(dy))
            } else {
                Enu::new(sign, 0.0, 0.0)
            };
            nearest.with_up(from.up()) + dir * (sep.horizontal_m + ESCAPE_MARGIN_M)
        };
        // Beside every sheet, not only clear of them: one left under another sheet (the way
        // home over it) could neither climb through it nor fly on past the first.
        let beside = |to: Enu| theirs.iter().all(|s| Sheet::point(to).gaps(s, sep).0 >= 0.0);
        let sides = [sideways(1.0), sideways(-1.0)];
        let (besides, others): (Vec<Enu>, Vec<Enu>) = sides.into_iter().partition(|&to| beside(to));
        for to in besides.into_iter().chain(others) {
            let flight = Carrot::timed(from, to, start, from.horizontal_distance(to) / ESCAPE_SPEED_MPS);
            let mine = Reservation::Flight { now: flight, next: None };
            let clear_of_others = (0..self.reserved.len())
                .filter(|&u| u != vehicle && u != cause)
                .all(|u| self.clear_of(vehicle, &mine, u, start));
            if clear_of_others && self.clear_of(vehicle, &Reservation::hover(to), cause, flight.arrive_s()) {
                self.reserve(vehicle, Some(mine));
                return Some(flight);
            }
        }
        None
    }

    /// Gets each of `in_the_way` (of `cause`'s claims) out of it where it can, as the one
    /// flying them sees them (`mover`; `None`: not the executor's to fly): one on a flight
    /// stops, hovering where it brakes to (inside `fence`, else where it is), and one still in
    /// the way then (or hovering in it) moves sideways out of it ([`Airspace::escape`]), if
    /// that ends inside `fence`. In turn, so do the vehicles in the way of a stop, on its way
    /// there ([`Reservation::braking`]) or where it ends. One that cannot get out (no side
    /// clear, or not the executor's to fly) is warned about. Returns the new flights to send,
    /// in order (a vehicle's later one replaces its earlier).
    pub fn make_way(
        &mut self,
        cause: usize,
        mut in_the_way: Vec<usize>,
        fence: &Geofence,
        mover: impl Fn(usize) -> Option<Mover>,
        now_s: f64,
    ) -> Vec<(usize, Carrot)> {
        let mut moved = vec![false; self.reserved.len()];
        let mut flights = Vec::new();
        while let Some(u) = in_the_way.pop() {
            if u == cause || std::mem::replace(&mut moved[u], true) {
                continue;
            }
            let Some(m) = mover(u) else {
                tracing::warn!(vehicle = u, "in the way of vehicle {cause}, and not the executor's to fly");
                continue;
            };
            if m.on_a_flight {
                let at = Some(m.stopping_point).filter(|&p| fence.check(p).is_ok()).unwrap_or(m.position);
                in_the_way.extend(self.conflicts(u, &Reservation::braking(m.position, at), now_s));
                in_the_way.extend(self.impose(u, Reservation::hover(at), now_s));
                flights.push((u, Carrot::fixed(at)));
                tracing::info!(vehicle = u, "stopped: in the way of vehicle {cause}");
            }
            if !self.in_the_way(u, cause, now_s) {
                continue;
            }
            let rest = self.reserved[u].map(|r| r.rest());
            match (self.escape(u, cause, now_s), rest) {
                (Some(flight), _) if fence.check(flight.end()).is_ok() => {
                    flights.push((u, flight));
                    tracing::info!(vehicle = u, "moving sideways out of the way of vehicle {cause}");
                }
                (Some(_), Some(rest)) => {
                    self.impose(u, Reservation::hover(rest), now_s);
                    tracing::warn!(vehicle = u, "in the way of vehicle {cause}: its way out leaves the geofence");
                }
                _ => tracing::warn!(vehicle = u, "in the way of vehicle {cause}, and no side out of it is clear"),
            }
        }
        flights
    }

    /// `vehicle` is out of the airspace (down).
    pub fn leave(&mut self, vehicle: usize) {
        self.reserve(vehicle, None);
        self.contingencies[vehicle] = None;
    }

    /// `vehicle`'s reservation lapses at `at_s` (until another replaces it): from then on it
    /// is in nobody's way. For a vehicle that went silent in PX4's Return or Land, once it must
    /// be down ([`Reservation::down_within_s`]), as no telemetry will say it is.
    pub fn lapse_at(&mut self, vehicle: usize, at_s: f64) {
        if let Some(Reservation::Anywhere(sheets)) = &mut self.reserved[vehicle] {
            for s in &mut sheets.all[..sheets.len] {
                s.until = s.until.min(at_s);
            }
        }
    }

    fn reserve(&mut self, vehicle: usize, reservation: Option<Reservation>) {
        self.reserved[vehicle] = reservation;
    }

    /// Reserves the column below `vehicle`'s resting point for its descent, if that column is
    /// clear of every other reservation from `now_s` on; whether it did.
    pub fn descend(&mut self, vehicle: usize, now_s: f64) -> bool {
        let Some(current) = self.reserved[vehicle] else { return true };
        if current.rests_from() > now_s {
            return false;
        }
        let column = Reservation::column(current.at(now_s));
        let clear = (0..self.reserved.len()).all(|u| u == vehicle || self.clear_of(vehicle, &column, u, now_s));
        if clear {
            self.reserve(vehicle, Some(column));
        }
        clear
    }

    /// A flight for `vehicle` from where its reservation comes to rest to `to` at a level, in
    /// `duration_s`, departing at or after `now_s` and its rest (see the module docs); reserved
    /// and returned, or `None` when nothing within [`MAX_HOLD_S`] is clear.
    pub fn clear(&mut self, vehicle: usize, to: Enu, now_s: f64, duration_s: Seconds) -> Option<Carrot> {
        let (from, start) = self.resting(vehicle, now_s)?;
        let altitudes = self.candidates(from, to, duration_s);
        let (levels, _) = self.levels_by_preference(from, to);
        let flights = |depart: f64| {
            let hold = depart - start;
            let direct = altitudes.iter().map(move |&up| Carrot::timed(from, to.with_up(up), depart, duration_s));
            // Holding, it may climb or descend in place to any level it reaches meanwhile.
            let in_place = levels
                .iter()
                .filter(move |up| (*up - from.up()).abs() <= MAX_LEVEL_CHANGE_MPS * hold)
                .filter_map(move |&up| {
                    let corner = from.with_up(up);
                    let climb = Carrot::timed(from, corner, start, (up - from.up()).abs() / MAX_LEVEL_CHANGE_MPS);
                    climb.then(Carrot::timed(corner, to.with_up(up), depart, duration_s))
                });
            direct.chain(in_place)
        };
        self.first_clear(vehicle, now_s, start, flights)
    }

    /// A climb or descent of `vehicle` where its reservation comes to rest, to `up`, at
    /// [`MAX_LEVEL_CHANGE_MPS`]; as [`Airspace::clear`].
    pub fn clear_vertical(&mut self, vehicle: usize, up: f64, now_s: f64) -> Option<Carrot> {
        let (from, start) = self.resting(vehicle, now_s)?;
        let duration = (from.up() - up).abs() / MAX_LEVEL_CHANGE_MPS;
        let flights = |depart: f64| std::iter::once(Carrot::timed(from, from.with_up(up), depart, duration));
        self.first_clear(vehicle, now_s, start, flights)
    }

    /// Where `vehicle`'s reservation comes to rest, and from when on (at the earliest
    /// `now_s`); `None` when it has none or descends.
    fn resting(&self, vehicle: usize, now_s: f64) -> Option<(Enu, f64)> {
        let last = self.reserved[vehicle]?.last().copied()?;
        Some((last.end(), now_s.max(last.arrive_s())))
    }

    /// The first of `flights(depart)` that is clear, for departures from `start` on in hold
    /// steps, reserved; counts the hold or the refusal.
    /// The flight under way at `now_s` stays in the reservation, the new one after it; while
    /// two are (one cleared after another), nothing more is cleared.
    fn first_clear<I: Iterator<Item = Carrot>>(
        &mut self,
        vehicle: usize,
        now_s: f64,
        start: f64,
        flights: impl Fn(f64) -> I,
    ) -> Option<Carrot> {
        if let Some(Reservation::Flight { now, next: Some(_) }) = self.reserved[vehicle] {
            if now.arrive_s() > now_s {
                return None;
            }
        }
        let under_way = self.reserved[vehicle].and_then(|r| r.last().copied());
        // Every candidate stays in the box of its start, its end and the levels: only the
        // reservations that reach into that box can conflict.
        let reach = flights(start + MAX_HOLD_S)
            .chain(flights(start))
            .map(|c| Reservation::Flight { now: c, next: None }.extent())
            .reduce(Box3::union)?;
        let near: Vec<usize> =
            (0..self.reserved.len()).filter(|&u| u != vehicle && self.boxes_meet(reach, u)).collect();
        for hold in HOLDS_S {
            for carrot in flights(start + hold) {
                let flight = match under_way {
                    Some(now) => Reservation::Flight { now, next: Some(carrot) },
                    None => Reservation::Flight { now: carrot, next: None },
                };
                // From its departure on: before, it rests where its reservation already did.
                let from_s = carrot.depart_s();
                if near.iter().all(|&u| self.clear_of(vehicle, &flight, u, from_s)) {
                    self.reserve(vehicle, Some(flight));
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
        None
    }

    pub fn holds(&self) -> Holds {
        self.holds
    }

    /// The altitudes a flight from `from` to `to` in `duration_s` may end at, in the order
    /// of preference of the module docs.
    fn candidates(&self, from: Enu, to: Enu, duration_s: Seconds) -> Vec<f64> {
        let reach = MAX_LEVEL_CHANGE_MPS * duration_s.max(0.0) + 1e-9;
        let reachable = |up: &f64| (up - from.up()).abs() <= reach;
        let (levels, band) = self.levels_by_preference(from, to);
        let mut order: Vec<f64> = levels[..band].iter().copied().filter(reachable).collect();
        if !order.iter().any(|up| (up - from.up()).abs() < 1e-9) {
            order.push(from.up());
        }
        order.extend(levels[band..].iter().copied().filter(reachable));
        order
    }

    /// Every level, in the order of preference of the module docs for a flight from `from` to
    /// `to`: those of the heading band, nearest `from` first, then the others, nearest first;
    /// and how many are in the band.
    fn levels_by_preference(&self, from: Enu, to: Enu) -> (Vec<f64>, usize) {
        let heading = (to.north() - from.north()).atan2(to.east() - from.east()).rem_euclid(std::f64::consts::TAU);
        let band = ((heading / std::f64::consts::TAU * HEADING_BANDS as f64) as usize).min(HEADING_BANDS - 1);
        let moves = from.horizontal_distance(to.with_up(from.up())) > 0.0;
        let mut levels: Vec<(bool, f64)> =
            self.levels.iter().enumerate().map(|(k, &up)| (!(moves && k % HEADING_BANDS == band), up)).collect();
        levels.sort_by(|a, b| a.0.cmp(&b.0).then((a.1 - from.up()).abs().total_cmp(&(b.1 - from.up()).abs())));
        let band = levels.iter().take_while(|(other, _)| !other).count();
        (levels.into_iter().map(|(_, up)| up).collect(), band)
    }

    /// Where `other` may be: its reservation and its contingency.
    fn claims(&self, other: usize) -> impl Iterator<Item = &Reservation> {
        self.reserved[other].iter().chain(&self.contingencies[other])
    }

    /// Whether anything `other` may be in reaches within the separation of `mine`.
    fn boxes_meet(&self, mine: Box3, other: usize) -> bool {
        self.claims(other).any(|theirs| mine.within(theirs.extent(), self.separation))
    }

    /// Whether `mine` (`vehicle`'s, from `from_s` on) keeps the separation from wherever
    /// `other` may be at every moment.
    fn clear_of(&self, vehicle: usize, mine: &Reservation, other: usize, from_s: f64) -> bool {
        debug_assert_ne!(vehicle, other);
        let (sep, extent) = (self.separation, mine.extent());
        self.claims(other).all(|theirs| !extent.within(theirs.extent(), sep) || separated(mine, theirs, from_s, sep))
    }
}

/// Whether `mine` and `theirs` keep the separation `sep` at every moment from `from_s` on.
fn separated(mine: &Reservation, theirs: &Reservation, from_s: f64, sep: Separation) -> bool {
    // Once both rest, nothing changes any more.
    let rest = mine.rests_from().max(theirs.rests_from()).max(from_s);
    if gaps_between(mine, mine.at(rest), theirs, theirs.at(rest), rest, sep).any(|(h, v)| h < 0.0 && v < 0.0) {
        return false;
    }
    // Before: from each moment, step as far as neither can close the larger gap (at their
    // speeds then, their accelerations and top speeds), and at least half a sample.
    let (((mh, mv), (mah, mav)), ((th, tv), (tah, tav))) = (mine.limits(), theirs.limits());
    let min_step = SAMPLE_S / 2.0;
    let mut t = from_s;
    while t < rest {
        let (a, b) = (mine.motion(t), theirs.motion(t));
        let speed_h = a.velocity.horizontal_norm() + b.velocity.horizontal_norm();
        let speed_v = a.velocity.up().abs() + b.velocity.up().abs();
        let step = gaps_between(mine, a.position, theirs, b.position, t, sep)
            .map(|(h, v)| open_for(h, speed_h, mah + tah, mh + th).max(open_for(v, speed_v, mav + tav, mv + tv)))
            .fold(f64::INFINITY, f64::min);
        if step < min_step {
            return false;
        }
        t += step;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exec::safety::DEFAULT_CEILING_M;
    use proptest::prelude::*;

    fn layers() -> Layers {
        Layers { base: 15.0, spacing: 2.5, ceiling: DEFAULT_CEILING_M }
    }

    fn stopped(at: Enu, by_s: f64) -> StoppingPoint {
        StoppingPoint { at, by_s }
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
                    let v = (p.up() - q.up()).abs() / SEPARATION.vertical_m;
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
        let a = air.clear(0, Enu::ground(100.0, 0.0), 0.0, 40.0).unwrap();
        let b = air.clear(1, Enu::ground(0.0, 100.0), 0.0, 40.0).unwrap();
        assert_eq!(a.end().up(), 15.0, "the first takes the lowest level of its band");
        assert!(b.end().up() != a.end().up() || b.depart_s() > 0.0, "the second flies another level or waits: {b:?}");
        assert!(worst(&air, 0.0) >= 1.0);
    }

    #[test]
    fn a_flight_through_a_hovering_vehicle_changes_level_and_never_disturbs_it() {
        let one_level = Layers { base: 15.0, spacing: 2.5, ceiling: 15.0 };
        let mut air = Airspace::new(2, &one_level);
        air.hover(0, Enu::new(50.0, 0.0, 15.0), 0.0);
        air.hover(1, Enu::new(0.0, 0.0, 15.0), 0.0);
        // One level only: the way is blocked for as long as vehicle 0 hovers there.
        assert_eq!(air.clear(1, Enu::ground(100.0, 0.0), 0.0, 20.0), None);
        assert_eq!(air.holds().refused, 1);
        assert_eq!(air.reservation(1), Some(Reservation::hover(Enu::new(0.0, 0.0, 15.0))));
        // With levels above, it climbs over.
        let mut air = Airspace::new(2, &layers());
        air.hover(0, Enu::new(50.0, 0.0, 15.0), 0.0);
        air.hover(1, Enu::new(0.0, 0.0, 15.0), 0.0);
        let over = air.clear(1, Enu::ground(100.0, 0.0), 0.0, 20.0).unwrap();
        assert!(over.end().up() > 15.0 && over.depart_s() == 0.0, "{over:?}");
        assert!(worst(&air, 0.0) >= 1.0);
    }

    #[test]
    fn a_flight_ends_clear_of_where_others_rest_or_is_not_cleared() {
        let one_level = Layers { base: 15.0, spacing: 2.5, ceiling: 15.0 };
        let mut air = Airspace::new(2, &one_level);
        air.hover(0, Enu::new(10.0, 0.0, 15.0), 0.0);
        air.hover(1, Enu::new(-50.0, 0.0, 15.0), 0.0);
        // Its end is 2 m from where 0 hovers for good.
        assert_eq!(air.clear(1, Enu::ground(10.0, 2.0), 0.0, 20.0), None);
        assert!(air.clear(1, Enu::ground(10.0, 3.0), 0.0, 20.0).is_some());
    }

    #[test]
    fn a_column_is_reserved_only_when_nobody_will_cross_it() {
        let mut air = Airspace::new(2, &layers());
        air.hover(0, Enu::new(0.0, 0.0, 30.0), 0.0);
        air.hover(1, Enu::new(-50.0, 0.0, 15.0), 0.0);
        let crossing = air.clear(1, Enu::ground(50.0, 0.0), 0.0, 20.0).unwrap();
        assert!(crossing.end().up() < 28.0, "it passes below vehicle 0: {crossing:?}");
        assert!(!air.descend(0, 0.0), "vehicle 1 passes under it");
        assert!(air.descend(0, 20.0), "once it has passed");
        // Nobody is cleared through the column now: climbing on the way, it would not be over
        // the column's top in time, so it holds, climbs in place, then flies over.
        air.hover(1, Enu::new(-50.0, 0.0, 15.0), 30.0);
        let over = air.clear(1, Enu::ground(50.0, 0.0), 30.0, 20.0).unwrap();
        // The first hold long enough to climb above 32.4 m is 20 s: to 35 m, its band's level.
        assert!(over.depart_s() == 30.0 && over.points().nth(1).unwrap() == Enu::new(-50.0, 0.0, 35.0), "{over:?}");
        assert_eq!(over.end(), Enu::new(50.0, 0.0, 35.0));
        assert!(air.holds().count == 1 && air.holds().total_s == 20.0, "{:?}", air.holds());
    }

    #[test]
    fn level_changes_stay_within_the_climb_rate() {
        let mut air = Airspace::new(1, &layers());
        air.hover(0, Enu::new(0.0, 0.0, 15.0), 0.0);
        for (i, duration) in [0.5, 1.0, 4.0, 30.0].into_iter().enumerate() {
            let to = Enu::ground(0.0, 10.0 * (i + 1) as f64);
            let c = air.clear(0, to, 100.0 * i as f64, duration).unwrap();
            assert!((c.end().up() - c.start().up()).abs() <= MAX_LEVEL_CHANGE_MPS * duration + 1e-9, "{c:?}");
        }
    }

    #[test]
    fn segment_distances() {
        let p = |e, n| Enu::new(e, n, 7.0);
        assert_eq!(segment_distance(p(0.0, 0.0), p(0.0, 0.0), p(3.0, 4.0), p(3.0, 4.0)), 5.0);
        assert_eq!(segment_distance(p(0.0, 1.0), p(0.0, 1.0), p(-5.0, 0.0), p(5.0, 0.0)), 1.0, "beside the middle");
        assert_eq!(segment_distance(p(8.0, 4.0), p(8.0, 4.0), p(-5.0, 0.0), p(5.0, 0.0)), 5.0, "beyond an end");
        assert_eq!(segment_distance(p(-1.0, -1.0), p(1.0, 1.0), p(-1.0, 1.0), p(1.0, -1.0)), 0.0, "crossing");
        assert_eq!(segment_distance(p(0.0, 2.0), p(9.0, 2.0), p(-5.0, 0.0), p(5.0, 0.0)), 2.0, "parallel");
        assert_eq!(segment_distance(p(7.0, 0.0), p(9.0, 0.0), p(-5.0, 0.0), p(5.0, 0.0)), 2.0, "in line, apart");
    }

    /// Vehicle 0 returns from (0, 100) at 25 m to its home at the origin: the way home above
    /// 25 m and the column over its home are its own, whatever altitude PX4 returns at.
    #[test]
    fn a_returning_vehicle_keeps_its_way_home_and_the_column_over_it() {
        let from = Enu::new(0.0, 100.0, 25.0);
        let back = |air: &Airspace| {
            Reservation::returning(from, stopped(from + Enu::new(0.0, 4.0, 0.0), 0.0), Enu::ZERO, 25.0..=air.ceiling)
        };
        let mut air = Airspace::new(4, &layers());
        air.hover(1, Enu::new(1.0, 50.0, 30.0), 0.0);
        air.hover(2, Enu::new(-50.0, 60.0, 15.0), 0.0);
        air.hover(3, Enu::new(2.0, 0.0, 15.0), 0.0);
        assert_eq!(air.impose(0, back(&air), 0.0), vec![1, 3], "1 hovers on the way above 25 m, 3 next to its home");
        // Below the way home, more than the vertical separation under 25 m, a flight crosses it.
        let under = air.clear(2, Enu::ground(50.0, 60.0), 0.0, 20.0).unwrap();
        assert!(under.end().up() < 25.0 - SEPARATION.vertical_m, "{under:?}");
        // At one level above 25 m, nothing crosses it while vehicle 0 returns.
        let high = Layers { base: 40.0, spacing: 2.5, ceiling: 40.0 };
        let mut air = Airspace::new(3, &high);
        air.hover(2, Enu::new(-50.0, 60.0, 40.0), 0.0);
        assert!(air.impose(0, back(&air), 0.0).is_empty());
        assert_eq!(air.clear(2, Enu::ground(50.0, 60.0), 0.0, 20.0), None);
        assert!(air.clear(2, Enu::ground(-50.0, 80.0), 0.0, 20.0).is_some(), "beside it, it flies");
        // Down, it is out of the airspace: the way is free.
        air.leave(0);
        assert!(air.clear(2, Enu::ground(50.0, 60.0), 0.0, 20.0).is_some());
    }

    #[test]
    fn a_return_climbs_clear_of_the_levels_only_above_the_top_one_and_without_a_cone() {
        let few = Layers { base: 15.0, spacing: 2.5, ceiling: 25.0 };
        let rtl = |above_home_m, cone| Some(ReturnAltitude { above_home_m, cone });
        assert!(climbs_clear(rtl(27.5, false), &few), "27.5 m: above 25 m + 2.4 m");
        assert!(!climbs_clear(rtl(27.0, false), &few), "27 m: within the separation of the top level");
        assert!(!climbs_clear(rtl(60.0, true), &few), "a cone: lower near home");
        assert!(!climbs_clear(None, &few), "not known");
    }

    /// With its parameters known, a returning vehicle reserves only the altitude it returns
    /// at: over its stop, along its way home and over its home.
    #[test]
    fn a_known_return_altitude_narrows_the_way_home_to_it() {
        let from = Enu::new(0.0, 100.0, 20.0);
        let back =
            |air: &mut Airspace| air.out_of_hands(0, FlightMode::AutoRtl, from, stopped(from, 0.0), Enu::ZERO, 0.0);
        let setup = |returns| {
            let mut air = Airspace::new(3, &layers()).with_returns(returns);
            air.hover(1, Enu::new(1.0, 50.0, 25.0), 0.0);
            air.hover(2, Enu::new(1.0, 50.0, 40.0), 0.0);
            air
        };
        let rtl = |cone| Some(ReturnAltitude { above_home_m: 40.0, cone });
        let mut air = setup(vec![rtl(false), None, None]);
        assert_eq!(back(&mut air), vec![2], "only the one at 40 m");
        assert_eq!(air.holds().in_the_way, 1);
        let mut air = setup(vec![rtl(true), None, None]);
        assert_eq!(back(&mut air), vec![1, 2], "a cone: 20 to 40 m");
        let mut air = setup(vec![None, None, None]);
        assert_eq!(back(&mut air), vec![1, 2], "not known: up to the ceiling");
        let mut air = setup(vec![Some(ReturnAltitude { above_home_m: 10.0, cone: false }), None, None]);
        assert!(back(&mut air).is_empty(), "above it: at 20 m, where it is");
        assert_eq!(air.holds().in_the_way, 0);
    }

    /// Braking to a stop, a vehicle passes whoever is beside its way there, even one clear of
    /// where it stops.
    #[test]
    fn a_braking_vehicle_is_in_the_way_of_those_beside_its_way_to_the_stop() {
        let (from, stop) = (Enu::new(0.0, 0.0, 20.0), Enu::new(6.0, 0.0, 20.0));
        let mut air = Airspace::new(3, &layers());
        air.hover(1, Enu::new(2.0, 1.0, 20.0), 0.0);
        air.hover(2, Enu::new(6.0, 5.0, 20.0), 0.0);
        assert_eq!(air.conflicts(0, &Reservation::braking(from, stop), 0.0), vec![1]);
        assert!(air.impose(0, Reservation::hover(stop), 0.0).is_empty(), "clear of the stop itself");
    }

    /// A Return from 100 m out at 20 m, climbing to 40 m: 100 m at 4 m/s, 20 m up at 2 m/s,
    /// 40 m down at 0.7 m/s, and the slack; a Land only its descent.
    #[test]
    fn a_return_or_a_landing_is_down_within_its_flight_at_px4s_slowest() {
        let from = Enu::new(0.0, 100.0, 20.0);
        let back = Reservation::returning(from, stopped(from, 0.0), Enu::ZERO, 40.0..=40.0);
        let want = 100.0 / 4.0 + 20.0 / 2.0 + 40.0 / 0.7 + DOWN_SLACK_S;
        assert!((back.down_within_s().unwrap() - want).abs() < 1e-9, "{:?}", back.down_within_s());
        let land = Reservation::column(from);
        assert!((land.down_within_s().unwrap() - (20.0 / 0.7 + DOWN_SLACK_S)).abs() < 1e-9);
        assert_eq!(Reservation::hover(from).down_within_s(), None);
    }

    /// Vehicle 0 returns from 15 m, braking 10 m east to a stop by 2 s, home 100 m north of
    /// the stop at 15 to 30 m (a cone), under a 25 m ceiling: its way to the stop and the climb
    /// there keep vehicle 1 from crossing them until it has climbed at PX4's slowest (15 m at
    /// 2 m/s, and the slack); the way home keeps vehicle 2 from crossing it for good.
    #[test]
    fn a_return_climbed_out_where_it_stopped_is_on_its_way_home() {
        let low = Layers { base: 15.0, spacing: 2.5, ceiling: 25.0 };
        let mut air = Airspace::new(3, &low);
        let (from, stop) = (Enu::new(0.0, 0.0, 15.0), stopped(Enu::new(10.0, 0.0, 15.0), 2.0));
        air.impose(0, Reservation::returning(from, stop, Enu::new(10.0, 100.0, 0.0), 15.0..=30.0), 0.0);
        air.hover(1, Enu::new(5.0, -20.0, 20.0), 0.0);
        air.hover(2, Enu::new(-10.0, 50.0, 20.0), 0.0);
        let climbed_s = 2.0 + 15.0 / SLOWEST_CLIMB_MPS + CLIMB_SLACK_S;
        let across_the_climb = |air: &mut Airspace, now| air.clear(1, Enu::ground(5.0, 20.0), now, 8.0).unwrap();
        let held = across_the_climb(&mut air.clone(), climbed_s - 9.0);
        assert!(held.depart_s() + 4.0 >= climbed_s, "held until it has climbed: {held:?}");
        assert_eq!(across_the_climb(&mut air.clone(), climbed_s).depart_s(), climbed_s, "climbed: on its way home");
        assert_eq!(air.clear(2, Enu::ground(30.0, 50.0), climbed_s, 8.0), None, "the way home is its own");
    }

    /// A reservation that lapses is in everyone's way until then and in nobody's after; one
    /// made again lapses no more.
    #[test]
    fn a_lapsed_reservation_is_in_nobodys_way() {
        let mut air = Airspace::new(2, &layers());
        air.impose(0, Reservation::column(Enu::new(0.0, 0.0, 120.0)), 0.0);
        air.lapse_at(0, 100.0);
        air.hover(1, Enu::new(-20.0, 0.0, 15.0), 0.0);
        let across = |air: &mut Airspace, now| air.clear(1, Enu::ground(20.0, 0.0), now, 8.0);
        assert_eq!(across(&mut air.clone(), 50.0), None, "before it lapses");
        assert!(across(&mut air.clone(), 100.0).is_some(), "once it has");
        air.impose(0, Reservation::column(Enu::new(0.0, 0.0, 120.0)), 0.0);
        assert_eq!(across(&mut air, 100.0), None, "made again");
    }

    /// Vehicle 0, quiet on its flight east at 20 m (the only level), may be returning home to
    /// the origin: its contingency is in the way of vehicle 1 hovering halfway home (and nobody
    /// else), it refuses flights across that way, and 1 can escape it. Its flight stays
    /// reserved throughout; heard again, the way home is free.
    #[test]
    fn a_quiet_vehicles_contingency_is_kept_clear_of_besides_its_flight() {
        let one_level = Layers { base: 20.0, spacing: 2.5, ceiling: 20.0 };
        let mut air = Airspace::new(3, &one_level);
        air.hover(0, Enu::new(0.0, 100.0, 20.0), 0.0);
        let east = air.clear(0, Enu::ground(100.0, 100.0), 0.0, 20.0).unwrap();
        let flight = air.reservation(0);
        let from = east.at(5.0).position;
        air.hover(1, (from * 0.5).with_up(20.0), 5.0);
        air.hover(2, Enu::new(-20.0, 20.0, 20.0), 5.0);
        let home = air.px4s_way(0, FlightMode::AutoRtl, from, stopped(from, 5.0), Enu::ZERO);
        assert_eq!(air.contingency(0, Some(home), 5.0), vec![1], "1 hovers on the way home");
        assert!(air.has_contingency(0));
        assert_eq!((air.reservation(0), air.holds().in_the_way), (flight, 1));
        let across_home = |air: &mut Airspace| air.clear(2, Enu::ground(20.0, 20.0), 5.0, 8.0);
        assert_eq!(across_home(&mut air.clone()), None, "across the way home");
        let escape = air.clone().escape(1, 0, 5.0).expect("a side of the way home is clear");
        assert!(air.clear_of(1, &Reservation::hover(escape.end()), 0, escape.arrive_s()));
        air.contingency(0, None, 5.0);
        assert!(!air.has_contingency(0));
        assert_eq!(air.reservation(0), flight);
        assert!(across_home(&mut air).is_some(), "heard again");
    }

    /// Vehicle 1 flies east through vehicle 0's way home and stops; where it stops, vehicle 2
    /// will fly by, so vehicle 2 stops too: the vehicles in the way of a stop get out of it in
    /// turn. One whose stop would be outside the geofence stops where it is (and, still in the
    /// way, moves aside), and one not the executor's to fly is left alone.
    #[test]
    fn the_vehicles_in_the_way_of_a_stop_stop_in_turn() {
        let one_level = Layers { base: 20.0, spacing: 2.5, ceiling: 20.0 };
        let mut air = Airspace::new(4, &one_level);
        let flight = |a: Enu, b: Enu, s: f64| Reservation::Flight { now: Carrot::timed(a, b, 0.0, s), next: None };
        air.impose(1, flight(Enu::new(-10.0, 0.0, 20.0), Enu::new(30.0, 0.0, 20.0), 8.0), 0.0);
        air.impose(2, flight(Enu::new(0.0, -30.0, 20.0), Enu::new(0.0, 30.0, 20.0), 12.0), 0.0);
        air.hover(3, Enu::new(60.0, 60.0, 20.0), 0.0);
        let from = Enu::new(-10.0, 20.0, 20.0);
        let in_the_way =
            air.out_of_hands(0, FlightMode::AutoRtl, from, stopped(from, 0.0), Enu::new(-10.0, -20.0, 0.0), 0.0);
        assert_eq!(in_the_way, vec![1]);
        let fence = Geofence { min: Enu::ground(-50.0, -50.0), max: Enu::ground(50.0, 50.0), ceiling: 40.0 };
        let stops = [Enu::new(-1.0, 0.0, 20.0), Enu::new(0.0, -29.0, 20.0)];
        let at = [Enu::new(-10.0, 0.0, 20.0), Enu::new(0.0, -30.0, 20.0)];
        let mover = |u: usize| {
            (u == 1 || u == 2).then(|| Mover { position: at[u - 1], stopping_point: stops[u - 1], on_a_flight: true })
        };
        let flights = air.clone().make_way(0, in_the_way.clone(), &fence, mover, 0.0);
        assert_eq!(flights, vec![(1, Carrot::fixed(stops[0])), (2, Carrot::fixed(stops[1]))]);
        let mut stopped_air = air.clone();
        stopped_air.make_way(0, in_the_way.clone(), &fence, mover, 0.0);
        assert!(!stopped_air.in_the_way(1, 2, 0.0) && !stopped_air.in_the_way(1, 0, 0.0));
        // Its stop outside the geofence, vehicle 1 stops where it is, in the way: it moves aside.
        let small = Geofence { max: Enu::ground(-2.0, 50.0), ..fence };
        let aside = air.clone().make_way(0, in_the_way, &small, mover, 0.0);
        assert_eq!(aside[0], (1, Carrot::fixed(at[0])));
        assert!(aside.len() == 2 && aside[1].0 == 1, "{aside:?}");
        let none = air.make_way(0, vec![3], &fence, mover, 0.0);
        assert!(none.is_empty(), "not the executor's: {none:?}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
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
                air.clear(v, Enu::ground(x, y), now, duration);
                prop_assert!(worst(&air, now) >= 1.0 - 1e-9);
            }
        }
    }
}
