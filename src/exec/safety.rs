//! Separation and containment rules of the executor, pure and unit-tested:
//! - the altitude levels under the ceiling, shared by the fleet (the flights between them
//!   are cleared by [`super::airspace`]);
//! - a coalition's members hover at distinct slots on a circle around the task point;
//! - a geofence, the mission's extent plus a margin, refuses setpoints outside it;
//! - the distances between vehicles, and the one below which a pair is a warning.
//!
//! Positions are `swarm_geo::Enu` in the mission frame, `up` above the depot's ground.
use swarm_geo::Enu;
use swarm_mission::Mission;
use swarm_rules::Metres;

/// Default transit altitude of the lowest layer when the mission names none.
pub const DEFAULT_ALTITUDE_M: Metres = 15.0;
/// Default ceiling: 120 m above the ground, the usual legal limit for drones (EU open
/// category, FAA part 107).
pub const DEFAULT_CEILING_M: Metres = 120.0;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layers {
    pub base: Metres,
    pub spacing: Metres,
    /// No layer, and no setpoint (the geofence), above this, m above the depot's ground.
    pub ceiling: Metres,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("fleet.altitude_m {base} m is above --ceiling-m {ceiling} m: no altitude level fits under the ceiling")]
pub struct AboveCeiling {
    pub base: Metres,
    pub ceiling: Metres,
}

impl Layers {
    /// How many levels fit between the base and the ceiling.
    pub fn count(&self) -> usize {
        match self.base <= self.ceiling {
            true => ((self.ceiling - self.base) / self.spacing + 1e-9).floor() as usize + 1,
            false => 0,
        }
    }

    /// Level `k` is at `base + k × spacing`.
    pub fn level(&self, k: usize) -> Metres {
        self.base + k as f64 * self.spacing
    }

    /// The highest level.
    pub fn top(&self) -> Metres {
        self.level(self.count().saturating_sub(1))
    }

    /// Vehicle `i` takes off to level `i` (modulo the levels: above that many vehicles, they
    /// share levels, which [`super::airspace`] keeps separated).
    pub fn take_off(&self, vehicle: usize) -> Metres {
        self.level(vehicle % self.count().max(1))
    }

    /// Whether there is a level under the ceiling at all.
    pub fn check(&self) -> Result<(), AboveCeiling> {
        match self.count() > 0 {
            true => Ok(()),
            false => Err(AboveCeiling { base: self.base, ceiling: self.ceiling }),
        }
    }
}

/// The point of slot `index` of `count` around `center`: the first slot is the task point
/// itself for a single vehicle; otherwise slots lie on a circle whose chord between neighbours
/// is `spacing`.
pub fn slot(center: Enu, index: usize, count: usize, spacing: Metres) -> Enu {
    if count <= 1 {
        return center;
    }
    let step = std::f64::consts::TAU / count as f64;
    let radius = spacing / (2.0 * (step / 2.0).sin());
    let angle = step * index as f64;
    Enu::ground(center.east() + radius * angle.cos(), center.north() + radius * angle.sin())
}

/// An axis-aligned box in the mission frame with an altitude ceiling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geofence {
    pub min: Enu,
    pub max: Enu,
    pub ceiling: Metres,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("setpoint ({:.1}, {:.1}, {:.1}) m lies outside the geofence", .0.east(), .0.north(), .0.up())]
pub struct OutsideFence(pub Enu);

impl Geofence {
    /// The bounding box of depot and tasks grown by `margin` (which also has to hold the
    /// slots and spawn points), up to the highest layer plus `margin` but never above the
    /// layers' ceiling.
    pub fn around(mission: &Mission, margin: Metres, layers: &Layers) -> Geofence {
        let points = std::iter::once(mission.depot).chain(mission.tasks.iter().map(|t| t.pos));
        let (mut min, mut max) =
            (Enu::ground(f64::INFINITY, f64::INFINITY), Enu::ground(f64::NEG_INFINITY, f64::NEG_INFINITY));
        for p in points {
            (min, max) = (min.inf(p), max.sup(p));
        }
        Geofence {
            min: min - Enu::ground(margin, margin),
            max: max + Enu::ground(margin, margin),
            ceiling: (layers.top() + margin).min(layers.ceiling),
        }
    }

    pub fn check(&self, t: Enu) -> Result<Enu, OutsideFence> {
        let inside = (self.min.east()..=self.max.east()).contains(&t.east())
            && (self.min.north()..=self.max.north()).contains(&t.north())
            && (0.0..=self.ceiling).contains(&t.up());
        if inside {
            Ok(t)
        } else {
            Err(OutsideFence(t))
        }
    }
}

/// Vehicles closer than this are reported as a separation warning.
pub const SEPARATION_WARNING_M: Metres = 2.0;

/// Every pair of `positions` (vehicle, position) with the distance between them.
pub fn separations(positions: &[(usize, Enu)]) -> impl Iterator<Item = (usize, usize, Metres)> + '_ {
    positions
        .iter()
        .enumerate()
        .flat_map(move |(i, (a, p))| positions[i + 1..].iter().map(move |(b, q)| (*a, *b, p.distance(*q))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_are_spacing_apart_and_centred() {
        let c = Enu::ground(10.0, -5.0);
        assert_eq!(slot(c, 0, 1, 3.0), c);
        for count in 2..8 {
            let pts: Vec<Enu> = (0..count).map(|i| slot(c, i, count, 3.0)).collect();
            for i in 0..count {
                let (a, b) = (pts[i], pts[(i + 1) % count]);
                let chord = a.horizontal_distance(b);
                assert!((chord - 3.0).abs() < 1e-9, "count {count}: {chord}");
            }
            let mx: f64 = pts.iter().map(|p| p.east()).sum::<f64>() / count as f64;
            assert!((mx - c.east()).abs() < 1e-9);
        }
    }

    #[test]
    fn layers_and_fence() {
        let layers = Layers { base: 15.0, spacing: 2.5, ceiling: DEFAULT_CEILING_M };
        assert_eq!((layers.count(), layers.level(4), layers.top()), (43, 25.0, 120.0), "15 to 120 m");
        assert_eq!((layers.take_off(0), layers.take_off(42), layers.take_off(43)), (15.0, 120.0, 15.0));
        assert_eq!(Layers { ceiling: 16.0, ..layers }.count(), 1);
        assert!(layers.check().is_ok());
        let above = Layers { ceiling: 14.0, ..layers }.check().unwrap_err();
        assert!(
            above.to_string().contains("--ceiling-m 14") && above.to_string().contains("fleet.altitude_m 15"),
            "{above}"
        );
        let mission = swarm_mission::parse(
            r#"{"version": 1, "fleet": {"size": 7, "speed_mps": 5}, "depot": {"x": 0, "y": 0},
                "tasks": [{"id": "a", "x": 100, "y": 50, "requirement": 1, "duration_s": 1}]}"#,
        )
        .unwrap();
        // Levels 15 to 30 m: the fence ends 20 m above the top one ...
        let low = Layers { ceiling: 30.0, ..layers };
        let fence = Geofence::around(&mission, 20.0, &Layers { ceiling: 30.0, ..layers });
        assert!(fence.check(Enu::new(110.0, -15.0, 30.0)).is_ok());
        assert!(fence.check(Enu::new(121.0, 0.0, 10.0)).is_err());
        assert!(fence.check(Enu::new(0.0, 0.0, 31.0)).is_err(), "the ceiling");
        assert!(fence.check(Enu::new(0.0, 0.0, -1.0)).is_err());
        // ... but never above the ceiling.
        assert_eq!(Geofence::around(&mission, 20.0, &low).ceiling, 30.0);
        assert_eq!(Geofence::around(&mission, 20.0, &layers).ceiling, 120.0);
    }

    #[test]
    fn separations_are_every_pair_once() {
        let p = |x, y, up| Enu::new(x, y, up);
        assert_eq!(separations(&[(4, p(0.0, 0.0, 0.0))]).count(), 0);
        let pairs: Vec<_> =
            separations(&[(0, p(0.0, 0.0, 0.0)), (3, p(3.0, 4.0, 0.0)), (7, p(3.0, 4.0, 2.0))]).collect();
        assert_eq!(pairs, vec![(0, 3, 5.0), (0, 7, 29f64.sqrt()), (3, 7, 2.0)]);
    }
}
