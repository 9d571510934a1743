//! Point-mass kinematics under PX4's two kinds of position control.
//!
//! Owns `PointMass` and its two control laws:
//! - [`PointMass::track`], OFFBOARD: PX4's multicopter position controller as it takes an
//!   offboard setpoint (`src/modules/mc_pos_control/PositionControl/PositionControl.cpp`). A
//!   P loop on position (MPC_XY_P, MPC_Z_P) plus the setpoint's velocity feed-forward gives
//!   the velocity setpoint, limited by MPC_XY_VEL_MAX (the position term first, as
//!   `ControlMath::constrainXY` does) and MPC_Z_VEL_MAX_UP/DN; a P loop on velocity
//!   (MPC_XY_VEL_P_ACC, MPC_Z_VEL_P_ACC) plus the acceleration feed-forward gives the
//!   acceleration, limited by the tilt (MPC_TILTMAX_AIR) horizontally and by the thrust
//!   (here the vertical acceleration limit) vertically. So a vehicle given only a moving
//!   position trails it by `speed / MPC_XY_P`, as PX4 does, and one given the velocity too
//!   tracks it. PX4's velocity integrator and derivative are left out: they cancel drag and
//!   wind, which a point mass does not have.
//! - [`PointMass::step`], the auto modes (take-off, hold, RTL, land): the desired velocity
//!   points at the target with a square-root braking profile (`v = sqrt(2·a·d)`, so the
//!   vehicle can always stop in time, as PX4's auto-mode trajectories do), capped by the speed
//!   limits; the velocity moves towards it by at most `a·dt` per step (MPC_ACC_HOR).
//!
//! Horizontal and vertical motion are limited separately, as PX4's MPC_XY_* and MPC_Z_*
//! parameters do. The ground is the plane `up = 0`.

use crate::config::VehicleParams;
use swarm_geo::Enu;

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
        Self {
            horizontal: Horizontal::Position { east: p.east(), north: p.north() },
            vertical: Vertical::Position(p.up()),
        }
    }
}

/// An offboard setpoint as PX4's position controller takes it: the position to hold (`None`
/// under velocity control) with velocity and acceleration feed-forward, zero on the axes the
/// type mask ignores (PX4 leaves those NaN, which adds nothing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    pub position: Option<Enu>,
    pub velocity: Enu,
    pub acceleration: Enu,
}

impl Setpoint {
    /// Hold `at`, no feed-forward.
    pub fn position(at: Enu) -> Self {
        Self { position: Some(at), velocity: Enu::ZERO, acceleration: Enu::ZERO }
    }

    /// Fly at `velocity`.
    pub fn velocity(velocity: Enu) -> Self {
        Self { position: None, velocity, acceleration: Enu::ZERO }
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
                let (ex, nx) = (east - self.position.east(), north - self.position.north());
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
                let err = up - self.position.up();
                let limit = if err >= 0.0 { p.max_up_speed_mps } else { p.max_down_speed_mps };
                err.signum() * braking_speed(err.abs(), p.max_v_accel_mps2, dt).min(limit)
            }
            Vertical::Velocity(v) => v.clamp(-p.max_down_speed_mps, p.max_up_speed_mps),
        };

        // Acceleration-limited velocity change, horizontal as a vector.
        let (mut ae, mut an) = (de - self.velocity.east(), dn - self.velocity.north());
        let h_change = ae.hypot(an);
        let h_max = p.max_h_accel_mps2 * dt;
        if h_change > h_max {
            ae *= h_max / h_change;
            an *= h_max / h_change;
        }
        let v_max = p.max_v_accel_mps2 * dt;
        let au = (desired_up - self.velocity.up()).clamp(-v_max, v_max);
        self.velocity = Enu::new(self.velocity.east() + ae, self.velocity.north() + an, self.velocity.up() + au);
        self.integrate(dt);
    }

    /// Advances one step of `dt` seconds under PX4's offboard position control (module docs).
    pub fn track(&mut self, sp: &Setpoint, p: &VehicleParams, dt: f64) {
        let from_position = sp.position.map_or(Enu::ZERO, |at| {
            let error = at - self.position;
            Enu::new(p.xy_pos_gain * error.east(), p.xy_pos_gain * error.north(), p.z_pos_gain * error.up())
        });
        let (east, north) = constrain_xy(
            (from_position.east(), from_position.north()),
            (sp.velocity.east(), sp.velocity.north()),
            p.max_h_speed_mps,
        );
        let up = (from_position.up() + sp.velocity.up()).clamp(-p.max_down_speed_mps, p.max_up_speed_mps);
        let error = Enu::new(east, north, up) - self.velocity;
        let mut accel = sp.acceleration
            + Enu::new(p.xy_vel_gain * error.east(), p.xy_vel_gain * error.north(), p.z_vel_gain * error.up());
        let h_limit = GRAVITY_MPS2 * p.max_tilt_deg.to_radians().tan();
        let h = accel.horizontal_norm();
        if h > h_limit {
            accel = (accel.horizontal() * (h_limit / h)).with_up(accel.up());
        }
        accel = accel.with_up(accel.up().clamp(-p.max_v_accel_mps2, p.max_v_accel_mps2));
        self.velocity = self.velocity + accel * dt;
        self.integrate(dt);
    }

    /// Unpowered: falls under gravity, keeping its horizontal velocity, until the ground.
    pub fn fall(&mut self, dt: f64) {
        self.velocity = self.velocity - Enu::new(0.0, 0.0, GRAVITY_MPS2 * dt);
        self.integrate(dt);
    }

    fn integrate(&mut self, dt: f64) {
        self.position = self.position + self.velocity * dt;
        if self.position.up() <= 0.0 {
            // Touchdown: the ground stops all motion.
            self.position = self.position.horizontal();
            if self.velocity.up() < 0.0 {
                self.velocity = Enu::ZERO;
            }
        }
    }
}

/// `v0 + v1` limited to `max`, giving up `v1` before `v0` (PX4's `ControlMath::constrainXY`,
/// src/modules/mc_pos_control/PositionControl/ControlMath.cpp): the position term of the
/// velocity setpoint keeps its share, the feed-forward gets what is left.
fn constrain_xy(v0: (f64, f64), v1: (f64, f64), max: f64) -> (f64, f64) {
    let norm = |(x, y): (f64, f64)| x.hypot(y);
    let sum = (v0.0 + v1.0, v0.1 + v1.1);
    let n0 = norm(v0);
    if norm(sum) <= max {
        sum
    } else if n0 >= max {
        (v0.0 / n0 * max, v0.1 / n0 * max)
    } else {
        // v0 + s·u1 on the circle of radius `max`, u1 the feed-forward's direction.
        let n1 = norm(v1);
        let u1 = (v1.0 / n1, v1.1 / n1);
        let m = u1.0 * v0.0 + u1.1 * v0.1;
        let s = -m + (m * m - (n0 * n0 - max * max)).sqrt();
        (v0.0 + u1.0 * s, v0.1 + u1.1 * s)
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
    let v_dist = velocity.up() * velocity.up() / (2.0 * BRAKING_MARGIN * p.max_v_accel_mps2);
    let h = if h_speed > 0.0 { velocity.horizontal() * (h_dist / h_speed) } else { Enu::ZERO };
    Enu::new(
        position.east() + h.east(),
        position.north() + h.north(),
        (position.up() + velocity.up().signum() * v_dist).max(0.0),
    )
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
            assert!(dv.up().abs() <= p.max_v_accel_mps2 * DT + 1e-9);
            max_h = max_h.max(body.velocity.horizontal_norm());
            max_up = max_up.max(body.velocity.up());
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
            assert!(body.velocity.up() >= -p.max_down_speed_mps - 1e-9);
        }
        assert!(body.position.up().abs() < 1e-6);
    }

    /// Follows a carrot moving east at `speed` for 60 s (after 1 s at rest); the distance
    /// behind it at the end. `feed_forward`: the setpoint carries the carrot's velocity.
    fn lag_behind_a_carrot(speed: f64, feed_forward: bool) -> f64 {
        let p = VehicleParams::default();
        let mut body = PointMass::at_rest(Enu::new(0.0, 0.0, 20.0));
        let steps = (61.0 / DT) as usize;
        for i in 1..=steps {
            let t = (i as f64 * DT - 1.0).max(0.0);
            let velocity = if t > 0.0 && feed_forward { Enu::new(speed, 0.0, 0.0) } else { Enu::ZERO };
            let sp = Setpoint { position: Some(Enu::new(speed * t, 0.0, 20.0)), velocity, acceleration: Enu::ZERO };
            body.track(&sp, &p, DT);
        }
        speed * 60.0 - body.position.east()
    }

    #[test]
    fn offboard_position_alone_lags_by_speed_over_the_gain_as_px4() {
        let gain = VehicleParams::default().xy_pos_gain;
        for speed in [3.0, 6.0] {
            let lag = lag_behind_a_carrot(speed, false);
            // Within one step's travel: the discrete loop's own lag.
            assert!(
                (lag - speed / gain).abs() <= speed * DT + 1e-9,
                "{speed} m/s: {lag} m behind, PX4: {}",
                speed / gain
            );
        }
    }

    #[test]
    fn offboard_velocity_feed_forward_tracks_the_carrot() {
        for speed in [3.0, 6.0] {
            let lag = lag_behind_a_carrot(speed, true);
            assert!(lag.abs() <= speed * DT + 1e-9, "{speed} m/s: {lag} m behind");
        }
    }

    #[test]
    fn offboard_step_respects_speed_tilt_and_climb_limits() {
        let p = VehicleParams::default();
        let mut body = PointMass::at_rest(Enu::new(0.0, 0.0, 10.0));
        let sp = Setpoint::position(Enu::new(300.0, 0.0, 40.0));
        let tilt_accel = GRAVITY_MPS2 * p.max_tilt_deg.to_radians().tan();
        let (mut max_h, mut max_up) = (0.0_f64, 0.0_f64);
        for _ in 0..(90.0 / DT) as usize {
            let before = body.velocity;
            body.track(&sp, &p, DT);
            let dv = body.velocity - before;
            assert!(dv.horizontal_norm() <= tilt_accel * DT + 1e-9);
            assert!(dv.up().abs() <= p.max_v_accel_mps2 * DT + 1e-9);
            max_h = max_h.max(body.velocity.horizontal_norm());
            max_up = max_up.max(body.velocity.up());
        }
        assert!(max_h <= p.max_h_speed_mps + 0.05 && max_h > p.max_h_speed_mps - 0.05, "{max_h}");
        assert!(max_up <= p.max_up_speed_mps + 0.05, "{max_up}");
        assert!(body.position.distance(Enu::new(300.0, 0.0, 40.0)) < 0.01, "{:?}", body.position);
    }

    #[test]
    fn feed_forward_gives_way_to_the_position_term_at_the_speed_limit() {
        assert_eq!(constrain_xy((3.0, 0.0), (4.0, 0.0), 12.0), (7.0, 0.0), "within the limit: the sum");
        assert_eq!(constrain_xy((15.0, 0.0), (0.0, 5.0), 12.0), (12.0, 0.0), "position term alone over it");
        let (x, y) = constrain_xy((6.0, 0.0), (0.0, 20.0), 10.0);
        assert!((x - 6.0).abs() < 1e-12 && (x.hypot(y) - 10.0).abs() < 1e-12, "({x}, {y})");
    }

    #[test]
    fn stops_on_the_ground_when_falling() {
        let mut body = PointMass::at_rest(Enu::new(0.0, 0.0, 5.0));
        for _ in 0..100 {
            body.fall(DT);
        }
        assert_eq!(body.position.up(), 0.0);
        assert_eq!(body.velocity, Enu::ZERO);
    }

    #[test]
    fn stopping_point_is_ahead_of_a_moving_vehicle() {
        let p = VehicleParams::default();
        let stop = stopping_point(Enu::new(0.0, 0.0, 10.0), Enu::new(6.0, 0.0, 0.0), &p);
        assert!((stop.east() - 36.0 / (2.0 * BRAKING_MARGIN * 3.0)).abs() < 1e-9);
        assert_eq!(stop.up(), 10.0);
    }
}
