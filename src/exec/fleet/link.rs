//! The radio: UDP sockets, MAVLink 2 framing, and routing by system id.
//!
//! Owns the bound sockets (one per [`Endpoint`]), encoding what the executor sends (MAVLink 2,
//! as system 255 component 190, a ground station's identity), decoding what arrives (MAVLink 1
//! or 2; malformed frames are dropped and logged at debug), each vehicle's route, and the
//! per-vehicle message counters.
//!
//! Vehicles are keyed by system id, not by socket: one socket may carry many system ids (behind
//! mavlink-router, or with every PX4 instance sending to one port). A vehicle's route is the
//! socket and source address of the last frame its autopilot (component 1) sent, so replies
//! follow a vehicle that changes address, as PX4 itself does with its peers.

use super::error::FleetError;
use super::vehicle::system_id;
use super::Endpoint;
use mavlink::dialects::common::MavMessage;
use mavlink::error::MessageReadError;
use mavlink::{MavHeader, MavlinkReader, MavlinkVersion, Message};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};
use std::sync::Mutex;
use tokio::net::UdpSocket;

/// The executor's MAVLink identity: system 255 and MAV_COMP_ID_MISSIONPLANNER, like a GCS.
pub(crate) const OWN_SYSTEM_ID: u8 = 255;
pub(crate) const OWN_COMPONENT_ID: u8 = 190;
/// MAV_COMP_ID_AUTOPILOT1: the only component the fleet listens to and commands.
pub(crate) const AUTOPILOT_COMPONENT_ID: u8 = 1;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Route {
    socket: usize,
    addr: SocketAddr,
}

pub(crate) struct Link {
    sockets: Vec<UdpSocket>,
    /// The `UdpOut` endpoints' remotes: the HEARTBEAT goes there before anyone is heard.
    remotes: Vec<Route>,
    /// Per vehicle index; `None` until its autopilot has been heard.
    routes: Mutex<Vec<Option<Route>>>,
    /// One sequence for everything this system sends (MAVLink counts per sender).
    sequence: AtomicU8,
    sent: Vec<AtomicU64>,
    received: Vec<AtomicU64>,
    /// Valid frames from other systems or components, and malformed data.
    ignored: AtomicU64,
}

impl Link {
    pub async fn bind(endpoints: &[Endpoint], vehicles: usize) -> Result<Link, FleetError> {
        let mut sockets = Vec::with_capacity(endpoints.len());
        let mut remotes = Vec::new();
        for endpoint in endpoints {
            let listen = match *endpoint {
                Endpoint::Udp { listen } => listen,
                Endpoint::UdpOut { remote } => {
                    let unspecified: std::net::IpAddr = match remote {
                        SocketAddr::V4(_) => std::net::Ipv4Addr::UNSPECIFIED.into(),
                        SocketAddr::V6(_) => std::net::Ipv6Addr::UNSPECIFIED.into(),
                    };
                    remotes.push(Route { socket: sockets.len(), addr: remote });
                    SocketAddr::new(unspecified, 0)
                }
            };
            let socket = UdpSocket::bind(listen)
                .await
                .map_err(|source| FleetError::Bind {
                    addr: listen,
                    source,
                })?;
            tracing::debug!(%listen, "listening");
            sockets.push(socket);
        }
        Ok(Link {
            sockets,
            remotes,
            routes: Mutex::new(vec![None; vehicles]),
            sequence: AtomicU8::new(0),
            sent: (0..vehicles).map(|_| AtomicU64::new(0)).collect(),
            received: (0..vehicles).map(|_| AtomicU64::new(0)).collect(),
            ignored: AtomicU64::new(0),
        })
    }

    pub fn sockets(&self) -> usize {
        self.sockets.len()
    }

    fn routes(&self) -> std::sync::MutexGuard<'_, Vec<Option<Route>>> {
        self.routes.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Where `vehicle` was last heard from.
    pub fn address(&self, vehicle: usize) -> Option<SocketAddr> {
        self.routes()
            .get(vehicle)
            .copied()
            .flatten()
            .map(|r| r.addr)
    }

    /// Sends `msg` to `vehicle`'s last known address. False when it has not been heard yet
    /// or the socket refused the datagram (a full send buffer counts as a lost packet: every
    /// protocol on top retries or streams).
    pub fn send(&self, vehicle: usize, msg: &MavMessage) -> bool {
        let Some(route) = self.routes().get(vehicle).copied().flatten() else {
            return false;
        };
        let ok = self.send_to(route, msg);
        if ok {
            self.sent[vehicle].fetch_add(1, Ordering::Relaxed);
        }
        ok
    }

    /// Sends `msg` once to every distinct known address (vehicles behind one router share one)
    /// and to every `UdpOut` remote.
    pub fn send_to_all(&self, msg: &MavMessage) {
        let mut routes: Vec<Route> = self.routes().iter().flatten().copied().collect();
        routes.extend(&self.remotes);
        routes.sort_by_key(|r| (r.socket, r.addr));
        routes.dedup();
        for route in routes {
            self.send_to(route, msg);
        }
    }

    fn send_to(&self, route: Route, msg: &MavMessage) -> bool {
        let Some(bytes) = encode(self.sequence.fetch_add(1, Ordering::Relaxed), msg) else {
            return false;
        };
        match self.sockets[route.socket].try_send_to(&bytes, route.addr) {
            Ok(_) => true,
            Err(e) => {
                tracing::debug!(addr = %route.addr, message = msg.message_name(), "send failed: {e}");
                false
            }
        }
    }

    /// Waits for the next datagram on `socket` and returns its frames as (vehicle index,
    /// message), learning each sender's route. Frames of other systems or components are
    /// counted as ignored.
    pub async fn recv(&self, socket: usize, buf: &mut [u8]) -> Vec<(usize, MavMessage)> {
        let (len, from) = match self.sockets[socket].recv_from(buf).await {
            Ok(r) => r,
            Err(e) => {
                tracing::debug!("UDP receive error: {e}");
                return Vec::new();
            }
        };
        let mut out = Vec::new();
        let (frames, malformed) = decode(&buf[..len]);
        self.ignored.fetch_add(malformed, Ordering::Relaxed);
        for (header, msg) in frames {
            let Some(vehicle) = vehicle_of(&header, self.sent.len()) else {
                tracing::debug!(%from, system_id = header.system_id, component_id = header.component_id, message = msg.message_name(), "frame from outside the fleet ignored");
                self.ignored.fetch_add(1, Ordering::Relaxed);
                continue;
            };
            let route = Some(Route { socket, addr: from });
            let previous = std::mem::replace(&mut self.routes()[vehicle], route);
            if previous != route {
                tracing::debug!(vehicle, system_id = system_id(vehicle), %from, "route learned");
            }
            self.received[vehicle].fetch_add(1, Ordering::Relaxed);
            out.push((vehicle, msg));
        }
        if malformed > 0 {
            tracing::debug!(%from, malformed, "malformed MAVLink data dropped");
        }
        out
    }

    /// (sent, received) messages of `vehicle`.
    pub fn counts(&self, vehicle: usize) -> (u64, u64) {
        (
            self.sent[vehicle].load(Ordering::Relaxed),
            self.received[vehicle].load(Ordering::Relaxed),
        )
    }

    pub fn ignored(&self) -> u64 {
        self.ignored.load(Ordering::Relaxed)
    }
}

/// One MAVLink 2 frame from the executor's identity.
fn encode(sequence: u8, msg: &MavMessage) -> Option<Vec<u8>> {
    let header = MavHeader {
        system_id: OWN_SYSTEM_ID.into(),
        component_id: OWN_COMPONENT_ID,
        sequence,
    };
    let mut buf = Vec::with_capacity(mavlink::consts::MAX_FRAME_SIZE);
    match mavlink::write_versioned_msg(&mut buf, MavlinkVersion::V2, header, msg) {
        Ok(_) => Some(buf),
        Err(e) => {
            tracing::error!(message = msg.message_name(), "cannot encode: {e}");
            None
        }
    }
}

/// Every valid MAVLink 1/2 frame in a datagram, and a count of what was unusable: frames that
/// do not parse (unknown message, bad enum value), or 1 for a datagram without any frame.
/// (Junk between frames and frames with a bad CRC are skipped by the reader itself.)
fn decode(datagram: &[u8]) -> (Vec<(MavHeader, MavMessage)>, u64) {
    let mut reader = MavlinkReader::new(datagram);
    let (mut frames, mut malformed) = (Vec::new(), 0);
    loop {
        match reader.read_any_message::<MavMessage>() {
            Ok(frame) => frames.push(frame),
            Err(MessageReadError::Parse(_)) => malformed += 1,
            // The end of the datagram; a truncated last frame ends here too.
            Err(MessageReadError::Io(_)) => break,
        }
    }
    if frames.is_empty() && malformed == 0 && !datagram.is_empty() {
        malformed = 1; // no frame start at all
    }
    (frames, malformed)
}

/// The fleet index of a frame's sender: vehicle `i` is system `i + 1`, and only its
/// autopilot component speaks for it.
fn vehicle_of(header: &MavHeader, vehicles: usize) -> Option<usize> {
    let index = usize::try_from(header.system_id).ok()?.checked_sub(1)?;
    (index < vehicles && header.component_id == AUTOPILOT_COMPONENT_ID).then_some(index)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::HEARTBEAT_DATA;

    fn frame(system_id: u8, component_id: u8, seq: u8) -> Vec<u8> {
        let header = MavHeader {
            system_id: system_id.into(),
            component_id,
            sequence: seq,
        };
        let mut buf = Vec::new();
        mavlink::write_versioned_msg(
            &mut buf,
            MavlinkVersion::V2,
            header,
            &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()),
        )
        .unwrap();
        buf
    }

    #[test]
    fn decode_keeps_valid_frames_and_counts_garbage() {
        let mut datagram = b"junk".to_vec();
        datagram.extend(frame(2, 1, 7));
        let mut bad_crc = frame(3, 1, 8);
        *bad_crc.last_mut().unwrap() ^= 0xFF;
        datagram.extend(&bad_crc);
        datagram.extend(frame(3, 1, 9));
        datagram.extend([0xFD, 9, 0]); // truncated
        let (frames, malformed) = decode(&datagram);
        // The reader skips a frame with a bad CRC and resynchronises on the next one.
        assert_eq!(
            frames.iter().map(|(h, _)| h.sequence).collect::<Vec<_>>(),
            [7, 9]
        );
        assert_eq!(malformed, 0);
        assert_eq!(decode(b"no mavlink here").0.len(), 0);
        assert_eq!(decode(b"no mavlink here").1, 1);
        assert_eq!(
            decode(&[0xFD; 300]).0.len(),
            0,
            "no panic on magic-only junk"
        );
    }

    #[test]
    fn encode_uses_the_gcs_identity() {
        let bytes = encode(42, &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())).unwrap();
        let (frames, _) = decode(&bytes);
        let h = frames[0].0;
        assert_eq!((h.system_id, h.component_id, h.sequence), (255, 190, 42));
    }

    #[test]
    fn only_autopilots_of_the_fleet_are_vehicles() {
        let h = |system_id: u32, component_id: u8| MavHeader {
            system_id,
            component_id,
            sequence: 0,
        };
        assert_eq!(vehicle_of(&h(1, 1), 3), Some(0));
        assert_eq!(vehicle_of(&h(3, 1), 3), Some(2));
        assert_eq!(vehicle_of(&h(4, 1), 3), None, "beyond the fleet");
        assert_eq!(vehicle_of(&h(0, 1), 3), None);
        assert_eq!(
            vehicle_of(&h(255, 190), 3),
            None,
            "our own echo through a router"
        );
        assert_eq!(vehicle_of(&h(2, 100), 3), None, "a camera on vehicle 2");
    }

    #[tokio::test]
    async fn routes_are_learned_per_system_id_on_a_shared_socket() {
        let any: SocketAddr = "127.0.0.1:0".parse().unwrap();
        let link = Link::bind(&[Endpoint::Udp { listen: any }], 3)
            .await
            .unwrap();
        let port = link.sockets[0].local_addr().unwrap();
        assert!(
            !link.send(0, &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())),
            "no route yet"
        );
        // Two "vehicles" behind different source sockets, talking to the one fleet socket.
        let (a, b) = (
            std::net::UdpSocket::bind(any).unwrap(),
            std::net::UdpSocket::bind(any).unwrap(),
        );
        a.send_to(&frame(1, 1, 0), port).unwrap();
        b.send_to(&[frame(3, 1, 0), frame(7, 1, 0)].concat(), port)
            .unwrap();
        let mut buf = vec![0u8; 65_536];
        let first = link.recv(0, &mut buf).await;
        let second = link.recv(0, &mut buf).await;
        let mut heard: Vec<usize> = first.iter().chain(&second).map(|(v, _)| *v).collect();
        heard.sort();
        assert_eq!(heard, [0, 2]);
        assert_eq!(link.address(0), Some(a.local_addr().unwrap()));
        assert_eq!(link.address(2), Some(b.local_addr().unwrap()));
        assert_eq!(link.address(1), None);
        assert_eq!(link.ignored(), 1, "sysid 7 is not in a fleet of 3");
        assert!(link.send(2, &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())));
        b.set_read_timeout(Some(std::time::Duration::from_secs(5)))
            .unwrap();
        let mut got = [0u8; 512];
        let (len, _) = b.recv_from(&mut got).unwrap();
        assert_eq!(decode(&got[..len]).0[0].0.system_id, 255);
        assert_eq!(link.counts(2), (1, 1));
    }
}
