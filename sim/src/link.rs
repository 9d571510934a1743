//! The radio: UDP sockets, MAVLink 2 framing, and the link faults (loss, latency).
//!
//! Owns the sockets (one per vehicle, or one per network shared by its vehicles), the address
//! each socket replies to, encoding outgoing messages as MAVLink 2 frames (one frame per
//! datagram, each vehicle with its own sequence counter, component MAV_COMP_ID_AUTOPILOT1),
//! decoding received datagrams (MAVLink 1 or 2; malformed or unknown frames are dropped and
//! logged), routing them to vehicles, and per-vehicle packet loss and latency in both
//! directions.
//!
//! Reply address: a socket first sends to its configured remote; once it receives a valid
//! MAVLink frame it replies to that frame's source address instead (PX4 does the same), so a
//! client may listen on the remote port or send from anywhere.
//!
//! Signing ([`SitlConfig::signing_key`], or a key installed by SETUP_SIGNING): every frame sent
//! is signed (each socket is one PX4 link with its own link id); of what arrives, only validly
//! signed frames, and unsigned HEARTBEAT and RADIO_STATUS ([`signing::accepted_unsigned`]),
//! reach the vehicles; and only a validly signed frame moves the reply address, so a spoofer
//! cannot pull the telemetry to itself.
//!
//! SETUP_SIGNING for a vehicle on a socket keys (or, with the blank key, un-keys) that socket,
//! as PX4 keys the MAVLink instance it arrived on (`check_for_signing` in
//! `src/modules/mavlink/mavlink_sign_control.cpp`): an unkeyed link takes it unsigned, a keyed
//! one only validly signed (what [`admitted`] lets through). PX4 also writes the key to its SD
//! card; the stub keeps it for the life of the process.
//!
//! Networks ([`SitlConfig::vehicles_per_network`]): each network's vehicles have system ids of
//! their own, counting from 1, so no socket ever carries two networks: in the shared layout
//! each network has its socket, and a frame is dispatched by target system among the vehicles
//! of the network it came in on.
//!
//! The GCS link ([`SitlConfig::gcs`]), as PX4 SITL's link to a ground station on 14550: one
//! more socket per network, sending that network's vehicles' telemetry to the ground station
//! (and moving its reply address as the others do); what arrives there is dispatched by target
//! system among that network's vehicles and handled like anything else, and the replies go
//! back on the link the message came in on. Link faults model the executor's radio; the GCS
//! link has none.
//!
//! Loss is decided per MAVLink message by a ChaCha8 RNG seeded with the config seed, one
//! stream per vehicle and direction, so a run is reproducible for a given seed and traffic.
//! Latency is in sim seconds, turned into wall time with the speedup; a constant delay keeps
//! packet order.

use crate::config::{Fault, Ports, SitlConfig};
use crate::error::SitlError;
use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, Message, SigningData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use swarm_px4::signing::{self, Signature, SigningKey};
use swarm_px4::{lock, udp, Clock, Layout, VehicleAddr, AUTOPILOT_COMPONENT_ID};
use tokio::net::UdpSocket;
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;
use tokio::time::Instant;

/// Where a vehicle can be reached, for printing and for clients in tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VehicleEndpoint {
    pub index: usize,
    /// Its network and its system id there ([`swarm_px4::Layout::addr`]).
    pub addr: VehicleAddr,
    /// The stub's socket for this vehicle (shared by its network's vehicles in shared-port mode).
    pub local: SocketAddr,
    /// Where it sends until it hears from a client; `None`: nowhere, it waits for one.
    pub remote: Option<SocketAddr>,
}

/// Which link a message came in on, so its replies go back there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Link {
    /// The vehicle's radio socket (the executor's, or any client's).
    Radio,
    /// The ground station's ([`SitlConfig::gcs`]).
    Gcs,
}

/// A decoded message for one vehicle.
#[derive(Debug, Clone)]
pub(crate) struct Inbound {
    /// Sim time it arrived (after the link's latency): the world handles it at this time.
    pub at_s: f64,
    pub vehicle: usize,
    pub link: Link,
    pub header: MavHeader,
    pub msg: MavMessage,
}

/// Loss probability and latency of one vehicle's link (the same in both directions).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct LinkQuality {
    loss: f64,
    latency_s: f64,
}

/// Per-vehicle link quality from the fault list: entries apply in order, a `vehicle: None`
/// entry to every vehicle, so a later per-vehicle entry refines an earlier global one.
fn link_qualities(config: &SitlConfig) -> Vec<LinkQuality> {
    let mut q = vec![LinkQuality::default(); config.vehicles];
    let targets = |vehicle: Option<usize>| match vehicle {
        Some(v) => v..v + 1,
        None => 0..config.vehicles,
    };
    for fault in &config.faults {
        match *fault {
            Fault::PacketLoss { vehicle, probability } => targets(vehicle).for_each(|v| q[v].loss = probability),
            Fault::Latency { vehicle, seconds } => targets(vehicle).for_each(|v| q[v].latency_s = seconds),
            Fault::Silent { .. } | Fault::Dropout { .. } | Fault::BatteryFailure { .. } | Fault::Return { .. } => {}
        }
    }
    q
}

/// One socket, the address it currently sends to (`None` until a client is heard, when it
/// has no configured remote), and its signing state.
struct Socket {
    socket: UdpSocket,
    link_id: u8,
    peer: Mutex<Option<SocketAddr>>,
    signer: Mutex<Option<Arc<SigningData>>>,
}

impl Socket {
    /// Binds `listen`, first sending to `remote`; link ids as PX4's: one per MAVLink instance,
    /// here the socket's number `index`.
    /// `vehicles`: how many vehicles the socket carries (for its buffer's warning).
    async fn bind(
        listen: SocketAddr,
        remote: Option<SocketAddr>,
        index: usize,
        vehicles: usize,
        config: &SitlConfig,
    ) -> Result<Arc<Socket>, SitlError> {
        let socket = udp::bind(listen, vehicles).await.map_err(|source| SitlError::Bind { addr: listen, source })?;
        let local = socket.local_addr().map_err(|source| SitlError::Bind { addr: listen, source })?;
        tracing::debug!(%local, ?remote, "bound");
        let link_id = u8::try_from(index).unwrap_or(u8::MAX);
        Ok(Arc::new(Socket {
            socket,
            link_id,
            peer: Mutex::new(remote),
            signer: Mutex::new(config.signing_key.as_ref().map(|k| Arc::new(k.signer(link_id)))),
        }))
    }

    fn peer(&self) -> Option<SocketAddr> {
        *lock(&self.peer)
    }

    fn signer(&self) -> Option<Arc<SigningData>> {
        lock(&self.signer).clone()
    }

    /// SETUP_SIGNING: from now on sign with `key` (a fresh replay state), or not at all.
    fn rekey(&self, key: Option<SigningKey>) {
        tracing::info!(link_id = self.link_id, keyed = key.is_some(), "SETUP_SIGNING: link signing changed");
        *lock(&self.signer) = key.map(|k| Arc::new(k.signer(self.link_id)));
    }

    fn send(&self, bytes: &[u8]) {
        let Some(peer) = self.peer() else {
            return; // nobody to talk to yet
        };
        // Non-blocking: the world loop must not wait on the network. A full socket buffer
        // drops the datagram, as a congested UDP link would.
        if let Err(e) = self.socket.try_send_to(bytes, peer) {
            tracing::debug!(%peer, "UDP send failed, datagram dropped: {e}");
        }
    }
}

/// Wall-clock delay queue: items come out `delay` after they went in, in order.
struct DelayLine<T> {
    tx: mpsc::UnboundedSender<(Instant, T)>,
    delay: Duration,
}

impl<T: Send + 'static> DelayLine<T> {
    /// Spawns the task that releases items to `deliver`; it ends when the line is dropped.
    fn spawn(delay: Duration, mut deliver: impl FnMut(T) + Send + 'static) -> Self {
        let (tx, mut rx) = mpsc::unbounded_channel::<(Instant, T)>();
        tokio::spawn(async move {
            while let Some((due, item)) = rx.recv().await {
                tokio::time::sleep_until(due).await;
                deliver(item);
            }
        });
        Self { tx, delay }
    }

    fn push(&self, item: T) {
        // Fails only when the task is gone, i.e. during shutdown.
        let _ = self.tx.send((Instant::now() + self.delay, item));
    }
}

/// A direction of one vehicle's link: loss RNG and optional delay.
struct Path<T> {
    loss: f64,
    rng: ChaCha8Rng,
    delay: Option<DelayLine<T>>,
}

impl<T> Path<T> {
    fn new(seed: u64, stream: u64, loss: f64, delay: Option<DelayLine<T>>) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self { loss, rng, delay }
    }

    fn lost(&mut self) -> bool {
        self.loss > 0.0 && self.rng.gen_bool(self.loss)
    }
}

fn wall_delay(latency_s: f64, speedup: f64) -> Option<Duration> {
    (latency_s > 0.0).then(|| Duration::from_secs_f64(latency_s / speedup))
}

/// Encodes one message as a MAVLink 2 frame from `system_id`/autopilot, signed with `signer`.
pub(crate) fn encode(system_id: u8, sequence: u8, msg: &MavMessage, signer: Option<&SigningData>) -> Option<Vec<u8>> {
    let header = MavHeader { system_id: system_id.into(), component_id: AUTOPILOT_COMPONENT_ID, sequence };
    signing::encode(header, msg, signer)
}

/// What of a received frame reaches the vehicles, and whether it may move the reply address.
fn admitted(frame: &signing::Frame, signed_link: bool) -> (bool, bool) {
    match (signed_link, frame.signature) {
        (false, _) => (true, true),
        (true, Signature::Valid) => (true, true),
        (true, Signature::Unsigned) => (signing::accepted_unsigned(&frame.msg), false),
        (true, Signature::Invalid | Signature::Unchecked) => (false, false),
    }
}

/// The bound sockets, before the tasks start.
pub(crate) struct Network {
    sockets: Vec<Arc<Socket>>,
    /// The GCS link of each network (none without [`SitlConfig::gcs`]).
    gcs: Vec<Arc<Socket>>,
    /// Socket index of each vehicle.
    socket_of: Vec<usize>,
    quality: Vec<LinkQuality>,
    endpoints: Vec<VehicleEndpoint>,
}

impl Network {
    pub async fn bind(config: &SitlConfig, ids: Layout) -> Result<Network, SitlError> {
        let n = config.vehicles;
        let addr = |port: u16| SocketAddr::new(config.host, port);
        // (listen, remote) per socket; port 0 binds an ephemeral port.
        let offset = |base: u16, i: usize| if base == 0 { 0 } else { base + i as u16 };
        let (layout, socket_of): (Vec<(SocketAddr, Option<SocketAddr>)>, Vec<usize>) = match config.ports {
            Ports::Shared { port, remote } => (
                (0..ids.networks()).map(|k| (addr(offset(port, k)), remote.map(addr))).collect(),
                (0..n).map(|i| ids.addr(i).network.0).collect(),
            ),
            Ports::PerVehicle { listen_base, remote_base } => (
                (0..n).map(|i| (addr(offset(listen_base, i)), remote_base.map(|base| addr(base + i as u16)))).collect(),
                (0..n).collect(),
            ),
        };
        let mut sockets = Vec::with_capacity(layout.len());
        for &(listen, remote) in &layout {
            let vehicles = socket_of.iter().filter(|&&s| s == sockets.len()).count();
            sockets.push(Socket::bind(listen, remote, sockets.len(), vehicles, config).await?);
        }
        let mut gcs = Vec::new();
        if let Some(to) = config.gcs {
            for _ in 0..ids.networks() {
                let index = sockets.len() + gcs.len();
                gcs.push(Socket::bind(addr(0), Some(to), index, ids.per_network(), config).await?);
            }
        }
        let endpoints = (0..n)
            .map(|i| {
                let s = &sockets[socket_of[i]];
                VehicleEndpoint {
                    index: i,
                    addr: ids.addr(i),
                    local: s.socket.local_addr().unwrap_or(layout[socket_of[i]].0),
                    remote: s.peer(),
                }
            })
            .collect();
        Ok(Network { sockets, gcs, socket_of, quality: link_qualities(config), endpoints })
    }

    pub fn endpoints(&self) -> &[VehicleEndpoint] {
        &self.endpoints
    }

    /// Starts one receive task per socket, feeding `to_world`; returns the sending half.
    pub fn start(
        self,
        config: &SitlConfig,
        clock: Clock,
        to_world: mpsc::UnboundedSender<Inbound>,
        shutdown: watch::Receiver<bool>,
    ) -> (Outbound, Vec<JoinHandle<()>>) {
        let n = self.socket_of.len();
        let mut receivers = Vec::new();
        for (s, socket) in self.sockets.iter().enumerate() {
            let paths: Vec<Listener> = (0..n)
                .filter(|&v| self.socket_of[v] == s)
                .map(|v| {
                    let q = self.quality[v];
                    let delay = wall_delay(q.latency_s, config.speedup).map(|d| {
                        let tx = to_world.clone();
                        DelayLine::spawn(d, move |m: Inbound| {
                            let _ = tx.send(Inbound { at_s: clock.now_s(), ..m });
                        })
                    });
                    let path = Path::new(config.seed, 2 * v as u64 + 1, q.loss, delay);
                    Listener { vehicle: v, system_id: self.endpoints[v].addr.system_id, path }
                })
                .collect();
            let receiver = Receiver {
                socket: socket.clone(),
                link: Link::Radio,
                shared: matches!(config.ports, Ports::Shared { .. }),
                paths,
                to_world: to_world.clone(),
                clock,
            };
            receivers.push(tokio::spawn(receiver.run(shutdown.clone())));
        }
        for (network, gcs) in self.gcs.iter().enumerate() {
            let paths = (self.endpoints.iter().filter(|e| e.addr.network.0 == network))
                .map(|e| Listener {
                    vehicle: e.index,
                    system_id: e.addr.system_id,
                    path: Path::new(config.seed, 0, 0.0, None),
                })
                .collect();
            let receiver = Receiver {
                socket: gcs.clone(),
                link: Link::Gcs,
                shared: true,
                paths,
                to_world: to_world.clone(),
                clock,
            };
            receivers.push(tokio::spawn(receiver.run(shutdown.clone())));
        }
        let paths = (0..n)
            .map(|v| {
                let q = self.quality[v];
                let socket = self.sockets[self.socket_of[v]].clone();
                let delay = wall_delay(q.latency_s, config.speedup)
                    .map(|d| DelayLine::spawn(d, move |bytes: Vec<u8>| socket.send(&bytes)));
                Path::new(config.seed, 2 * v as u64, q.loss, delay)
            })
            .collect();
        let outbound = Outbound {
            sockets: self.sockets,
            gcs: self.gcs,
            socket_of: self.socket_of,
            addrs: self.endpoints.iter().map(|e| e.addr).collect(),
            paths,
            sequence: vec![0; n],
        };
        (outbound, receivers)
    }
}

/// The sending side, owned by the world loop.
pub(crate) struct Outbound {
    sockets: Vec<Arc<Socket>>,
    /// Each network's GCS link (none without one).
    gcs: Vec<Arc<Socket>>,
    socket_of: Vec<usize>,
    addrs: Vec<VehicleAddr>,
    paths: Vec<Path<Vec<u8>>>,
    sequence: Vec<u8>,
}

impl Outbound {
    /// Sends telemetry `msg` as vehicle `vehicle`: on its radio (subject to its link's loss
    /// and latency) and to the ground station.
    pub fn send(&mut self, vehicle: usize, msg: &MavMessage) {
        let seq = self.next_sequence(vehicle);
        self.radio(vehicle, seq, msg);
        self.to_gcs(vehicle, seq, msg);
    }

    /// Sends `msg` as vehicle `vehicle` back on the link that asked for it.
    pub fn reply(&mut self, link: Link, vehicle: usize, msg: &MavMessage) {
        let seq = self.next_sequence(vehicle);
        match link {
            Link::Gcs => self.to_gcs(vehicle, seq, msg),
            Link::Radio => self.radio(vehicle, seq, msg),
        }
    }

    /// To the ground station, on the vehicle's network's GCS link, if there is one.
    fn to_gcs(&self, vehicle: usize, seq: u8, msg: &MavMessage) {
        let addr = self.addrs[vehicle];
        if let Some(socket) = self.gcs.get(addr.network.0) {
            if let Some(bytes) = encode(addr.system_id, seq, msg, socket.signer().as_deref()) {
                socket.send(&bytes);
            }
        }
    }

    /// The sequence number of the vehicle's next message; it advances even for lost packets,
    /// so the receiver can see the loss.
    fn next_sequence(&mut self, vehicle: usize) -> u8 {
        let seq = self.sequence[vehicle];
        self.sequence[vehicle] = seq.wrapping_add(1);
        seq
    }

    fn radio(&mut self, vehicle: usize, seq: u8, msg: &MavMessage) {
        let path = &mut self.paths[vehicle];
        if path.lost() {
            return;
        }
        let socket = &self.sockets[self.socket_of[vehicle]];
        let Some(bytes) = encode(self.addrs[vehicle].system_id, seq, msg, socket.signer().as_deref()) else {
            return;
        };
        match &path.delay {
            Some(line) => line.push(bytes),
            None => socket.send(&bytes),
        }
    }
}

/// A vehicle a socket receives for: its index, its system id on the socket's network, and the
/// inbound path to it.
struct Listener {
    vehicle: usize,
    system_id: u8,
    path: Path<Inbound>,
}

struct Receiver {
    socket: Arc<Socket>,
    link: Link,
    shared: bool,
    /// The vehicles on this socket, all of one network.
    paths: Vec<Listener>,
    to_world: mpsc::UnboundedSender<Inbound>,
    clock: Clock,
}

impl Receiver {
    async fn run(mut self, mut shutdown: watch::Receiver<bool>) {
        let mut buf = vec![0u8; 65_536];
        loop {
            tokio::select! {
                r = self.socket.socket.recv_from(&mut buf) => match r {
                    Ok((len, from)) => self.datagram(&buf[..len], from),
                    Err(e) => tracing::debug!("UDP receive error: {e}"),
                },
                // A value or a dropped handle both mean stop.
                _ = shutdown.changed() => break,
            }
        }
    }

    fn datagram(&mut self, datagram: &[u8], from: SocketAddr) {
        let at_s = self.clock.now_s();
        let signer = self.socket.signer();
        let (frames, malformed) = signing::decode(datagram, signer.as_deref());
        if malformed > 0 {
            tracing::warn!(%from, len = datagram.len(), malformed, "malformed MAVLink data dropped");
        }
        for frame in frames {
            let (deliver, moves_peer) = admitted(&frame, signer.is_some());
            if !deliver {
                tracing::debug!(%from, system_id = frame.header.system_id, message = frame.msg.message_name(), signature = ?frame.signature, "frame refused: not validly signed");
                continue;
            }
            if moves_peer {
                *lock(&self.socket.peer) = Some(from);
            }
            let signing::Frame { header, msg, .. } = frame;
            if let MavMessage::SETUP_SIGNING(setup) = &msg {
                let ours = self.paths.iter().any(|l| l.system_id == setup.target_system);
                if ours && setup.target_component == AUTOPILOT_COMPONENT_ID {
                    self.socket.rekey(signing::requested_key(setup));
                }
                continue; // the link's business, not the vehicle's
            }
            // Shared socket: dispatch by target system (broadcasts and untargeted messages
            // go to every vehicle); own socket: everything goes to its vehicle, which ignores
            // what is addressed to others.
            let target = msg.target_system_id().filter(|&t| t != 0);
            for Listener { vehicle, system_id, path } in &mut self.paths {
                if self.shared && target.is_some_and(|t| t != *system_id) {
                    continue;
                }
                if path.lost() {
                    continue;
                }
                let inbound = Inbound { at_s, vehicle: *vehicle, link: self.link, header, msg: msg.clone() };
                match &path.delay {
                    Some(line) => line.push(inbound),
                    None => {
                        let _ = self.to_world.send(inbound);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::HEARTBEAT_DATA;

    #[test]
    fn frames_come_from_the_vehicles_autopilot() {
        let msg = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let (frames, malformed) = signing::decode(&encode(7, 42, &msg, None).unwrap(), None);
        let h = frames[0].header;
        assert_eq!((h.system_id, h.component_id, h.sequence, malformed), (7, AUTOPILOT_COMPONENT_ID, 42, 0));
    }

    #[test]
    fn a_signed_link_admits_signed_frames_and_unsigned_heartbeats_only() {
        use mavlink::dialects::common::COMMAND_LONG_DATA;
        let frame = |msg: MavMessage, signature| signing::Frame { header: MavHeader::default(), msg, signature };
        let hb = || MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let cmd = || MavMessage::COMMAND_LONG(COMMAND_LONG_DATA::default());
        assert_eq!(admitted(&frame(cmd(), Signature::Valid), true), (true, true));
        assert_eq!(admitted(&frame(hb(), Signature::Unsigned), true), (true, false));
        assert_eq!(admitted(&frame(cmd(), Signature::Unsigned), true), (false, false));
        assert_eq!(admitted(&frame(cmd(), Signature::Invalid), true), (false, false));
        assert_eq!(admitted(&frame(cmd(), Signature::Unchecked), false), (true, true));
    }

    #[test]
    fn link_quality_global_then_specific() {
        let config = SitlConfig {
            vehicles: 3,
            faults: vec![
                Fault::PacketLoss { vehicle: None, probability: 0.1 },
                Fault::PacketLoss { vehicle: Some(2), probability: 0.5 },
                Fault::Latency { vehicle: Some(0), seconds: 0.2 },
            ],
            ..Default::default()
        };
        let q = link_qualities(&config);
        assert_eq!(q[0], LinkQuality { loss: 0.1, latency_s: 0.2 });
        assert_eq!(q[1], LinkQuality { loss: 0.1, latency_s: 0.0 });
        assert_eq!(q[2], LinkQuality { loss: 0.5, latency_s: 0.0 });
    }

    #[test]
    fn loss_is_seeded_and_close_to_its_probability() {
        let draws = |seed| {
            let mut p: Path<()> = Path::new(seed, 0, 0.3, None);
            (0..10_000).filter(|_| p.lost()).count()
        };
        assert_eq!(draws(1), draws(1));
        let lost = draws(1);
        assert!((2700..3300).contains(&lost), "{lost}");
    }
}
