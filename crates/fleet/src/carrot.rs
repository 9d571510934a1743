//! The carrot: the moving point a vehicle's setpoints follow.
//!
//! Owns [`Carrot`] and its speed profile. A leg of length `L` that the simulator flies in
//! `T = L / v` (the fleet speed `v`) becomes a carrot that speeds up at [`ACCEL_MPS2`], cruises
//! and slows down at the same rate, cruising just fast enough that the whole leg, ramps
//! included, takes exactly `T`. Every setpoint carries the carrot's position, velocity and
//! acceleration at the moment it is sent (PX4 uses the last two as feed-forward,
//! `PositionControl.cpp`), so the vehicle flies the leg on the simulator's schedule: a
//! position alone would leave it `speed / MPC_XY_P` behind (about 5 m at 5 m/s) and settling
//! for seconds at every arrival. A leg too short for the ramps at [`ACCEL_MPS2`] (under
//! `4 v² / a`, 33 m at 5 m/s) speeds up and slows down harder, still within `T`, but never
//! harder than [`MAX_ACCEL_MPS2`]: a leg shorter than `MAX_ACCEL_MPS2 · T² / 4` (8.3 m in the
//! 1.7 s the simulator gives it at 5 m/s) takes longer than `T` instead, so that the vehicle
//! can follow it (and the airspace's clearance holds).

use swarm_geo::Enu;

/// The carrot's acceleration on its ramps, m/s²: PX4's MPC_ACC_HOR default, well inside what
/// an offboard multicopter can follow (its tilt limit allows about g).
pub const ACCEL_MPS2: f64 = 3.0;
/// The hardest ramp of a short leg, m/s²: PX4's MPC_ACC_HOR_MAX default (5) and a little more,
/// well inside the 45° tilt limit (about g) that the feed-forward acceleration saturates at.
pub const MAX_ACCEL_MPS2: f64 = 6.0;

/// Where the setpoints go: a straight leg, or two one after the other (a climb in place, then
/// the leg: [`Carrot::then`]). A fixed target goes nowhere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Carrot {
    first: Segment,
    then: Option<Segment>,
}

/// From `from` (resting there until `depart_s`) to `to` (resting there from `arrive_s` on),
/// fleet clock.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    from: Enu,
    to: Enu,
    depart_s: f64,
    arrive_s: f64,
    /// Acceleration of the ramps (m/s²) and the cruise speed (m/s), along the leg.
    accel_mps2: f64,
    cruise_mps: f64,
}

/// The carrot at one instant: what one setpoint carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    pub position: Enu,
    pub velocity: Enu,
    pub acceleration: Enu,
}

impl Carrot {
    pub fn fixed(at: Enu) -> Carrot {
        let rest = Segment { from: at, to: at, depart_s: 0.0, arrive_s: 0.0, accel_mps2: 0.0, cruise_mps: 0.0 };
        Carrot { first: rest, then: None }
    }

    /// The straight leg from `from` to `to`, leaving at `depart_s` and arriving when a vehicle
    /// at `speed_mps` would (the simulator's travel time).
    pub fn leg(from: Enu, to: Enu, depart_s: f64, speed_mps: f64) -> Carrot {
        Carrot::timed(from, to, depart_s, from.distance(to) / speed_mps)
    }

    /// A leg from `from` to `to` that departs at `depart_s` and takes `duration_s`: the same
    /// profile as [`Carrot::leg`] at the speed that takes that long.
    pub fn timed(from: Enu, to: Enu, depart_s: f64, duration_s: f64) -> Carrot {
        let length = from.distance(to);
        if !(length > 0.0 && duration_s > 0.0 && duration_s.is_finite()) {
            // Nothing to fly, or no time to fly it: at `to`, from `depart_s` on, so that a
            // caller waiting for its departure waits, and what follows departs no earlier.
            let rest = Segment { from: to, to, depart_s, arrive_s: depart_s, accel_mps2: 0.0, cruise_mps: 0.0 };
            return Carrot { first: rest, then: None };
        }
        let duration = duration_s.max(2.0 * (length / MAX_ACCEL_MPS2).sqrt());
        let (accel_mps2, cruise_mps) = if ACCEL_MPS2 * duration * duration >= 4.0 * length {
            // length = cruise · (duration − cruise / accel): the smaller root.
            let a = ACCEL_MPS2;
            (a, (a * duration - (a * a * duration * duration - 4.0 * a * length).sqrt()) / 2.0)
        } else {
            // Up for half the time and down for the other half.
            let a = 4.0 * length / (duration * duration);
            (a, a * duration / 2.0)
        };
        let leg = Segment { from, to, depart_s, arrive_s: depart_s + duration, accel_mps2, cruise_mps };
        Carrot { first: leg, then: None }
    }

    /// This one-leg carrot, then the one-leg carrot `next` from where this one ends, departing
    /// once this one rests (`None` otherwise).
    pub fn then(self, next: Carrot) -> Option<Carrot> {
        let fits = self.then.is_none()
            && next.then.is_none()
            && next.first.from == self.first.to
            && next.first.depart_s >= self.first.arrive_s;
        fits.then_some(Carrot { first: self.first, then: Some(next.first) })
    }

    fn last(&self) -> &Segment {
        self.then.as_ref().unwrap_or(&self.first)
    }

    fn segments(&self) -> impl Iterator<Item = &Segment> {
        std::iter::once(&self.first).chain(&self.then)
    }

    pub fn start(&self) -> Enu {
        self.first.from
    }

    pub fn end(&self) -> Enu {
        self.last().to
    }

    /// Every point where it changes direction: start, the corner (two legs), end.
    pub fn points(&self) -> impl Iterator<Item = Enu> + '_ {
        std::iter::once(self.first.from).chain(self.segments().map(|s| s.to))
    }

    /// When it leaves its start (fleet clock, s).
    pub fn depart_s(&self) -> f64 {
        self.first.depart_s
    }

    /// When it rests at its end (fleet clock, s).
    pub fn arrive_s(&self) -> f64 {
        self.last().arrive_s
    }

    /// Its highest horizontal and vertical speeds, m/s.
    pub fn top_speeds(&self) -> (f64, f64) {
        self.components(|s| s.cruise_mps)
    }

    /// Its highest horizontal and vertical accelerations, m/s².
    pub fn top_accelerations(&self) -> (f64, f64) {
        self.components(|s| s.accel_mps2)
    }

    /// The largest horizontal and vertical components of `along` (a magnitude along a segment)
    /// over the segments.
    fn components(&self, along: fn(&Segment) -> f64) -> (f64, f64) {
        self.segments().fold((0.0, 0.0), |(h, v), s| {
            let (dh, dv) = (s.from.horizontal_distance(s.to), (s.from.up() - s.to.up()).abs());
            let length = dh.hypot(dv).max(f64::MIN_POSITIVE);
            (h.max(along(s) * dh / length), v.max(along(s) * dv / length))
        })
    }

    pub fn is_finite(&self) -> bool {
        self.segments()
            .all(|s| s.from.is_finite() && s.to.is_finite() && s.depart_s.is_finite() && s.arrive_s.is_finite())
    }

    /// Where the carrot is, how fast it moves and how it accelerates at mission time `t`.
    pub fn at(&self, t: f64) -> Motion {
        match &self.then {
            Some(second) if t >= second.depart_s => second.at(t),
            _ => self.first.at(t),
        }
    }
}

impl Segment {
    fn at(&self, t: f64) -> Motion {
        let rest = |position| Motion { position, velocity: Enu::default(), acceleration: Enu::default() };
        if t <= self.depart_s || self.arrive_s <= self.depart_s {
            return rest(if self.arrive_s <= self.depart_s { self.to } else { self.from });
        }
        if t >= self.arrive_s {
            return rest(self.to);
        }
        let (a, u) = (self.accel_mps2, self.cruise_mps);
        let length = self.from.distance(self.to);
        let ramp = u / a;
        let (since, until) = (t - self.depart_s, self.arrive_s - t);
        let (along, speed, accel) = if since < ramp {
            (a * since * since / 2.0, a * since, a)
        } else if until < ramp {
            (length - a * until * until / 2.0, a * until, -a)
        } else {
            (u * ramp / 2.0 + u * (since - ramp), u, 0.0)
        };
        let unit = (self.to - self.from) / length;
        Motion { position: self.from + unit * along, velocity: unit * speed, acceleration: unit * accel }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_fixed_carrot_rests() {
        let c = Carrot::fixed(Enu::new(1.0, 2.0, 3.0));
        for t in [-1.0, 0.0, 5.0] {
            assert_eq!(c.at(t).position, Enu::new(1.0, 2.0, 3.0));
            assert_eq!(c.at(t).velocity, Enu::default());
        }
        assert_eq!(Carrot::leg(Enu::new(0.0, 0.0, 5.0), Enu::new(0.0, 0.0, 5.0), 3.0, 5.0).at(4.0).position.up(), 5.0);
    }

    #[test]
    fn a_leg_with_nothing_to_fly_still_departs_when_cleared() {
        // The flight home of a vehicle already over home: it departs once its descent rests.
        let home = Enu::new(1.0, 2.0, 10.0);
        let c = Carrot::timed(home, home, 360.0, 0.0);
        assert_eq!((c.depart_s(), c.arrive_s(), c.start(), c.end()), (360.0, 360.0, home, home));
        assert_eq!(c.at(0.0).position, home);
        let after = Carrot::timed(Enu::new(1.0, 2.0, 30.0), home, 340.0, 20.0).then(c);
        assert!(after.is_some(), "it may follow a flight that rests before it departs");
    }

    #[test]
    fn a_long_leg_ramps_at_the_carrot_acceleration_and_cruises_a_little_faster() {
        // 200 m at 5 m/s: 40 s. cruise · (40 − cruise / 3) = 200 → 5.2196 m/s.
        let c = Carrot::leg(Enu::new(0.0, 0.0, 15.0), Enu::new(200.0, 0.0, 15.0), 10.0, 5.0);
        let cruise = (120.0 - (14400.0_f64 - 2400.0).sqrt()) / 2.0;
        assert!((c.at(30.0).velocity.east() - cruise).abs() < 1e-12, "{:?}", c.at(30.0));
        assert!((c.at(10.5).acceleration.east() - ACCEL_MPS2).abs() < 1e-12);
        assert!((c.at(49.5).acceleration.east() + ACCEL_MPS2).abs() < 1e-12);
        assert_eq!(c.at(50.0).position, Enu::new(200.0, 0.0, 15.0), "arrives on the simulator's time");
        assert_eq!(c.at(9.0).position, Enu::new(0.0, 0.0, 15.0), "waits for its departure");
    }

    proptest! {
        /// The carrot moves continuously along the leg, never backwards, at a speed and
        /// acceleration that match its positions, and is at the end after length / speed, or
        /// as soon after as ramps of at most MAX_ACCEL_MPS2 allow.
        #[test]
        fn the_profile_is_continuous_and_consistent(
            length in 0.5..2000.0_f64, heading in 0.0..std::f64::consts::TAU, speed in 1.0..15.0_f64, depart in 0.0..100.0_f64,
        ) {
            let from = Enu::new(10.0, -20.0, 15.0);
            let to = Enu::new(10.0 + length * heading.cos(), -20.0 + length * heading.sin(), 15.0);
            let c = Carrot::leg(from, to, depart, speed);
            let duration = (length / speed).max(2.0 * (length / MAX_ACCEL_MPS2).sqrt());
            prop_assert!((c.arrive_s() - depart - duration).abs() < 1e-9);
            let dt = duration / 2000.0;
            let mut before = c.at(depart);
            prop_assert!(before.position.distance(from) < 1e-9);
            for i in 1..=2000 {
                let now = c.at(depart + f64::from(i) * dt);
                let step = now.position.distance(before.position);
                let mean_speed = (now.velocity.norm() + before.velocity.norm()) / 2.0;
                prop_assert!((step - mean_speed * dt).abs() <= 1e-6 * length + c.first.accel_mps2 * dt * dt, "{i}: {step} vs {}", mean_speed * dt);
                prop_assert!(now.position.distance(from) + 1e-9 >= before.position.distance(from));
                before = now;
            }
            prop_assert!(c.at(depart + duration).position.distance(to) < 1e-9);
            prop_assert!(c.first.accel_mps2 >= ACCEL_MPS2 - 1e-9 && c.first.accel_mps2 <= MAX_ACCEL_MPS2 + 1e-9);
            prop_assert!(c.first.cruise_mps >= length / duration - 1e-9);
        }
    }
}
