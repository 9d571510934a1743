//! One vehicle: PX4's commander/navigator behaviour reduced to a synchronous state machine.
//!
//! Owns arming, flight modes, the offboard-stream bookkeeping, failsafes, auto-disarm, the
//! battery model and the guidance that turns the mode into a `MotionTarget` for the
//! `PointMass`. Nothing here knows about MAVLink or time sources: the caller feeds commands
//! (in domain types, ENU metres, sim seconds) and calls [`Vehicle::step`] at a fixed rate.
//!
//! PX4 behaviours modelled (parameter names in [`VehicleParams`]):
//! - Arming is refused in the air (unless forced) and with a failed/empty battery; arming an
//!   armed vehicle is accepted and changes nothing (PX4's TRANSITION_NOT_CHANGED).
//!   Disarming in the air needs force; a force-disarmed vehicle falls.
//! - Armed on the ground without taking off for COM_DISARM_PRFLT → disarm; landed after a
//!   flight for COM_DISARM_LAND → disarm.
//! - OFFBOARD is accepted once one setpoint arrived within COM_OF_LOSS_T, as in current PX4
//!   (`offboard_available` in src/modules/commander/HealthAndArmingChecks/checks/offboardCheck.cpp;
//!   its local-position condition always holds here); [`VehicleParams::offboard_stream_min_s`]
//!   selects the stricter stream rule of PX4's docs instead. In OFFBOARD, no setpoint for
//!   COM_OF_LOSS_T → [`VehicleParams::offboard_loss_action`] (PX4's default: Return), after an
//!   optional hold of [`VehicleParams::failsafe_hold_s`] in AUTO.LOITER; any mode the client
//!   picks ends the failsafe.
//! - MANUAL and POSCTL are refused: the stub has no RC, and PX4 refuses them without manual
//!   control input. AUTO.MISSION is refused: the stub has no mission.
//! - Battery at BAT_EMERGEN_THR or failed while flying → AUTO.LAND, and only LAND is accepted
//!   after that until touchdown.

use crate::config::{OffboardLossAction, VehicleParams};
pub use crate::kinematics::Setpoint;
use crate::kinematics::{stopping_point, Horizontal, MotionTarget, PointMass, Vertical};
use std::f64::consts::{PI, TAU};
use swarm_geo::Enu;
use swarm_px4::param::ReturnAltitude;
use swarm_px4::{FlightMode, LandedState};

/// A vehicle counts as touching the ground below this height (m).
const GROUND_CONTACT_M: f64 = 0.01;
/// The offboard stream counts as continuous while gaps are shorter than this: > 2 Hz.
const MAX_STREAM_GAP_S: f64 = 0.5;
/// Takeoff and the RTL climb count as done within this of their altitude (m).
const ALTITUDE_REACHED_M: f64 = 0.1;
/// RTL starts its descent within this horizontal distance of home (m), at most this slow.
const HOME_REACHED_M: f64 = 0.5;
const HOME_REACHED_SPEED_MPS: f64 = 0.5;

/// Answer to a command, with PX4-style reasons for refusals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandResult {
    Accepted,
    /// Might work later (e.g. OFFBOARD before the setpoint stream is established).
    TemporarilyRejected(&'static str),
    Denied(&'static str),
}

/// Heading in radians, compass convention (0 = north, clockwise), as MAVLink's yaw.
pub type HeadingRad = f64;

/// The position controller's input: PX4 runs its auto modes and OFFBOARD differently.
enum Control {
    Auto(MotionTarget),
    Offboard(Setpoint),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Guidance {
    /// On the ground: stay there.
    Ground,
    Hold(Enu),
    Takeoff {
        east: f64,
        north: f64,
        up: f64,
    },
    Offboard,
    RtlClimb {
        up: f64,
    },
    RtlReturn {
        up: f64,
    },
    /// Vertical descent at MPC_LAND_SPEED (AUTO.LAND, last RTL phase).
    Descend {
        east: f64,
        north: f64,
    },
}

/// Setpoints received, for the "is streaming" and "is lost" checks.
#[derive(Debug, Clone, Default)]
struct OffboardStream {
    latest: Option<(Setpoint, Option<HeadingRad>)>,
    last_at_s: Option<f64>,
    streaming_since_s: f64,
}

impl OffboardStream {
    fn receive(&mut self, now: f64, setpoint: Setpoint, heading: Option<HeadingRad>) {
        if self.last_at_s.is_none_or(|t| now - t > MAX_STREAM_GAP_S) {
            self.streaming_since_s = now;
        }
        self.last_at_s = Some(now);
        self.latest = Some((setpoint, heading));
    }

    fn age(&self, now: f64) -> f64 {
        self.last_at_s.map_or(f64::INFINITY, |t| now - t)
    }

    /// Whether OFFBOARD may engage: PX4's rule (`min_duration_s` 0) needs one setpoint younger
    /// than COM_OF_LOSS_T (`data_is_recent` in offboardCheck.cpp); the strict rule a stream
    /// with gaps < 0.5 s for `min_duration_s`.
    fn available(&self, now: f64, loss_timeout_s: f64, min_duration_s: f64) -> bool {
        if min_duration_s <= 0.0 {
            return self.age(now) < loss_timeout_s;
        }
        // A small tolerance so a 20 Hz stream that started exactly `min_duration_s` ago counts.
        self.age(now) <= MAX_STREAM_GAP_S && now - self.streaming_since_s >= min_duration_s - 1e-6
    }
}

/// A vehicle's simulated autopilot and airframe.
#[derive(Debug, Clone)]
pub struct Vehicle {
    params: VehicleParams,
    home: Enu,
    body: PointMass,
    heading: HeadingRad,
    target_heading: Option<HeadingRad>,
    armed: bool,
    armed_at_s: f64,
    flew_since_arming: bool,
    on_ground: bool,
    touchdown_at_s: Option<f64>,
    mode: FlightMode,
    guidance: Guidance,
    offboard: OffboardStream,
    /// Set while holding after an offboard loss; the time the failsafe started.
    offboard_failsafe_since_s: Option<f64>,
    battery_used_pct: f64,
    battery_failed: bool,
    battery_failsafe: bool,
    now_s: f64,
}

impl Vehicle {
    /// The PX4 modes the stub models; [`Vehicle::set_mode`] takes only these (the autopilot
    /// refuses the others as unknown).
    pub const MODES: [FlightMode; 8] = [
        FlightMode::Manual,
        FlightMode::Posctl,
        FlightMode::Offboard,
        FlightMode::AutoTakeoff,
        FlightMode::AutoLoiter,
        FlightMode::AutoMission,
        FlightMode::AutoRtl,
        FlightMode::AutoLand,
    ];

    /// A disarmed vehicle on the ground at `home` (its spawn point), in AUTO.LOITER (what PX4
    /// SITL shows without RC), at sim time 0.
    pub fn new(params: VehicleParams, home: Enu) -> Self {
        Self {
            params,
            home,
            body: PointMass::at_rest(home),
            heading: 0.0,
            target_heading: None,
            armed: false,
            armed_at_s: 0.0,
            flew_since_arming: false,
            on_ground: true,
            touchdown_at_s: None,
            mode: FlightMode::AutoLoiter,
            guidance: Guidance::Ground,
            offboard: OffboardStream::default(),
            offboard_failsafe_since_s: None,
            battery_used_pct: 0.0,
            battery_failed: false,
            battery_failsafe: false,
            now_s: 0.0,
        }
    }

    // ---- observers -------------------------------------------------------------------------

    pub fn params(&self) -> &VehicleParams {
        &self.params
    }
    /// Changes parameters in flight (PARAM_SET); callers validate first.
    pub fn params_mut(&mut self) -> &mut VehicleParams {
        &mut self.params
    }
    pub fn home(&self) -> Enu {
        self.home
    }
    pub fn position(&self) -> Enu {
        self.body.position
    }
    pub fn velocity(&self) -> Enu {
        self.body.velocity
    }
    pub fn heading(&self) -> HeadingRad {
        self.heading
    }
    pub fn armed(&self) -> bool {
        self.armed
    }
    pub fn mode(&self) -> FlightMode {
        self.mode
    }
    pub fn now_s(&self) -> f64 {
        self.now_s
    }
    pub fn battery_failed(&self) -> bool {
        self.battery_failed
    }
    /// 0..=100.
    pub fn battery_remaining_pct(&self) -> f64 {
        if self.battery_failed {
            0.0
        } else {
            (100.0 - self.battery_used_pct).max(0.0)
        }
    }
    /// True while a failsafe (offboard loss or battery) is steering the vehicle.
    pub fn in_failsafe(&self) -> bool {
        self.offboard_failsafe_since_s.is_some() || self.battery_failsafe
    }

    pub fn landed_state(&self) -> LandedState {
        if self.on_ground {
            LandedState::OnGround
        } else if self.mode == FlightMode::AutoTakeoff {
            LandedState::Takeoff
        } else if matches!(self.guidance, Guidance::Descend { .. }) {
            LandedState::Landing
        } else {
            LandedState::InAir
        }
    }

    fn battery_critical(&self) -> bool {
        self.battery_remaining_pct() <= self.params.battery_emergency_pct
    }

    // ---- commands --------------------------------------------------------------------------

    /// MAV_CMD_COMPONENT_ARM_DISARM with param1 = 1.
    pub fn arm(&mut self, force: bool) -> CommandResult {
        if self.armed {
            return CommandResult::Accepted;
        }
        if !force {
            if !self.on_ground {
                return CommandResult::Denied("Arming denied: not landed");
            }
            if self.battery_critical() {
                return CommandResult::Denied("Arming denied: battery critical");
            }
            if self.mode == FlightMode::Offboard && self.offboard.age(self.now_s) > self.params.offboard_loss_timeout_s
            {
                return CommandResult::Denied("Arming denied: no offboard signal");
            }
        }
        self.armed = true;
        self.armed_at_s = self.now_s;
        self.flew_since_arming = false;
        self.touchdown_at_s = None;
        self.guidance = match self.mode {
            FlightMode::Offboard => Guidance::Offboard,
            _ if self.on_ground => Guidance::Ground,
            _ => self.guidance,
        };
        CommandResult::Accepted
    }

    /// MAV_CMD_COMPONENT_ARM_DISARM with param1 = 0.
    pub fn disarm(&mut self, force: bool) -> CommandResult {
        if !self.armed {
            return CommandResult::Accepted;
        }
        if !self.on_ground && !force {
            return CommandResult::Denied("Disarming denied: not landed");
        }
        self.disarm_now();
        CommandResult::Accepted
    }

    fn disarm_now(&mut self) {
        self.armed = false;
        self.flew_since_arming = false;
        self.touchdown_at_s = None;
        self.offboard_failsafe_since_s = None;
        if self.on_ground {
            self.guidance = Guidance::Ground;
        }
    }

    /// MAV_CMD_DO_SET_MODE, to one of [`Vehicle::MODES`].
    pub fn set_mode(&mut self, mode: FlightMode) -> CommandResult {
        if self.battery_failsafe && mode != FlightMode::AutoLand {
            return CommandResult::Denied("Mode change denied: battery failsafe active");
        }
        if mode == self.mode {
            // Re-selecting the current mode is still the client taking over from a failsafe.
            self.offboard_failsafe_since_s = None;
            return CommandResult::Accepted;
        }
        match mode {
            FlightMode::Manual | FlightMode::Posctl => {
                return CommandResult::Denied("Mode change denied: no manual control input")
            }
            FlightMode::AutoMission => return CommandResult::Denied("Mode change denied: no valid mission"),
            FlightMode::Offboard
                if !self.offboard.available(
                    self.now_s,
                    self.params.offboard_loss_timeout_s,
                    self.params.offboard_stream_min_s,
                ) =>
            {
                return CommandResult::TemporarilyRejected("Mode change denied: no offboard setpoint stream")
            }
            FlightMode::AutoTakeoff => return self.takeoff(None),
            _ => {}
        }
        self.offboard_failsafe_since_s = None;
        self.enter(mode);
        CommandResult::Accepted
    }

    /// MAV_CMD_NAV_TAKEOFF (and DO_SET_MODE AUTO.TAKEOFF): climb vertically to `up`
    /// (default MIS_TAKEOFF_ALT above home), then hold.
    pub fn takeoff(&mut self, up: Option<f64>) -> CommandResult {
        if !self.armed {
            return CommandResult::Denied("Takeoff denied: disarmed");
        }
        if self.battery_failsafe {
            return CommandResult::Denied("Takeoff denied: battery failsafe active");
        }
        let p = self.body.position;
        let up = up.unwrap_or(self.home.up() + self.params.takeoff_alt_m);
        if up <= p.up() + ALTITUDE_REACHED_M && self.on_ground {
            return CommandResult::Denied("Takeoff denied: altitude not above ground");
        }
        // In the air, a takeoff to below the current altitude just holds (it never descends).
        let up = up.max(p.up());
        self.offboard_failsafe_since_s = None;
        self.mode = FlightMode::AutoTakeoff;
        self.guidance = Guidance::Takeoff { east: p.east(), north: p.north(), up };
        CommandResult::Accepted
    }

    /// MAV_CMD_NAV_LAND.
    pub fn land(&mut self) -> CommandResult {
        self.offboard_failsafe_since_s = None;
        self.enter(FlightMode::AutoLand);
        CommandResult::Accepted
    }

    /// MAV_CMD_NAV_RETURN_TO_LAUNCH.
    pub fn return_to_launch(&mut self) -> CommandResult {
        self.set_mode(FlightMode::AutoRtl)
    }

    /// A SET_POSITION_TARGET_* message, already converted to ENU.
    pub fn offboard_setpoint(&mut self, setpoint: Setpoint, heading: Option<HeadingRad>) {
        self.offboard.receive(self.now_s, setpoint, heading);
    }

    /// The battery fails now ([`crate::Fault::BatteryFailure`]).
    pub fn fail_battery(&mut self) {
        self.battery_failed = true;
    }

    /// Switches mode and sets up its guidance, without any checks.
    fn enter(&mut self, mode: FlightMode) {
        self.mode = mode;
        let p = self.body.position;
        self.guidance = if self.on_ground && mode != FlightMode::Offboard {
            Guidance::Ground
        } else {
            match mode {
                FlightMode::Offboard => Guidance::Offboard,
                FlightMode::AutoRtl => {
                    let rtl = ReturnAltitude { above_home_m: self.params.rtl_return_alt_m, cone: false };
                    Guidance::RtlClimb { up: *rtl.range(p.up(), self.home.up()).end() }
                }
                FlightMode::AutoLand => Guidance::Descend { east: p.east(), north: p.north() },
                // Hold, and the modes `set_mode` refuses before getting here.
                _ => Guidance::Hold(stopping_point(p, self.body.velocity, &self.params)),
            }
        };
    }

    // ---- time ------------------------------------------------------------------------------

    /// Advances `dt` sim seconds: failsafes, motion, touchdown, mode completion, auto-disarm.
    pub fn step(&mut self, dt: f64) {
        self.now_s += dt;
        let now = self.now_s;
        if self.armed {
            self.battery_used_pct += 100.0 * dt / self.params.battery_endurance_s;
        }
        self.check_failsafes(now);

        if self.armed {
            match self.control() {
                Control::Auto(target) => self.body.step(&target, &self.params, dt),
                Control::Offboard(setpoint) => self.body.track(&setpoint, &self.params, dt),
            }
            self.turn(dt);
        } else if !self.on_ground {
            self.body.fall(dt);
        }

        let was_on_ground = self.on_ground;
        self.on_ground = self.body.position.up() <= GROUND_CONTACT_M && self.body.velocity.up() <= 0.0;
        if !self.on_ground {
            self.flew_since_arming |= self.armed;
            self.touchdown_at_s = None;
        } else if !was_on_ground {
            self.touchdown_at_s = Some(now);
            // Offboard keeps following setpoints (it may take off again); the rest stay down.
            if self.guidance != Guidance::Offboard {
                self.guidance = Guidance::Ground;
            }
            self.battery_failsafe = false;
        }

        self.complete_guidance_phase();
        self.auto_disarm(now);
    }

    fn check_failsafes(&mut self, now: f64) {
        if !self.armed {
            return;
        }
        if self.mode == FlightMode::Offboard && self.offboard.age(now) > self.params.offboard_loss_timeout_s {
            tracing::warn!("offboard setpoints lost: failsafe");
            self.enter(FlightMode::AutoLoiter);
            self.offboard_failsafe_since_s = Some(now);
        }
        // The hold (if any) ends in the action (Hold: it goes on holding); a client's mode
        // change clears the failsafe.
        let action = self.params.offboard_loss_action;
        if let Some(since) = self.offboard_failsafe_since_s {
            if action != OffboardLossAction::Hold
                && self.mode == FlightMode::AutoLoiter
                && now - since >= self.params.failsafe_hold_s
            {
                tracing::warn!("offboard loss failsafe: {action:?}");
                self.enter(action.mode());
                self.offboard_failsafe_since_s = None;
            }
        }
        if !self.on_ground && !self.battery_failsafe && self.battery_critical() {
            tracing::warn!("battery critical: failsafe to AUTO.LAND");
            self.offboard_failsafe_since_s = None;
            self.enter(FlightMode::AutoLand);
            self.battery_failsafe = true;
        }
    }

    /// What the position controller does now: an auto mode's target, or the offboard setpoint.
    fn control(&mut self) -> Control {
        let p = self.body.position;
        let auto = Control::Auto;
        match self.guidance {
            Guidance::Ground => auto(MotionTarget::position(p.with_up(0.0))),
            Guidance::Hold(at) => auto(MotionTarget::position(at)),
            Guidance::Takeoff { east, north, up } => auto(MotionTarget::position(Enu::new(east, north, up))),
            Guidance::RtlClimb { up } => auto(MotionTarget {
                horizontal: Horizontal::Velocity { east: 0.0, north: 0.0 },
                vertical: Vertical::Position(up),
            }),
            Guidance::RtlReturn { up } => auto(MotionTarget::position(self.home.with_up(up))),
            Guidance::Descend { east, north } => auto(MotionTarget {
                horizontal: Horizontal::Position { east, north },
                vertical: Vertical::Velocity(-self.params.land_speed_mps),
            }),
            Guidance::Offboard => match self.offboard.latest {
                Some((setpoint, heading)) => {
                    if heading.is_some() {
                        self.target_heading = heading;
                    }
                    Control::Offboard(setpoint)
                }
                None => Control::Offboard(Setpoint::position(p)),
            },
        }
    }

    /// Turns towards the target heading at MPC_YAWRAUTO_MAX.
    fn turn(&mut self, dt: f64) {
        let Some(target) = self.target_heading else {
            return;
        };
        let diff = (target - self.heading + PI).rem_euclid(TAU) - PI;
        let max = self.params.max_yaw_rate_dps.to_radians() * dt;
        self.heading = (self.heading + diff.clamp(-max, max)).rem_euclid(TAU);
    }

    fn complete_guidance_phase(&mut self) {
        let p = self.body.position;
        match self.guidance {
            Guidance::Takeoff { up, .. } if (p.up() - up).abs() < ALTITUDE_REACHED_M && !self.on_ground => {
                self.enter(FlightMode::AutoLoiter);
            }
            Guidance::RtlClimb { up } if p.up() >= up - ALTITUDE_REACHED_M => {
                self.guidance = Guidance::RtlReturn { up };
            }
            Guidance::RtlReturn { .. }
                if (p - self.home).horizontal_norm() < HOME_REACHED_M
                    && self.body.velocity.horizontal_norm() < HOME_REACHED_SPEED_MPS =>
            {
                self.guidance = Guidance::Descend { east: self.home.east(), north: self.home.north() };
            }
            _ => {}
        }
    }

    fn auto_disarm(&mut self, now: f64) {
        if !self.armed || !self.on_ground {
            return;
        }
        let preflight = !self.flew_since_arming && now - self.armed_at_s >= self.params.disarm_preflight_s;
        let landed =
            self.touchdown_at_s.is_some_and(|t| self.flew_since_arming && now - t >= self.params.disarm_land_s);
        if preflight || landed {
            tracing::info!(preflight, landed, "auto-disarm");
            self.disarm_now();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.02;

    fn vehicle() -> Vehicle {
        with_params(VehicleParams::default())
    }

    fn with_params(params: VehicleParams) -> Vehicle {
        Vehicle::new(params, Enu::new(3.0, -3.0, 0.0))
    }

    fn run(v: &mut Vehicle, seconds: f64) {
        for _ in 0..(seconds / DT).round() as usize {
            v.step(DT);
        }
    }

    /// Streams a position setpoint at `hz` for `seconds`.
    fn stream(v: &mut Vehicle, at: Enu, hz: f64, seconds: f64) {
        let every = (1.0 / hz / DT).round() as usize;
        for i in 0..(seconds / DT).round() as usize {
            if i % every == 0 {
                v.offboard_setpoint(Setpoint::position(at), None);
            }
            v.step(DT);
        }
    }

    fn airborne(alt: f64) -> Vehicle {
        airborne_with(VehicleParams::default(), alt)
    }

    fn airborne_with(params: VehicleParams, alt: f64) -> Vehicle {
        let mut v = with_params(params);
        assert_eq!(v.arm(false), CommandResult::Accepted);
        assert_eq!(v.takeoff(Some(alt)), CommandResult::Accepted);
        run(&mut v, 20.0);
        assert_eq!(v.mode(), FlightMode::AutoLoiter);
        v
    }

    #[test]
    fn takeoff_climbs_to_altitude_and_holds() {
        let mut v = vehicle();
        v.arm(false);
        v.takeoff(None);
        run(&mut v, 0.5);
        assert_eq!(v.landed_state(), LandedState::Takeoff);
        run(&mut v, 10.0);
        assert_eq!(v.mode(), FlightMode::AutoLoiter);
        assert_eq!(v.landed_state(), LandedState::InAir);
        assert!((v.position().up() - 2.5).abs() < 0.15, "{:?}", v.position());
        assert!((v.position() - v.home()).horizontal_norm() < 1e-6, "takeoff is vertical");
        run(&mut v, 30.0);
        assert!(v.armed(), "no auto-disarm in the air");
        assert!((v.position().up() - 2.5).abs() < 0.15);
    }

    #[test]
    fn takeoff_refused_when_disarmed_or_below_ground() {
        let mut v = vehicle();
        assert!(matches!(v.takeoff(None), CommandResult::Denied(_)));
        v.arm(false);
        assert!(matches!(v.takeoff(Some(-5.0)), CommandResult::Denied(_)));
    }

    #[test]
    fn takeoff_below_current_altitude_in_the_air_holds() {
        let mut v = airborne(10.0);
        assert_eq!(v.takeoff(Some(3.0)), CommandResult::Accepted);
        run(&mut v, 1.0);
        assert_eq!(v.mode(), FlightMode::AutoLoiter);
        assert!((v.position().up() - 10.0).abs() < 0.15);
    }

    #[test]
    fn offboard_can_land_and_take_off_again() {
        let mut v = airborne(5.0);
        let ground = v.home().horizontal();
        stream(&mut v, ground, 20.0, 1.0);
        assert_eq!(v.set_mode(FlightMode::Offboard), CommandResult::Accepted);
        let mut t = 0.0;
        while v.landed_state() != LandedState::OnGround {
            stream(&mut v, ground, 20.0, 0.05);
            t += 0.05;
            assert!(t < 10.0, "never touched down");
        }
        stream(&mut v, ground, 20.0, 1.0);
        assert!(v.armed(), "within COM_DISARM_LAND");
        let up = ground + Enu::new(0.0, 0.0, 4.0);
        stream(&mut v, up, 20.0, 5.0);
        assert!((v.position().up() - 4.0).abs() < 0.05, "{:?}", v.position());
    }

    #[test]
    fn preflight_auto_disarm_after_10_s() {
        let mut v = vehicle();
        v.arm(false);
        run(&mut v, 9.9);
        assert!(v.armed());
        run(&mut v, 0.2);
        assert!(!v.armed());
    }

    #[test]
    fn arming_refused_in_air_and_disarm_refused_unless_forced() {
        let mut v = airborne(10.0);
        assert!(matches!(v.disarm(false), CommandResult::Denied(_)));
        assert_eq!(v.arm(false), CommandResult::Accepted, "already armed");
        assert_eq!(v.disarm(true), CommandResult::Accepted);
        assert!(matches!(v.arm(false), CommandResult::Denied(_)), "not landed");
        run(&mut v, 5.0);
        assert_eq!(v.landed_state(), LandedState::OnGround, "falls when force-disarmed");
    }

    /// The strict rule: a 1 s stream before OFFBOARD.
    fn strict() -> VehicleParams {
        VehicleParams { offboard_stream_min_s: 1.0, ..VehicleParams::default() }
    }

    #[test]
    fn offboard_accepted_after_one_recent_setpoint_as_in_px4() {
        let mut v = airborne(10.0);
        let at = Enu::new(10.0, 10.0, 10.0);
        assert!(matches!(v.set_mode(FlightMode::Offboard), CommandResult::TemporarilyRejected(_)), "no setpoint yet");
        v.offboard_setpoint(Setpoint::position(at), None);
        run(&mut v, 1.02);
        assert!(
            matches!(v.set_mode(FlightMode::Offboard), CommandResult::TemporarilyRejected(_)),
            "the setpoint is older than COM_OF_LOSS_T"
        );
        v.offboard_setpoint(Setpoint::position(at), None);
        run(&mut v, 0.5);
        assert_eq!(v.set_mode(FlightMode::Offboard), CommandResult::Accepted);
        assert_eq!(v.mode(), FlightMode::Offboard);
    }

    #[test]
    fn offboard_refused_without_stream_and_too_short_or_slow_stream() {
        let mut v = airborne_with(strict(), 10.0);
        let at = Enu::new(10.0, 10.0, 10.0);
        assert!(matches!(v.set_mode(FlightMode::Offboard), CommandResult::TemporarilyRejected(_)));
        stream(&mut v, at, 20.0, 0.5);
        assert!(matches!(v.set_mode(FlightMode::Offboard), CommandResult::TemporarilyRejected(_)));
        let mut slow = airborne_with(strict(), 10.0);
        stream(&mut slow, at, 1.0, 3.0);
        assert!(
            matches!(slow.set_mode(FlightMode::Offboard), CommandResult::TemporarilyRejected(_)),
            "1 Hz is not > 2 Hz"
        );
    }

    #[test]
    fn offboard_accepted_after_1_s_of_stream_and_reaches_setpoint() {
        let mut v = airborne_with(strict(), 10.0);
        let at = Enu::new(20.0, -15.0, 12.0);
        stream(&mut v, at, 4.0, 1.0);
        assert_eq!(v.set_mode(FlightMode::Offboard), CommandResult::Accepted);
        stream(&mut v, at, 20.0, 15.0);
        assert_eq!(v.mode(), FlightMode::Offboard);
        assert!(v.position().distance(at) < 0.05, "{:?}", v.position());
    }

    #[test]
    fn offboard_loss_returns_after_com_of_loss_t_as_px4_does_without_rc() {
        let mut v = airborne(10.0);
        let at = Enu::new(10.0, 0.0, 10.0);
        stream(&mut v, at, 20.0, 1.5);
        assert_eq!(v.set_mode(FlightMode::Offboard), CommandResult::Accepted);
        stream(&mut v, at, 20.0, 5.0);
        run(&mut v, 0.9);
        assert_eq!(v.mode(), FlightMode::Offboard, "within COM_OF_LOSS_T");
        run(&mut v, 0.2);
        assert_eq!(v.mode(), FlightMode::AutoRtl, "no COM_FAIL_ACT_T hold");
        let mut waited = 0.0;
        while v.armed() {
            v.step(DT);
            waited += DT;
            assert!(waited < 120.0, "RTL never landed and disarmed");
        }
        assert!((v.position() - v.home()).horizontal_norm() < 0.6, "{:?}", v.position());
    }

    #[test]
    fn offboard_loss_holds_then_lands_then_disarms() {
        let mut v = airborne_with(
            VehicleParams {
                offboard_loss_action: OffboardLossAction::Land,
                failsafe_hold_s: 5.0,
                ..VehicleParams::default()
            },
            10.0,
        );
        let at = Enu::new(10.0, 0.0, 10.0);
        stream(&mut v, at, 20.0, 1.5);
        v.set_mode(FlightMode::Offboard);
        stream(&mut v, at, 20.0, 5.0);
        run(&mut v, 0.9);
        assert_eq!(v.mode(), FlightMode::Offboard, "within COM_OF_LOSS_T");
        run(&mut v, 0.2);
        assert_eq!(v.mode(), FlightMode::AutoLoiter);
        assert!(v.in_failsafe());
        run(&mut v, 4.8);
        assert_eq!(v.mode(), FlightMode::AutoLoiter);
        run(&mut v, 0.2);
        assert_eq!(v.mode(), FlightMode::AutoLand);
        run(&mut v, 1.0);
        assert_eq!(v.landed_state(), LandedState::Landing);
        let mut waited = 0.0;
        while v.landed_state() != LandedState::OnGround {
            v.step(DT);
            waited += DT;
            assert!(waited < 30.0, "never touched down");
        }
        run(&mut v, 1.9);
        assert!(v.armed(), "disarms COM_DISARM_LAND after touchdown, not before");
        run(&mut v, 0.2);
        assert!(!v.armed());
    }

    #[test]
    fn mode_change_during_failsafe_hold_cancels_landing() {
        let mut v = airborne_with(
            VehicleParams {
                offboard_loss_action: OffboardLossAction::Land,
                failsafe_hold_s: 5.0,
                ..VehicleParams::default()
            },
            10.0,
        );
        let here = v.position();
        stream(&mut v, here, 20.0, 1.5);
        v.set_mode(FlightMode::Offboard);
        run(&mut v, 2.0);
        assert_eq!(v.mode(), FlightMode::AutoLoiter);
        assert_eq!(v.set_mode(FlightMode::AutoRtl), CommandResult::Accepted);
        run(&mut v, 6.0);
        assert_eq!(v.mode(), FlightMode::AutoRtl);
        assert!(!v.in_failsafe());
    }

    #[test]
    fn land_descends_at_land_speed() {
        let mut v = airborne(10.0);
        v.land();
        run(&mut v, 3.0);
        assert!((v.velocity().up() + 0.7).abs() < 1e-6, "{:?}", v.velocity());
        run(&mut v, 20.0);
        assert_eq!(v.landed_state(), LandedState::OnGround);
    }

    #[test]
    fn rtl_climbs_returns_and_lands_home() {
        let mut v = airborne(10.0);
        let away = Enu::new(60.0, 40.0, 10.0);
        stream(&mut v, away, 20.0, 1.0);
        v.set_mode(FlightMode::Offboard);
        stream(&mut v, away, 20.0, 20.0);
        assert_eq!(v.return_to_launch(), CommandResult::Accepted);
        run(&mut v, 8.0);
        assert!(v.position().up() > 29.0, "climbs to RTL_RETURN_ALT first: {:?}", v.position());
        run(&mut v, 80.0);
        assert_eq!(v.landed_state(), LandedState::OnGround);
        assert!((v.position() - v.home()).horizontal_norm() < 0.5);
        run(&mut v, 2.5);
        assert!(!v.armed());
    }

    #[test]
    fn manual_and_mission_modes_refused() {
        let mut v = vehicle();
        assert!(matches!(v.set_mode(FlightMode::Posctl), CommandResult::Denied(_)));
        assert!(matches!(v.set_mode(FlightMode::AutoMission), CommandResult::Denied(_)));
    }

    #[test]
    fn battery_failure_lands_and_blocks_other_modes_and_arming() {
        let mut v = airborne(10.0);
        v.fail_battery();
        run(&mut v, 0.1);
        assert_eq!(v.mode(), FlightMode::AutoLand);
        assert_eq!(v.battery_remaining_pct(), 0.0);
        assert!(matches!(v.set_mode(FlightMode::AutoLoiter), CommandResult::Denied(_)));
        run(&mut v, 20.0);
        run(&mut v, 3.0);
        assert!(!v.armed());
        assert!(matches!(v.arm(false), CommandResult::Denied(_)));
    }

    #[test]
    fn battery_drains_with_armed_time() {
        let mut v = airborne(10.0);
        let before = v.battery_remaining_pct();
        run(&mut v, 60.0);
        let drained = before - v.battery_remaining_pct();
        assert!((drained - 5.0).abs() < 0.01, "60 s of 1200 s endurance: {drained}");
    }

    #[test]
    fn offboard_velocity_setpoint_is_clamped() {
        let mut v = airborne(10.0);
        for _ in 0..(1.5 / DT) as usize {
            v.offboard_setpoint(Setpoint::velocity(Enu::new(50.0, 0.0, 10.0)), Some(PI / 2.0));
            v.step(DT);
        }
        assert_eq!(v.set_mode(FlightMode::Offboard), CommandResult::Accepted);
        for _ in 0..(10.0 / DT) as usize {
            v.offboard_setpoint(Setpoint::velocity(Enu::new(50.0, 0.0, 10.0)), Some(PI / 2.0));
            v.step(DT);
        }
        assert!((v.velocity().east() - v.params().max_h_speed_mps).abs() < 1e-6, "{:?}", v.velocity());
        assert!((v.velocity().up() - v.params().max_up_speed_mps).abs() < 1e-6);
        assert!((v.heading() - PI / 2.0).abs() < 1e-6, "turned east");
    }
}
