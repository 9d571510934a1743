//! Telemetry plausibility: positions and homes a real vehicle could have reported. Pure.
//!
//! Owns [`Plausibility`]. A spoofer that got past routes and signatures (or a broken GPS) is
//! betrayed by jumps: a position is rejected when reaching it from the last accepted one would
//! have needed more than 3× the fleet speed plus a margin (PX4's top speed, MPC_XY_VEL_MAX, so
//! that a vehicle flying home at full speed always passes), with a few metres of slack for
//! GPS noise and bunched packets; a HOME_POSITION that moves by more than a few metres is
//! rejected too (PX4 resets home at arming, where the vehicle stands, so only by GPS noise).
//! Rejections are measured from the last *accepted* position, so a real vehicle that was
//! rejected (an EKF reset) is accepted again once the growing allowance covers it.

use super::security::PX4_MAX_SPEED_MPS;
use swarm_geo::Enu;

/// Slack on every position check (m).
const SLACK_M: f64 = 5.0;
/// Largest accepted move of the reported home (m).
const HOME_JUMP_M: f64 = 10.0;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Plausibility {
    max_speed_mps: f64,
}

impl Plausibility {
    pub const fn for_fleet_speed(fleet_speed_mps: f64) -> Plausibility {
        Plausibility { max_speed_mps: 3.0 * fleet_speed_mps + PX4_MAX_SPEED_MPS }
    }

    /// Whether `p`, received at `now_s`, can follow `last` (position and mission time).
    pub fn position(&self, last: Option<(Enu, f64)>, p: Enu, now_s: f64) -> bool {
        p.is_finite() && last.is_none_or(|(q, t)| p.distance(q) <= self.max_speed_mps * (now_s - t).max(0.0) + SLACK_M)
    }

    /// Whether `home` can replace the known `old` one.
    pub fn home(&self, old: Option<Enu>, home: Enu) -> bool {
        home.is_finite() && old.is_none_or(|o| o.distance(home) <= HOME_JUMP_M)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jumps_are_rejected_and_fast_flight_is_not() {
        let p = Plausibility::for_fleet_speed(5.0); // 27 m/s
        let at = |x| Enu::new(x, 0.0, 10.0);
        assert!(p.position(None, at(500.0), 0.0), "the first position is taken");
        assert!(p.position(Some((at(0.0), 0.0)), at(1.2), 0.1), "12 m/s");
        assert!(p.position(Some((at(0.0), 0.0)), at(4.0), 0.0), "bunched packets: slack");
        assert!(!p.position(Some((at(0.0), 0.0)), at(120.0), 0.5), "a jump of 120 m in 0.5 s");
        assert!(p.position(Some((at(0.0), 0.0)), at(120.0), 5.0), "…but not after 5 s");
        assert!(!p.position(None, Enu::new(f64::NAN, 0.0, 0.0), 0.0));
        assert!(p.home(None, at(0.0)));
        assert!(p.home(Some(at(0.0)), at(2.0)));
        assert!(!p.home(Some(at(0.0)), at(50.0)));
    }
}
