//! Mission time: the runtime's time since a start × speedup.
//!
//! Owns [`Clock`] and [`Pace`]. Every duration and rate of the executor's fleet and of the SITL
//! stub is in these seconds, so one clock converts them to the runtime's time. Each side starts
//! its own (the fleet when it connects, the stub when it starts); the two differ only by the
//! gap between the two starts.
//!
//! Built on Tokio's clock, which runs at one of two paces:
//! - [`Pace::Wall`]: wall time. Real vehicles, PX4 SITL, `swarm-exec sim`.
//! - [`Pace::Lockstep`]: Tokio's paused clock (a current-thread runtime built with
//!   `start_paused`, Tokio's `test-util`). Time stands still while any task of the runtime can
//!   run or a `spawn_blocking` call is working, and otherwise jumps to the next timer. A fleet
//!   and a stub on one such runtime then advance together, step by step: mission time is
//!   independent of how fast or loaded the machine is, and runs as fast as the CPU allows.
//!   The clock reads either the same way; what must know the pace is whatever keeps time on a
//!   thread of its own (the fleet's setpoint stream), so the pace is part of its configuration.

use std::time::Duration;
use tokio::time::Instant;

/// What drives the runtime's time, and so mission time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pace {
    /// Wall time × speedup.
    #[default]
    Wall,
    /// The runtime's paused clock × speedup: every side on the one runtime, in lockstep.
    Lockstep,
}

/// Mission seconds = the runtime's seconds since the clock started × speedup. Cheap to copy.
#[derive(Debug, Clone, Copy)]
pub struct Clock {
    start: Instant,
    speedup: f64,
}

impl Clock {
    /// Starts at mission time 0 now. `speedup` must be positive and finite (both sides'
    /// configurations check it).
    pub fn start(speedup: f64) -> Clock {
        Clock { start: Instant::now(), speedup }
    }

    /// Mission seconds since the start.
    pub fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64() * self.speedup
    }

    pub fn speedup(&self) -> f64 {
        self.speedup
    }

    /// Wall time that `mission_s` mission seconds take. Negative or NaN is zero; values too
    /// large for a `Duration` saturate (so a huge timeout never panics).
    pub fn wall(&self, mission_s: f64) -> Duration {
        Duration::try_from_secs_f64((mission_s / self.speedup).max(0.0)).unwrap_or(Duration::MAX)
    }

    /// A ticker every `period_s` mission seconds (at least 1 ms of wall time, so no speedup
    /// makes it spin). After a stall it resumes the rate rather than catching up in a burst.
    pub fn interval(&self, period_s: f64) -> tokio::time::Interval {
        let mut ticker = tokio::time::interval(self.wall(period_s).max(Duration::from_millis(1)));
        ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        ticker
    }

    /// Sleeps `mission_s` mission seconds. (Takes the clock by value so that
    /// `fleet.clock().sleep(s)` can be polled in a `select!`.)
    pub async fn sleep(self, mission_s: f64) {
        tokio::time::sleep(self.wall(mission_s)).await;
    }

    /// Sleeps until the clock reads `t_s` (returns at once if it already does).
    pub async fn sleep_until(self, t_s: f64) {
        match self.start.checked_add(self.wall(t_s)) {
            Some(deadline) => tokio::time::sleep_until(deadline).await,
            None => tokio::time::sleep(Duration::MAX).await,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_time_scales_and_never_panics() {
        let c = Clock::start(10.0);
        assert_eq!(c.wall(1.0), Duration::from_millis(100));
        assert_eq!(c.wall(-3.0), Duration::ZERO);
        assert_eq!(c.wall(f64::NAN), Duration::ZERO);
        assert_eq!(c.wall(f64::INFINITY), Duration::MAX);
    }

    #[tokio::test]
    async fn sleep_until_follows_mission_time() {
        let c = Clock::start(20.0);
        c.sleep_until(2.0).await; // 0.1 s of wall time
        let t = c.now_s();
        assert!((2.0..3.0).contains(&t), "{t}");
        c.sleep_until(1.0).await; // in the past: returns at once
        assert!(c.now_s() - t < 0.5);
    }

    /// On a paused runtime an hour of mission time passes at once, and exactly.
    #[tokio::test(start_paused = true)]
    async fn a_lockstep_clock_reads_the_paused_runtime() {
        let c = Clock::start(2.0);
        c.sleep_until(3600.0).await;
        assert_eq!(c.now_s(), 3600.0);
    }
}
