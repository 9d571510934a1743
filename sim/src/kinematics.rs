//! Point-mass kinematics with PX4-like speed and acceleration limits.
//!
//! Owns `PointMass` and the tracking law that stands in for PX4's position controller: the
//! desired velocity points at the target with a square-root braking profile
//! (`v = sqrt(2·a·d)`, so the vehicle can always stop in time), capped by the speed limits;
//! the actual velocity moves towards it by at most `a·dt` per step. Horizontal and vertical
//! motion are limited separately, as PX4's MPC_XY_* and MPC_Z_* parameters do.
//! The ground is the plane `up = 0`.

use crate::config::VehicleParams;
use crate::geo::Enu;

/// Standard gravity, for a vehicle disarmed in the air.
const GRAVITY_MPS2: f64 = 9.81;

/// Braking uses this share of the acceleration limit, leaving headroom so the discrete,
/// acceleration-limited velocity loop does not overshoot the target.
const BRAKING_MARGIN: f64 = 0.8;

/// What the horizontal controller tracks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Horizontal {
    Position { east: f64, north: f64 },
    Velocity { east: f64, north: f64 },
}

/// What the vertical controller tracks (`up` in the common ENU frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Vertical {
    Position(f64),
    Velocity(f64),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MotionTarget {
    pub horizontal: Horizontal,
    pub vertical: Vertical,
}

impl MotionTarget {
    pub fn position(p: Enu) -> Self {
        Self { horizontal: Horizontal::Position { east: p.east, north: p.north }, vertical: Vertical::Position(p.up) }
    }
}

/// Position (m) and velocity (m/s) in the common ENU frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PointMass {
    pub position: Enu,
    pub velocity: Enu,
}

impl PointMass {
    pub fn at_rest(position: Enu) -> Self {
        Self { position, velocity: Enu::ZERO }
    }

    /// Advances one step of `dt` seconds towards `target` under the limits in `p`.
    pub fn step(&mut self, target: &MotionTarget, p: &VehicleParams, dt: f64) {
        let (de, dn) = match target.horizontal {
            Horizontal::Position { east, north } => {
                let (ex, nx) = (east - self.position.east, north - self.position.north);
                let dist = ex.hypot(nx);
                let speed = braking_speed(dist, p.max_h_accel_mps2, dt).min(p.max_h_speed_mps);
                if dist > 0.0 {
                    (ex / dist * speed, nx / dist * speed)
                } else {
                    (0.0, 0.0)
                }
            }
            Horizontal::Velocity { east, north } => {
                let speed = east.hypot(north);
                let scale = if speed > p.max_h_speed_mps { p.max_h_speed_mps / speed } else { 1.0 };
                (east * scale, north * scale)
            }
        };
        let desired_up = match target.vertical {
            Vertical::Position(up) => {
                let err = up - self.position.up;
                let limit = if err >= 0.0 { p.max_up_speed_mps } else { p.max_down_speed_mps };
                err.signum() * braking_speed(err.abs(), p.max_v_accel_mps2, dt).min(limit)
            }
            Vertical::Velocity(v) => v.clamp(-p.max_down_speed_mps, p.max_up_speed_mps),
        };

        // Acceleration-limited velocity change, horizontal as a vector.
        let (mut ae, mut an) = (de - self.velocity.east, dn - self.velocity.north);
        let h_change = ae.hypot(an);
        let h_max = p.max_h_accel_mps2 * dt;
        if h_change > h_max {
            ae *= h_max / h_change;
            an *= h_max / h_change;
        }
        let v_max = p.max_v_accel_mps2 * dt;
        let au = (desired_up - self.velocity.up).clamp(-v_max, v_max);
        self.velocity = Enu::new(self.velocity.east + ae, self.velocity.north + an, self.velocity.up + au);
        self.integrate(dt);
    }

    /// Unpowered: falls under gravity, keeping its horizontal velocity, until the ground.
    pub fn fall(&mut self, dt: f64) {
        self.velocity.up -= GRAVITY_MPS2 * dt;
        self.integrate(dt);
    }

    fn integrate(&mut self, dt: f64) {
        self.position = self.position + self.velocity * dt;
        if self.position.up <= 0.0 {
            // Touchdown: the ground stops all motion.
            self.position.up = 0.0;
            if self.velocity.up < 0.0 {
                self.velocity = Enu::ZERO;
            }
        }
    }
}

/// Fastest speed from which the vehicle can still stop within `dist`, and never more than it
/// can cover in one step (so it lands on the target instead of oscillating around it).
fn braking_speed(dist: f64, accel: f64, dt: f64) -> f64 {
    (2.0 * BRAKING_MARGIN * accel * dist).sqrt().min(dist / dt)
}

/// Where a vehicle moving with `velocity` comes to rest when braking at the limits in `p`
/// (PX4's hold modes stop at such a point rather than snapping back to where they were).
pub(crate) fn stopping_point(position: Enu, velocity: Enu, p: &VehicleParams) -> Enu {
    let h_speed = velocity.horizontal_norm();
    let h_dist = h_speed * h_speed / (2.0 * BRAKING_MARGIN * p.max_h_accel_mps2);
    let v_dist = velocity.up * velocity.up / (2.0 * BRAKING_MARGIN * p.max_v_accel_mps2);
    let h = if h_speed > 0.0 { velocity.horizontal() * (h_dist / h_speed) } else { Enu::ZERO };
    Enu::new(position.east + h.east, position.north + h.north, (position.up + velocity.up.signum() * v_dist).max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.02;

    #[test]
    fn respects_speed_and_acceleration_limits_and_arrives() {
        let p = VehicleParams::default();
        let mut body = PointMass::at_rest(Enu::new(0.0, 0.0, 0.0));
        let target = MotionTarget::position(Enu::new(300.0, -200.0, 40.0));
        let mut max_h: f64 = 0.0;
        let mut max_up: f64 = 0.0;
        for _ in 0..(120.0 / DT) as usize {
            let before = body.velocity;
            body.step(&target, &p, DT);
            let dv = body.velocity - before;
            assert!(dv.horizontal_norm() <= p.max_h_accel_mps2 * DT + 1e-9);
            assert!(dv.up.abs() <= p.max_v_accel_mps2 * DT + 1e-9);
            max_h = max_h.max(body.velocity.horizontal_norm());
            max_up = max_up.max(body.velocity.up);
        }
        assert!(max_h <= p.max_h_speed_mps + 1e-9 && max_h > p.max_h_speed_mps - 0.01, "{max_h}");
        assert!(max_up <= p.max_up_speed_mps + 1e-9, "{max_up}");
        assert!(body.position.distance(Enu::new(300.0, -200.0, 40.0)) < 0.01, "{:?}", body.position);
        assert!(body.velocity.norm() < 0.01);
    }

    #[test]
    fn descends_no_faster_than_the_down_limit() {
        let p = VehicleParams::default();
        let mut body = PointMass::at_rest(Enu::new(0.0, 0.0, 30.0));
        let target = MotionTarget::position(Enu::new(0.0, 0.0, 0.0));
        for _ in 0..(60.0 / DT) as usize {
            body.step(&target, &p, DT);
            assert!(body.velocity.up >= -p.max_down_speed_mps - 1e-9);
        }
        assert!(body.position.up.abs() < 1e-6);
    }

    #[test]
    fn stops_on_the_ground_when_falling() {
        let mut body = PointMass::at_rest(Enu::new(0.0, 0.0, 5.0));
        for _ in 0..100 {
            body.fall(DT);
        }
        assert_eq!(body.position.up, 0.0);
        assert_eq!(body.velocity, Enu::ZERO);
    }

    #[test]
    fn stopping_point_is_ahead_of_a_moving_vehicle() {
        let p = VehicleParams::default();
        let stop = stopping_point(Enu::new(0.0, 0.0, 10.0), Enu::new(6.0, 0.0, 0.0), &p);
        assert!((stop.east - 36.0 / (2.0 * BRAKING_MARGIN * 3.0)).abs() < 1e-9);
        assert_eq!(stop.up, 10.0);
    }
}
