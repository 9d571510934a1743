//! A minimal ground station over real loopback UDP, written against rust-mavlink only, so
//! the tests check the bytes on the wire rather than the stub's own types.

#![allow(dead_code)] // each test binary uses a different subset

use mavlink::dialects::common::*;
use mavlink::error::MessageReadError;
use mavlink::{MavHeader, MavlinkReader, MavlinkVersion};
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use tokio::net::UdpSocket;
use tokio::time::Instant;

pub const GCS_SYSTEM_ID: u8 = 245;
pub const GCS_COMPONENT_ID: u8 = 190;

pub fn addr(port: u16) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], port))
}

pub fn encode(msg: &MavMessage, sequence: u8) -> Vec<u8> {
    let header = MavHeader { system_id: GCS_SYSTEM_ID.into(), component_id: GCS_COMPONENT_ID, sequence };
    let mut buf = Vec::new();
    mavlink::write_versioned_msg(&mut buf, MavlinkVersion::V2, header, msg).unwrap();
    buf
}

/// A ground-station socket: receives what the stub sends to `local`, sends to `stub`.
pub struct Gcs {
    pub socket: Arc<UdpSocket>,
    pub stub: SocketAddr,
    seq: u8,
    pending: std::collections::VecDeque<(MavHeader, MavMessage)>,
}

impl Gcs {
    /// A ground station on an ephemeral port that speaks first, as a `udpout://` client does:
    /// it sends HEARTBEATs to the stub's socket `stub` until the first frame comes back (the
    /// stub, bound without a remote, replies to whoever it hears from). Kept in `pending`.
    pub async fn connect(stub: SocketAddr) -> Gcs {
        let socket = UdpSocket::bind(addr(0)).await.unwrap();
        let mut gcs = Gcs { socket: Arc::new(socket), stub, seq: 0, pending: Default::default() };
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            gcs.send(&gcs_heartbeat()).await;
            if let Some(frame) = gcs.recv(Duration::from_millis(200)).await {
                gcs.pending.push_front(frame);
                return gcs;
            }
            assert!(Instant::now() < deadline, "the stub at {stub} never answered");
        }
    }

    pub async fn send(&mut self, msg: &MavMessage) {
        self.seq = self.seq.wrapping_add(1);
        self.socket.send_to(&encode(msg, self.seq), self.stub).await.unwrap();
    }

    /// Next frame, or `None` after `timeout` (the runtime's time).
    pub async fn recv(&mut self, timeout: Duration) -> Option<(MavHeader, MavMessage)> {
        let deadline = Instant::now() + timeout;
        let mut buf = vec![0u8; 65_536];
        while self.pending.is_empty() {
            let (len, _) = tokio::time::timeout_at(deadline, self.socket.recv_from(&mut buf)).await.ok()?.unwrap();
            let mut reader = MavlinkReader::new(&buf[..len]);
            loop {
                match reader.read_any_message::<MavMessage>() {
                    Ok(frame) => self.pending.push_back(frame),
                    Err(MessageReadError::Io(_)) => break,
                    Err(e) => panic!("stub sent a malformed frame: {e}"),
                }
            }
        }
        self.pending.pop_front()
    }

    /// Waits (`timeout`, the runtime's time) for the first frame for which `f` returns `Some`.
    pub async fn wait_for<T>(
        &mut self,
        timeout: Duration,
        what: &str,
        mut f: impl FnMut(&MavHeader, &MavMessage) -> Option<T>,
    ) -> T {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let Some((h, m)) = self.recv(left).await else { panic!("timed out waiting for {what}") };
            if let Some(t) = f(&h, &m) {
                return t;
            }
        }
    }

    /// Sends a COMMAND_LONG and returns the result of its COMMAND_ACK.
    pub async fn command(&mut self, target: u8, command: MavCmd, params: [f32; 7], timeout: Duration) -> MavResult {
        self.send(&command_long(target, command, params)).await;
        self.wait_for(timeout, &format!("ACK of {command:?}"), |h, m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == command && h.system_id == u32::from(target) => {
                assert_eq!(a.target_system, GCS_SYSTEM_ID, "ACK goes to the sender");
                assert_eq!(a.target_component, GCS_COMPONENT_ID);
                Some(a.result)
            }
            _ => None,
        })
        .await
    }
}

/// The HEARTBEAT of a ground station.
pub fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        mavlink_version: 3,
        ..Default::default()
    })
}

pub fn command_long(target: u8, command: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system: target,
        target_component: 1,
        confirmation: 0,
    })
}

/// A LOCAL_NED position setpoint with yaw, as MAVSDK's PositionNedYaw sends it.
pub fn position_setpoint(target: u8, north: f32, east: f32, down: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        x: north,
        y: east,
        z: down,
        type_mask: PositionTargetTypemask::from_bits_retain(0x09F8),
        target_system: target,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

/// MAV_CMD_DO_SET_MODE parameters for a PX4 custom mode.
pub fn set_mode_params(main: u8, sub: u8) -> [f32; 7] {
    [1.0, f32::from(main), f32::from(sub), 0.0, 0.0, 0.0, 0.0]
}

/// Arm (1) / disarm (0) parameters.
pub fn arm_params(arm: bool) -> [f32; 7] {
    [if arm { 1.0 } else { 0.0 }, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
}

/// MAV_CMD_NAV_TAKEOFF with every parameter NaN ("use the defaults"), as MAVSDK sends it.
pub const TAKEOFF_DEFAULTS: [f32; 7] = [f32::NAN; 7];
