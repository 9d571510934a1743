//! The radio: UDP sockets, MAVLink 2 framing and signing, and routing by (network, system id).
//!
//! Owns the bound sockets (one per [`Endpoint`], each on the network it was given for),
//! encoding what the executor sends (MAVLink 2, as its own [`Identity`], signed when a key is
//! configured), decoding what arrives (MAVLink 1 or 2; malformed frames are dropped and logged
//! at debug), the per-vehicle message counters, and the [`Ingress`] that judges each frame
//! (pinned routes, signatures).
//!
//! Vehicles are keyed by network and system id, not by socket: one socket may carry many
//! system ids of its network (behind mavlink-router, or with every PX4 instance sending to one
//! port), and each network has ids of its own. A vehicle's route is the socket and source
//! address its autopilot (component 1) was pinned to (see `ingress`).

use super::error::FleetError;
use super::ingress::{Ingress, Route, Verdict};
use super::Endpoint;
use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, Message, SigningData};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use swarm_px4::signing::{self, SigningKey};
use swarm_px4::{lock, udp, Clock};
use swarm_px4::{Layout, NetworkId};
use tokio::net::UdpSocket;

/// Our link id in signatures (one link: the receivers tell our streams apart by system and
/// component id).
const LINK_ID: u8 = 0;

/// Who the executor is on the air: its system id and MAV_COMP_ID_MISSIONPLANNER (190), the
/// component of a ground station, which is what PX4 expects of a GCS; the system id (not QGC's
/// 255, not MAVSDK's 245) tells us apart from other ground stations on the same vehicles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Identity {
    pub system_id: u8,
    pub component_id: u8,
}

impl Identity {
    pub const COMPONENT_ID: u8 = 190;
}

/// The executor's HEARTBEAT: a ground station (MAV_TYPE_GCS), which is how PX4 tells one.
pub(crate) fn gcs_heartbeat() -> MavMessage {
    use mavlink::dialects::common::{MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA};
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// A received frame the fleet acts on.
#[derive(Debug, Clone)]
pub(crate) struct Received {
    pub vehicle: usize,
    pub msg: MavMessage,
    /// Only proof of life (an unsigned HEARTBEAT on a signed link): nothing else is taken from it.
    pub alive_only: bool,
}

/// Frames claiming one vehicle that were not believed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Refused {
    /// Not from it: another address, or (signed) a bad or missing signature.
    pub spoofed: u64,
    pub bad_signatures: u64,
    /// Unsigned on a signed link (unsigned HEARTBEATs, which are not spoofed, included).
    pub unsigned: u64,
}

pub(crate) struct Link {
    sockets: Vec<UdpSocket>,
    /// The network of each socket.
    networks: Vec<NetworkId>,
    /// The `UdpOut` endpoints' remotes: the HEARTBEAT goes there before anyone is heard.
    remotes: Vec<Route>,
    identity: Identity,
    ingress: Mutex<Ingress>,
    /// Signs what is sent and verifies what arrives (with a key).
    signer: Option<SigningData>,
    /// One sequence for everything this system sends (MAVLink counts per sender); held while a
    /// frame is encoded and sent, so that signature timestamps leave in increasing order.
    sequence: Mutex<u8>,
    clock: Clock,
    sent: Vec<AtomicU64>,
    received: Vec<AtomicU64>,
    /// Valid frames from other systems or components, and malformed data.
    ignored: AtomicU64,
}

/// What [`Link::bind`] needs besides the endpoints.
pub(crate) struct LinkSetup<'a> {
    pub layout: Layout,
    pub identity: Identity,
    pub key: Option<&'a SigningKey>,
    /// Operator-fixed addresses: (vehicle index, address).
    pub fixed: &'a [(usize, std::net::SocketAddr)],
    pub lost_after_s: f64,
    pub clock: Clock,
}

/// The sockets of every network's endpoints (index = network), the network of each, and the
/// routes of the `UdpOut` remotes (who is spoken to first).
pub(crate) struct Bound {
    pub sockets: Vec<UdpSocket>,
    pub networks: Vec<NetworkId>,
    pub remotes: Vec<Route>,
}

/// One socket per endpoint of each network; a network's `vehicles_per_network` vehicles are
/// shared among its sockets (for the buffer's warning).
pub(crate) async fn bind_endpoints(
    networks: &[Vec<Endpoint>],
    vehicles_per_network: usize,
) -> Result<Bound, FleetError> {
    let mut sockets = Vec::new();
    let mut of = Vec::new();
    let mut remotes = Vec::new();
    let endpoints = networks.iter().enumerate().flat_map(|(k, e)| {
        let per_socket = vehicles_per_network.div_ceil(e.len().max(1));
        e.iter().map(move |e| (NetworkId(k), e, per_socket))
    });
    for (network, endpoint, per_socket) in endpoints {
        let listen = match *endpoint {
            Endpoint::Udp { listen } => listen,
            Endpoint::UdpOut { remote } => {
                let unspecified: std::net::IpAddr = match remote {
                    SocketAddr::V4(_) => std::net::Ipv4Addr::UNSPECIFIED.into(),
                    SocketAddr::V6(_) => std::net::Ipv6Addr::UNSPECIFIED.into(),
                };
                remotes.push(Route { network, socket: sockets.len(), addr: remote });
                SocketAddr::new(unspecified, 0)
            }
        };
        let socket = udp::bind(listen, per_socket).await.map_err(|source| FleetError::Bind { addr: listen, source })?;
        tracing::debug!(%listen, %network, "listening");
        sockets.push(socket);
        of.push(network);
    }
    Ok(Bound { sockets, networks: of, remotes })
}

impl Link {
    pub async fn bind(networks: &[Vec<Endpoint>], setup: LinkSetup<'_>) -> Result<Link, FleetError> {
        let Bound { sockets, networks, remotes } = bind_endpoints(networks, setup.layout.per_network()).await?;
        let n = setup.layout.vehicles();
        Ok(Link {
            sockets,
            networks,
            remotes,
            identity: setup.identity,
            ingress: Mutex::new(Ingress::new(
                setup.layout,
                setup.fixed,
                setup.key.is_some(),
                setup.lost_after_s,
                setup.clock.speedup(),
            )),
            signer: setup.key.map(|k| k.signer(LINK_ID)),
            sequence: Mutex::new(0),
            clock: setup.clock,
            sent: (0..n).map(|_| AtomicU64::new(0)).collect(),
            received: (0..n).map(|_| AtomicU64::new(0)).collect(),
            ignored: AtomicU64::new(0),
        })
    }

    pub fn sockets(&self) -> usize {
        self.sockets.len()
    }

    pub fn identity(&self) -> Identity {
        self.identity
    }

    pub fn signed(&self) -> bool {
        self.signer.is_some()
    }

    /// Where `vehicle`'s route is pinned.
    pub fn address(&self, vehicle: usize) -> Option<std::net::SocketAddr> {
        lock(&self.ingress).route(vehicle).map(|r| r.addr)
    }

    /// Sends `msg` to `vehicle`'s route. False when it has none yet or the socket refused the
    /// datagram (a full send buffer counts as a lost packet: every protocol on top retries or
    /// streams).
    pub fn send(&self, vehicle: usize, msg: &MavMessage) -> bool {
        let route = lock(&self.ingress).route(vehicle);
        self.send_on(vehicle, route, msg)
    }

    /// Every vehicle's route (index = vehicle), taken under one lock of the ingress that the
    /// receivers hold for every datagram: for a sender of many messages at once.
    pub fn routes(&self) -> Vec<Option<Route>> {
        let ingress = lock(&self.ingress);
        (0..self.sent.len()).map(|v| ingress.route(v)).collect()
    }

    /// [`Link::send`] on a route already looked up (`None`: not heard yet, nothing sent).
    pub fn send_on(&self, vehicle: usize, route: Option<Route>, msg: &MavMessage) -> bool {
        let Some(route) = route else {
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
        let mut routes: Vec<Route> = lock(&self.ingress).routes().collect();
        routes.extend(&self.remotes);
        routes.sort_by_key(|r| (r.socket, r.addr));
        routes.dedup();
        for route in routes {
            self.send_to(route, msg);
        }
    }

    fn send_to(&self, route: Route, msg: &MavMessage) -> bool {
        let mut sequence = lock(&self.sequence);
        let header = MavHeader {
            system_id: self.identity.system_id.into(),
            component_id: self.identity.component_id,
            sequence: *sequence,
        };
        *sequence = sequence.wrapping_add(1);
        let Some(bytes) = signing::encode(header, msg, self.signer.as_ref()) else {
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

    /// Waits for the next datagram on `socket` and returns the frames the fleet acts on (see
    /// [`Link::judge`]).
    pub async fn recv(&self, socket: usize, buf: &mut [u8]) -> Vec<Received> {
        let (len, from) = match self.sockets[socket].recv_from(buf).await {
            Ok(r) => r,
            Err(e) => {
                tracing::debug!("UDP receive error: {e}");
                return Vec::new();
            }
        };
        self.judge(&buf[..len], Route { network: self.networks[socket], socket, addr: from })
    }

    /// Decodes a datagram from `from` and judges each frame ([`Ingress`]); frames of other
    /// systems or components and malformed data are counted as ignored, spoofed ones by the
    /// ingress.
    pub fn judge(&self, datagram: &[u8], from: Route) -> Vec<Received> {
        let (frames, malformed) = signing::decode(datagram, self.signer.as_ref());
        self.ignored.fetch_add(malformed, Ordering::Relaxed);
        if malformed > 0 {
            tracing::debug!(from = %from.addr, malformed, "malformed MAVLink data dropped");
        }
        let now = self.clock.now_s();
        let mut out = Vec::new();
        let mut ingress = lock(&self.ingress);
        for frame in frames {
            let (vehicle, alive_only) = match ingress.judge(&frame.header, &frame.msg, frame.signature, from, now) {
                Verdict::Accept(v) => (v, false),
                Verdict::Alive(v) => (v, true),
                Verdict::Spoofed(_) => continue,
                Verdict::Ignored => {
                    tracing::debug!(from = %from.addr, system_id = frame.header.system_id, component_id = frame.header.component_id, message = frame.msg.message_name(), "frame ignored");
                    self.ignored.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
            };
            self.received[vehicle].fetch_add(1, Ordering::Relaxed);
            out.push(Received { vehicle, msg: frame.msg, alive_only });
        }
        out
    }

    /// (sent, received) messages of `vehicle`.
    pub fn counts(&self, vehicle: usize) -> (u64, u64) {
        (self.sent[vehicle].load(Ordering::Relaxed), self.received[vehicle].load(Ordering::Relaxed))
    }

    /// The frames claiming `vehicle` that were not believed.
    pub fn refused(&self, vehicle: usize) -> Refused {
        let ingress = lock(&self.ingress);
        Refused {
            spoofed: ingress.spoofed(vehicle),
            bad_signatures: ingress.bad_signatures(vehicle),
            unsigned: ingress.unsigned(vehicle),
        }
    }

    pub fn ignored(&self) -> u64 {
        self.ignored.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::HEARTBEAT_DATA;
    use std::net::SocketAddr;

    const US: Identity = Identity { system_id: 200, component_id: Identity::COMPONENT_ID };

    fn frame(system_id: u8, component_id: u8, seq: u8) -> Vec<u8> {
        let header = MavHeader { system_id: system_id.into(), component_id, sequence: seq };
        signing::encode(header, &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()), None).unwrap()
    }

    async fn link(vehicles: usize, key: Option<&SigningKey>) -> Link {
        let any: SocketAddr = "127.0.0.1:0".parse().unwrap();
        let layout = Layout::one_network(vehicles).unwrap();
        let setup = LinkSetup { layout, identity: US, key, fixed: &[], lost_after_s: 2.0, clock: Clock::start(1.0) };
        Link::bind(&[vec![Endpoint::Udp { listen: any }]], setup).await.unwrap()
    }

    #[tokio::test]
    async fn routes_are_pinned_per_system_id_on_a_shared_socket() {
        let any: SocketAddr = "127.0.0.1:0".parse().unwrap();
        let link = link(3, None).await;
        let port = link.sockets[0].local_addr().unwrap();
        assert!(!link.send(0, &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())), "no route yet");
        // Two "vehicles" behind different source sockets, talking to the one fleet socket.
        let (a, b) = (std::net::UdpSocket::bind(any).unwrap(), std::net::UdpSocket::bind(any).unwrap());
        a.send_to(&frame(1, 1, 0), port).unwrap();
        b.send_to(&[frame(3, 1, 0), frame(7, 1, 0)].concat(), port).unwrap();
        let mut buf = vec![0u8; 65_536];
        let first = link.recv(0, &mut buf).await;
        let second = link.recv(0, &mut buf).await;
        let mut heard: Vec<usize> = first.iter().chain(&second).map(|r| r.vehicle).collect();
        heard.sort();
        assert_eq!(heard, [0, 2]);
        assert_eq!(link.address(0), Some(a.local_addr().unwrap()));
        assert_eq!(link.address(2), Some(b.local_addr().unwrap()));
        assert_eq!(link.address(1), None);
        assert_eq!(link.ignored(), 1, "sysid 7 is not in a fleet of 3");
        // b now claims vehicle 0: refused, counted, the route stays.
        b.send_to(&frame(1, 1, 1), port).unwrap();
        assert!(link.recv(0, &mut buf).await.is_empty());
        assert_eq!((link.refused(0).spoofed, link.refused(0).bad_signatures), (1, 0));
        assert_eq!(link.address(0), Some(a.local_addr().unwrap()));
        assert!(link.send(2, &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())));
        b.set_read_timeout(Some(std::time::Duration::from_secs(5))).unwrap();
        let mut got = [0u8; 512];
        let (len, _) = b.recv_from(&mut got).unwrap();
        let h = signing::decode(&got[..len], None).0[0].header;
        assert_eq!((h.system_id, h.component_id), (200, 190), "our own identity");
        assert_eq!(link.counts(2), (1, 1));
    }

    #[tokio::test]
    async fn a_frame_counts_for_its_system_id_on_the_network_it_came_in_on() {
        // Network 0: vehicles 0, 1 (sysids 1, 2); network 1: vehicle 2 (sysid 1).
        let any: SocketAddr = "127.0.0.1:0".parse().unwrap();
        let layout = Layout::new(3, 2).unwrap();
        let setup =
            LinkSetup { layout, identity: US, key: None, fixed: &[], lost_after_s: 2.0, clock: Clock::start(1.0) };
        let networks = [vec![Endpoint::Udp { listen: any }], vec![Endpoint::Udp { listen: any }]];
        let link = Link::bind(&networks, setup).await.unwrap();
        let net1 = link.sockets[1].local_addr().unwrap();
        let vehicle = std::net::UdpSocket::bind(any).unwrap();
        let mut buf = vec![0u8; 65_536];
        // Sysid 2 is network 0's vehicle 1: on network 1 it is nobody's.
        vehicle.send_to(&frame(2, 1, 0), net1).unwrap();
        assert!(link.recv(1, &mut buf).await.is_empty());
        assert_eq!((link.ignored(), link.counts(1), link.address(1)), (1, (0, 0), None), "not credited to vehicle 1");
        // Sysid 1 on network 1 is vehicle 2, not network 0's vehicle 0.
        vehicle.send_to(&frame(1, 1, 1), net1).unwrap();
        let heard: Vec<usize> = link.recv(1, &mut buf).await.iter().map(|r| r.vehicle).collect();
        assert_eq!(heard, [2]);
        assert_eq!((link.counts(2), link.counts(0), link.address(0)), ((0, 1), (0, 0), None));
        assert_eq!(link.address(2), Some(vehicle.local_addr().unwrap()));
    }

    #[tokio::test]
    async fn with_a_key_everything_sent_is_signed() {
        let key = SigningKey::generate();
        let link = link(1, Some(&key)).await;
        let vehicle = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let from = Route { network: NetworkId(0), socket: 0, addr: vehicle.local_addr().unwrap() };
        let signer = key.signer(0);
        let signed = |seq| {
            let header = MavHeader { system_id: 1, component_id: 1, sequence: seq };
            signing::encode(header, &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()), Some(&signer)).unwrap()
        };
        assert!(link.judge(&frame(1, 1, 0), from).is_empty(), "unsigned does not pin");
        assert_eq!(link.judge(&signed(1), from).len(), 1);
        let alive = link.judge(&frame(1, 1, 2), from);
        assert!(alive[0].alive_only, "unsigned HEARTBEAT: proof of life only");
        link.sockets[0].writable().await.unwrap(); // try_send_to needs known readiness
        assert!(link.send(0, &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())));
        vehicle.set_read_timeout(Some(std::time::Duration::from_secs(5))).unwrap();
        let mut got = [0u8; 512];
        let (len, _) = vehicle.recv_from(&mut got).unwrap();
        let their_view = key.signer(1);
        assert_eq!(signing::decode(&got[..len], Some(&their_view)).0[0].signature, signing::Signature::Valid);
    }
}
