//! One vehicle's MAVLink side: turns received messages into [`Vehicle`] commands and replies.
//!
//! Owns the message dispatch of a PX4 autopilot as far as the stub models it: COMMAND_LONG /
//! COMMAND_INT (answered with COMMAND_ACK to the sender, plus STATUSTEXT on refusals as PX4
//! does), SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT, the parameter protocol, TIMESYNC, and
//! the vehicle's telemetry streams. Synchronous and pure: `Autopilot::handle` returns the
//! replies, `Autopilot::due_telemetry` the streamed messages; the caller moves bytes.
//!
//! Messages addressed to another system, or to a component other than 0 (all) or 1
//! (autopilot), are ignored. Commands the stub does not know get MAV_RESULT_UNSUPPORTED.

use crate::params;
use crate::telemetry::{autopilot_version, home_position, Stream, StreamScheduler};
use crate::vehicle::{CommandResult, HeadingRad, Setpoint, Vehicle};
use mavlink::dialects::common::*;
use mavlink::{MavHeader, Message, MessageData};
use swarm_geo::{Enu, Geodetic, MapProjection};
use swarm_px4::{FlightMode, VehicleAddr, AUTOPILOT_COMPONENT_ID};

/// MAV_CMD_COMPONENT_ARM_DISARM param2 magic that forces (dis)arming.
const FORCE_ARM_MAGIC: f32 = 21196.0;

/// How often PX4's commander publishes vehicle_status when nothing changes, s.
const STATUS_PERIOD_S: f64 = 0.5;

/// A command's parameters, from COMMAND_LONG or COMMAND_INT.
struct Command {
    id: MavCmd,
    params: [f32; 4],
    /// Altitude (param7 / z) and whether it is relative to home instead of AMSL.
    altitude: f32,
    altitude_relative: bool,
}

pub(crate) struct Autopilot {
    vehicle: Vehicle,
    /// Its network and system id: it answers only what targets that id.
    addr: VehicleAddr,
    plane: MapProjection,
    streams: StreamScheduler,
    /// The stub's time acceleration, reported as SIM_SPEEDUP.
    speedup: f64,
    /// The mode the last CURRENT_MODE carried, and when it went.
    mode_sent: Option<(FlightMode, f64)>,
}

impl Autopilot {
    pub fn new(
        addr: VehicleAddr,
        vehicle: Vehicle,
        plane: MapProjection,
        streams: StreamScheduler,
        speedup: f64,
    ) -> Self {
        Self { vehicle, addr, plane, streams, speedup, mode_sent: None }
    }

    fn param_values(&self) -> params::Values<'_> {
        params::Values { vehicle: self.vehicle.params(), speedup: self.speedup }
    }

    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    pub fn vehicle_mut(&mut self) -> &mut Vehicle {
        &mut self.vehicle
    }

    pub fn addr(&self) -> VehicleAddr {
        self.addr
    }

    /// Streamed messages due now (call after each physics step).
    pub fn due_telemetry(&mut self) -> Vec<MavMessage> {
        let now = self.vehicle.now_s();
        let due = self.streams.due(now).into_iter().filter(|&s| s != Stream::CurrentMode || self.new_status(now));
        due.collect::<Vec<_>>().into_iter().map(|s| s.build(&self.vehicle, &self.plane)).collect()
    }

    /// Whether PX4 would have a new vehicle_status for CURRENT_MODE to send: commander
    /// publishes one when the mode changes and every [`STATUS_PERIOD_S`], and the stream sends
    /// only a new one (`_vehicle_status_sub.update`, src/modules/mavlink/streams/CURRENT_MODE.hpp).
    fn new_status(&mut self, now: f64) -> bool {
        let mode = self.vehicle.mode();
        let new = self.mode_sent.is_none_or(|(sent, at)| sent != mode || now - at >= STATUS_PERIOD_S - 1e-9);
        if new {
            self.mode_sent = Some((mode, now));
        }
        new
    }

    fn addressed_to_us(&self, msg: &MavMessage) -> bool {
        let system_ok = msg.target_system_id().is_none_or(|t| t == 0 || t == self.addr.system_id);
        let component_ok = msg.target_component_id().is_none_or(|c| c == 0 || c == AUTOPILOT_COMPONENT_ID);
        system_ok && component_ok
    }

    /// Handles one received message; returns the replies, in order.
    pub fn handle(&mut self, from: MavHeader, msg: &MavMessage) -> Vec<MavMessage> {
        if !self.addressed_to_us(msg) {
            return Vec::new();
        }
        match msg {
            MavMessage::COMMAND_LONG(c) => self.command(
                from,
                Command {
                    id: c.command,
                    params: [c.param1, c.param2, c.param3, c.param4],
                    altitude: c.param7,
                    altitude_relative: false,
                },
            ),
            // The *_INT frames are deprecated synonyms that clients still send.
            #[allow(deprecated)]
            MavMessage::COMMAND_INT(c) => self.command(
                from,
                Command {
                    id: c.command,
                    params: [c.param1, c.param2, c.param3, c.param4],
                    altitude: c.z,
                    altitude_relative: matches!(
                        c.frame,
                        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
                    ),
                },
            ),
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                self.local_setpoint(sp);
                Vec::new()
            }
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(sp) => {
                self.global_setpoint(sp);
                Vec::new()
            }
            MavMessage::PARAM_REQUEST_LIST(_) => params::list(self.param_values()),
            MavMessage::PARAM_REQUEST_READ(r) => {
                params::read(self.param_values(), r.param_id.to_str().unwrap_or(""), r.param_index)
                    .into_iter()
                    .collect()
            }
            MavMessage::PARAM_SET(s) => vec![params::set(self.vehicle.params_mut(), self.speedup, s)],
            // A request (tc1 == 0) is answered with our clock; answers to others are ignored.
            MavMessage::TIMESYNC(t) if t.tc1 == 0 => vec![MavMessage::TIMESYNC(TIMESYNC_DATA {
                tc1: (self.vehicle.now_s() * 1e9).round() as i64,
                ts1: t.ts1,
                target_system: sender_system(from),
                target_component: from.component_id,
            })],
            _ => Vec::new(),
        }
    }

    // REQUEST_AUTOPILOT_CAPABILITIES and GET_HOME_POSITION are deprecated in favour of
    // REQUEST_MESSAGE, but older clients (and PX4) still use them.
    #[allow(deprecated)]
    fn command(&mut self, from: MavHeader, cmd: Command) -> Vec<MavMessage> {
        let mut extra = Vec::new();
        let result = match cmd.id {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                let force = cmd.params[1] == FORCE_ARM_MAGIC;
                if cmd.params[0] > 0.5 { self.vehicle.arm(force) } else { self.vehicle.disarm(force) }.into()
            }
            MavCmd::MAV_CMD_DO_SET_MODE => self.set_mode(cmd.params),
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                let up = cmd.altitude.is_finite().then(|| {
                    if cmd.altitude_relative {
                        self.vehicle.home().up() + f64::from(cmd.altitude)
                    } else {
                        f64::from(cmd.altitude) - self.plane.origin().alt_m
                    }
                });
                self.vehicle.takeoff(up).into()
            }
            MavCmd::MAV_CMD_NAV_LAND => self.vehicle.land().into(),
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => self.vehicle.return_to_launch().into(),
            MavCmd::MAV_CMD_REQUEST_MESSAGE => match self.one_shot(cmd.params[0]) {
                Some(msg) => {
                    extra.push(msg);
                    Outcome::Accepted
                }
                None => Outcome::Unsupported,
            },
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                extra.push(autopilot_version(self.addr));
                Outcome::Accepted
            }
            MavCmd::MAV_CMD_GET_HOME_POSITION => {
                extra.push(home_position(&self.vehicle, &self.plane));
                Outcome::Accepted
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let id = cmd.params[0];
                let known =
                    id >= 0.0 && self.streams.set_interval(id as u32, f64::from(cmd.params[1]), self.vehicle.now_s());
                if known {
                    Outcome::Accepted
                } else {
                    Outcome::Unsupported
                }
            }
            other => {
                tracing::debug!(system_id = self.addr.system_id, command = ?other, "unsupported command");
                Outcome::Unsupported
            }
        };
        let mut replies = vec![MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: cmd.id,
            result: result.mav_result(),
            progress: 0,
            result_param2: 0,
            target_system: sender_system(from),
            target_component: from.component_id,
        })];
        tracing::debug!(system_id = self.addr.system_id, command = ?cmd.id, params = ?cmd.params, result = ?result.mav_result(), "command");
        if let Some(reason) = result.reason() {
            tracing::info!(system_id = self.addr.system_id, command = ?cmd.id, reason, "command refused");
            replies.push(MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                severity: MavSeverity::MAV_SEVERITY_WARNING,
                text: reason.into(),
                ..Default::default()
            }));
        }
        replies.extend(extra);
        replies
    }

    fn set_mode(&mut self, params: [f32; 4]) -> Outcome {
        let flags = MavModeFlag::from_bits_retain(params[0] as u8);
        if !flags.contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) {
            return Outcome::Refused(CommandResult::Denied("Mode change denied: only PX4 custom modes"));
        }
        let as_u8 = |x: f32| (x.is_finite() && (0.0..=255.0).contains(&x)).then(|| x.round() as u8);
        let mode = as_u8(params[1]).zip(as_u8(params[2])).map(|(main, sub)| FlightMode::from_main_sub(main, sub));
        match mode.filter(|m| Vehicle::MODES.contains(m)) {
            Some(mode) => self.vehicle.set_mode(mode).into(),
            None => Outcome::Refused(CommandResult::Denied("Mode change denied: unknown mode")),
        }
    }

    /// The message MAV_CMD_REQUEST_MESSAGE asks for, if the stub produces it.
    fn one_shot(&self, message_id: f32) -> Option<MavMessage> {
        if !message_id.is_finite() || message_id < 0.0 {
            return None;
        }
        let id = message_id as u32;
        if id == AUTOPILOT_VERSION_DATA::ID {
            return Some(autopilot_version(self.addr));
        }
        Stream::from_message_id(id).map(|s| s.build(&self.vehicle, &self.plane))
    }

    fn local_setpoint(&mut self, sp: &SET_POSITION_TARGET_LOCAL_NED_DATA) {
        if sp.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED {
            tracing::debug!(system_id = self.addr.system_id, frame = ?sp.coordinate_frame, "setpoint frame not supported, dropped");
            return;
        }
        // The local NED origin is the spawn point, which is also home.
        let origin = self.vehicle.home();
        let position = || {
            [sp.x, sp.y, sp.z]
                .iter()
                .all(|v| v.is_finite())
                .then(|| origin + Enu::from_ned(sp.x.into(), sp.y.into(), sp.z.into()))
        };
        self.apply_setpoint(sp.type_mask, position, [sp.vx, sp.vy, sp.vz], [sp.afx, sp.afy, sp.afz], sp.yaw);
    }

    // MAV_FRAME_*_INT are deprecated synonyms of the plain frames that clients still send.
    #[allow(deprecated)]
    fn global_setpoint(&mut self, sp: &SET_POSITION_TARGET_GLOBAL_INT_DATA) {
        let home_alt_amsl = self.plane.origin().alt_m + self.vehicle.home().up();
        let alt_offset = match sp.coordinate_frame {
            MavFrame::MAV_FRAME_GLOBAL | MavFrame::MAV_FRAME_GLOBAL_INT => 0.0,
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => home_alt_amsl,
            other => {
                tracing::debug!(system_id = self.addr.system_id, frame = ?other, "setpoint frame not supported, dropped");
                return;
            }
        };
        let plane = self.plane;
        let position = || {
            sp.alt.is_finite().then(|| {
                plane.to_enu(Geodetic::new(
                    f64::from(sp.lat_int) * 1e-7,
                    f64::from(sp.lon_int) * 1e-7,
                    f64::from(sp.alt) + alt_offset,
                ))
            })
        };
        self.apply_setpoint(sp.type_mask, position, [sp.vx, sp.vy, sp.vz], [sp.afx, sp.afy, sp.afz], sp.yaw);
    }

    /// Interprets the type mask the way PX4's mavlink receiver does for the cases the stub
    /// models (`handle_message_set_position_target_*` in src/modules/mavlink/mavlink_receiver.cpp):
    /// a full position setpoint (x, y, z used), else a full velocity setpoint; each velocity
    /// and acceleration axis not ignored is feed-forward (acceleration unless FORCE_SET, which
    /// the stub does not model); yaw when not ignored. Anything else (acceleration/force only,
    /// partial position or velocity) and non-finite values are dropped, and then do not count
    /// towards the offboard stream.
    fn apply_setpoint(
        &mut self,
        mask: PositionTargetTypemask,
        position: impl FnOnce() -> Option<Enu>,
        velocity_ned: [f32; 3],
        acceleration_ned: [f32; 3],
        yaw: f32,
    ) {
        use PositionTargetTypemask as M;
        let position_ignored = M::POSITION_TARGET_TYPEMASK_X_IGNORE
            | M::POSITION_TARGET_TYPEMASK_Y_IGNORE
            | M::POSITION_TARGET_TYPEMASK_Z_IGNORE;
        let velocity_ignored = M::POSITION_TARGET_TYPEMASK_VX_IGNORE
            | M::POSITION_TARGET_TYPEMASK_VY_IGNORE
            | M::POSITION_TARGET_TYPEMASK_VZ_IGNORE;
        // An ignored axis adds nothing (PX4 sets it NaN); a used one must be finite.
        let axes = |values: [f32; 3], ignore: [M; 3]| -> Option<Enu> {
            let used = |i: usize| {
                if mask.contains(ignore[i]) {
                    Some(0.0)
                } else {
                    values[i].is_finite().then_some(f64::from(values[i]))
                }
            };
            Some(Enu::from_ned(used(0)?, used(1)?, used(2)?))
        };
        let velocity = axes(
            velocity_ned,
            [
                M::POSITION_TARGET_TYPEMASK_VX_IGNORE,
                M::POSITION_TARGET_TYPEMASK_VY_IGNORE,
                M::POSITION_TARGET_TYPEMASK_VZ_IGNORE,
            ],
        );
        let acceleration = if mask.contains(M::POSITION_TARGET_TYPEMASK_FORCE_SET) {
            Some(Enu::ZERO)
        } else {
            axes(
                acceleration_ned,
                [
                    M::POSITION_TARGET_TYPEMASK_AX_IGNORE,
                    M::POSITION_TARGET_TYPEMASK_AY_IGNORE,
                    M::POSITION_TARGET_TYPEMASK_AZ_IGNORE,
                ],
            )
        };
        let setpoint = match (velocity, acceleration) {
            (Some(velocity), Some(acceleration)) if !mask.intersects(position_ignored) => {
                position().map(|at| Setpoint { position: Some(at), velocity, acceleration })
            }
            (Some(velocity), Some(acceleration)) if !mask.intersects(velocity_ignored) => {
                Some(Setpoint { position: None, velocity, acceleration })
            }
            _ => None,
        };
        let Some(setpoint) = setpoint else {
            tracing::debug!(
                system_id = self.addr.system_id,
                ?mask,
                "setpoint type not supported or not finite, dropped"
            );
            return;
        };
        let heading: Option<HeadingRad> = (!mask.contains(M::POSITION_TARGET_TYPEMASK_YAW_IGNORE) && yaw.is_finite())
            .then(|| f64::from(yaw).rem_euclid(std::f64::consts::TAU));
        self.vehicle.offboard_setpoint(setpoint, heading);
    }
}

/// The sender's system id as a u8 (MAVLink 2's 32-bit ids above 255 cannot be addressed).
fn sender_system(from: MavHeader) -> u8 {
    u8::try_from(from.system_id).unwrap_or(0)
}

/// A command's outcome, including the protocol-level "unknown command".
enum Outcome {
    Accepted,
    Refused(CommandResult),
    Unsupported,
}

impl From<CommandResult> for Outcome {
    fn from(r: CommandResult) -> Self {
        match r {
            CommandResult::Accepted => Outcome::Accepted,
            refused => Outcome::Refused(refused),
        }
    }
}

impl Outcome {
    fn mav_result(&self) -> MavResult {
        match self {
            Outcome::Accepted => MavResult::MAV_RESULT_ACCEPTED,
            Outcome::Refused(CommandResult::TemporarilyRejected(_)) => MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
            Outcome::Refused(_) => MavResult::MAV_RESULT_DENIED,
            Outcome::Unsupported => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }

    fn reason(&self) -> Option<&'static str> {
        match self {
            Outcome::Refused(CommandResult::TemporarilyRejected(r) | CommandResult::Denied(r)) => Some(r),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{TelemetryRates, VehicleParams};

    const GCS: MavHeader = MavHeader { system_id: 245, component_id: 190, sequence: 0 };
    const DT: f64 = 0.02;

    fn autopilot() -> Autopilot {
        let plane = MapProjection::new(Geodetic::PX4_SITL_HOME);
        let vehicle = Vehicle::new(VehicleParams::default(), Enu::new(3.0, 0.0, 0.0));
        Autopilot::new(
            VehicleAddr { network: Default::default(), system_id: 1 },
            vehicle,
            plane,
            StreamScheduler::new(&TelemetryRates::default(), 0.0),
            1.0,
        )
    }

    fn long(target_system: u8, target_component: u8, command: MavCmd, p: [f32; 7]) -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command,
            target_system,
            target_component,
            confirmation: 0,
        })
    }

    fn ack(replies: &[MavMessage]) -> &COMMAND_ACK_DATA {
        match replies.first() {
            Some(MavMessage::COMMAND_ACK(a)) => a,
            other => panic!("expected COMMAND_ACK first, got {other:?}"),
        }
    }

    fn run(ap: &mut Autopilot, seconds: f64) {
        for _ in 0..(seconds / DT).round() as usize {
            ap.vehicle_mut().step(DT);
        }
    }

    #[test]
    fn ignores_messages_for_other_systems_and_components() {
        let mut ap = autopilot();
        let arm = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert!(ap.handle(GCS, &long(2, 1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm)).is_empty());
        assert!(ap.handle(GCS, &long(1, 100, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm)).is_empty());
        assert!(!ap.vehicle().armed());
        let replies = ap.handle(GCS, &long(0, 0, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm));
        let a = ack(&replies);
        assert_eq!((a.result, a.target_system, a.target_component), (MavResult::MAV_RESULT_ACCEPTED, 245, 190));
        assert!(ap.vehicle().armed());
    }

    #[test]
    fn refusals_come_with_a_statustext_and_unknown_commands_are_unsupported() {
        let mut ap = autopilot();
        let replies = ap.handle(GCS, &long(1, 1, MavCmd::MAV_CMD_DO_SET_MODE, [0.0, 4.0, 3.0, 0.0, 0.0, 0.0, 0.0]));
        assert_eq!(ack(&replies).result, MavResult::MAV_RESULT_DENIED, "no CUSTOM_MODE_ENABLED flag");
        assert!(matches!(&replies[1], MavMessage::STATUSTEXT(t) if t.severity == MavSeverity::MAV_SEVERITY_WARNING));
        let replies = ap.handle(GCS, &long(1, 1, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert_eq!(ack(&replies).result, MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
        let replies = ap.handle(GCS, &long(1, 1, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert_eq!(ack(&replies).result, MavResult::MAV_RESULT_DENIED, "ALTCTL is not modelled");
        let replies = ap.handle(GCS, &long(1, 1, MavCmd::MAV_CMD_DO_SET_SERVO, [0.0; 7]));
        assert_eq!((ack(&replies).result, replies.len()), (MavResult::MAV_RESULT_UNSUPPORTED, 1));
        let replies =
            ap.handle(GCS, &long(1, 1, MavCmd::MAV_CMD_REQUEST_MESSAGE, [9999.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert_eq!(ack(&replies).result, MavResult::MAV_RESULT_UNSUPPORTED);
    }

    #[test]
    fn request_message_and_message_interval() {
        let mut ap = autopilot();
        let replies =
            ap.handle(GCS, &long(1, 1, MavCmd::MAV_CMD_REQUEST_MESSAGE, [242.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert_eq!(ack(&replies).result, MavResult::MAV_RESULT_ACCEPTED);
        assert!(matches!(replies[1], MavMessage::HOME_POSITION(_)));
        let interval =
            |id: u32| long(1, 1, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [id as f32, 100_000.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let replies = ap.handle(GCS, &interval(HEARTBEAT_DATA::ID));
        assert_eq!(ack(&replies).result, MavResult::MAV_RESULT_UNSUPPORTED, "PX4 keeps HEARTBEAT at 1 Hz");
        let replies = ap.handle(GCS, &interval(CURRENT_MODE_DATA::ID));
        assert_eq!(ack(&replies).result, MavResult::MAV_RESULT_ACCEPTED);
        let (mut modes, mut heartbeats, idle) = (Vec::new(), 0, ap.vehicle().mode());
        // Steps at t = 0.02 .. 0.98, CURRENT_MODE due at 0.02 (set "now" at 0), then every 0.1 s.
        for step in 1..50 {
            if step == 36 {
                assert_eq!(ap.vehicle_mut().set_mode(FlightMode::AutoLand), CommandResult::Accepted);
            }
            ap.vehicle_mut().step(DT);
            for m in ap.due_telemetry() {
                if let MavMessage::CURRENT_MODE(c) = &m {
                    modes.push((
                        (ap.vehicle().now_s() * 100.0).round() as u32,
                        FlightMode::from_custom_mode(c.custom_mode),
                    ));
                }
                heartbeats += usize::from(matches!(m, MavMessage::HEARTBEAT(_)));
            }
        }
        let land = FlightMode::AutoLand;
        assert_eq!(modes, [(2, idle), (60, idle), (80, land)], "every 0.5 s, and when first due after a change");
        assert_eq!(heartbeats, 1, "HEARTBEAT at 1 Hz");
    }

    #[test]
    fn command_int_takeoff_with_relative_altitude() {
        let mut ap = autopilot();
        ap.handle(GCS, &long(1, 1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        let takeoff = MavMessage::COMMAND_INT(COMMAND_INT_DATA {
            command: MavCmd::MAV_CMD_NAV_TAKEOFF,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            z: 7.0,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        });
        assert_eq!(ack(&ap.handle(GCS, &takeoff)).result, MavResult::MAV_RESULT_ACCEPTED);
        run(&mut ap, 10.0);
        assert!((ap.vehicle().position().up() - 7.0).abs() < 0.15, "{:?}", ap.vehicle().position());
    }

    #[test]
    fn global_int_setpoints_fly_to_the_geodetic_target() {
        let mut ap = autopilot();
        ap.handle(GCS, &long(1, 1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        ap.handle(GCS, &long(1, 1, MavCmd::MAV_CMD_NAV_TAKEOFF, [f32::NAN; 7]));
        run(&mut ap, 5.0);
        let target = Enu::new(-10.0, 20.0, 6.0);
        let geo = MapProjection::new(Geodetic::PX4_SITL_HOME).to_geodetic(target);
        let setpoint = MavMessage::SET_POSITION_TARGET_GLOBAL_INT(SET_POSITION_TARGET_GLOBAL_INT_DATA {
            lat_int: (geo.lat_deg * 1e7).round() as i32,
            lon_int: (geo.lon_deg * 1e7).round() as i32,
            alt: 6.0,
            type_mask: PositionTargetTypemask::from_bits_retain(0x0DF8),
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            ..Default::default()
        });
        let offboard = long(1, 1, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        for i in 0..1000 {
            if i % 5 == 0 {
                assert!(ap.handle(GCS, &setpoint).is_empty(), "setpoints are not acknowledged");
            }
            if i == 60 {
                assert_eq!(ack(&ap.handle(GCS, &offboard)).result, MavResult::MAV_RESULT_ACCEPTED);
            }
            ap.vehicle_mut().step(DT);
        }
        assert!(ap.vehicle().position().distance(target) < 0.05, "{:?}", ap.vehicle().position());
    }

    /// Streams a target moving north at 4 m/s in LOCAL_NED with `type_mask` (the velocity
    /// fields always carry the target's velocity) for 20 s; how far behind the vehicle ends.
    fn lag_with_mask(type_mask: u16) -> f64 {
        let mut ap = autopilot();
        ap.handle(GCS, &long(1, 1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        ap.handle(GCS, &long(1, 1, MavCmd::MAV_CMD_NAV_TAKEOFF, [f32::NAN; 7]));
        run(&mut ap, 5.0);
        let setpoint = |t: f64| {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
                x: (4.0 * t) as f32,
                z: -2.5,
                vx: 4.0,
                type_mask: PositionTargetTypemask::from_bits_retain(type_mask),
                target_system: 1,
                target_component: 1,
                coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
                ..Default::default()
            })
        };
        ap.handle(GCS, &setpoint(0.0));
        let offboard = long(1, 1, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(ack(&ap.handle(GCS, &offboard)).result, MavResult::MAV_RESULT_ACCEPTED);
        for i in 0..1000 {
            ap.handle(GCS, &setpoint(f64::from(i) * DT));
            ap.vehicle_mut().step(DT);
        }
        80.0 - (ap.vehicle().position() - ap.vehicle().home()).north()
    }

    #[test]
    fn velocity_feed_forward_is_used_unless_the_type_mask_ignores_it() {
        let position_only = lag_with_mask(0x0DF8);
        assert!((position_only - 4.0 / 0.95).abs() < 0.1, "PX4's P loop trails by v/MPC_XY_P: {position_only}");
        let with_velocity = lag_with_mask(0x0DC0);
        assert!(with_velocity.abs() < 0.1, "feed-forward tracks: {with_velocity}");
    }

    #[test]
    fn answers_timesync_requests_and_parameter_reads() {
        let mut ap = autopilot();
        run(&mut ap, 1.0);
        let request = MavMessage::TIMESYNC(TIMESYNC_DATA { tc1: 0, ts1: 42, ..Default::default() });
        match ap.handle(GCS, &request).as_slice() {
            [MavMessage::TIMESYNC(t)] => {
                assert_eq!((t.tc1, t.ts1, t.target_system), (1_000_000_000, 42, 245))
            }
            other => panic!("{other:?}"),
        }
        let reply = MavMessage::TIMESYNC(TIMESYNC_DATA { tc1: 5, ts1: 42, ..Default::default() });
        assert!(ap.handle(GCS, &reply).is_empty());
        let list = MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA { target_system: 1, target_component: 1 });
        let values = ap.handle(GCS, &list);
        assert!(!values.is_empty() && values.iter().all(|m| matches!(m, MavMessage::PARAM_VALUE(_))));
    }
}
