//! Setpoint streams: every vehicle's position target sent as SET_POSITION_TARGET_GLOBAL_INT
//! at the configured rate by one ticker ([`Streams`]). At wall pace the ticker has an OS thread
//! of its own (a single-threaded runtime), so that the flight loop, a dry run's stub or a burst
//! of telemetry on the main runtime never delays it; in lockstep it is a task beside them.
//!
//! Owns [`StreamState`] (the [`Carrot`] it follows, since when it has been streaming without a
//! gap, the achieved rate, the largest interval between two setpoints), the ticker and the
//! message builder [`setpoint`]: each setpoint is the carrot's position, velocity and
//! acceleration at the moment it is sent.
//!
//! Why a stream: PX4 enters OFFBOARD only while setpoints are arriving, and leaves it (its
//! offboard-loss failsafe, COM_OF_LOSS_T) when they stop, so the current target is resent at a
//! fixed rate until it changes. Nothing is sent while a vehicle has no target (before
//! take-off, once landing or RTL has taken over), while it is lost (then PX4's failsafe takes
//! the vehicle the executor can no longer watch), and a stream stops by itself once its
//! vehicle, having been in the air, is on the ground and disarmed.

use super::carrot::{Carrot, Motion};
use super::frame::global_from_horizontal;
use super::ingress::Route;
use super::shared::Shared;
use mavlink::dialects::common::{MavFrame, MavMessage, PositionTargetTypemask, SET_POSITION_TARGET_GLOBAL_INT_DATA};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use swarm_geo::Geodetic;
use swarm_px4::{lock, Pace, AUTOPILOT_COMPONENT_ID};

/// Position with velocity and acceleration feed-forward; yaw and yaw rate ignored
/// (0b0000_1100_0000_0000).
const POSITION_VELOCITY_ACCELERATION: u16 = 0x0C00;
/// Window over which the achieved setpoint rate is measured (mission seconds).
const RATE_WINDOW_S: f64 = 1.0;
/// A vehicle's setpoints lapsed when none was sent for longer than this (mission seconds):
/// half PX4's default COM_OF_LOSS_T (1 s), ten setpoint periods at 20 Hz.
pub const STARVED_GAP_S: f64 = 0.5;
/// For this long after its setpoints resumed, in mission seconds, or [`STARVED_RECENT_WALL_S`]
/// of wall time if that is longer, a vehicle counts as starved still: its HEARTBEAT (1 Hz)
/// showing the failsafe's mode may come that much later, and after a stall the executor reads
/// a backlog of telemetry first.
pub const STARVED_RECENT_S: f64 = 5.0;
pub const STARVED_RECENT_WALL_S: f64 = 2.0;

#[derive(Debug, Clone, Default)]
pub(crate) struct StreamState {
    target: Option<Carrot>,
    /// Mission time of the first setpoint sent in the current gap-free run.
    streaming_since_s: Option<f64>,
    /// The vehicle was seen in the air during this stream (so on-ground-and-disarmed means
    /// landed, not a take-off PX4 disarmed before the climb: that one is armed again).
    airborne_seen: bool,
    meter: RateMeter,
    /// Mission time of the last setpoint sent while streaming (None while paused or stopped).
    last_sent_s: Option<f64>,
    /// The largest interval between two consecutive setpoints of one run, mission seconds:
    /// what PX4's offboard-loss time-out (COM_OF_LOSS_T) sees of the executor's scheduling.
    max_gap_s: f64,
    /// Mission time of the last setpoint sent, kept through a pause while the vehicle is silent
    /// (None while stopped): what the vehicle last received from the executor.
    last_fed_s: Option<f64>,
    /// Mission time at which setpoints resumed after a lapse longer than [`STARVED_GAP_S`].
    resumed_after_lapse_s: Option<f64>,
}

impl StreamState {
    /// Follows `target` from the next setpoint on; starts the stream if it was stopped.
    pub fn set_target(&mut self, target: Carrot) {
        if self.target.is_none() {
            self.streaming_since_s = None;
            self.airborne_seen = false;
        }
        self.target = Some(target);
    }

    pub fn stop(&mut self) {
        self.target = None;
        self.streaming_since_s = None;
        self.last_sent_s = None;
        self.last_fed_s = None;
        self.resumed_after_lapse_s = None;
    }

    pub fn target(&self) -> Option<Carrot> {
        self.target
    }

    /// How long setpoints have been flowing without interruption (0 when they are not).
    pub fn streamed_for_s(&self, now_s: f64) -> f64 {
        self.streaming_since_s.map_or(0.0, |t| now_s - t)
    }

    pub fn rate_hz(&self, now_s: f64) -> f64 {
        self.meter.rate_hz(now_s)
    }

    pub fn max_gap_s(&self) -> f64 {
        self.max_gap_s
    }

    /// Whether the stream has a target and its setpoints lapsed (none sent for longer than
    /// [`STARVED_GAP_S`], for a gap of the executor's or a pause while the vehicle was silent)
    /// now or within the last `recent_s` (see [`STARVED_RECENT_S`]). A vehicle that drops out
    /// of OFFBOARD then does so through its offboard-loss failsafe: the executor's doing, not
    /// a pilot's.
    pub fn starved(&self, now_s: f64, recent_s: f64) -> bool {
        let lapsing = self.last_fed_s.is_some_and(|t| now_s - t > STARVED_GAP_S);
        let lapsed = self.resumed_after_lapse_s.is_some_and(|t| now_s - t <= recent_s);
        self.target.is_some() && (lapsing || lapsed)
    }

    /// Counts the time since the last setpoint of this run into the largest gap: at every tick,
    /// before anything decides whether to send, so that a stall of the executor's is a gap
    /// even where the vehicle looks silent after it (and its stream pauses).
    fn note_gap(&mut self, now_s: f64) {
        if let Some(last) = self.last_sent_s {
            self.max_gap_s = self.max_gap_s.max(now_s - last);
        }
    }

    /// A setpoint went out at `now_s` (the tick counted its gap first, [`StreamState::note_gap`]).
    fn record_sent(&mut self, now_s: f64) {
        if self.last_fed_s.is_some_and(|t| now_s - t > STARVED_GAP_S) {
            self.resumed_after_lapse_s = Some(now_s);
        }
        self.last_fed_s = Some(now_s);
        self.last_sent_s = Some(now_s);
        self.streaming_since_s.get_or_insert(now_s);
        self.meter.record(now_s);
    }
}

/// Setpoints sent per mission second, over the last complete window.
#[derive(Debug, Clone, Default)]
struct RateMeter {
    window_start_s: f64,
    count: u32,
    rate_hz: f64,
}

impl RateMeter {
    fn record(&mut self, now_s: f64) {
        if self.count == 0 && now_s - self.window_start_s > 2.0 * RATE_WINDOW_S {
            self.window_start_s = now_s; // first send after a pause: start a fresh window
        }
        self.count += 1;
        let elapsed = now_s - self.window_start_s;
        if elapsed >= RATE_WINDOW_S {
            self.rate_hz = f64::from(self.count - 1) / elapsed;
            self.window_start_s = now_s;
            self.count = 1;
        }
    }

    /// 0 once no setpoint has been sent for two windows.
    fn rate_hz(&self, now_s: f64) -> f64 {
        if now_s - self.window_start_s > 2.0 * RATE_WINDOW_S {
            0.0
        } else {
            self.rate_hz
        }
    }
}

/// The setpoint message to `system_id` for the carrot's `motion`, or `None` if it has no global
/// position.
/// Velocity and acceleration are NED, as the message wants them.
#[allow(deprecated)] // MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, see below
pub(crate) fn setpoint(system_id: u8, origin: &Geodetic, motion: Motion, time_boot_ms: u32) -> Option<MavMessage> {
    let Motion { position, velocity: v, acceleration: a } = motion;
    let (lat_int, lon_int) = global_from_horizontal(origin, position)?;
    if !(position.up().is_finite() && v.is_finite() && a.is_finite()) {
        return None;
    }
    Some(MavMessage::SET_POSITION_TARGET_GLOBAL_INT(SET_POSITION_TARGET_GLOBAL_INT_DATA {
        time_boot_ms,
        lat_int,
        lon_int,
        alt: position.up() as f32,
        vx: v.north() as f32,
        vy: v.east() as f32,
        vz: -v.up() as f32,
        afx: a.north() as f32,
        afy: a.east() as f32,
        afz: -a.up() as f32,
        type_mask: PositionTargetTypemask::from_bits_retain(POSITION_VELOCITY_ACCELERATION),
        target_system: system_id,
        target_component: AUTOPILOT_COMPONENT_ID,
        // Altitude relative to home: independent of each vehicle's AMSL estimate and local
        // origin. The `_INT` frame is deprecated in MAVLink in favour of its plain synonym,
        // but it is the one PX4's receiver handles for this message.
        coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ..Default::default()
    }))
}

/// The setpoint streams' ticker; it stops (within one setpoint period) when this is dropped.
pub(crate) struct Streams {
    stop: Arc<AtomicBool>,
}

impl Streams {
    /// Starts the ticker: one tick per setpoint period, each sending every vehicle's setpoint.
    /// At [`Pace::Wall`] on an OS thread of its own (sending needs no reactor of its own: a
    /// non-blocking send on the main runtime's sockets); at [`Pace::Lockstep`] as a task on the
    /// calling runtime, whose paused clock is the only one that mission time may follow.
    pub fn start(shared: Arc<Shared>) -> std::io::Result<Streams> {
        let stop = Arc::new(AtomicBool::new(false));
        let ticker = run(shared.clone(), stop.clone());
        match shared.config.pace {
            Pace::Wall => {
                let runtime = tokio::runtime::Builder::new_current_thread().enable_time().build()?;
                std::thread::Builder::new().name("setpoints".into()).spawn(move || {
                    raise_priority();
                    runtime.block_on(ticker)
                })?;
            }
            Pace::Lockstep => drop(tokio::spawn(ticker)),
        }
        Ok(Streams { stop })
    }
}

async fn run(shared: Arc<Shared>, stop: Arc<AtomicBool>) {
    let mut ticker = shared.clock.interval(1.0 / shared.config.setpoint_rate_hz);
    while !stop.load(Ordering::Relaxed) {
        ticker.tick().await;
        let routes = shared.link.routes();
        routes.into_iter().enumerate().for_each(|(v, route)| tick(&shared, v, route));
    }
}

/// Niceness the setpoint thread asks for: on a busy machine its sends come first (they are
/// what PX4's offboard-loss time-out watches), then telemetry, then whatever the process runs
/// at a lower priority (the executor's planner: nice 10).
const STREAM_NICE: i32 = -10;

/// Raises the calling thread's scheduling priority, where the process may (CAP_SYS_NICE).
fn raise_priority() {
    if let Err(e) = super::set_thread_niceness(STREAM_NICE) {
        tracing::debug!("setpoint thread: nice {STREAM_NICE} refused ({e}); default priority");
    }
}

impl Drop for Streams {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

fn tick(shared: &Shared, vehicle: usize, route: Option<Route>) {
    let now = shared.clock.now_s();
    let slot = &shared.vehicles[vehicle];
    let (lost, airborne, landed_and_disarmed) = {
        let t = lock(&slot.telemetry);
        (t.is_lost(now, shared.lost_after_s(now)), t.landed_state.is_airborne(), t.landed_and_disarmed())
    };
    let mut stream = lock(&slot.stream);
    let Some(target) = stream.target else { return };
    stream.note_gap(now);
    stream.airborne_seen |= airborne;
    if stream.airborne_seen && landed_and_disarmed {
        tracing::info!(vehicle, addr = %shared.addr(vehicle), "landed and disarmed: setpoint stream stopped");
        stream.stop();
        return;
    }
    if lost {
        // A deliberate pause (PX4's failsafe takes over), not a gap of the executor's.
        stream.streaming_since_s = None;
        stream.last_sent_s = None;
        return;
    }
    let system_id = shared.addr(vehicle).system_id;
    let Some(msg) = setpoint(system_id, &shared.config.origin, target.at(now), (now * 1e3) as u32) else {
        tracing::warn!(vehicle, ?target, "target has no global position; stream stopped");
        stream.stop();
        return;
    };
    if shared.link.send_on(vehicle, route, &msg) {
        stream.record_sent(now);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_geo::Enu;

    const ORIGIN: Geodetic = Geodetic::PX4_SITL_HOME;

    /// A setpoint sent at `t`, as a tick sends it.
    fn send(s: &mut StreamState, t: f64) {
        s.note_gap(t);
        s.record_sent(t);
    }

    #[test]
    fn setpoint_is_global_relative_with_ned_feed_forward() {
        let motion = Motion {
            position: Enu::new(0.0, 0.0, 12.5),
            velocity: Enu::new(4.0, 3.0, 0.5),
            acceleration: Enu::new(-1.0, 2.0, 0.0),
        };
        let Some(MavMessage::SET_POSITION_TARGET_GLOBAL_INT(sp)) = setpoint(3, &ORIGIN, motion, 1234) else {
            panic!("no setpoint")
        };
        assert_eq!((sp.target_system, sp.target_component), (3, 1));
        #[allow(deprecated)]
        let frame = MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT;
        assert_eq!(sp.coordinate_frame, frame);
        assert_eq!(sp.type_mask.bits(), 0b0000_1100_0000_0000, "yaw and yaw rate ignored, the rest used");
        assert_eq!((sp.lat_int, sp.lon_int, sp.alt, sp.time_boot_ms), (473_977_420, 85_455_940, 12.5, 1234));
        assert_eq!((sp.vx, sp.vy, sp.vz), (3.0, 4.0, -0.5), "north, east, down");
        assert_eq!((sp.afx, sp.afy, sp.afz), (2.0, -1.0, 0.0));
        let nan = Motion { position: Enu::new(0.0, 0.0, f64::NAN), ..motion };
        assert!(setpoint(1, &ORIGIN, nan, 0).is_none());
    }

    #[test]
    fn state_restarts_and_measures_its_rate() {
        let mut s = StreamState::default();
        assert_eq!(s.streamed_for_s(5.0), 0.0);
        s.set_target(Carrot::fixed(Enu::new(1.0, 2.0, 3.0)));
        s.streaming_since_s = Some(4.0);
        s.set_target(Carrot::fixed(Enu::new(5.0, 2.0, 3.0)));
        assert_eq!(s.streamed_for_s(5.5), 1.5, "a new target does not restart a running stream");
        for i in 0..=40 {
            send(&mut s, 4.0 + f64::from(i) * 0.05); // 20 Hz for 2 s, then one late setpoint
        }
        send(&mut s, 6.3);
        assert!((s.max_gap_s() - 0.3).abs() < 1e-9, "{}", s.max_gap_s());
        assert!((s.rate_hz(6.0) - 20.0).abs() < 0.5, "{}", s.rate_hz(6.0));
        assert_eq!(s.rate_hz(9.0), 0.0, "stalled");
        s.stop();
        assert_eq!((s.target(), s.streamed_for_s(10.0)), (None, 0.0));
        s.set_target(Carrot::fixed(Enu::new(1.0, 2.0, 3.0)));
        send(&mut s, 20.0);
        assert!((s.max_gap_s() - 0.3).abs() < 1e-9, "a stopped stream's pause is no gap");
    }

    #[test]
    fn a_lapse_of_the_setpoints_starves_the_vehicle_for_a_while() {
        let mut s = StreamState::default();
        s.set_target(Carrot::fixed(Enu::new(1.0, 2.0, 3.0)));
        for i in 0..=20 {
            send(&mut s, f64::from(i) * 0.05);
        }
        assert!(
            !s.starved(1.0, STARVED_RECENT_S) && !s.starved(1.0 + STARVED_GAP_S, STARVED_RECENT_S),
            "streaming, or a gap still short"
        );
        assert!(s.starved(1.0 + STARVED_GAP_S + 0.01, STARVED_RECENT_S), "no setpoint for longer than the lapse");
        // A pause while the vehicle is silent (`last_sent_s` cleared) is a lapse too: it got nothing.
        s.last_sent_s = None;
        let resumed = 3.0;
        let mut now = resumed;
        while now < resumed + STARVED_RECENT_S + 0.1 {
            send(&mut s, now);
            assert_eq!(s.starved(now, STARVED_RECENT_S), now - resumed <= STARVED_RECENT_S, "at {now} s");
            now += 0.05;
        }
        assert!((s.max_gap_s() - 0.05).abs() < 1e-9, "a pause while silent is not a gap of the stream");
        s.stop();
        assert!(!s.starved(100.0, STARVED_RECENT_S), "a stopped stream starves nobody");
        s.set_target(Carrot::fixed(Enu::new(1.0, 2.0, 3.0)));
        send(&mut s, 200.0);
        assert!(!s.starved(200.1, STARVED_RECENT_S), "a stream started again after a stop is no lapse");
    }
}
