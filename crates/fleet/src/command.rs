//! The MAVLink command protocol: COMMAND_LONG, its COMMAND_ACK, retries, and confirmation of
//! the effect in telemetry.
//!
//! Owns [`Command`], the commands the fleet sends (HOME_POSITION's request, arming and
//! disarming, OFFBOARD, NAV_LAND, RTL) and [`run`]. Over UDP the command or its ACK may be
//! lost, so a command without an ACK is resent (`confirmation` counts the retransmissions, as
//! the protocol asks).
//! An ACK is not the effect: PX4 may accept a mode change and then leave the mode, and an ACK
//! can be lost while the effect happened. So a command is done only when its `done` check on
//! the vehicle's telemetry holds (e.g. the HEARTBEAT shows the mode), and is resent until then
//! or the deadline. TEMPORARILY_REJECTED is retried after a pause (e.g. OFFBOARD before PX4 has
//! seen the setpoint stream); DENIED, FAILED, UNSUPPORTED and CANCELLED are final, and
//! reported with the command's name. IN_PROGRESS is not a result: the command is not resent and
//! its final ACK is awaited until the deadline. Only ACKs addressed to our system and component
//! and naming the command sent count (the link's identity; another ground station's ACKs are
//! not ours). One command at a time per vehicle, as the protocol requires.

use super::error::FleetError;
use super::shared::Shared;
use super::vehicle::Telemetry;
use mavlink::dialects::common::{
    MavCmd, MavMessage, MavModeFlag, MavResult, COMMAND_ACK_DATA, COMMAND_LONG_DATA, HOME_POSITION_DATA,
};
use mavlink::MessageData;
use swarm_px4::mode::main_mode;
use swarm_px4::{lock, AUTOPILOT_COMPONENT_ID};
use tokio::sync::broadcast::{self, error::RecvError};

/// How long to wait for a COMMAND_ACK before resending (mission seconds).
const ACK_TIMEOUT_S: f64 = 1.0;
/// After an ACCEPTED, how long the effect may take to show: PX4 sends HEARTBEAT at 1 Hz, so
/// this covers two of them, one of which may be lost (mission seconds).
const CONFIRM_TIMEOUT_S: f64 = 2.5;
/// Pause after TEMPORARILY_REJECTED (mission seconds).
const RETRY_DELAY_S: f64 = 0.5;
/// Deadline of one command of the flight procedures, including its retries (mission seconds).
pub(super) const COMMAND_TIMEOUT_S: f64 = 20.0;

/// A COMMAND_LONG to send, with a name for logs and errors.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Command {
    pub what: &'static str,
    pub id: MavCmd,
    pub params: [f32; 7],
}

/// HOME_POSITION, once (at connect, and before a flight home that lacks it).
pub(super) const REQUEST_HOME: Command = Command {
    what: "request of HOME_POSITION",
    id: MavCmd::MAV_CMD_REQUEST_MESSAGE,
    params: [HOME_POSITION_DATA::ID as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
};

pub(super) fn arm_command(arm: bool) -> Command {
    Command {
        what: if arm { "arming" } else { "disarming" },
        id: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        params: [if arm { 1.0 } else { 0.0 }, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    }
}

pub(super) const OFFBOARD: Command = Command {
    what: "switch to OFFBOARD",
    id: MavCmd::MAV_CMD_DO_SET_MODE,
    params: [
        MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32,
        main_mode::OFFBOARD as f32,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
};

/// NaN: keep the heading, land where the vehicle is.
pub(super) const LAND: Command = Command {
    what: "NAV_LAND",
    id: MavCmd::MAV_CMD_NAV_LAND,
    params: [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, f32::NAN],
};

pub(super) const RTL: Command = Command { what: "RTL", id: MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, params: [0.0; 7] };

enum Reply {
    Done,
    Ack(MavResult),
    NoAck,
}

/// Sends `command` to `vehicle` until `done(telemetry)` holds (retrying as the module docs
/// say); fails on a final refusal or after `timeout_s` mission seconds.
pub(crate) async fn run(
    shared: &Shared,
    vehicle: usize,
    command: Command,
    done: impl Fn(&Telemetry) -> bool,
    timeout_s: f64,
) -> Result<(), FleetError> {
    let slot = &shared.vehicles[vehicle];
    let addr = shared.addr(vehicle);
    let _one_at_a_time = slot.command_lock.lock().await;
    let clock = shared.clock;
    let deadline = clock.now_s() + timeout_s;
    let is_done = || done(&lock(&slot.telemetry));
    let mut confirmation: u8 = 0;
    loop {
        if is_done() {
            return Ok(());
        }
        let left = deadline - clock.now_s();
        if left <= 0.0 {
            return Err(FleetError::Timeout { vehicle, addr, what: command.what, timeout_s });
        }
        // Subscribe before sending so that a fast ACK cannot be missed.
        let mut acks = shared.acks.subscribe();
        shared.link.send(vehicle, &command_long(addr.system_id, command, confirmation));
        confirmation = confirmation.saturating_add(1);
        let pause =
            match wait_ack(shared, (vehicle, command), &mut acks, &is_done, ACK_TIMEOUT_S.min(left), deadline).await {
                Reply::Done => return Ok(()),
                Reply::Ack(MavResult::MAV_RESULT_ACCEPTED) => {
                    if shared.wait_until(CONFIRM_TIMEOUT_S.min(left), is_done).await {
                        return Ok(());
                    }
                    tracing::warn!(
                        vehicle,
                        %addr,
                        "{}: accepted but not shown in telemetry; resending",
                        command.what
                    );
                    0.0
                }
                Reply::Ack(MavResult::MAV_RESULT_TEMPORARILY_REJECTED) => {
                    tracing::warn!(vehicle, %addr, "{}: temporarily rejected; retrying", command.what);
                    RETRY_DELAY_S
                }
                Reply::Ack(result) => return Err(FleetError::Rejected { vehicle, addr, what: command.what, result }),
                Reply::NoAck => {
                    tracing::warn!(vehicle, %addr, "{}: no ACK; resending", command.what);
                    0.0
                }
            };
        if pause > 0.0 && shared.wait_until(pause.min(left), is_done).await {
            return Ok(());
        }
    }
}

/// Waits up to `timeout_s` for this command's final ACK from `vehicle`, or for `is_done`; after
/// an IN_PROGRESS, up to `deadline_s` (mission time).
async fn wait_ack(
    shared: &Shared,
    (vehicle, command): (usize, Command),
    acks: &mut broadcast::Receiver<(usize, COMMAND_ACK_DATA)>,
    is_done: &impl Fn() -> bool,
    timeout_s: f64,
    deadline_s: f64,
) -> Reply {
    let mut until = shared.clock.now_s() + timeout_s;
    loop {
        let notified = shared.notify.notified();
        tokio::pin!(notified);
        notified.as_mut().enable();
        if is_done() {
            return Reply::Done;
        }
        let left = until - shared.clock.now_s();
        if left <= 0.0 {
            return Reply::NoAck;
        }
        tokio::select! {
            r = acks.recv() => match r {
                Ok((v, ack)) if v == vehicle && ack.command == command.id => {
                    if ack.result != MavResult::MAV_RESULT_IN_PROGRESS {
                        return Reply::Ack(ack.result);
                    }
                    tracing::debug!(vehicle, addr = %shared.addr(vehicle), progress = ack.progress, "{}: in progress", command.what);
                    until = deadline_s;
                }
                Ok(_) | Err(RecvError::Lagged(_)) => {}
                Err(RecvError::Closed) => return Reply::NoAck,
            },
            _ = &mut notified => {}
            _ = shared.clock.sleep(left) => return Reply::NoAck,
        }
    }
}

fn command_long(target_system: u8, command: Command, confirmation: u8) -> MavMessage {
    let [param1, param2, param3, param4, param5, param6, param7] = command.params;
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1,
        param2,
        param3,
        param4,
        param5,
        param6,
        param7,
        command: command.id,
        target_system,
        target_component: AUTOPILOT_COMPONENT_ID,
        confirmation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_long_addresses_the_autopilot_and_counts_retransmissions() {
        let cmd = Command {
            what: "arm",
            id: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            params: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        };
        let MavMessage::COMMAND_LONG(c) = command_long(4, cmd, 2) else { unreachable!() };
        assert_eq!((c.target_system, c.target_component, c.confirmation), (4, 1, 2));
        assert_eq!((c.command, c.param1), (MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0));
    }

    #[test]
    fn request_home_names_home_position() {
        assert_eq!(REQUEST_HOME.params[0], 242.0);
    }

    #[test]
    fn offboard_command_is_px4_custom_mode_6() {
        assert_eq!(OFFBOARD.params[..3], [1.0, 6.0, 0.0]);
    }
}
