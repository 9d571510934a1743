//! [`Enu`]: the one position and velocity type.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::ops::{Add, Div, Mul, Neg, Sub};

/// A position (m) or velocity (m/s) in a local east-north-up frame. Cheap to copy.
/// Serialized as `{"east": .., "north": .., "up": ..}`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(from = "Named", into = "Named")]
pub struct Enu(Vector3<f64>);

impl Enu {
    pub const ZERO: Enu = Enu::new(0.0, 0.0, 0.0);

    pub const fn new(east: f64, north: f64, up: f64) -> Enu {
        Enu(Vector3::new(east, north, up))
    }

    /// A point on the frame's ground (`up` = 0): a mission's depot or task.
    pub const fn ground(east: f64, north: f64) -> Enu {
        Enu::new(east, north, 0.0)
    }

    /// From MAVLink's north-east-down components.
    pub fn from_ned(north: f64, east: f64, down: f64) -> Enu {
        Enu::new(east, north, -down)
    }

    /// `[north, east, down]`, the component order of MAVLink's local frames.
    pub fn to_ned(self) -> [f64; 3] {
        [self.north(), self.east(), -self.up()]
    }

    pub fn east(self) -> f64 {
        self.0.x
    }

    pub fn north(self) -> f64 {
        self.0.y
    }

    pub fn up(self) -> f64 {
        self.0.z
    }

    /// The same horizontal position at another height.
    pub fn with_up(self, up: f64) -> Enu {
        Enu::new(self.east(), self.north(), up)
    }

    /// The vertical component removed.
    pub fn horizontal(self) -> Enu {
        self.with_up(0.0)
    }

    pub fn vector(self) -> Vector3<f64> {
        self.0
    }

    /// Euclidean length (for a velocity: the speed).
    pub fn norm(self) -> f64 {
        self.0.norm()
    }

    /// Length of the horizontal part.
    pub fn horizontal_norm(self) -> f64 {
        self.east().hypot(self.north())
    }

    /// Straight-line (3-D) distance.
    pub fn distance(self, other: Enu) -> f64 {
        (self - other).norm()
    }

    /// Distance on the ground: the allocation problem's metric.
    pub fn horizontal_distance(self, other: Enu) -> f64 {
        (self.east() - other.east()).hypot(self.north() - other.north())
    }

    /// Componentwise minimum: with [`Enu::sup`], the corners of a bounding box.
    pub fn inf(self, other: Enu) -> Enu {
        Enu(self.0.inf(&other.0))
    }

    /// Componentwise maximum.
    pub fn sup(self, other: Enu) -> Enu {
        Enu(self.0.sup(&other.0))
    }

    pub fn is_finite(self) -> bool {
        self.0.iter().all(|c| c.is_finite())
    }
}

impl From<Vector3<f64>> for Enu {
    fn from(v: Vector3<f64>) -> Enu {
        Enu(v)
    }
}

impl Add for Enu {
    type Output = Enu;
    fn add(self, o: Enu) -> Enu {
        Enu(self.0 + o.0)
    }
}

impl Sub for Enu {
    type Output = Enu;
    fn sub(self, o: Enu) -> Enu {
        Enu(self.0 - o.0)
    }
}

impl Mul<f64> for Enu {
    type Output = Enu;
    fn mul(self, k: f64) -> Enu {
        Enu(self.0 * k)
    }
}

impl Div<f64> for Enu {
    type Output = Enu;
    fn div(self, k: f64) -> Enu {
        Enu(self.0 / k)
    }
}

impl Neg for Enu {
    type Output = Enu;
    fn neg(self) -> Enu {
        Enu(-self.0)
    }
}

/// The serialized form: named components.
#[derive(Serialize, Deserialize)]
struct Named {
    east: f64,
    north: f64,
    up: f64,
}

impl From<Named> for Enu {
    fn from(n: Named) -> Enu {
        Enu::new(n.east, n.north, n.up)
    }
}

impl From<Enu> for Named {
    fn from(e: Enu) -> Named {
        Named { east: e.east(), north: e.north(), up: e.up() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances() {
        let a = Enu::new(0.0, 0.0, 10.0);
        let b = Enu::new(3.0, 4.0, 22.0);
        assert_eq!(a.horizontal_distance(b), 5.0);
        assert_eq!(a.distance(b), 13.0);
        assert_eq!((b - a).horizontal_norm(), 5.0);
        assert!(!Enu::new(f64::NAN, 0.0, 0.0).is_finite());
        assert!(!Enu::new(0.0, 0.0, f64::INFINITY).is_finite());
        assert_eq!(a.inf(b), Enu::new(0.0, 0.0, 10.0));
        assert_eq!(a.sup(b), b);
        assert_eq!((a + b) / 2.0, Enu::new(1.5, 2.0, 16.0));
    }

    #[test]
    fn ned_conversion_swaps_axes_and_sign() {
        let v = Enu::from_ned(1.0, 2.0, 3.0);
        assert_eq!(v, Enu::new(2.0, 1.0, -3.0));
        assert_eq!(v.to_ned(), [1.0, 2.0, 3.0]);
    }

    #[test]
    fn serializes_with_named_components() {
        let json = serde_json::to_string(&Enu::new(1.5, -2.0, 3.0)).unwrap();
        assert_eq!(json, r#"{"east":1.5,"north":-2.0,"up":3.0}"#);
        assert_eq!(serde_json::from_str::<Enu>(&json).unwrap(), Enu::new(1.5, -2.0, 3.0));
    }
}
